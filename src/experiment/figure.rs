//! The experiment's figure: a row of panels per task, R_eval against the number of queries.
//!
//! Eight methods in one panel cannot be told apart, and a mean over a few seeds of 0/1-like
//! outcomes jumps from one query to the next. So the methods are split into columns — GEM
//! against the paper's loop, GEM's ablations, GEM against the baselines — with GEM repeated in
//! each as the reference, and every curve is a running mean over the last few queries. Each
//! method keeps one colour and dash pattern everywhere; each column has a legend naming its
//! lines and the dashed oracle line. Laid out once on a [`Canvas`], written as SVG and PNG.

use super::axes::{Axis, Frame, TICK_PX};
use super::canvas::{Anchor, Canvas, Label, Pen, Rgb};
use super::font::{Fonts, Weight};
use super::results::{CurvePoint, TaskCurves};
use crate::files::write_atomic;
use anyhow::Result;
use gem_driver::MethodName;
use gem_learn::gem::Method;
use std::path::{Path, PathBuf};

/// Size of one panel (plot, its ticks and titles), pixels.
const PANEL: (f32, f32) = (400.0, 290.0);
/// The plot inside a panel: left, top, right and bottom insets, pixels.
const PLOT_INSETS: (f32, f32, f32, f32) = (50.0, 30.0, 18.0, 50.0);
/// Blank border around the figure, pixels.
const MARGIN: f32 = 16.0;
/// Room left of the first column for the y-axis titles, pixels.
const Y_TITLE_ROOM: f32 = 22.0;
/// Text sizes, pixels.
const HEADER_PX: f32 = 16.0;
const TITLE_PX: f32 = 14.0;
const TEXT_PX: f32 = 13.0;
/// Height of a legend or caption line, pixels.
const LINE_HEIGHT: f32 = 20.0;
/// Length of a legend's line sample, pixels.
const SAMPLE: f32 = 32.0;
const TEXT_COLOUR: Rgb = Rgb(40, 40, 40);
const BAND_OPACITY: f32 = 0.14;
const ORACLE: Pen = Pen {
    colour: Rgb::BLACK,
    width: 1.5,
    dash: &[10.0, 4.0],
};

const GEM: MethodName = MethodName::Gem(Method::Gem);

/// The columns: a title and its methods, GEM first as the reference.
const GROUPS: [(&str, &[MethodName]); 3] = [
    (
        "GEM vs the paper's loop",
        &[GEM, MethodName::Gem(Method::GemPaper)],
    ),
    (
        "GEM's ablations",
        &[
            GEM,
            MethodName::Gem(Method::GemNoPrev),
            MethodName::Gem(Method::GemFullGraph),
            MethodName::Gem(Method::GemNoMappings),
        ],
    ),
    (
        "GEM vs the baselines",
        &[
            GEM,
            MethodName::Mairl,
            MethodName::Gem(Method::RandomQuery),
            MethodName::Request,
        ],
    ),
];

const SOLID: &[f32] = &[];
const DASHED: &[f32] = &[7.0, 3.5];
const DASH_DOT: &[f32] = &[9.0, 3.0, 2.0, 3.0];
const DOTTED: &[f32] = &[2.0, 2.5];

/// How a method's line is drawn: fixed for the built-in methods so that figures compare, and
/// within every column each line has its own dash pattern as well as its own colour.
pub(super) fn pen(method: &str, place_in_column: usize) -> Pen {
    let known = |colour, dash| Pen {
        colour,
        width: 2.0,
        dash,
    };
    match MethodName::ALL.iter().find(|m| m.name() == method) {
        Some(&GEM) => Pen {
            width: 2.6,
            ..known(Rgb(31, 119, 180), SOLID)
        },
        Some(MethodName::Gem(Method::GemPaper)) => known(Rgb(230, 110, 0), DASHED),
        Some(MethodName::Gem(Method::GemNoPrev)) => known(Rgb(44, 160, 44), DASHED),
        Some(MethodName::Gem(Method::GemFullGraph)) => known(Rgb(148, 103, 189), DASH_DOT),
        Some(MethodName::Gem(Method::GemNoMappings)) => known(Rgb(140, 86, 75), DOTTED),
        Some(MethodName::Mairl) => known(Rgb(110, 110, 110), DASHED),
        Some(MethodName::Gem(Method::RandomQuery)) => known(Rgb(214, 39, 140), DASH_DOT),
        Some(MethodName::Request) => known(Rgb(0, 150, 160), DOTTED),
        _ => {
            const OTHERS: [Rgb; 4] = [
                Rgb(188, 189, 34),
                Rgb(214, 39, 40),
                Rgb(23, 190, 207),
                Rgb(127, 127, 127),
            ];
            const DASHES: [&[f32]; 4] = [SOLID, DASHED, DASH_DOT, DOTTED];
            known(
                OTHERS[place_in_column % OTHERS.len()],
                DASHES[place_in_column % DASHES.len()],
            )
        }
    }
}

