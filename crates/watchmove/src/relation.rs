//! Spatial relations between two objects' centres, in the strict form of the paper's table and
//! in the original code's lenient form.

use crate::state::State;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Angular half-width of the directional relations (0.1 π = 18°).
pub const DIRECTION_TOLERANCE: f64 = 0.1 * PI;
/// `close` holds below this centre distance.
pub const CLOSE_DISTANCE: f64 = 2.5;
/// Half-width of the `distance` band.
pub const DISTANCE_BAND: f64 = 0.5;
/// Cross-axis slack of the lenient directional relations.
pub const LENIENT_SLACK: f64 = 2.5;

/// A kind of relation between objects a and b (a is the subject: `right_of` = a right of b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "relation", content = "value", rename_all = "snake_case")]
pub enum RelationKind {
    /// a is right of b: |atan2(dy, dx)| < 0.1π.
    RightOf,
    /// a is left of b.
    LeftOf,
    /// a is above b: |atan2(dy, dx) − π/2| < 0.1π.
    Above,
    /// a is below b.
    Below,
    /// Centres closer than 2.5.
    Close,
    /// Centre distance within 0.5 of the value.
    Distance(f64),
    /// Centre distance greater than the value.
    FartherThan(f64),
    /// a is up-right of b: dx > 0 and dy > 0.
    Diagonal,
}

impl RelationKind {
    /// The name used in task files.
    pub fn name(&self) -> &'static str {
        match self {
            RelationKind::RightOf => "right_of",
            RelationKind::LeftOf => "left_of",
            RelationKind::Above => "above",
            RelationKind::Below => "below",
            RelationKind::Close => "close",
            RelationKind::Distance(_) => "distance",
            RelationKind::FartherThan(_) => "farther_than",
            RelationKind::Diagonal => "diagonal",
        }
    }

    /// The parameter of `distance` and `farther_than`.
    pub fn value(&self) -> Option<f64> {
        match *self {
            RelationKind::Distance(v) | RelationKind::FartherThan(v) => Some(v),
            _ => None,
        }
    }

    /// All relation names, for error messages.
    pub const NAMES: [&'static str; 8] = [
        "right_of",
        "left_of",
        "above",
        "below",
        "close",
        "distance",
        "farther_than",
        "diagonal",
    ];

    /// Builds a relation from its name and optional value; the error says what is wrong.
    pub fn from_parts(name: &str, value: Option<f64>) -> Result<RelationKind, String> {
        let needs_value = matches!(name, "distance" | "farther_than");
        match (needs_value, value) {
            (true, None) => return Err(format!("relation `{name}` requires `value`")),
            (false, Some(_)) if RelationKind::NAMES.contains(&name) => {
                return Err(format!("relation `{name}` takes no `value`"))
            }
            (true, Some(v)) if !(v.is_finite() && v > 0.0) => {
                return Err(format!(
                    "relation `{name}` needs a positive finite `value`, got {v}"
                ))
            }
            _ => {}
        }
        Ok(match name {
            "right_of" => RelationKind::RightOf,
            "left_of" => RelationKind::LeftOf,
            "above" => RelationKind::Above,
            "below" => RelationKind::Below,
            "close" => RelationKind::Close,
            "distance" => RelationKind::Distance(value.unwrap_or_default()),
            "farther_than" => RelationKind::FartherThan(value.unwrap_or_default()),
            "diagonal" => RelationKind::Diagonal,
            other => {
                return Err(format!(
                    "unknown relation `{other}` (expected one of: {})",
                    RelationKind::NAMES.join(", ")
                ))
            }
        })
    }
}

/// A relation between two specific objects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Relation {
    /// What must hold.
    pub kind: RelationKind,
    /// Subject object index.
    pub a: usize,
    /// Reference object index.
    pub b: usize,
}

