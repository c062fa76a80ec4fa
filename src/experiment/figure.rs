//! The experiment's figure: one panel per task, R_eval against the number of queries, a
//! mean ± standard-error band per method and the oracle line dashed; drawn once for SVG and
//! once for PNG by the same code.

use super::canvas::Canvas;
use super::results::TaskCurves;
use crate::files::write_atomic;
use crate::learner::MethodName;
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Size of one panel, in pixels.
const PANEL: (u32, u32) = (560, 420);
/// Height of one row of the legend under the panels.
const LEGEND_ROW: u32 = 32;
/// Width of one legend column (room for the longest method name).
const LEGEND_COLUMN_PX: u32 = 310;
/// Legend entries per row.
const LEGEND_COLUMNS: usize = 4;
/// Panel titles' text size in pixels. Text sizes are whole multiples of the PNG font's 8-pixel
/// cells, so that both formats show the same layout.
const TITLE_PX: u32 = 24;
/// Every other text's size in pixels.
const TEXT_PX: u32 = 16;
/// Panels per row at most.
const COLUMNS: usize = 4;

/// The colour of a method: fixed for the spec's methods so that figures compare.
fn colour(method: &str) -> RGBColor {
    const FIXED: [RGBColor; 8] = [
        RGBColor(120, 120, 120), // mairl
        RGBColor(31, 119, 180),  // gem
        RGBColor(255, 127, 14),  // gem-paper
        RGBColor(44, 160, 44),   // gem-no-prev
        RGBColor(148, 103, 189), // gem-full-graph
        RGBColor(140, 86, 75),   // gem-no-mappings
        RGBColor(227, 119, 194), // random-query
        RGBColor(23, 190, 207),  // request
    ];
    match MethodName::ALL.iter().position(|m| m.name() == method) {
        Some(index) => FIXED[index],
        None => {
            let c = Palette99::pick(method.len() + 8).to_rgba();
            RGBColor(c.0, c.1, c.2)
        }
    }
}

/// Writes `figure.svg` and `figure.png` into `dir`; returns their paths.
pub fn write(dir: &Path, curves: &[TaskCurves]) -> Result<(PathBuf, PathBuf)> {
    let size = figure_size(curves.len(), methods_of(curves).len() + 1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root, curves).map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
    }
    let mut canvas = Canvas::new(size.0, size.1);
    {
        let root = (&mut canvas).into_drawing_area();
        draw(&root, curves).map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
    }
    let (svg_path, png_path) = (dir.join("figure.svg"), dir.join("figure.png"));
    write_atomic(&svg_path, svg.as_bytes())?;
    write_atomic(&png_path, &canvas.to_png()?)?;
    Ok((svg_path, png_path))
}

fn grid(panels: usize) -> (usize, usize) {
    let columns = panels.clamp(1, COLUMNS);
    (panels.max(1).div_ceil(columns), columns)
}

/// Legend rows for `entries` entries.
fn legend_rows(entries: usize) -> u32 {
    entries.div_ceil(LEGEND_COLUMNS).max(1) as u32
}

fn figure_size(panels: usize, legend_entries: usize) -> (u32, u32) {
    let (rows, columns) = grid(panels);
    (
        // Wide enough for a full legend row even with one panel.
        (PANEL.0 * columns as u32).max(LEGEND_COLUMNS as u32 * LEGEND_COLUMN_PX),
        PANEL.1 * rows as u32 + LEGEND_ROW * legend_rows(legend_entries) + 16,
    )
}