/// Length of a legend's line sample for `dash`: whole repeats of the pattern ending on a dash,
/// at most [`SAMPLE`] long, so that every sample shows its pattern cleanly.
fn sample_length(dash: &[f32]) -> f32 {
    let (period, last_gap) = (
        dash.iter().sum::<f32>(),
        dash.last().copied().unwrap_or(0.0),
    );
    if period <= 0.0 {
        return SAMPLE;
    }
    let repeats = ((SAMPLE + last_gap) / period).floor().max(1.0);
    repeats * period - last_gap
}

/// One column of panels: its title and the methods it draws, in the methods' order.
#[derive(Debug, Clone, PartialEq)]
struct Column {
    title: String,
    methods: Vec<String>,
}

/// The methods of the curves, in the methods' order (the curves' own order).
fn methods_of(curves: &[TaskCurves]) -> Vec<String> {
    let builtin_place = |m: &str| MethodName::ALL.iter().position(|k| k.name() == m);
    let mut methods: Vec<(usize, String)> = curves
        .iter()
        .flat_map(|t| t.methods.iter())
        .map(|(m, _)| (builtin_place(m).unwrap_or(usize::MAX), m.clone()))
        .collect();
    methods.sort();
    methods.dedup();
    methods.into_iter().map(|(_, m)| m).collect()
}

/// The columns that have something to show: a group is drawn when a method other than its
/// reference ran; methods of no group get a column of their own.
fn columns(curves: &[TaskCurves]) -> Vec<Column> {
    let present = methods_of(curves);
    let ran = |m: &MethodName| present.iter().any(|p| p == m.name());
    let mut columns: Vec<Column> = GROUPS
        .iter()
        .filter(|(_, members)| members.iter().any(|m| *m != GEM && ran(m)))
        .map(|(title, members)| Column {
            title: title.to_string(),
            methods: members
                .iter()
                .filter(|m| ran(m))
                .map(|m| m.name().to_string())
                .collect(),
        })
        .collect();
    let grouped = |m: &String| GROUPS.iter().any(|(_, g)| g.iter().any(|k| k.name() == m));
    let others: Vec<String> = present.iter().filter(|m| !grouped(m)).cloned().collect();
    if !others.is_empty() {
        let reference = present.iter().filter(|m| *m == GEM.name()).cloned();
        columns.push(Column {
            title: "other methods".to_string(),
            methods: reference.chain(others).collect(),
        });
    }
    if columns.is_empty() && !present.is_empty() {
        columns.push(Column {
            title: "methods".to_string(),
            methods: present,
        });
    }
    columns
}

/// Queries of the running mean for a budget of `budget` queries: a tenth of it, at least 3.
fn window_of(budget: usize) -> usize {
    ((budget as f64 / 10.0).round() as usize).max(3)
}

/// A point of a drawn curve: the running mean of the mean and of the standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Smoothed {
    queries: f64,
    mean: f64,
    se: f64,
}

/// At each point, the average of the points of the last `window` queries (that point and
/// those less than `window` queries before it); points without a finite mean are left out.
fn running_mean(points: &[CurvePoint], window: usize) -> Vec<Smoothed> {
    let finite: Vec<&CurvePoint> = points.iter().filter(|p| p.mean.is_finite()).collect();
    finite
        .iter()
        .map(|p| {
            let recent: Vec<&&CurvePoint> = finite
                .iter()
                .filter(|q| q.queries <= p.queries && q.queries + window > p.queries)
                .collect();
            let n = recent.len() as f64;
            let se = |q: &&&CurvePoint| if q.se.is_finite() { q.se } else { 0.0 };
            Smoothed {
                queries: p.queries as f64,
                mean: recent.iter().map(|q| q.mean).sum::<f64>() / n,
                se: recent.iter().map(se).sum::<f64>() / n,
            }
        })
        .collect()
}