/// Whether an angle is within `tol` of `target`, on the circle.
fn angle_within(angle: f64, target: f64, tol: f64) -> bool {
    let diff = (angle - target + PI).rem_euclid(2.0 * PI) - PI;
    diff.abs() < tol
}

impl Relation {
    /// A relation of `kind` between `a` and `b`.
    pub fn new(kind: RelationKind, a: usize, b: usize) -> Self {
        Relation { kind, a, b }
    }

    /// The strict semantics of the paper's table: the oracle for queries and evaluation.
    pub fn holds(&self, state: &State) -> bool {
        let (pa, pb) = (&state.poses[self.a], &state.poses[self.b]);
        let (dx, dy) = (pa.x - pb.x, pa.y - pb.y);
        let d = dx.hypot(dy);
        let a = dy.atan2(dx);
        match self.kind {
            RelationKind::RightOf => angle_within(a, 0.0, DIRECTION_TOLERANCE),
            RelationKind::LeftOf => angle_within(a, PI, DIRECTION_TOLERANCE),
            RelationKind::Above => angle_within(a, PI / 2.0, DIRECTION_TOLERANCE),
            RelationKind::Below => angle_within(a, -PI / 2.0, DIRECTION_TOLERANCE),
            RelationKind::Close => d < CLOSE_DISTANCE,
            RelationKind::Distance(x) => x - DISTANCE_BAND < d && d < x + DISTANCE_BAND,
            RelationKind::FartherThan(x) => d > x,
            RelationKind::Diagonal => dx > 0.0 && dy > 0.0,
        }
    }

    /// How deep `state` lies inside the relation: the distance the offset between the two
    /// centres (p_a − p_b) may move, in any direction, before the relation's truth changes —
    /// positive inside, negative outside (the signed distance of the offset to the boundary of
    /// the relation's region). Because it is a distance it is 1-Lipschitz in the offset: when
    /// each centre moves by at most w, the margin changes by at most 2w, which is what lets the
    /// expert aim for a target from which its stopping tolerance cannot leave the goal. A margin
    /// above zero implies [`Relation::holds`].
    pub fn margin(&self, state: &State) -> f64 {
        let (pa, pb) = (&state.poses[self.a], &state.poses[self.b]);
        let (dx, dy) = (pa.x - pb.x, pa.y - pb.y);
        let d = dx.hypot(dy);
        let cone = |axis: f64| {
            // Signed distance of (dx, dy) to the cone of half-angle 0.1π around `axis`.
            let off = ((dy.atan2(dx) - axis + PI).rem_euclid(2.0 * PI) - PI).abs();
            let gap = DIRECTION_TOLERANCE - off;
            if gap >= -PI / 2.0 {
                d * gap.sin()
            } else {
                -d
            }
        };
        match self.kind {
            RelationKind::RightOf => cone(0.0),
            RelationKind::LeftOf => cone(PI),
            RelationKind::Above => cone(PI / 2.0),
            RelationKind::Below => cone(-PI / 2.0),
            RelationKind::Close => CLOSE_DISTANCE - d,
            RelationKind::Distance(x) => DISTANCE_BAND - (d - x).abs(),
            RelationKind::FartherThan(x) => d - x,
            RelationKind::Diagonal => {
                if dx > 0.0 && dy > 0.0 {
                    dx.min(dy)
                } else {
                    -dx.min(0.0).hypot(dy.min(0.0))
                }
            }
        }
    }

    /// Whether two relations constrain the same thing, after rewriting each to a canonical
    /// form (`left_of(a, b)` is `right_of(b, a)`; the distance relations are symmetric).
    pub fn same_meaning(&self, other: &Relation) -> bool {
        fn canonical(r: &Relation) -> (&'static str, usize, usize, Option<u64>) {
            let value = r.kind.value().map(f64::to_bits);
            match r.kind {
                RelationKind::LeftOf => ("right_of", r.b, r.a, value),
                RelationKind::Below => ("above", r.b, r.a, value),
                RelationKind::Close | RelationKind::Distance(_) | RelationKind::FartherThan(_) => {
                    (r.kind.name(), r.a.min(r.b), r.a.max(r.b), value)
                }
                _ => (r.kind.name(), r.a, r.b, value),
            }
        }
        canonical(self) == canonical(other)
    }

