//! A navigation field: the cost of the cheapest route from every point of the room to one
//! object's target, around the other objects.
//!
//! The room is a grid of nodes [`SPACING`] apart. A node costs more to cross the deeper the
//! moving object's centre would sink into another object's clearance disc there (the sum of
//! the two bounding radii and a small gap), by a weight per object, so routes go round objects
//! when they can and through the cheapest one when they cannot (a push). Centres too close to
//! a wall are out of bounds. Dijkstra from the target gives each node its cost to go; the
//! value of a point is the cheapest node around it plus the straight step there, and, within
//! [`EXACT_RADIUS`] of the target, the plain distance, so that the last steps aim at the
//! target itself. Descending it never meets a local minimum of the grid.

use crate::world::Rect;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Distance between grid nodes (m).
pub const SPACING: f64 = 0.25;
/// Within this distance of the target the value is the straight-line distance.
pub const EXACT_RADIUS: f64 = 0.75;
/// Share of the inner radius a centre must keep from a wall for its node to be open.
const WALL_SLACK: f64 = 0.9;
/// What a point no open node reaches is worth, beyond its straight distance: far more than any
/// route, so that the object heads straight back into the field.
const OUTSIDE: f64 = 1e6;
/// Gap added to the two bounding radii of a clearance disc (m).
const CLEARANCE_GAP: f64 = 0.15;

/// Another object, as the field sees it.
#[derive(Debug, Clone, Copy)]
pub struct Obstacle {
    /// Its centre.
    pub at: [f64; 2],
    /// Its bounding radius.
    pub radius: f64,
    /// How much crossing its clearance disc costs: added to a node's cost per unit of depth
    /// (0 at the disc's edge, 1 at its centre).
    pub weight: f64,
}

/// The cost to go to one target over the room's grid.
#[derive(Debug, Clone)]
pub struct Field {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    cost: Vec<f64>,
    to_go: Vec<f64>,
    target: [f64; 2],
}

impl Field {
    /// The field of an object of bounding radius `radius` and inner radius `inner` going to
    /// `target` inside `walls`, around `obstacles`.
    pub fn new(
        walls: &Rect,
        radius: f64,
        inner: f64,
        target: [f64; 2],
        obstacles: &[Obstacle],
    ) -> Field {
        let nx = (walls.width() / SPACING).floor() as usize + 1;
        let ny = (walls.height() / SPACING).floor() as usize + 1;
        let origin = [walls.x_min, walls.y_min];
        let mut cost = vec![f64::INFINITY; nx * ny];
        for iy in 0..ny {
            for ix in 0..nx {
                let [x, y] = [
                    origin[0] + ix as f64 * SPACING,
                    origin[1] + iy as f64 * SPACING,
                ];
                let to_wall = (x - walls.x_min)
                    .min(walls.x_max - x)
                    .min(y - walls.y_min)
                    .min(walls.y_max - y);
                // A centre this close to a wall is impossible; the slack keeps a corridor
                // exactly as wide as the object open despite rounding.
                if to_wall < WALL_SLACK * inner {
                    continue;
                }
                // Sliding along a wall is fine, hugging it a little dearer than open floor.
                let mut c = 1.0 + 0.5 * ((radius - to_wall) / radius).max(0.0);
                for o in obstacles {
                    let clearance = radius + o.radius + CLEARANCE_GAP;
                    let d = (x - o.at[0]).hypot(y - o.at[1]);
                    if d < clearance {
                        c += o.weight * (clearance - d) / clearance;
                    }
                }
                cost[iy * nx + ix] = c;
            }
        }
        let mut field = Field {
            origin,
            nx,
            ny,
            cost,
            to_go: vec![f64::INFINITY; nx * ny],
            target,
        };
        field.fill();
        field
    }

    fn node(&self, ix: usize, iy: usize) -> [f64; 2] {
        [
            self.origin[0] + ix as f64 * SPACING,
            self.origin[1] + iy as f64 * SPACING,
        ]
    }

