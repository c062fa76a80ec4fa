//! The room: walls and the sampling bounds.

use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle `[x_min, y_min, x_max, y_max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Left edge.
    pub x_min: f64,
    /// Bottom edge.
    pub y_min: f64,
    /// Right edge.
    pub x_max: f64,
    /// Top edge.
    pub y_max: f64,
}

impl Rect {
    /// A rectangle from its four edges.
    pub const fn new(x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Self {
        Rect {
            x_min,
            y_min,
            x_max,
            y_max,
        }
    }

    /// Whether (x, y) is inside or on the boundary.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x_min..=self.x_max).contains(&x) && (self.y_min..=self.y_max).contains(&y)
    }

    /// The edges as `[x_min, y_min, x_max, y_max]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.x_min, self.y_min, self.x_max, self.y_max]
    }

    /// Width (x extent).
    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }

    /// Height (y extent).
    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }

    /// Whether the rectangle has positive, finite extent.
    pub fn is_valid(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite()) && self.width() > 0.0 && self.height() > 0.0
    }
}

/// The geometry of the room a scenario is played in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Inner faces of the four walls.
    pub walls: Rect,
    /// Where object centres may be placed by samplers and where feasible states live.
    pub bounds: Rect,
}

impl WorldConfig {
    /// Watch&Move's room: walls at x ∈ [6, 26], y ∈ [2, 22]; centres in [8, 24] × [4, 20].
    pub const DEFAULT: WorldConfig = WorldConfig {
        walls: Rect::new(6.0, 2.0, 26.0, 22.0),
        bounds: Rect::new(8.0, 4.0, 24.0, 20.0),
    };
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig::DEFAULT
    }
}
