//! The noise figure: the fraction of runs solved against the simulated person's mistake rate,
//! one line per method, at 30 queries and at the final query.
//!
//! Drawn only when some method ran with at least two mistake rates (an exact oracle counting
//! as rate 0): `gem experiment --oracle mistakes:0.05 --oracle mistakes:0.2 …`. Other oracles
//! (`boundary`, `skips`, combinations) have no place on this axis and are left out. The final
//! query of a task is its longest budget among the rows, so shorter runs of the same task
//! (a 30-query sweep collected beside the full budgets) count at 30 queries only.

use super::chart::{
    self, axis_range, label, line, middle, Axes, Drawing, Fonts, Weight, TEXT_COLOUR,
};
use super::figure::pen;
use super::results::{held_at, runs, Row};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::{Circle, Color, DrawingArea, DrawingBackend};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The query count of the first panel: "about 30 answers".
const EARLY: usize = 30;
/// Size of one panel, pixels.
const PANEL: (f64, f64) = (420.0, 320.0);
/// The plot inside a panel: left, top, right and bottom insets, pixels.
const INSETS: (u32, u32, u32, u32) = (64, 34, 44, 52);
const MARGIN: f64 = 16.0;
const TEXT_PX: f64 = 13.0;
const LEGEND_ROW: f64 = 20.0;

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

/// The noise figure laid out: a legend row per method, then the two panels.
struct NoiseFigure<'a> {
    fonts: Fonts,
    series: &'a BTreeMap<String, Series>,
    max_rate: f64,
}

impl NoiseFigure<'_> {
    fn legend_height(&self) -> f64 {
        LEGEND_ROW * self.series.len() as f64
    }

    /// Panel `panel` (0: at [`EARLY`] queries, 1: at the final query) with its left edge at
    /// `left` and its top at `top`.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        panel: usize,
        (left, top): (f64, f64),
    ) -> Result<()> {
        let title = [format!("at {EARLY} queries"), "at the final query".into()];
        let area = root
            .clone()
            .shrink((left as i32, top as i32), (PANEL.0 as u32, PANEL.1 as u32));
        let bold = self.fonts.text(14.0, Weight::Bold, TEXT_COLOUR);
        let at = (f64::from(INSETS.0), middle(16.0, 14.0));
        label(&area, &title[panel], at, &bold)?;
        let (x_range, x_decimals) = axis_range(0.0, self.max_rate.max(0.05), 5);
        let (y_range, y_decimals) = axis_range(0.0, 1.0, 6);
        let mut chart = chart::plot(&area, INSETS, x_range, y_range)?;
        let axes = Axes {
            ticks: (5, 6),
            decimals: (x_decimals, y_decimals),
            x_title: ("mistake rate (answers flipped)", 14.0),
            y_title: Some(("fraction of runs solved", left + 12.0)),
        };
        chart::axes(root, &mut chart, &self.fonts, &axes)?;
        // Count labels already placed in this panel: a label that would overlap one is moved
        // down below it (two methods often share a point).
        let mut placed: Vec<(f64, f64)> = Vec::new();
        for (place, (method, rates)) in self.series.iter().enumerate() {
            let points: Vec<(f64, usize, usize)> = rates
                .iter()
                .filter(|(_, cells)| cells[panel].1 > 0)
                .map(|(&rate, cells)| (rate as f64 / 1e6, cells[panel].0, cells[panel].1))
                .collect();
            let pen = pen(method, place);
            let data: Vec<(f64, f64)> = points
                .iter()
                .map(|&(rate, solved, runs)| (rate, solved as f64 / runs as f64))
                .collect();
            line(chart.plotting_area(), &data, pen)?;
            let counts = self.fonts.text(11.0, Weight::Regular, pen.colour);
            let marker = pen.colour.filled();
            for (at, &(_, solved, runs)) in data.iter().zip(&points) {
                let (x, y) = chart.backend_coord(at);
                root.draw(&Circle::new((x, y), 3, marker))
                    .map_err(chart::failed)?;
                let mut at = (f64::from(x) + 5.0, f64::from(y) - 9.0);
                while placed
                    .iter()
                    .any(|p| (p.0 - at.0).abs() < 32.0 && (p.1 - at.1).abs() < 12.0)
                {
                    at.1 += 12.0;
                }
                placed.push(at);
                label(root, &format!("{solved}/{runs}"), at, &counts)?;
            }
        }
        Ok(())
    }
}

impl Drawing for NoiseFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let width = 2.0 * MARGIN + 2.0 * PANEL.0;
        let height = MARGIN + 24.0 + self.legend_height() + PANEL.1 + MARGIN;
        (width.ceil() as u32, height.ceil() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let title = "Runs solved against the simulated person's mistake rate";
        let bold = self.fonts.text(16.0, Weight::Bold, TEXT_COLOUR);
        label(root, title, (MARGIN, middle(MARGIN + 14.0, 16.0)), &bold)?;
        let text = self.fonts.text(TEXT_PX, Weight::Regular, TEXT_COLOUR);
        for (place, method) in self.series.keys().enumerate() {
            let y = middle(MARGIN + 24.0 + LEGEND_ROW * (place as f64 + 0.7), TEXT_PX);
            chart::legend_row(root, (MARGIN, y), pen(method, place), method, &text)?;
        }
        let top = MARGIN + 24.0 + self.legend_height();
        for panel in 0..2 {
            self.draw_panel(root, panel, (MARGIN + PANEL.0 * panel as f64, top))?;
        }
        Ok(())
    }
}

/// Writes `noise.svg` and `noise.png` into `dir` when some method ran with two mistake rates
/// or more; returns their paths, or `None` when there is nothing to draw.
pub fn write(dir: &Path, rows: &[Row]) -> Result<Option<(PathBuf, PathBuf)>> {
    let series = series(rows);
    if series.is_empty() {
        return Ok(None);
    }
    let max_rate = series
        .values()
        .flat_map(|rates| rates.keys())
        .map(|&r| r as f64 / 1e6)
        .fold(0.0, f64::max);
    let figure = NoiseFigure {
        fonts: Fonts::embedded()?,
        series: &series,
        max_rate,
    };
    chart::write(dir, "noise", &figure).map(Some)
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