/// The methods of the curves, in the spec's order.
fn methods_of(curves: &[TaskCurves]) -> Vec<&str> {
    let mut methods: Vec<&str> = curves
        .iter()
        .flat_map(|t| t.methods.iter().map(|(m, _)| m.as_str()))
        .collect();
    methods.sort_by_key(|m| {
        (
            MethodName::ALL.iter().position(|k| k.name() == *m),
            m.to_string(),
        )
    });
    methods.dedup();
    methods
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curves: &[TaskCurves],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (rows, columns) = grid(curves.len());
    let (panels_area, legend_area) = root.split_vertically(PANEL.1 * rows as u32);
    let (panels_area, _) = panels_area.split_horizontally(PANEL.0 * columns as u32);
    for (area, task) in panels_area.split_evenly((rows, columns)).iter().zip(curves) {
        draw_panel(area, task)?;
    }
    draw_legend(&legend_area, &methods_of(curves))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    task: &TaskCurves,
) -> DrawResult<DB> {
    let max_queries = task
        .methods
        .iter()
        .flat_map(|(_, points)| points.iter().map(|p| p.queries))
        .max()
        .unwrap_or(1)
        .max(1);
    let (mut low, mut high) = (0.0f64, 1.0f64);
    for (_, points) in &task.methods {
        for p in points.iter().filter(|p| p.mean.is_finite()) {
            low = low.min(p.mean - p.se);
            high = high.max(p.mean + p.se);
        }
    }
    if task.oracle.is_finite() {
        high = high.max(task.oracle);
    }
    let pad = 0.05 * (high - low);
    let y_range = (low - pad)..(high + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(&task.task, ("sans-serif", TITLE_PX))
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(84)
        .build_cartesian_2d(0f64..max_queries as f64, y_range)?;
    chart
        .configure_mesh()
        .x_desc("queries")
        .y_desc("R_eval")
        .x_labels(max_queries.min(6) + 1)
        .y_labels(6)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.1}"))
        .label_style(("sans-serif", TEXT_PX))
        .axis_desc_style(("sans-serif", TEXT_PX))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (method, points) in &task.methods {
        let colour = colour(method);
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.queries as f64, p.mean + p.se))
            .chain(
                points
                    .iter()
                    .rev()
                    .map(|p| (p.queries as f64, p.mean - p.se)),
            )
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            colour.mix(0.18).filled(),
        )))?;
        chart.draw_series(LineSeries::new(
            points.iter().map(|p| (p.queries as f64, p.mean)),
            colour.stroke_width(2),
        ))?;
    }
    if task.oracle.is_finite() {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, task.oracle), (max_queries as f64, task.oracle)],
            8,
            6,
            BLACK.stroke_width(2),
        ))?;
    }
    Ok(())
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    methods: &[&str],
) -> DrawResult<DB> {
    let style = ("sans-serif", TEXT_PX).into_font();
    let (width, _) = area.dim_in_pixel();
    let column_width = (width / LEGEND_COLUMNS as u32).max(LEGEND_COLUMN_PX) as i32;
    let position = |entry: usize| {
        let (row, column) = (entry / LEGEND_COLUMNS, entry % LEGEND_COLUMNS);
        (
            20 + column as i32 * column_width,
            LEGEND_ROW as i32 / 2 + 8 + row as i32 * LEGEND_ROW as i32,
        )
    };
    for (entry, method) in methods.iter().enumerate() {
        let (x, y) = position(entry);
        area.draw(&Rectangle::new(
            [(x, y - 3), (x + 36, y + 3)],
            colour(method).filled(),
        ))?;
        area.draw(&Text::new(
            method.to_string(),
            (x + 46, y - 8),
            style.clone(),
        ))?;
    }
    // The oracle line, dashed as in the panels.
    let (x, y) = position(methods.len());
    for dash in 0..3 {
        let left = x + dash * 14;
        area.draw(&PathElement::new(
            [(left, y), (left + 8, y)],
            BLACK.stroke_width(2),
        ))?;
    }
    area.draw(&Text::new("oracle".to_string(), (x + 46, y - 8), style))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::results::CurvePoint;

    #[test]
    fn the_figure_is_written_as_svg_and_png() {
        let point = |queries, mean| CurvePoint {
            queries,
            mean,
            se: 0.1,
            seeds: 3,
        };
        let curves: Vec<TaskCurves> = (1..=5)
            .map(|t| TaskCurves {
                task: format!("task{t}"),
                methods: vec![
                    ("mairl".into(), vec![point(1, 0.1), point(2, 0.1)]),
                    ("gem".into(), vec![point(1, 0.2), point(2, 0.8)]),
                ],
                oracle: 0.9,
            })
            .collect();
        let dir = tempfile::tempdir().expect("dir");
        let (svg, png) = write(dir.path(), &curves).expect("figure");
        let svg = std::fs::read_to_string(svg).expect("svg");
        assert!(svg.contains("task5") && svg.contains("oracle"));
        assert!(svg.contains("R_eval") && svg.contains("queries"));
        let png = std::fs::read(png).expect("png");
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(
            figure_size(5, 3),
            (4 * PANEL.0, 2 * PANEL.1 + LEGEND_ROW + 16)
        );
    }
}
