//! The noise figure: the fraction of runs solved against the simulated person's mistake rate,
//! one line per method, at 30 queries and at the final query.
//!
//! Drawn only when some method ran with at least two mistake rates (an exact oracle counting
//! as rate 0): `gem experiment --oracle mistakes:0.05 --oracle mistakes:0.2 …`. Other oracles
//! (`boundary`, `skips`, combinations) have no place on this axis and are left out. The final
//! query of a task is its longest budget among the rows, so shorter runs of the same task
//! (a 30-query sweep collected beside the full budgets) count at 30 queries only.

use super::axes::{Axis, Frame};
use super::canvas::{Canvas, Label};
use super::figure::{pen, text, x_title, y_title};
use super::font::{Fonts, Weight};
use super::results::{held_at, runs, Row};
use crate::files::write_atomic;
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The query count of the first panel: "about 30 answers".
const EARLY: usize = 30;
const PANEL: (f32, f32) = (420.0, 320.0);
const INSETS: (f32, f32, f32, f32) = (64.0, 34.0, 44.0, 52.0);
const MARGIN: f32 = 16.0;
const LEGEND_PX: f32 = 13.0;
const LEGEND_ROW: f32 = 20.0;

/// One method's solved fractions: per mistake rate, (solved, runs) at [`EARLY`] queries and at
/// the final query.
type Series = BTreeMap<u64, [(usize, usize); 2]>;

/// The mistake rate a method label names: `gem` → 0, `gem@mistakes-0.1` → 0.1; `None` for any
/// other oracle.
fn mistake_rate(label: &str) -> Option<(&str, f64)> {
    match label.split_once('@') {
        None => Some((label, 0.0)),
        Some((method, oracle)) => {
            let rate: f64 = oracle.strip_prefix("mistakes-")?.parse().ok()?;
            (rate.is_finite() && (0.0..=1.0).contains(&rate)).then_some((method, rate))
        }
    }
}

/// Per method, per rate (in millionths, to key exactly), the solved counts of its runs.
fn series(rows: &[Row]) -> BTreeMap<String, Series> {
    // The final query is the task's longest budget among the rows: a shorter run (a 30-query
    // sweep beside the full-budget ones) counts at 30 queries only.
    let mut budgets: BTreeMap<&str, usize> = BTreeMap::new();
    for row in rows {
        let budget = budgets.entry(row.task.as_str()).or_default();
        *budget = (*budget).max(row.queries);
    }
    let mut out: BTreeMap<String, Series> = BTreeMap::new();
    for (((_, task), (_, label), _), points) in runs(rows) {
        let Some((method, rate)) = mistake_rate(&label) else {
            continue;
        };
        let Some(last) = points.last() else { continue };
        let cell = out
            .entry(method.to_string())
            .or_default()
            .entry((rate * 1e6).round() as u64)
            .or_default();
        if let Some(held) = held_at(&points, EARLY) {
            cell[0].0 += usize::from(held);
            cell[0].1 += 1;
        }
        if budgets.get(task.as_str()) == Some(&last.queries) {
            cell[1].0 += usize::from(last.success);
            cell[1].1 += 1;
        }
    }
    out.retain(|_, rates| rates.len() >= 2);
    out
}

