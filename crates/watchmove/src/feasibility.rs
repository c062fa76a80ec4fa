//! Which states are physically possible: centres inside the sampling bounds, centres at least
//! 1.6 apart, and no two shapes overlapping at their poses (real convex overlap, via parry2d).

use crate::shape::ObjectSpec;
use crate::state::{Pose, State};
use crate::world::WorldConfig;
use parry2d::math::{Pose as IsoPose, Vector};
use parry2d::query::intersection_test;
use parry2d::shape::{Ball, ConvexPolygon, SharedShape};
use std::fmt;

/// Minimum distance between two object centres (the original code's only overlap rule).
pub const MIN_CENTRE_DISTANCE: f64 = 1.6;

/// Why a state is not feasible.
#[derive(Debug, Clone, PartialEq)]
pub enum Infeasible {
    /// The state has the wrong number of objects.
    WrongCount {
        /// Objects in the scenario.
        expected: usize,
        /// Poses in the state.
        got: usize,
    },
    /// A pose contains NaN or infinity.
    NotFinite(usize),
    /// A centre lies outside the sampling bounds.
    OutOfBounds(usize),
    /// Two centres are closer than 1.6.
    TooClose(usize, usize),
    /// Two shapes overlap.
    Overlap(usize, usize),
}

impl fmt::Display for Infeasible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Infeasible::WrongCount { expected, got } => {
                write!(f, "expected {expected} objects, got {got}")
            }
            Infeasible::NotFinite(i) => write!(f, "object {i} has a non-finite pose"),
            Infeasible::OutOfBounds(i) => write!(f, "object {i} is outside the bounds"),
            Infeasible::TooClose(i, j) => write!(
                f,
                "objects {i} and {j} are closer than {MIN_CENTRE_DISTANCE} (centre to centre)"
            ),
            Infeasible::Overlap(i, j) => write!(f, "objects {i} and {j} overlap"),
        }
    }
}

impl std::error::Error for Infeasible {}

/// Collision geometry of a scenario's objects, built once and reused for every check.
#[derive(Clone)]
pub struct Feasibility {
    world: WorldConfig,
    shapes: Vec<SharedShape>,
    radii: Vec<f64>,
    inner_radii: Vec<f64>,
}

impl fmt::Debug for Feasibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Feasibility")
            .field("world", &self.world)
            .field("radii", &self.radii)
            .finish()
    }
}

/// The parry2d collision shape of an object, in its body frame.
pub fn collision_shape(object: &ObjectSpec) -> SharedShape {
    match object.shape.vertices(object.size) {
        None => SharedShape::new(Ball::new(object.size as f32)),
        Some(vs) => {
            let points: Vec<Vector> = vs
                .iter()
                .map(|[x, y]| Vector::new(*x as f32, *y as f32))
                .collect();
            let polygon = ConvexPolygon::from_convex_polyline(points)
                .expect("built-in shapes are convex and non-degenerate");
            SharedShape::new(polygon)
        }
    }
}

fn iso(pose: &Pose) -> IsoPose {
    IsoPose::new(Vector::new(pose.x as f32, pose.y as f32), pose.angle as f32)
}

impl Feasibility {
    /// The checker for these objects in this room.
    pub fn new(objects: &[ObjectSpec], world: WorldConfig) -> Self {
        Feasibility {
            world,
            shapes: objects.iter().map(collision_shape).collect(),
            radii: objects
                .iter()
                .map(|o| o.shape.bounding_radius(o.size))
                .collect(),
            inner_radii: objects
                .iter()
                .map(|o| o.shape.inner_radius(o.size))
                .collect(),
        }
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.shapes.len()
    }

    /// Radius of the smallest disc about object `i`'s centre that holds its shape.
    pub fn bounding_radius(&self, i: usize) -> f64 {
        self.radii[i]
    }

    /// A distance below which the centres of objects `i` and `j` can never be in a feasible
    /// state, whatever their angles: the centre rule's 1.6, or more when the discs inscribed
    /// in the two shapes would overlap.
    pub fn min_centre_distance(&self, i: usize, j: usize) -> f64 {
        MIN_CENTRE_DISTANCE.max(self.inner_radii[i] + self.inner_radii[j])
    }

    /// The room this checker uses.
    pub fn world(&self) -> &WorldConfig {
        &self.world
    }