    /// Dijkstra from the nodes around the target.
    fn fill(&mut self) {
        let mut heap = BinaryHeap::new();
        let (cx, cy) = self.cell(self.target);
        for (ix, iy) in [(cx, cy), (cx + 1, cy), (cx, cy + 1), (cx + 1, cy + 1)] {
            if ix < self.nx && iy < self.ny {
                let k = iy * self.nx + ix;
                if self.cost[k].is_finite() {
                    let [x, y] = self.node(ix, iy);
                    let v = (x - self.target[0]).hypot(y - self.target[1]) * self.cost[k];
                    if v < self.to_go[k] {
                        self.to_go[k] = v;
                        heap.push(Reverse((v.to_bits(), k)));
                    }
                }
            }
        }
        while let Some(Reverse((bits, k))) = heap.pop() {
            let v = f64::from_bits(bits);
            if v > self.to_go[k] {
                continue;
            }
            let (ix, iy) = (k % self.nx, k / self.nx);
            for (dx, dy) in NEIGHBOURS {
                let (jx, jy) = (ix as isize + dx, iy as isize + dy);
                if jx < 0 || jy < 0 || jx as usize >= self.nx || jy as usize >= self.ny {
                    continue;
                }
                let j = jy as usize * self.nx + jx as usize;
                if !self.cost[j].is_finite() {
                    continue;
                }
                let step = SPACING * ((dx * dx + dy * dy) as f64).sqrt();
                let w = v + step * (self.cost[k] + self.cost[j]) / 2.0;
                if w < self.to_go[j] {
                    self.to_go[j] = w;
                    heap.push(Reverse((w.to_bits(), j)));
                }
            }
        }
    }

    /// The grid cell (its lower-left node) holding `p`, clamped to the grid.
    fn cell(&self, p: [f64; 2]) -> (usize, usize) {
        let clamp = |v: f64, n: usize| (v.max(0.0).floor() as usize).min(n.saturating_sub(2));
        (
            clamp((p[0] - self.origin[0]) / SPACING, self.nx),
            clamp((p[1] - self.origin[1]) / SPACING, self.ny),
        )
    }

    /// The cost to go from `p`; beyond the reach of every open node, a huge value that falls
    /// towards the target.
    pub fn value(&self, p: [f64; 2]) -> f64 {
        let straight = (p[0] - self.target[0]).hypot(p[1] - self.target[1]);
        if straight < EXACT_RADIUS {
            return straight;
        }
        let (cx, cy) = self.cell(p);
        let mut best = f64::INFINITY;
        for iy in cy.saturating_sub(1)..(cy + 3).min(self.ny) {
            for ix in cx.saturating_sub(1)..(cx + 3).min(self.nx) {
                let k = iy * self.nx + ix;
                if !self.to_go[k].is_finite() {
                    continue;
                }
                let [x, y] = self.node(ix, iy);
                best = best.min(self.to_go[k] + (p[0] - x).hypot(p[1] - y) * self.cost[k]);
            }
        }
        if best.is_finite() {
            best
        } else {
            OUTSIDE + straight
        }
    }
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::WorldConfig;

    #[test]
    fn the_field_goes_round_an_obstacle() {
        let walls = WorldConfig::DEFAULT.walls;
        let wall_of = Obstacle {
            at: [16.0, 12.0],
            radius: 2.0,
            weight: 50.0,
        };
        let field = Field::new(&walls, 0.8, 0.8, [22.0, 12.0], &[wall_of]);
        // Straight through costs far more than the detour's length.
        let start = [10.0, 12.0];
        let v = field.value(start);
        assert!(v.is_finite() && v > 12.0 && v < 20.0, "{v}");
        // Descending the field from the start never enters the obstacle's core.
        let mut p = start;
        for _ in 0..400 {
            let next = (0..16)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::PI / 8.0;
                    [p[0] + 0.3 * a.cos(), p[1] + 0.3 * a.sin()]
                })
                .min_by(|a, b| field.value(*a).total_cmp(&field.value(*b)))
                .expect("sixteen");
            if field.value(next) >= field.value(p) {
                break;
            }
            p = next;
            assert!((p[0] - 16.0).hypot(p[1] - 12.0) > 2.0, "{p:?}");
        }
        assert!((p[0] - 22.0).hypot(p[1] - 12.0) < 0.3, "{p:?}");
        // Near the target the value is the distance itself.
        assert!((field.value([22.5, 12.0]) - 0.5).abs() < 1e-12);
    }
}
