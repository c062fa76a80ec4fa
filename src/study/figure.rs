//! The study's figure, as the paper draws its human experiment: R_eval against the number of
//! answers, one line per method (the mean across participants) in a band of ± one standard
//! error, and one dashed line for the exact goal: the oracle line, the task's own (the true
//! goal's R_eval in the test layouts, the same whichever method learns), averaged over every
//! finished session.

use crate::experiment::chart::{
    self, axis_range, label, line, middle, Axes, Drawing, Fonts, Pattern, Pen, Weight, TEXT_COLOUR,
};
use crate::experiment::figure::pen;
use crate::study::tally::plural;
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::{Color, DrawingArea, DrawingBackend, Polygon, BLACK};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One method's curve: after k answers (k from 1), mean and standard error of R_eval across
/// the participants whose session reached k, and how many did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodCurve {
    /// The method.
    pub method: String,
    /// `(answers, mean, s.e., sessions)`.
    pub points: Vec<(usize, f64, f64, usize)>,
    /// The oracle line, measured in the method's finished sessions (their mean): the task's,
    /// so the figure draws one line for all methods (see [`write()`]).
    pub oracle: Option<f64>,
}

const SIZE: (f64, f64) = (720.0, 420.0);
/// The plot's left, top, right and bottom insets, pixels.
const INSETS: (u32, u32, u32, u32) = (70, 16, 24, 56);
const MARGIN: f64 = 16.0;
const TEXT_PX: f64 = 13.0;
const LEGEND_ROW: f64 = 20.0;
/// The exact goal's line: thin, black, dashed (as the experiment's figure draws its oracle).
const ORACLE: Pen = Pen {
    colour: BLACK,
    width: 1,
    pattern: Pattern::Dashed(10, 4),
};

struct StudyFigure<'a> {
    fonts: Fonts,
    curves: &'a [MethodCurve],
    /// The exact goal's R_eval, if a session is over.
    oracle: Option<f64>,
}

impl StudyFigure<'_> {
    fn legend_rows(&self) -> usize {
        self.curves.len() + usize::from(self.oracle().is_some())
    }

    fn legend_height(&self) -> f64 {
        LEGEND_ROW * self.legend_rows() as f64
    }

    fn oracle(&self) -> Option<f64> {
        self.oracle.filter(|o| o.is_finite())
    }

    fn y_bounds(&self) -> (f64, f64) {
        let values = self
            .curves
            .iter()
            .flat_map(|c| c.points.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
            .chain(self.oracle());
        let (low, high) = values
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        if low.is_finite() {
            (low, high)
        } else {
            (-1.0, 1.0)
        }
    }
}