fn draw(series: &BTreeMap<String, Series>) -> Canvas {
    let methods: Vec<&String> = series.keys().collect();
    let legend_height = LEGEND_ROW * methods.len() as f32;
    let width = 2.0 * MARGIN + 2.0 * PANEL.0;
    let top = MARGIN + 24.0 + legend_height;
    let height = top + PANEL.1 + MARGIN;
    let mut canvas = Canvas::new(width.ceil() as u32, height.ceil() as u32);
    canvas.text(text(
        "Runs solved against the simulated person's mistake rate",
        [MARGIN, MARGIN + 14.0],
        16.0,
        Weight::Bold,
    ));
    for (place, method) in methods.iter().enumerate() {
        let y = MARGIN + 24.0 + LEGEND_ROW * (place as f32 + 0.7);
        let pen = pen(method, place);
        canvas.line(vec![[MARGIN, y - 4.0], [MARGIN + 30.0, y - 4.0]], pen);
        canvas.text(text(
            *method,
            [MARGIN + 36.0, y],
            LEGEND_PX,
            Weight::Regular,
        ));
    }
    let max_rate = series
        .values()
        .flat_map(|rates| rates.keys())
        .map(|&r| r as f64 / 1e6)
        .fold(0.0, f64::max);
    for (panel, title) in [format!("at {EARLY} queries"), "at the final query".into()]
        .iter()
        .enumerate()
    {
        let left = MARGIN + PANEL.0 * panel as f32;
        let frame = Frame {
            left: left + INSETS.0,
            top: top + INSETS.1,
            width: PANEL.0 - INSETS.0 - INSETS.2,
            height: PANEL.1 - INSETS.1 - INSETS.3,
            x: Axis::covering(0.0, max_rate.max(0.05), 4),
            y: Axis::covering(0.0, 1.0, 6),
        };
        canvas.text(text(title, [frame.left, top + 16.0], 14.0, Weight::Bold));
        frame.draw(&mut canvas);
        x_title(
            &mut canvas,
            &frame,
            "mistake rate (answers flipped)",
            13.0,
            14.0,
        );
        y_title(
            &mut canvas,
            &frame,
            "fraction of runs solved",
            left + 12.0,
            13.0,
        );
        // Count labels already placed in this panel: a label that would overlap one is moved
        // down below it (two methods often share a point).
        let mut placed: Vec<[f32; 2]> = Vec::new();
        for (place, method) in methods.iter().enumerate() {
            let points: Vec<(f64, usize, usize)> = series[*method]
                .iter()
                .filter(|(_, cells)| cells[panel].1 > 0)
                .map(|(&rate, cells)| (rate as f64 / 1e6, cells[panel].0, cells[panel].1))
                .collect();
            let pen = pen(method, place);
            let pixels: Vec<[f32; 2]> = points
                .iter()
                .map(|&(rate, solved, runs)| frame.at(rate, solved as f64 / runs as f64))
                .collect();
            canvas.line(pixels.clone(), pen);
            for (&[x, y], &(_, solved, runs)) in pixels.iter().zip(&points) {
                canvas.line(vec![[x - 3.0, y], [x + 3.0, y]], pen);
                canvas.line(vec![[x, y - 3.0], [x, y + 3.0]], pen);
                let mut at = [x + 5.0, y - 5.0];
                while placed
                    .iter()
                    .any(|p| (p[0] - at[0]).abs() < 32.0 && (p[1] - at[1]).abs() < 12.0)
                {
                    at[1] += 12.0;
                }
                placed.push(at);
                canvas.text(Label {
                    colour: pen.colour,
                    ..text(format!("{solved}/{runs}"), at, 11.0, Weight::Regular)
                });
            }
        }
    }
    canvas
}

/// Writes `noise.svg` and `noise.png` into `dir` when some method ran with two mistake rates
/// or more; returns their paths, or `None` when there is nothing to draw.
pub fn write(dir: &Path, rows: &[Row]) -> Result<Option<(PathBuf, PathBuf)>> {
    let series = series(rows);
    if series.is_empty() {
        return Ok(None);
    }
    let fonts = Fonts::embedded()?;
    let canvas = draw(&series);
    let (svg_path, png_path) = (dir.join("noise.svg"), dir.join("noise.png"));
    write_atomic(&svg_path, canvas.to_svg().as_bytes())?;
    write_atomic(&png_path, &canvas.to_png(&fonts)?)?;
    Ok(Some((svg_path, png_path)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, seed: u64, queries: usize, success: bool) -> Row {
        Row {
            task: "task1".into(),
            method: method.into(),
            seed,
            queries,
            r_eval: if success { 0.8 } else { -0.2 },
            success,
            lenient_success: success,
            displacement: 1.0,
            graph: String::new(),
            mappings: String::new(),
            wall_s: 1.0,
            oracle_r_eval: 0.9,
            true_hypothesis: None,
            executed: None,
            random_layouts: None,
        }
    }

    #[test]
    fn rates_come_from_the_labels_and_other_oracles_are_left_out() {
        assert_eq!(mistake_rate("gem"), Some(("gem", 0.0)));
        assert_eq!(
            mistake_rate("request@mistakes-0.05"),
            Some(("request", 0.05))
        );
        assert_eq!(mistake_rate("gem@boundary-4"), None);
        assert_eq!(mistake_rate("gem@boundary-4_mistakes-0.1"), None);
    }

    #[test]
    fn solved_fractions_at_30_and_at_the_end_per_rate() {
        let rows = vec![
            row("gem", 0, 30, true),
            row("gem", 0, 50, true),
            row("gem@mistakes-0.1", 0, 30, false),
            row("gem@mistakes-0.1", 0, 50, true),
            row("gem@mistakes-0.1", 1, 20, true),
            row("gem", 1, 30, false),
            row("gem@boundary-4", 0, 50, true),
            row("request", 0, 50, false),
        ];
        let series = series(&rows);
        // request ran with one rate only: nothing to draw for it.
        assert_eq!(series.keys().collect::<Vec<_>>(), ["gem"]);
        let gem = &series["gem"];
        // The 30-query run counts at 30 only, beside the 50-query one.
        assert_eq!(gem[&0], [(1, 2), (1, 1)]);
        // The 20-query run has no point at 30 queries, nor at the final one.
        assert_eq!(gem[&100_000], [(0, 1), (1, 1)]);
        let dir = tempfile::tempdir().expect("dir");
        let (svg, png) = write(dir.path(), &rows).expect("write").expect("drawn");
        let svg = std::fs::read_to_string(svg).expect("svg");
        assert!(svg.contains("at the final query") && svg.contains("1/2"));
        assert_eq!(&std::fs::read(png).expect("png")[1..4], b"PNG");
        let exact_only = vec![row("gem", 0, 30, true)];
        assert_eq!(write(dir.path(), &exact_only).expect("write"), None);
    }
}