    /// The same relation between the objects that play `a` and `b` under `relabelling`
    /// (`relabelling[i]` is the object that plays object i).
    pub fn relabelled(&self, relabelling: &[usize]) -> Relation {
        Relation::new(self.kind, relabelling[self.a], relabelling[self.b])
    }

    /// The original evaluation's lenient variant: directional relations also hold when the
    /// subject is on the right side with less than 2.5 of cross-axis offset. Never the score.
    pub fn holds_lenient(&self, state: &State) -> bool {
        let (pa, pb) = (&state.poses[self.a], &state.poses[self.b]);
        let (dx, dy) = (pa.x - pb.x, pa.y - pb.y);
        let slack = match self.kind {
            RelationKind::RightOf => dx > 0.0 && dy.abs() < LENIENT_SLACK,
            RelationKind::LeftOf => dx < 0.0 && dy.abs() < LENIENT_SLACK,
            RelationKind::Above => dy > 0.0 && dx.abs() < LENIENT_SLACK,
            RelationKind::Below => dy < 0.0 && dx.abs() < LENIENT_SLACK,
            _ => false,
        };
        slack || self.holds(state)
    }
}

impl fmt::Display for Relation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind.value() {
            Some(v) => write!(f, "{}({}, {}, {})", self.kind.name(), self.a, self.b, v),
            None => write!(f, "{}({}, {})", self.kind.name(), self.a, self.b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::Pose;

    fn two(a: (f64, f64), b: (f64, f64)) -> State {
        State::new(vec![Pose::new(a.0, a.1, 0.0), Pose::new(b.0, b.1, 0.0)])
    }

    #[test]
    fn directions_on_hand_made_states() {
        let right = two((18.0, 12.0), (16.0, 12.0));
        assert!(Relation::new(RelationKind::RightOf, 0, 1).holds(&right));
        assert!(Relation::new(RelationKind::LeftOf, 1, 0).holds(&right));
        assert!(!Relation::new(RelationKind::LeftOf, 0, 1).holds(&right));
        assert!(!Relation::new(RelationKind::Above, 0, 1).holds(&right));
        // 17° off the axis holds, 19° does not.
        let at = |deg: f64| {
            let r = deg.to_radians();
            two((16.0 + 3.0 * r.cos(), 12.0 + 3.0 * r.sin()), (16.0, 12.0))
        };
        assert!(Relation::new(RelationKind::RightOf, 0, 1).holds(&at(17.0)));
        assert!(!Relation::new(RelationKind::RightOf, 0, 1).holds(&at(19.0)));
        assert!(Relation::new(RelationKind::Above, 0, 1).holds(&at(90.0 + 17.0)));
        assert!(!Relation::new(RelationKind::Above, 0, 1).holds(&at(90.0 - 19.0)));
        assert!(Relation::new(RelationKind::Below, 0, 1).holds(&at(-90.0 + 17.0)));
        assert!(Relation::new(RelationKind::LeftOf, 0, 1).holds(&at(180.0 - 17.0)));
        assert!(Relation::new(RelationKind::LeftOf, 0, 1).holds(&at(-180.0 + 17.0)));
    }

    #[test]
    fn distances_on_hand_made_states() {
        let s = two((14.0, 16.0), (14.0, 11.6));
        assert!(!Relation::new(RelationKind::Close, 0, 1).holds(&s));
        assert!(Relation::new(RelationKind::Distance(4.5), 0, 1).holds(&s));
        assert!(!Relation::new(RelationKind::Distance(5.5), 0, 1).holds(&s));
        assert!(Relation::new(RelationKind::FartherThan(4.0), 0, 1).holds(&s));
        assert!(!Relation::new(RelationKind::FartherThan(5.0), 0, 1).holds(&s));
        let near = two((14.0, 16.0), (15.0, 17.0));
        assert!(Relation::new(RelationKind::Close, 0, 1).holds(&near));
        assert!(!Relation::new(RelationKind::Diagonal, 0, 1).holds(&near));
        assert!(Relation::new(RelationKind::Diagonal, 1, 0).holds(&near));
    }

    #[test]
    fn lenient_is_wider_than_strict() {
        // 40° off axis, 2 m up: lenient right_of, not strict.
        let s = two((18.4, 14.0), (16.0, 12.0));
        let r = Relation::new(RelationKind::RightOf, 0, 1);
        assert!(!r.holds(&s));
        assert!(r.holds_lenient(&s));
        let a = Relation::new(RelationKind::Above, 0, 1);
        assert!(a.holds_lenient(&s) && !a.holds(&s));
    }

    #[test]
    fn margins_agree_with_holds_and_measure_the_room_left() {
        // Right of at 10° and 3 m: the cone's edge is 8° away, 3 sin 8° = 0.418.
        let at = |deg: f64, r: f64| {
            let a = deg.to_radians();
            two((16.0 + r * a.cos(), 12.0 + r * a.sin()), (16.0, 12.0))
        };
        let right = Relation::new(RelationKind::RightOf, 0, 1);
        assert!((right.margin(&at(10.0, 3.0)) - 3.0 * 8f64.to_radians().sin()).abs() < 1e-9);
        assert!(right.margin(&at(25.0, 3.0)) < 0.0);
        assert!(
            (right.margin(&at(180.0, 3.0)) + 3.0).abs() < 1e-9,
            "behind: -|v|"
        );
        let kinds = [
            RelationKind::RightOf,
            RelationKind::LeftOf,
            RelationKind::Above,
            RelationKind::Below,
            RelationKind::Close,
            RelationKind::Distance(3.0),
            RelationKind::FartherThan(2.8),
            RelationKind::Diagonal,
        ];
        for kind in kinds {
            let r = Relation::new(kind, 0, 1);
            for step in 0..72 {
                for radius in [1.0, 2.4, 2.9, 3.2, 6.0] {
                    let s = at(step as f64 * 5.0 + 0.5, radius);
                    let m = r.margin(&s);
                    if m > 1e-12 {
                        assert!(r.holds(&s), "{r}: margin {m} at {:?}", s.poses[0]);
                    }
                    if m < -1e-12 {
                        assert!(!r.holds(&s), "{r}: margin {m} at {:?}", s.poses[0]);
                    }
                    // Moving one centre by 0.1 changes the margin by at most 0.1.
                    let mut moved = s.clone();
                    moved.poses[0].x += 0.06;
                    moved.poses[0].y -= 0.08;
                    assert!((r.margin(&moved) - m).abs() <= 0.1 + 1e-9, "{r}");
                }
            }
        }
        let d = Relation::new(RelationKind::Diagonal, 0, 1);
        assert!((d.margin(&two((17.0, 14.0), (16.0, 12.0))) - 1.0).abs() < 1e-12);
        assert!((d.margin(&two((17.0, 11.0), (16.0, 12.0))) + 1.0).abs() < 1e-12);
        let swap = Relation::new(RelationKind::RightOf, 0, 2).relabelled(&[1, 0, 2]);
        assert_eq!((swap.a, swap.b), (1, 2));
    }

    #[test]
    fn parameter_rules() {
        assert!(RelationKind::from_parts("distance", None).is_err());
        assert!(RelationKind::from_parts("close", Some(1.0)).is_err());
        assert!(RelationKind::from_parts("near", None).is_err());
        assert!(RelationKind::from_parts("farther_than", Some(f64::NAN)).is_err());
        assert_eq!(
            RelationKind::from_parts("distance", Some(4.5)),
            Ok(RelationKind::Distance(4.5))
        );
    }
}