/// Points of a drawn curve over a budget of `budget` queries: about 60 of them, the first and
/// the last kept. A point a pixel or two from the next adds only jitter within the running
/// mean's window, and breaks the dash patterns that tell the lines apart.
fn thinned(curve: Vec<Smoothed>, budget: usize) -> Vec<Smoothed> {
    let stride = (budget / 60).max(1);
    let last = curve.len().saturating_sub(1);
    curve
        .into_iter()
        .enumerate()
        .filter(|(i, p)| *i == 0 || *i == last || (p.queries as usize).is_multiple_of(stride))
        .map(|(_, p)| p)
        .collect()
}

/// One task's row: its curves as drawn and the axes its panels share.
struct TaskRow<'a> {
    task: &'a TaskCurves,
    window: usize,
    curves: Vec<(&'a str, Vec<Smoothed>)>,
    x: Axis,
    y: Axis,
}

fn row<'a>(task: &'a TaskCurves, columns: &[Column]) -> TaskRow<'a> {
    let budget = task
        .methods
        .iter()
        .flat_map(|(_, points)| points.iter().map(|p| p.queries))
        .max()
        .unwrap_or(0);
    let window = window_of(budget);
    let drawn = |m: &str| columns.iter().any(|c| c.methods.iter().any(|k| k == m));
    let curves: Vec<(&str, Vec<Smoothed>)> = task
        .methods
        .iter()
        .filter(|(m, _)| drawn(m))
        .map(|(m, points)| (m.as_str(), thinned(running_mean(points, window), budget)))
        .collect();
    let values = curves
        .iter()
        .flat_map(|(_, c)| c.iter().flat_map(|p| [p.mean - p.se, p.mean + p.se]))
        .chain([task.oracle])
        .filter(|v| v.is_finite());
    let (low, high) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (low, high) = if low <= high { (low, high) } else { (0.0, 1.0) };
    let pad = 0.04 * (high - low);
    TaskRow {
        task,
        window,
        curves,
        x: Axis::from_zero(budget as f64, 5),
        y: Axis::covering(low - pad, high + pad, 6),
    }
}

/// A label in the figures' text colour, anchored at its start.
pub(super) fn text(text: impl Into<String>, at: [f32; 2], size: f32, weight: Weight) -> Label {
    Label {
        text: text.into(),
        at,
        size,
        weight,
        colour: TEXT_COLOUR,
        anchor: Anchor::Start,
        upwards: false,
    }
}

/// The horizontal axis' title, centred under the tick labels, `gap` pixels below them.
pub(super) fn x_title(
    canvas: &mut Canvas,
    frame: &Frame,
    title: impl Into<String>,
    size: f32,
    gap: f32,
) {
    let at = [
        frame.left + frame.width / 2.0,
        frame.top + frame.height + gap + TICK_PX + size,
    ];
    canvas.text(Label {
        anchor: Anchor::Middle,
        ..text(title, at, size, Weight::Regular)
    });
}

/// The vertical axis' title, reading upwards, centred beside the frame at `x`.
pub(super) fn y_title(
    canvas: &mut Canvas,
    frame: &Frame,
    title: impl Into<String>,
    x: f32,
    size: f32,
) {
    canvas.text(Label {
        anchor: Anchor::Middle,
        upwards: true,
        ..text(
            title,
            [x, frame.top + frame.height / 2.0],
            size,
            Weight::Regular,
        )
    });
}

/// A legend: a line sample and a name per entry, flowing into lines of `width` pixels.
/// Returns the entries' places (sample start, baseline) and the number of lines.
fn legend_places(entries: &[String], width: f32, fonts: &Fonts) -> (Vec<[f32; 2]>, usize) {
    let (mut x, mut line) = (0.0f32, 0usize);
    let mut places = Vec::new();
    for entry in entries {
        let extent = SAMPLE + 6.0 + fonts.width(entry, TEXT_PX, Weight::Regular);
        if x > 0.0 && x + extent > width {
            (x, line) = (0.0, line + 1);
        }
        places.push([x, line as f32 * LINE_HEIGHT]);
        x += extent + 18.0;
    }
    (places, line + 1)
}

