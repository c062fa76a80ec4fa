//! Object shapes and colours, and their geometry in the body frame.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The default object size R (metres); every built-in object uses it.
pub const DEFAULT_SIZE: f64 = 0.8;

/// Density of every object (kg/m²).
pub const DENSITY: f64 = 2.0;

/// The five shapes of Watch&Move, in the order of their one-hot index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// A disc of radius R.
    Circle,
    /// An isosceles trapezoid, wide side down: 3R at the base, R at the top, 2R tall.
    Trapezoid,
    /// A square of side 2R.
    Square,
    /// A triangle with base 2R and apex 3R above the base.
    Triangle,
    /// A rectangle 2R wide and R tall.
    Rectangle,
}

/// The five colours of Watch&Move, in the order of their one-hot index. Colour has no physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Color {
    /// Colour id 0.
    Blue,
    /// Colour id 1.
    Orange,
    /// Colour id 2.
    Green,
    /// Colour id 3.
    Red,
    /// Colour id 4.
    Purple,
}

impl Shape {
    /// All shapes in index order.
    pub const ALL: [Shape; 5] = [
        Shape::Circle,
        Shape::Trapezoid,
        Shape::Square,
        Shape::Triangle,
        Shape::Rectangle,
    ];

    /// Index of the shape in the observation's one-hot block.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in task files.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Circle => "circle",
            Shape::Trapezoid => "trapezoid",
            Shape::Square => "square",
            Shape::Triangle => "triangle",
            Shape::Rectangle => "rectangle",
        }
    }

    /// Polygon vertices in the body frame (counter-clockwise) for size `r`; `None` for the circle.
    /// The body origin is the mean of the vertices, as in the original environment.
    pub fn vertices(self, r: f64) -> Option<Vec<[f64; 2]>> {
        let unit: &[[f64; 2]] = match self {
            Shape::Circle => return None,
            Shape::Trapezoid => &[[-1.5, -1.0], [1.5, -1.0], [0.5, 1.0], [-0.5, 1.0]],
            Shape::Square => &[[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]],
            Shape::Triangle => &[[-1.0, -1.0], [1.0, -1.0], [0.0, 2.0]],
            Shape::Rectangle => &[[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]],
        };
        Some(unit.iter().map(|[x, y]| [x * r, y * r]).collect())
    }

    /// Radius of the largest disc about the body origin that the shape contains.
    pub fn inner_radius(self, r: f64) -> f64 {
        match self.vertices(r) {
            None => r,
            Some(vs) => (0..vs.len())
                .map(|k| {
                    let ([x1, y1], [x2, y2]) = (vs[k], vs[(k + 1) % vs.len()]);
                    // Distance from the origin to the edge's line.
                    (x1 * y2 - x2 * y1).abs() / (x2 - x1).hypot(y2 - y1)
                })
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Radius of the smallest disc about the body origin that contains the shape.
    pub fn bounding_radius(self, r: f64) -> f64 {
        match self.vertices(r) {
            None => r,
            Some(vs) => vs.iter().map(|[x, y]| x.hypot(*y)).fold(0.0, f64::max),
        }
    }
}

impl Color {
    /// All colours in index order.
    pub const ALL: [Color; 5] = [
        Color::Blue,
        Color::Orange,
        Color::Green,
        Color::Red,
        Color::Purple,
    ];

    /// Index of the colour in the observation's one-hot block.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in task files.
    pub fn name(self) -> &'static str {
        match self {
            Color::Blue => "blue",
            Color::Orange => "orange",
            Color::Green => "green",
            Color::Red => "red",
            Color::Purple => "purple",
        }
    }

    /// An sRGB colour for drawing.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Color::Blue => [52, 120, 220],
            Color::Orange => [245, 150, 30],
            Color::Green => [60, 170, 80],
            Color::Red => [215, 50, 50],
            Color::Purple => [150, 70, 190],
        }
    }
}

/// Error for a shape or colour name that does not exist.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} `{name}` (expected one of: {expected})")]
pub struct UnknownName {
    /// What was being named ("shape", "colour", …).
    pub kind: &'static str,
    /// The name given.
    pub name: String,
    /// The accepted names, comma-separated.
    pub expected: String,
}

impl FromStr for Shape {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Shape::ALL
            .into_iter()
            .find(|shape| shape.name() == s)
            .ok_or_else(|| UnknownName {
                kind: "shape",
                name: s.to_string(),
                expected: Shape::ALL.map(Shape::name).join(", "),
            })
    }
}

impl FromStr for Color {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Color::ALL
            .into_iter()
            .find(|color| color.name() == s)
            .ok_or_else(|| UnknownName {
                kind: "colour",
                name: s.to_string(),
                expected: Color::ALL.map(Color::name).join(", "),
            })
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for Color {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One object of a scenario: what it looks like. Its pose lives in a [`crate::State`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Geometry.
    pub shape: Shape,
    /// Colour (a feature only).
    pub color: Color,
    /// Size R in metres.
    pub size: f64,
}

impl ObjectSpec {
    /// An object of the default size.
    pub fn new(shape: Shape, color: Color) -> Self {
        ObjectSpec {
            shape,
            color,
            size: DEFAULT_SIZE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertices_have_zero_mean() {
        for shape in Shape::ALL {
            if let Some(vs) = shape.vertices(0.8) {
                let n = vs.len() as f64;
                let mx: f64 = vs.iter().map(|v| v[0]).sum::<f64>() / n;
                let my: f64 = vs.iter().map(|v| v[1]).sum::<f64>() / n;
                assert!(
                    mx.abs() < 1e-12 && my.abs() < 1e-12,
                    "{shape}: ({mx}, {my})"
                );
            }
        }
    }

    #[test]
    fn inner_radii() {
        let r = 0.8;
        assert_eq!(Shape::Circle.inner_radius(r), r);
        assert!((Shape::Square.inner_radius(r) - r).abs() < 1e-12);
        assert!((Shape::Rectangle.inner_radius(r) - r / 2.0).abs() < 1e-12);
        assert!((Shape::Triangle.inner_radius(r) - 2.0 / 10f64.sqrt() * r).abs() < 1e-12);
        assert!((Shape::Trapezoid.inner_radius(r) - 2.0 / 5f64.sqrt() * r).abs() < 1e-12);
    }

    #[test]
    fn names_round_trip() {
        for shape in Shape::ALL {
            assert_eq!(shape.name().parse::<Shape>(), Ok(shape));
        }
        for color in Color::ALL {
            assert_eq!(color.name().parse::<Color>(), Ok(color));
        }
        assert!("hexagon".parse::<Shape>().is_err());
    }
}