impl Drawing for StudyFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let height = MARGIN + 24.0 + SIZE.1 + self.legend_height();
        (SIZE.0 as u32, height.ceil() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let bold = self.fonts.text(16.0, Weight::Bold, TEXT_COLOUR);
        let title = "R_eval against the number of answers, mean ± s.e. across participants";
        label(root, title, (MARGIN, middle(MARGIN + 14.0, 16.0)), &bold)?;
        let text = self.fonts.text(TEXT_PX, Weight::Regular, TEXT_COLOUR);
        let row_y =
            |place: usize| middle(MARGIN + 24.0 + LEGEND_ROW * (place as f64 + 0.7), TEXT_PX);
        for (place, curve) in self.curves.iter().enumerate() {
            let n = curve.points.first().map_or(0, |p| p.3);
            let entry = format!(
                "{} ({})",
                curve.method,
                plural(n, "participant", "participants")
            );
            let y = row_y(place);
            chart::legend_row(root, (MARGIN, y), pen(&curve.method, place), &entry, &text)?;
        }
        if let Some(oracle) = self.oracle() {
            let entry = format!("the exact goal (oracle line), R_eval {oracle:+.2}");
            let y = row_y(self.curves.len());
            chart::legend_row(root, (MARGIN, y), ORACLE, &entry, &text)?;
        }
        let top = (MARGIN + 24.0 + self.legend_height()) as i32;
        let area = root
            .clone()
            .shrink((0, top), (SIZE.0 as u32, SIZE.1 as u32));
        let longest = self
            .curves
            .iter()
            .filter_map(|c| c.points.last().map(|p| p.0))
            .max()
            .unwrap_or(1);
        let (x_range, x_decimals) = axis_range(0.0, longest as f64, 6);
        let (low, high) = self.y_bounds();
        let (y_range, y_decimals) = axis_range(low, high, 6);
        let (x_span, y_span) = ((x_range.start, x_range.end), (y_range.start, y_range.end));
        let mut chart = chart::plot(&area, INSETS, x_range, y_range)?;
        let axes = Axes {
            ticks: (6, 6),
            decimals: (x_decimals, y_decimals),
            x_title: ("answers", 14.0),
            y_title: Some(("R_eval (test layouts)", MARGIN + 8.0)),
        };
        chart::axes(root, &mut chart, &self.fonts, &axes)?;
        if let Some(oracle) = self.oracle() {
            let (x0, x1) = x_span;
            let y = oracle.clamp(y_span.0, y_span.1);
            line(chart.plotting_area(), &[(x0, y), (x1, y)], ORACLE)?;
        }
        for (place, curve) in self.curves.iter().enumerate() {
            let pen = pen(&curve.method, place);
            let upper = curve.points.iter().map(|p| (p.0 as f64, p.1 + p.2));
            let lower = curve.points.iter().rev().map(|p| (p.0 as f64, p.1 - p.2));
            let band: Vec<(f64, f64)> = upper.chain(lower).collect();
            if band.len() >= 3 {
                chart
                    .plotting_area()
                    .draw(&Polygon::new(band, pen.colour.mix(0.18).filled()))
                    .map_err(chart::failed)?;
            }
            let means: Vec<(f64, f64)> = curve.points.iter().map(|p| (p.0 as f64, p.1)).collect();
            line(chart.plotting_area(), &means, pen)?;
        }
        Ok(())
    }
}

/// Writes `r_eval.svg` and `r_eval.png` into `dir`: the methods' `curves` and one line at
/// `oracle`, the exact goal's R_eval (the mean over every finished session: the line is the
/// task's, not a method's).
pub fn write(
    dir: &Path,
    curves: &[MethodCurve],
    oracle: Option<f64>,
) -> Result<(PathBuf, PathBuf)> {
    let figure = StudyFigure {
        fonts: Fonts::embedded()?,
        curves,
        oracle,
    };
    chart::write(dir, "r_eval", &figure)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(method: &str, oracle: f64, participants: usize) -> MethodCurve {
        MethodCurve {
            method: method.into(),
            points: vec![(1, 0.1, 0.0, participants), (2, 0.3, 0.05, participants)],
            oracle: Some(oracle),
        }
    }

    fn svg(curves: &[MethodCurve], oracle: Option<f64>) -> String {
        let figure = StudyFigure {
            fonts: Fonts::embedded().expect("fonts"),
            curves,
            oracle,
        };
        chart::to_svg(&figure).expect("an SVG")
    }

    #[test]
    fn one_oracle_line_for_all_methods_named_the_exact_goals() {
        let curves = [curve("gem", 0.8, 1), curve("request", 0.8, 2)];
        let drawn = svg(&curves, Some(0.8));
        assert_eq!(
            drawn.matches("the exact goal (oracle line)").count(),
            1,
            "{drawn}"
        );
        assert!(drawn.contains("gem (1 participant)"), "{drawn}");
        assert!(drawn.contains("request (2 participants)"), "{drawn}");
        assert!(
            !drawn.contains("oracle line +"),
            "no method has its own line"
        );
        let without = svg(&curves, None);
        assert!(!without.contains("exact goal"), "no session over: no line");
        // Nothing to draw is still a figure.
        assert!(svg(&[], None).contains("<svg"));
    }
}