/// `text` broken into lines of at most `width` pixels, at word boundaries.
fn wrapped(text: &str, width: f32, fonts: &Fonts) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(line)
                if fonts.width(&format!("{line} {word}"), TEXT_PX, Weight::Regular) <= width =>
            {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// What the lines, bands and dashed line are, under the panels.
fn caption(curves: &[TaskCurves]) -> String {
    let seeds = curves
        .iter()
        .flat_map(|t| {
            t.methods
                .iter()
                .flat_map(|(_, p)| p.iter().map(|p| p.seeds))
        })
        .max()
        .unwrap_or(0);
    format!(
        "R_eval of each method's goal choice after every query: the mean over seeds (up to \
         {seeds}), then its running mean over the last k queries (k in each row's axis title). \
         GEM (solid blue) is in every column as the reference; its shading is ± one standard error \
         over seeds, averaged the same way. Dashed black: the oracle line, the best R_eval \
         achievable."
    )
}

/// The whole figure on a canvas.
fn draw(curves: &[TaskCurves], fonts: &Fonts) -> Canvas {
    let columns = columns(curves);
    if columns.is_empty() {
        let mut canvas = Canvas::new(480, 80);
        canvas.text(text(
            "No results to plot.",
            [MARGIN, 44.0],
            TITLE_PX,
            Weight::Bold,
        ));
        return canvas;
    }
    let width = 2.0 * MARGIN + Y_TITLE_ROOM + PANEL.0 * columns.len() as f32;
    let with_oracle = curves.iter().any(|t| t.oracle.is_finite());
    let legends: Vec<(Vec<String>, Vec<[f32; 2]>, usize)> = columns
        .iter()
        .map(|column| {
            let mut entries = column.methods.clone();
            if with_oracle {
                entries.push("oracle".to_string());
            }
            let (places, lines) = legend_places(&entries, PANEL.0 - PLOT_INSETS.0, fonts);
            (entries, places, lines)
        })
        .collect();
    let legend_lines = legends
        .iter()
        .map(|(_, _, lines)| *lines)
        .max()
        .unwrap_or(1);
    let header = HEADER_PX + 14.0 + legend_lines as f32 * LINE_HEIGHT;
    let caption = wrapped(&caption(curves), width - 2.0 * MARGIN, fonts);
    let panels_top = MARGIN + header;
    let caption_top = panels_top + PANEL.1 * curves.len() as f32 + 8.0;
    let height = caption_top + LINE_HEIGHT * caption.len() as f32 + MARGIN;
    let mut canvas = Canvas::new(width.ceil() as u32, height.ceil() as u32);

    let columns_left = MARGIN + Y_TITLE_ROOM;
    for (index, (column, (entries, places, _))) in columns.iter().zip(&legends).enumerate() {
        let left = columns_left + PANEL.0 * index as f32 + PLOT_INSETS.0;
        canvas.text(text(
            &column.title,
            [left, MARGIN + HEADER_PX],
            HEADER_PX,
            Weight::Bold,
        ));
        let legend_top = MARGIN + HEADER_PX + 10.0 + TEXT_PX;
        for (place, entry) in entries.iter().enumerate() {
            let [x, y] = places[place];
            let (x, y) = (left + x, legend_top + y);
            let pen = match column.methods.iter().position(|m| m == entry) {
                Some(place) => pen(entry, place),
                None => ORACLE,
            };
            let mid = y - 0.32 * TEXT_PX;
            canvas.line(vec![[x, mid], [x + sample_length(pen.dash), mid]], pen);
            canvas.text(text(entry, [x + SAMPLE + 6.0, y], TEXT_PX, Weight::Regular));
        }
    }
    for (index, task) in curves.iter().enumerate() {
        let row = row(task, &columns);
        let top = panels_top + PANEL.1 * index as f32;
        for (place, column) in columns.iter().enumerate() {
            let left = columns_left + PANEL.0 * place as f32;
            draw_panel(&mut canvas, fonts, &row, column, [left, top], place == 0);
        }
    }
    for (line, words) in caption.iter().enumerate() {
        let y = caption_top + TEXT_PX + LINE_HEIGHT * line as f32;
        canvas.text(text(words, [MARGIN, y], TEXT_PX, Weight::Regular));
    }
    canvas
}

/// One panel at `[left, top]`: the row's task, the column's methods.
fn draw_panel(
    canvas: &mut Canvas,
    fonts: &Fonts,
    row: &TaskRow,
    column: &Column,
    [left, top]: [f32; 2],
    first: bool,
) {
    let (inset_left, inset_top, inset_right, inset_bottom) = PLOT_INSETS;
    let frame = Frame {
        left: left + inset_left,
        top: top + inset_top,
        width: PANEL.0 - inset_left - inset_right,
        height: PANEL.1 - inset_top - inset_bottom,
        x: row.x.clone(),
        y: row.y.clone(),
    };
    // The task in bold, the column after it: a panel says what it is even far from the header.
    let baseline = top + TITLE_PX + 4.0;
    canvas.text(text(
        &row.task.task,
        [frame.left, baseline],
        TITLE_PX,
        Weight::Bold,
    ));
    let after = frame.left + fonts.width(&format!("{} ", row.task.task), TITLE_PX, Weight::Bold);
    canvas.text(Label {
        colour: Rgb(110, 110, 110),
        ..text(&column.title, [after, baseline], TITLE_PX, Weight::Regular)
    });
    frame.draw(canvas);
    x_title(canvas, &frame, "queries", TEXT_PX, 12.0);
    if first {
        let title = format!("R_eval (running mean over {} queries)", row.window);
        y_title(canvas, &frame, title, left + 6.0, TEXT_PX);
    }
    let curves: Vec<(usize, &str, &Vec<Smoothed>)> = column
        .methods
        .iter()
        .enumerate()
        .filter_map(|(place, m)| {
            let found = row.curves.iter().find(|(name, _)| name == m);
            found.map(|(name, points)| (place, *name, points))
        })
        .collect();
    // One band, the reference's: more would bury the lines under each other.
    for (place, method, points) in curves.iter().filter(|(place, ..)| *place == 0) {
        let upper = points.iter().map(|p| frame.at(p.queries, p.mean + p.se));
        let lower = points
            .iter()
            .rev()
            .map(|p| frame.at(p.queries, p.mean - p.se));
        canvas.area(
            upper.chain(lower).collect(),
            pen(method, *place).colour,
            BAND_OPACITY,
        );
    }
    if row.task.oracle.is_finite() {
        let [x0, y] = frame.at(frame.x.low, row.task.oracle);
        let x1 = frame.left + frame.width;
        canvas.line(vec![[x0, y], [x1, y]], ORACLE);
        // Named at its left end, where learning curves are still low, above the line unless
        // that leaves the plot.
        let baseline = if y - frame.top > 16.0 {
            y - 4.0
        } else {
            y + 13.0
        };
        canvas.text(Label {
            colour: Rgb::BLACK,
            ..text("oracle", [x0 + 4.0, baseline], 11.0, Weight::Regular)
        });
    }
    // GEM, the reference, last: on top of the others.
    for (place, method, points) in curves.iter().rev() {
        let line = points.iter().map(|p| frame.at(p.queries, p.mean)).collect();
        canvas.line(line, pen(method, *place));
    }
}

/// Writes `figure.svg` and `figure.png` into `dir`; returns their paths.
pub fn write(dir: &Path, curves: &[TaskCurves]) -> Result<(PathBuf, PathBuf)> {
    let fonts = Fonts::embedded()?;
    let canvas = draw(curves, &fonts);
    let (svg_path, png_path) = (dir.join("figure.svg"), dir.join("figure.png"));
    write_atomic(&svg_path, canvas.to_svg().as_bytes())?;
    write_atomic(&png_path, &canvas.to_png(&fonts)?)?;
    Ok((svg_path, png_path))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(queries: usize, mean: f64) -> CurvePoint {
        CurvePoint {
            queries,
            mean,
            se: 0.1,
            seeds: 3,
        }
    }

    fn task(name: &str, methods: &[&str]) -> TaskCurves {
        TaskCurves {
            task: name.to_string(),
            methods: methods
                .iter()
                .map(|m| {
                    let points = (0..=20)
                        .map(|q| point(q, f64::from(q as u32 % 2)))
                        .collect();
                    (m.to_string(), points)
                })
                .collect(),
            oracle: 0.9,
        }
    }

    #[test]
    fn the_figure_is_written_as_svg_and_png() {
        let curves: Vec<TaskCurves> = (1..=5)
            .map(|t| task(&format!("task{t}"), &["mairl", "gem"]))
            .collect();
        let dir = tempfile::tempdir().expect("dir");
        let (svg, png) = write(dir.path(), &curves).expect("figure");
        let svg = std::fs::read_to_string(svg).expect("svg");
        assert!(svg.contains("task5") && svg.contains(">oracle</text>"));
        assert!(svg.contains("R_eval (running mean over 3 queries)") && svg.contains(">queries<"));
        let png = std::fs::read(png).expect("png");
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn the_same_curves_give_the_same_bytes() {
        let curves = vec![task("task1", &["gem", "gem-paper", "request"])];
        let (a, b) = (
            tempfile::tempdir().expect("dir"),
            tempfile::tempdir().expect("dir"),
        );
        let (svg_a, png_a) = write(a.path(), &curves).expect("figure");
        let (svg_b, png_b) = write(b.path(), &curves).expect("figure");
        let read = |p: &PathBuf| std::fs::read(p).expect("read");
        assert_eq!(read(&svg_a), read(&svg_b));
        assert_eq!(read(&png_a), read(&png_b));
    }

    #[test]
    fn the_png_text_is_set_in_the_embedded_face() {
        // A title's pixels: anti-aliased outlines leave many grey levels; a bitmap font none.
        let curves = vec![task("task1", &["gem", "mairl"])];
        let dir = tempfile::tempdir().expect("dir");
        let (_, png) = write(dir.path(), &curves).expect("figure");
        let pixmap = tiny_skia::Pixmap::decode_png(&std::fs::read(png).expect("png")).expect("png");
        let (x0, y0) = (MARGIN + Y_TITLE_ROOM + PLOT_INSETS.0, MARGIN);
        let mut levels = std::collections::BTreeSet::new();
        for x in x0 as u32..x0 as u32 + 150 {
            for y in y0 as u32..(y0 + HEADER_PX) as u32 + 4 {
                let p = pixmap.pixel(x, y).expect("pixel");
                if p.red() == p.green() && p.green() == p.blue() && p.red() < 250 {
                    levels.insert(p.red());
                }
            }
        }
        assert!(
            levels.len() > 20,
            "{} grey levels in the header",
            levels.len()
        );
    }

    #[test]
    fn methods_split_into_columns_with_gem_as_reference() {
        let all: Vec<&str> = MethodName::ALL.iter().map(|m| m.name()).collect();
        let all_columns = columns(&[task("task1", &all)]);
        let titles: Vec<&str> = all_columns.iter().map(|c| c.title.as_str()).collect();
        assert_eq!(
            titles,
            [
                "GEM vs the paper's loop",
                "GEM's ablations",
                "GEM vs the baselines"
            ]
        );
        for column in &all_columns {
            assert_eq!(column.methods[0], "gem");
        }
        // Every method is drawn, and no column repeats a dash pattern or a colour.
        for name in &all {
            assert!(
                all_columns
                    .iter()
                    .any(|c| c.methods.iter().any(|m| m == name)),
                "{name}"
            );
        }
        for column in &all_columns {
            let pens: Vec<Pen> = column
                .methods
                .iter()
                .enumerate()
                .map(|(i, m)| pen(m, i))
                .collect();
            for (i, a) in pens.iter().enumerate() {
                for b in &pens[i + 1..] {
                    assert!(a.dash != b.dash && a.colour != b.colour, "{}", column.title);
                }
            }
        }
        // Legend samples end on a dash.
        let samples: Vec<f32> = [SOLID, DASHED, DASH_DOT, DOTTED, ORACLE.dash]
            .iter()
            .map(|d| sample_length(d))
            .collect();
        assert_eq!(samples, [32.0, 28.0, 31.0, 29.0, 24.0]);
        // Only what ran: GEM and R0 make one column; an unknown method gets its own.
        let few = columns(&[task("task1", &["mairl", "gem", "mine", "another"])]);
        let titles: Vec<&str> = few.iter().map(|c| c.title.as_str()).collect();
        assert_eq!(titles, ["GEM vs the baselines", "other methods"]);
        assert_eq!(few[1].methods, ["gem", "another", "mine"]);
        assert_eq!(columns(&[task("task1", &["gem"])])[0].methods, ["gem"]);
    }

    #[test]
    fn curves_are_running_means_over_the_last_queries() {
        let points: Vec<CurvePoint> = [0.0, 1.0, 0.0, 1.0, f64::NAN, 1.0]
            .iter()
            .enumerate()
            .map(|(q, &m)| point(q, m))
            .collect();
        let smoothed = running_mean(&points, 3);
        let means: Vec<f64> = smoothed.iter().map(|p| p.mean).collect();
        // Query 4 has no mean: left out, and query 5 averages queries 3 and 5.
        assert_eq!(means, [0.0, 0.5, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
        assert!(smoothed.iter().all(|p| (p.se - 0.1).abs() < 1e-12));
        assert_eq!((window_of(12), window_of(50), window_of(300)), (3, 5, 30));
    }

    #[test]
    fn no_curves_still_make_a_figure() {
        let dir = tempfile::tempdir().expect("dir");
        let (svg, _) = write(dir.path(), &[]).expect("figure");
        assert!(std::fs::read_to_string(svg)
            .expect("svg")
            .contains("No results"));
    }
}