    /// `Ok` when the state is feasible, else the first reason it is not.
    pub fn check(&self, state: &State) -> Result<(), Infeasible> {
        if state.len() != self.shapes.len() {
            return Err(Infeasible::WrongCount {
                expected: self.shapes.len(),
                got: state.len(),
            });
        }
        for (i, p) in state.poses.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.angle.is_finite()) {
                return Err(Infeasible::NotFinite(i));
            }
            if !self.world.bounds.contains(p.x, p.y) {
                return Err(Infeasible::OutOfBounds(i));
            }
        }
        for i in 0..state.len() {
            for j in i + 1..state.len() {
                self.check_pair(state, i, j)?;
            }
        }
        Ok(())
    }

    /// Whether the state is feasible.
    pub fn is_feasible(&self, state: &State) -> bool {
        self.check(state).is_ok()
    }

    /// Whether objects `i` and `j` are apart (centre rule and shape overlap) in `state`.
    pub fn check_pair(&self, state: &State, i: usize, j: usize) -> Result<(), Infeasible> {
        let (pi, pj) = (&state.poses[i], &state.poses[j]);
        let d = pi.distance(pj);
        if d < MIN_CENTRE_DISTANCE {
            return Err(Infeasible::TooClose(i, j));
        }
        if d > self.radii[i] + self.radii[j] {
            return Ok(());
        }
        let overlapping = intersection_test(
            &iso(pi),
            self.shapes[i].as_ref(),
            &iso(pj),
            self.shapes[j].as_ref(),
        )
        .map(|hit| hit.intersecting)
        .unwrap_or(true);
        if overlapping {
            Err(Infeasible::Overlap(i, j))
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Color, Shape};

    fn objs(shapes: &[Shape]) -> Vec<ObjectSpec> {
        shapes
            .iter()
            .map(|&s| ObjectSpec::new(s, Color::Blue))
            .collect()
    }

    #[test]
    fn centre_rule_and_bounds() {
        let f = Feasibility::new(&objs(&[Shape::Circle, Shape::Circle]), WorldConfig::DEFAULT);
        let s =
            |x1: f64, x2: f64| State::new(vec![Pose::new(x1, 10.0, 0.0), Pose::new(x2, 10.0, 0.0)]);
        assert_eq!(f.check(&s(10.0, 11.5)), Err(Infeasible::TooClose(0, 1)));
        assert_eq!(f.check(&s(10.0, 11.7)), Ok(()));
        assert_eq!(f.check(&s(7.9, 11.7)), Err(Infeasible::OutOfBounds(0)));
        assert_eq!(f.check(&s(f64::NAN, 11.7)), Err(Infeasible::NotFinite(0)));
    }

    #[test]
    fn real_overlap_beyond_the_centre_rule() {
        // Two trapezoids 2.0 apart side by side: bases (3R = 2.4 wide) overlap by 0.4.
        let f = Feasibility::new(
            &objs(&[Shape::Trapezoid, Shape::Trapezoid]),
            WorldConfig::DEFAULT,
        );
        let side = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(12.0, 10.0, 0.0)]);
        assert_eq!(f.check(&side), Err(Infeasible::Overlap(0, 1)));
        // Rotate one by π: its narrow top now faces the other's wide base side — still overlaps
        // at 2.0? The flipped trapezoid spans |x| ≤ 1.2 at y = +0.8 and the other |x| ≤ 1.2 at
        // y = −0.8, so at y = 0 both span 0.8: 10.8 vs 11.2, apart.
        let flipped = State::new(vec![
            Pose::new(10.0, 10.0, 0.0),
            Pose::new(12.0, 10.0, std::f64::consts::PI),
        ]);
        assert_eq!(f.check(&flipped), Ok(()));
        let far = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(12.5, 10.0, 0.0)]);
        assert_eq!(f.check(&far), Ok(()));
    }

    #[test]
    fn rectangle_angle_matters() {
        let f = Feasibility::new(
            &objs(&[Shape::Rectangle, Shape::Rectangle]),
            WorldConfig::DEFAULT,
        );
        // Side by side 1.62 apart: flat, the edges are 0.02 apart; turned by π/4, a corner of
        // the second reaches 0.849 towards the first and overlaps it.
        let flat = State::new(vec![
            Pose::new(10.0, 10.0, 0.0),
            Pose::new(11.62, 10.0, 0.0),
        ]);
        assert_eq!(f.check(&flat), Ok(()));
        let upright = State::new(vec![
            Pose::new(10.0, 10.0, 0.0),
            Pose::new(11.62, 10.0, std::f64::consts::FRAC_PI_4),
        ]);
        assert_eq!(f.check(&upright), Err(Infeasible::Overlap(0, 1)));
    }
}
