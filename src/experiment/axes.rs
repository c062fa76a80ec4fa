//! Axes of one panel: round tick values, their labels, and the mapping from data to pixels.

use super::canvas::{Anchor, Canvas, Label, Pen, Rgb};
use super::font::Weight;

/// One axis: its range and tick values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The value at the axis' start.
    pub low: f64,
    /// The value at its end.
    pub high: f64,
    /// Tick values, inside `[low, high]`, increasing.
    pub ticks: Vec<f64>,
    /// Decimals of the tick labels.
    decimals: usize,
}

/// A round step (1, 2 or 5 × 10ⁿ) giving about `count` steps over `span`.
fn round_step(span: f64, count: usize) -> f64 {
    let raw = (span / count.max(1) as f64).max(f64::MIN_POSITIVE);
    let magnitude = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * magnitude)
}

/// Decimals that show `step` exactly (step = 1, 2 or 5 × 10ⁿ).
fn decimals_of(step: f64) -> usize {
    (-step.log10().floor()).max(0.0) as usize
}

impl Axis {
    /// An axis over `[low, high]` widened to whole steps, about `count` of them (a y axis).
    pub fn covering(low: f64, high: f64, count: usize) -> Axis {
        let (low, high) = if high > low {
            (low, high)
        } else {
            (low - 0.5, low + 0.5)
        };
        let step = round_step(high - low, count);
        let (first, last) = ((low / step).floor() as i64, (high / step).ceil() as i64);
        Axis {
            low: first as f64 * step,
            high: last as f64 * step,
            ticks: (first..=last).map(|k| k as f64 * step).collect(),
            decimals: decimals_of(step),
        }
    }

    /// An axis from 0 to exactly `high`, ticks at whole steps, about `count` of them (an x axis
    /// of queries, which ends at the budget).
    pub fn from_zero(high: f64, count: usize) -> Axis {
        let high = if high > 0.0 { high } else { 1.0 };
        let step = round_step(high, count).max(1.0);
        let last = (high / step + 1e-9).floor() as i64;
        Axis {
            low: 0.0,
            high,
            ticks: (0..=last).map(|k| k as f64 * step).collect(),
            decimals: decimals_of(step),
        }
    }

    /// A tick's label, a true minus sign for negative values.
    pub fn label(&self, value: f64) -> String {
        let text = format!("{:.*}", self.decimals, value);
        match text.strip_prefix('-') {
            // −0.0 prints as "-0.0": no sign for zero.
            Some(digits) if digits.chars().any(|c| c.is_ascii_digit() && c != '0') => {
                format!("−{digits}")
            }
            Some(digits) => digits.to_string(),
            None => text,
        }
    }

    /// Where `value` falls between 0 (low) and 1 (high).
    fn fraction(&self, value: f64) -> f64 {
        (value - self.low) / (self.high - self.low)
    }
}

/// A plot area on the canvas and the axes it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Left edge, pixels.
    pub left: f32,
    /// Top edge, pixels.
    pub top: f32,
    /// Width, pixels.
    pub width: f32,
    /// Height, pixels.
    pub height: f32,
    /// The horizontal axis.
    pub x: Axis,
    /// The vertical axis.
    pub y: Axis,
}

/// Size of tick labels, pixels.
pub const TICK_PX: f32 = 12.0;
const AXIS_COLOUR: Rgb = Rgb(90, 90, 90);
const GRID_COLOUR: Rgb = Rgb(228, 228, 228);
const TEXT_COLOUR: Rgb = Rgb(60, 60, 60);

impl Frame {
    /// The pixel of data point `(x, y)`.
    pub fn at(&self, x: f64, y: f64) -> [f32; 2] {
        [
            self.left + self.x.fraction(x) as f32 * self.width,
            self.top + self.height - self.y.fraction(y) as f32 * self.height,
        ]
    }

    /// Grid lines at the y ticks, the left and bottom axes, their ticks and tick labels.
    pub fn draw(&self, canvas: &mut Canvas) {
        let (bottom, right) = (self.top + self.height, self.left + self.width);
        let thin = |colour| Pen {
            colour,
            width: 1.0,
            dash: &[],
        };
        let text = |text: String, at, anchor| Label {
            text,
            at,
            size: TICK_PX,
            weight: Weight::Regular,
            colour: TEXT_COLOUR,
            anchor,
            upwards: false,
        };
        for &value in &self.y.ticks {
            let y = self.at(self.x.low, value)[1];
            canvas.line(vec![[self.left, y], [right, y]], thin(GRID_COLOUR));
            canvas.line(
                vec![[self.left - 4.0, y], [self.left, y]],
                thin(AXIS_COLOUR),
            );
            // Baseline a third of the text size below the tick: digits centred on it.
            let at = [self.left - 7.0, y + 0.36 * TICK_PX];
            canvas.text(text(self.y.label(value), at, Anchor::End));
        }
        for &value in &self.x.ticks {
            let x = self.at(value, self.y.low)[0];
            canvas.line(vec![[x, bottom], [x, bottom + 4.0]], thin(AXIS_COLOUR));
            let at = [x, bottom + 6.0 + TICK_PX];
            canvas.text(text(self.x.label(value), at, Anchor::Middle));
        }
        let axes = vec![[self.left, self.top], [self.left, bottom], [right, bottom]];
        canvas.line(axes, thin(AXIS_COLOUR));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let y = Axis::covering(-0.93, 0.41, 5);
        assert_eq!((y.low, y.high), (-1.0, 0.5));
        assert_eq!(y.ticks, vec![-1.0, -0.5, 0.0, 0.5]);
        let y = Axis::covering(-0.93, 0.41, 8);
        assert_eq!(
            (y.low, y.high, y.ticks.len()),
            (-1.0, 0.6000000000000001, 9)
        );
        assert_eq!(y.label(-0.6000000000000001), "−0.6");
        assert_eq!(y.label(-0.0), "0.0");
        assert_eq!(y.label(0.4), "0.4");
        let flat = Axis::covering(0.3, 0.3, 5);
        assert!(flat.low < 0.3 && flat.high > 0.3);

        let x = Axis::from_zero(300.0, 5);
        assert_eq!(x.high, 300.0);
        assert_eq!(x.ticks, vec![0.0, 100.0, 200.0, 300.0]);
        assert_eq!(x.label(200.0), "200");
        let x = Axis::from_zero(12.0, 5);
        assert_eq!(x.ticks, vec![0.0, 5.0, 10.0]);
        assert_eq!(Axis::from_zero(3.0, 5).ticks, vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn data_maps_into_the_frame() {
        let frame = Frame {
            left: 10.0,
            top: 20.0,
            width: 100.0,
            height: 50.0,
            x: Axis::from_zero(10.0, 5),
            y: Axis::covering(0.0, 1.0, 5),
        };
        assert_eq!(frame.at(0.0, 0.0), [10.0, 70.0]);
        assert_eq!(frame.at(10.0, 1.0), [110.0, 20.0]);
    }
}
