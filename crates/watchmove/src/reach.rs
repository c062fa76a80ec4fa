//! Reaching a goal: the feasible state of least displacement from a layout that satisfies a
//! goal, and the sound checks that say when no state can.
//!
//! This reads the goal, so only the experimenter's side (the goal-only expert, the oracle
//! line) uses it; a learner never does.
//!
//! The search ([`nearest_goal_state`]): every non-empty subset of the goal's objects (with their
//! look-alikes) is moved by U(−r, r) per axis for a few radii, the least-displacement state
//! that satisfies the goal is kept, and rounds of resampling around it with a shrinking radius
//! refine it. It is the oracle line's search, draw for draw. Sampling finds narrow goals
//! (several relations on the same objects) only rarely, so [`goal_state`] falls back to
//! building a state relation by relation ([`construct`]) and refining that.

use crate::feasibility::Feasibility;
use crate::goal::Goal;
use crate::relation::{Relation, RelationKind, CLOSE_DISTANCE, DIRECTION_TOLERANCE, DISTANCE_BAND};
use crate::sampler::perturb_many;
use crate::state::State;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Settings of the search; the defaults are the oracle line's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchConfig {
    /// Candidates per subset of the goal's objects and per radius.
    pub candidates: usize,
    /// Radii of the first search (each object of the subset moves by U(−r, r) per axis).
    pub radii: [f64; 4],
    /// Rounds of local refinement around the best state.
    pub refine_rounds: usize,
    /// Candidates per refinement round.
    pub refine_candidates: usize,
    /// Radius factor per round.
    pub shrink: f64,
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            candidates: 2000,
            radii: [2.5, 5.0, 10.0, 16.0],
            refine_rounds: 10,
            refine_candidates: 400,
            shrink: 0.7,
        }
    }
}

/// A state that satisfies what was asked, and how far it is from the layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reached {
    /// The state.
    pub state: State,
    /// Σ_i |p_i − p_i⁰| from the layout.
    pub displacement: f64,
    /// The objects the search moved to find it (all the goal's when the layout itself
    /// qualified).
    pub moved: Vec<usize>,
}

/// Why no goal state was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReachError {
    /// No state can satisfy the goal (a sound check said so).
    #[error("the goal cannot be satisfied: {0}")]
    Contradictory(Contradiction),
    /// The search found none, although no check proved that none exists.
    #[error(
        "no feasible state satisfying {} found after {candidates} candidates",
        list(relations)
    )]
    NotFound {
        /// The goal's relations.
        relations: Vec<Relation>,
        /// How many candidate states were tried.
        candidates: usize,
    },
}

/// Relations that no state can satisfy together, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Contradiction {
    /// The relations at fault (one or two).
    pub relations: Vec<Relation>,
    /// Why, in words.
    pub reason: String,
}

impl fmt::Display for Contradiction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.relations.as_slice() {
            [one] => write!(f, "{one} cannot hold: {}", self.reason),
            many => write!(
                f,
                "{} cannot {} hold: {}",
                many.iter()
                    .map(|r| r.to_string())
                    .collect::<Vec<_>>()
                    .join(" and "),
                if many.len() == 2 { "both" } else { "all" },
                self.reason
            ),
        }
    }
}

fn list(relations: &[Relation]) -> String {
    relations
        .iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// How many candidates [`nearest_state`] draws for `objects.len()` objects (the layout
/// included), for messages.
fn candidates_drawn(objects: usize, config: &SearchConfig) -> usize {
    let subsets = (1usize << objects.min(16)) - 1;
    1 + subsets * config.radii.len() * config.candidates
        + config.refine_rounds * config.refine_candidates
}

/// The least-displacement feasible state from `layout` that satisfies `goal` (strict, with
/// look-alikes), found by the sampling search of the module documentation; `None` when no
/// sampled state satisfies it. The layout itself counts when it already does. For the same
/// config and random stream it is the oracle line's state, bit for bit.
pub fn nearest_goal_state<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    layout: &State,
    config: &SearchConfig,
    rng: &mut R,
) -> Option<Reached> {
    let accept = |s: &State| goal.holds(s);
    nearest_state(
        &accept,
        &goal.involved_objects(),
        feasibility,
        layout,
        config,
        rng,
    )
}

/// The least-displacement feasible state from `layout` that `accept` accepts, moving subsets
/// of `objects` (see the module documentation); `None` when no sampled state is accepted.
pub fn nearest_state<R: Rng + ?Sized>(
    accept: &dyn Fn(&State) -> bool,
    objects: &[usize],
    feasibility: &Feasibility,
    layout: &State,
    config: &SearchConfig,
    rng: &mut R,
) -> Option<Reached> {
    let mut best: Option<Reached> = None;
    if feasibility.is_feasible(layout) {
        offer(accept, layout, vec![layout.clone()], objects, &mut best);
    }
    // Subsets as bit masks over the objects (at most four in the benchmark).
    for mask in 1u32..(1 << objects.len().min(16)) {
        let movable: Vec<usize> = objects
            .iter()
            .enumerate()
            .filter(|(k, _)| mask & (1 << k) != 0)
            .map(|(_, &o)| o)
            .collect();
        for &radius in &config.radii {
            let candidates = perturb_many(
                feasibility,
                layout,
                &movable,
                radius,
                config.candidates,
                rng,
            );
            offer(accept, layout, candidates, &movable, &mut best);
        }
    }
    let best = best?;
    Some(refine(accept, feasibility, layout, best, config, rng))
}

/// Keeps in `best` the least-displacement accepted state of `candidates`.
fn offer(
    accept: &dyn Fn(&State) -> bool,
    layout: &State,
    candidates: Vec<State>,
    movable: &[usize],
    best: &mut Option<Reached>,
) {
    for state in candidates {
        if !accept(&state) {
            continue;
        }
        let displacement = state.displacement_from(layout);
        if best.as_ref().is_none_or(|b| displacement < b.displacement) {
            *best = Some(Reached {
                state,
                displacement,
                moved: movable.to_vec(),
            });
        }
    }
}

/// Rounds of resampling the moved objects around `start`, from a radius on the order of its
/// displacement per object, shrinking; keeps whatever lowers the displacement.
fn refine<R: Rng + ?Sized>(
    accept: &dyn Fn(&State) -> bool,
    feasibility: &Feasibility,
    layout: &State,
    start: Reached,
    config: &SearchConfig,
    rng: &mut R,
) -> Reached {
    let Reached {
        mut state, moved, ..
    } = start;
    let mut displacement = state.displacement_from(layout);
    let mut radius = (displacement / moved.len().max(1) as f64).max(0.5);
    for _ in 0..config.refine_rounds {
        let mut round = None;
        let candidates = perturb_many(
            feasibility,
            &state,
            &moved,
            radius,
            config.refine_candidates,
            rng,
        );
        offer(accept, layout, candidates, &moved, &mut round);
        if let Some(r) = round {
            if r.displacement < displacement {
                displacement = r.displacement;
                state = r.state;
            }
        }
        radius *= config.shrink;
    }
    Reached {
        state,
        displacement,
        moved,
    }
}

/// How many times [`goal_state`] tries to build a state relation by relation.
pub const CONSTRUCT_ATTEMPTS: usize = 60;

/// The least-displacement feasible state from `layout` in which the goal holds with
/// [`Goal::margin`] above `margin` (with `margin` 0, simply where it holds): the sampling
/// search, then, when that finds nothing, states built relation by relation and refined.
/// A goal that no state can satisfy is reported as [`ReachError::Contradictory`] (see
/// [`contradiction`]); one the search cannot satisfy as [`ReachError::NotFound`].
pub fn goal_state<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    layout: &State,
    margin: f64,
    config: &SearchConfig,
    rng: &mut R,
) -> Result<Reached, ReachError> {
    if let Some(c) = contradiction(goal, feasibility) {
        return Err(ReachError::Contradictory(c));
    }
    let deep = |s: &State| goal.margin(s) > margin;
    let holds = |s: &State| goal.holds(s);
    let accept: &dyn Fn(&State) -> bool = if margin > 0.0 { &deep } else { &holds };
    let objects = goal.involved_objects();
    if let Some(found) = nearest_state(accept, &objects, feasibility, layout, config, rng) {
        return Ok(found);
    }
    for attempt in 0..CONSTRUCT_ATTEMPTS {
        // Half the attempts keep the first object where the layout has it, half draw it anew.
        let anchored = attempt % 2 == 0;
        let Some(state) = construct(goal, feasibility, layout, margin, anchored, rng) else {
            continue;
        };
        if !accept(&state) {
            continue;
        }
        let start = Reached {
            displacement: state.displacement_from(layout),
            state,
            moved: goal.objects(),
        };
        return Ok(refine(accept, feasibility, layout, start, config, rng));
    }
    Err(ReachError::NotFound {
        relations: goal.relations().to_vec(),
        candidates: candidates_drawn(objects.len(), config)
            + CONSTRUCT_ATTEMPTS * PLACEMENT_TRIES * objects.len(),
    })
}

/// Draws per object while [`construct`] places it.
const PLACEMENT_TRIES: usize = 300;

/// A feasible state in which every relation of `goal`, as written, holds with margin above
/// `margin`, built from `layout`: in each group of related objects one object stays (or, if
/// not `anchored`, is drawn anew), and the others are placed one at a time, each at an offset
/// drawn from the region of one relation to an object already placed, until every relation
/// among the placed objects holds. Objects outside the goal stay. `None` when a placement
/// fails.
pub fn construct<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    layout: &State,
    margin: f64,
    anchored: bool,
    rng: &mut R,
) -> Option<State> {
    let relations = goal.relations();
    let bounds = feasibility.world().bounds;
    let n = layout.len();
    let in_goal = goal.objects();
    let mut state = layout.clone();
    let mut placed = vec![false; n];
    let degree = |o: usize| relations.iter().filter(|r| r.a == o || r.b == o).count();
    // Goal objects not yet placed do not count: they will move.
    let clear_of_placed = |state: &State, placed: &[bool], o: usize| {
        (0..n).all(|k| {
            let settled = placed[k] || !in_goal.contains(&k);
            k == o || !settled || feasibility.check_pair(state, o.min(k), o.max(k)).is_ok()
        })
    };
    let deep_enough = |state: &State, placed: &[bool], o: usize| {
        relations
            .iter()
            .filter(|r| (r.a == o && placed[r.b]) || (r.b == o && placed[r.a]))
            .all(|r| r.margin(state) > margin)
    };
    while let Some(&start) = in_goal.iter().find(|&&o| !placed[o]) {
        // The group's anchor: its most related object (the first such).
        let group = connected(relations, start);
        let anchor = group
            .iter()
            .copied()
            .max_by_key(|&o| (degree(o), std::cmp::Reverse(o)))
            .unwrap_or(start);
        if !anchored {
            let placed_ok = (0..PLACEMENT_TRIES).any(|_| {
                state.poses[anchor].x = rng.gen_range(bounds.x_min..=bounds.x_max);
                state.poses[anchor].y = rng.gen_range(bounds.y_min..=bounds.y_max);
                clear_of_placed(&state, &placed, anchor)
            });
            if !placed_ok {
                return None;
            }
        }
        placed[anchor] = true;
        while let Some(r) = relations
            .iter()
            .find(|r| placed[r.a] != placed[r.b])
            .copied()
        {
            let (o, other) = if placed[r.a] { (r.b, r.a) } else { (r.a, r.b) };
            let floor = feasibility.min_centre_distance(r.a, r.b);
            let ok = (0..PLACEMENT_TRIES).any(|_| {
                let Some([dx, dy]) = sample_offset(r.kind, margin, floor, rng) else {
                    return false;
                };
                // The offset is p_a − p_b.
                let sign = if o == r.a { 1.0 } else { -1.0 };
                let (x, y) = (
                    state.poses[other].x + sign * dx,
                    state.poses[other].y + sign * dy,
                );
                if !bounds.contains(x, y) {
                    return false;
                }
                state.poses[o].x = x;
                state.poses[o].y = y;
                placed[o] = true;
                let fits = clear_of_placed(&state, &placed, o) && deep_enough(&state, &placed, o);
                placed[o] = false;
                fits
            });
            if !ok {
                return None;
            }
            placed[o] = true;
        }
    }
    let deep = relations.iter().all(|r| r.margin(&state) > margin);
    (deep && feasibility.is_feasible(&state)).then_some(state)
}

/// The objects connected to `start` through relations.
fn connected(relations: &[Relation], start: usize) -> Vec<usize> {
    let mut group = vec![start];
    let mut k = 0;
    while k < group.len() {
        let o = group[k];
        for r in relations {
            for (x, y) in [(r.a, r.b), (r.b, r.a)] {
                if x == o && !group.contains(&y) {
                    group.push(y);
                }
            }
        }
        k += 1;
    }
    group
}

/// How far beyond its region's edge [`sample_offset`] draws unbounded distances.
const OFFSET_REACH: f64 = 7.0;

/// An offset p_a − p_b drawn from the region where a relation of `kind` holds with margin
/// above `margin` and the centres are at least `floor` apart; `None` when the draw missed.
fn sample_offset<R: Rng + ?Sized>(
    kind: RelationKind,
    margin: f64,
    floor: f64,
    rng: &mut R,
) -> Option<[f64; 2]> {
    let polar = |d: f64, angle: f64| [d * angle.cos(), d * angle.sin()];
    let ring = |low: f64, high: f64, rng: &mut R| {
        let low = low.max(floor);
        (low < high).then(|| polar(rng.gen_range(low..high), rng.gen_range(-PI..PI)))
    };
    let cone = |axis: f64, rng: &mut R| {
        let d = rng.gen_range(floor..floor + OFFSET_REACH);
        // d · sin(tolerance − deviation) must exceed the margin.
        let spread = DIRECTION_TOLERANCE - (margin / d).min(1.0).asin();
        (spread > 0.0).then(|| polar(d, axis + rng.gen_range(-spread..spread)))
    };
    let offset = match kind {
        RelationKind::RightOf => cone(0.0, rng)?,
        RelationKind::LeftOf => cone(PI, rng)?,
        RelationKind::Above => cone(PI / 2.0, rng)?,
        RelationKind::Below => cone(-PI / 2.0, rng)?,
        RelationKind::Close => ring(0.0, CLOSE_DISTANCE - margin, rng)?,
        RelationKind::Distance(x) => {
            ring(x - DISTANCE_BAND + margin, x + DISTANCE_BAND - margin, rng)?
        }
        RelationKind::FartherThan(x) => ring(x + margin, x + margin + OFFSET_REACH, rng)?,
        RelationKind::Diagonal => {
            let dx = rng.gen_range(margin..margin + OFFSET_REACH);
            let dy = rng.gen_range(margin..margin + OFFSET_REACH);
            (dx.hypot(dy) >= floor).then_some([dx, dy])?
        }
    };
    Some(offset)
}

/// An open arc of directions (radians, `low < high`, shorter than π).
#[derive(Debug, Clone, Copy)]
struct Arc {
    low: f64,
    high: f64,
}

impl Arc {
    fn around(axis: f64, half: f64) -> Arc {
        Arc {
            low: axis - half,
            high: axis + half,
        }
    }

    fn contains(&self, angle: f64) -> bool {
        let shifted = self.low + (angle - self.low).rem_euclid(2.0 * PI);
        shifted > self.low && shifted < self.high
    }

    /// The common part of two arcs shorter than π (one arc or none).
    fn intersect(&self, other: &Arc) -> Option<Arc> {
        let centre = (self.low + self.high) / 2.0;
        let other_centre = (other.low + other.high) / 2.0;
        let turn = ((centre - other_centre) / (2.0 * PI)).round() * 2.0 * PI;
        let (low, high) = (
            self.low.max(other.low + turn),
            self.high.min(other.high + turn),
        );
        (low < high).then_some(Arc { low, high })
    }
}

/// The directions of p_i − p_j that relation `r` on the pair {i, j} allows, if it constrains
/// the direction.
fn direction_arc(r: &Relation, i: usize) -> Option<Arc> {
    let (axis, half) = match r.kind {
        RelationKind::RightOf => (0.0, DIRECTION_TOLERANCE),
        RelationKind::LeftOf => (PI, DIRECTION_TOLERANCE),
        RelationKind::Above => (PI / 2.0, DIRECTION_TOLERANCE),
        RelationKind::Below => (-PI / 2.0, DIRECTION_TOLERANCE),
        RelationKind::Diagonal => (PI / 4.0, PI / 4.0),
        _ => return None,
    };
    let flip = if r.a == i { 0.0 } else { PI };
    Some(Arc::around(axis + flip, half))
}

/// The longest offset two centres inside a `width` × `height` box can have in a direction of
/// `arc` (the supremum, the arc being open); the box's diagonal without an arc.
fn longest_offset(arc: Option<&Arc>, width: f64, height: f64) -> f64 {
    let reach = |angle: f64| {
        let (c, s) = (angle.cos().abs(), angle.sin().abs());
        let along_x = if c > 1e-12 { width / c } else { f64::INFINITY };
        let along_y = if s > 1e-12 { height / s } else { f64::INFINITY };
        along_x.min(along_y)
    };
    let Some(arc) = arc else {
        return width.hypot(height);
    };
    let corner = height.atan2(width);
    [corner, PI - corner, PI + corner, -corner]
        .into_iter()
        .filter(|&a| arc.contains(a))
        .chain([arc.low, arc.high])
        .map(reach)
        .fold(0.0, f64::max)
}

/// Relations of `goal` that no feasible state can satisfy together, found by sound checks
/// only: on each pair of objects, directions that exclude each other (`left_of(0, 1)` with
/// `right_of(0, 1)`, `above` with `below`, …), and distances that exclude each other or
/// cannot be met — closer than two shapes can be, or farther apart than the room allows in
/// the directions the pair's relations leave (centres lie in the bounds). Look-alikes do not
/// matter: a relabelling moves the relations of a pair together. `None` when no check fails,
/// which does not prove that a state exists.
pub fn contradiction(goal: &Goal, feasibility: &Feasibility) -> Option<Contradiction> {
    let bounds = feasibility.world().bounds;
    for (i, j) in goal.edges() {
        let on_pair: Vec<&Relation> = goal
            .relations()
            .iter()
            .filter(|r| (r.a.min(r.b), r.a.max(r.b)) == (i, j))
            .collect();
        let arcs: Vec<(Arc, &Relation)> = on_pair
            .iter()
            .filter_map(|r| direction_arc(r, i).map(|arc| (arc, *r)))
            .collect();
        let mut common: Option<(Arc, &Relation)> = None;
        for &(arc, r) in &arcs {
            common = match common {
                None => Some((arc, r)),
                Some((c, first)) => match c.intersect(&arc) {
                    Some(both) => Some((both, first)),
                    None => {
                        return Some(Contradiction {
                            relations: vec![*first, *r],
                            reason: format!(
                                "no direction from object {j} to object {i} satisfies both"
                            ),
                        })
                    }
                },
            };
        }
        // The distance d between the two centres: lower < d < upper.
        let mut lower: (f64, Option<&Relation>) = (feasibility.min_centre_distance(i, j), None);
        let room = longest_offset(
            common.as_ref().map(|c| &c.0),
            bounds.width(),
            bounds.height(),
        );
        let mut upper: (f64, Option<&Relation>) = (room, None);
        for r in &on_pair {
            let (low, high) = match r.kind {
                RelationKind::Close => (None, Some(CLOSE_DISTANCE)),
                RelationKind::Distance(x) => (Some(x - DISTANCE_BAND), Some(x + DISTANCE_BAND)),
                RelationKind::FartherThan(x) => (Some(x), None),
                _ => (None, None),
            };
            if let Some(low) = low.filter(|&l| l > lower.0) {
                lower = (low, Some(*r));
            }
            if let Some(high) = high.filter(|&h| h < upper.0) {
                upper = (high, Some(*r));
            }
        }
        if lower.0 < upper.0 {
            continue;
        }
        return Some(match (lower.1, upper.1) {
            (Some(a), Some(b)) => Contradiction {
                relations: vec![*a, *b],
                reason: format!(
                    "one needs objects {i} and {j} more than {} apart, the other less than {}",
                    lower.0, upper.0
                ),
            },
            (None, Some(b)) => Contradiction {
                relations: vec![*b],
                reason: format!(
                    "objects {i} and {j} cannot come closer than {:.2} (centre to centre)",
                    lower.0
                ),
            },
            (Some(a), None) => {
                let mut relations = vec![*a];
                let within = match &common {
                    Some((_, d)) => {
                        relations.push(**d);
                        format!(" in the directions {d} allows")
                    }
                    None => String::new(),
                };
                Contradiction {
                    relations,
                    reason: format!(
                        "centres in the bounds [{}] are at most {:.2} apart{within}",
                        bounds.to_array().map(|v| v.to_string()).join(", "),
                        upper.0
                    ),
                }
            }
            (None, None) => Contradiction {
                relations: on_pair.iter().map(|r| **r).collect(),
                reason: format!("objects {i} and {j} do not fit in the bounds"),
            },
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Color, ObjectSpec, Shape};
    use crate::state::Pose;
    use crate::world::WorldConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn three() -> (Feasibility, State) {
        let objects = [
            ObjectSpec::new(Shape::Circle, Color::Red),
            ObjectSpec::new(Shape::Square, Color::Blue),
            ObjectSpec::new(Shape::Triangle, Color::Green),
        ];
        let layout = State::new(vec![
            Pose::new(10.0, 10.0, 0.0),
            Pose::new(16.0, 16.0, 0.0),
            Pose::new(20.0, 8.0, 0.0),
        ]);
        (Feasibility::new(&objects, WorldConfig::DEFAULT), layout)
    }

    fn goal(relations: &[(RelationKind, usize, usize)]) -> Goal {
        Goal::new(
            relations
                .iter()
                .map(|&(k, a, b)| Relation::new(k, a, b))
                .collect(),
        )
    }

    #[test]
    fn contradictions_are_found_and_named() {
        let (feas, _) = three();
        type Case<'a> = (&'a [(RelationKind, usize, usize)], &'a str);
        let cases: [Case; 6] = [
            (
                &[(RelationKind::LeftOf, 0, 1), (RelationKind::RightOf, 0, 1)],
                "left_of(0, 1) and right_of(0, 1) cannot both hold",
            ),
            (
                &[(RelationKind::Above, 0, 1), (RelationKind::Above, 1, 0)],
                "above(0, 1) and above(1, 0)",
            ),
            (
                &[(RelationKind::Diagonal, 2, 1), (RelationKind::LeftOf, 2, 1)],
                "diagonal(2, 1) and left_of(2, 1)",
            ),
            (
                &[(RelationKind::Distance(30.0), 0, 1)],
                "distance(0, 1, 30) cannot hold: centres in the bounds",
            ),
            (
                &[
                    (RelationKind::RightOf, 0, 1),
                    (RelationKind::FartherThan(17.5), 1, 0),
                ],
                "farther_than(1, 0, 17.5) and right_of(0, 1)",
            ),
            (
                &[
                    (RelationKind::Close, 0, 1),
                    (RelationKind::FartherThan(3.0), 0, 1),
                ],
                "farther_than(0, 1, 3) and close(0, 1)",
            ),
        ];
        for (relations, expected) in cases {
            let c = contradiction(&goal(relations), &feas).expect("contradictory");
            assert!(c.to_string().contains(expected), "{c} vs {expected}");
        }
        let too_close = contradiction(&goal(&[(RelationKind::Distance(1.0), 0, 1)]), &feas);
        assert!(too_close
            .expect("below 1.6")
            .to_string()
            .contains("cannot come closer than 1.60"));
        // Satisfiable goals pass: 16.5 m right of fits (16 / cos 18° = 16.82), diagonal and
        // right of overlap, a long diagonal fits the room's diagonal (22.6).
        for ok in [
            &[
                (RelationKind::RightOf, 0, 1),
                (RelationKind::FartherThan(16.5), 0, 1),
            ][..],
            &[
                (RelationKind::Diagonal, 0, 1),
                (RelationKind::RightOf, 0, 1),
            ],
            &[
                (RelationKind::Diagonal, 0, 1),
                (RelationKind::Distance(22.0), 0, 1),
            ],
            &[(RelationKind::LeftOf, 0, 1), (RelationKind::RightOf, 1, 0)],
        ] {
            assert_eq!(contradiction(&goal(ok), &feas), None, "{ok:?}");
        }
    }

    #[test]
    fn the_search_finds_a_close_goal_state() {
        let (feas, layout) = three();
        let g = goal(&[(RelationKind::RightOf, 0, 1), (RelationKind::Close, 0, 2)]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let found = nearest_goal_state(&g, &feas, &layout, &SearchConfig::default(), &mut rng)
            .expect("reachable");
        assert!(g.holds(&found.state) && feas.is_feasible(&found.state));
        assert!((found.state.displacement_from(&layout) - found.displacement).abs() < 1e-12);
        let deep = goal_state(&g, &feas, &layout, 0.3, &SearchConfig::default(), &mut rng)
            .expect("reachable with margin");
        assert!(g.margin(&deep.state) > 0.3);
        assert!(deep.displacement >= found.displacement - 1.0);
    }

    #[test]
    fn construction_places_narrow_goals() {
        let (feas, layout) = three();
        // Three relations on the same three objects, with a distance band: narrow.
        let g = goal(&[
            (RelationKind::Distance(4.0), 0, 1),
            (RelationKind::Above, 2, 1),
            (RelationKind::Diagonal, 2, 0),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let built = (0..40)
            .find_map(|k| construct(&g, &feas, &layout, 0.3, k % 2 == 0, &mut rng))
            .expect("constructible");
        assert!(g.margin(&built) > 0.3 && feas.is_feasible(&built));
    }

    #[test]
    fn arcs() {
        let right = Arc::around(0.0, 0.3);
        let left = Arc::around(PI, 0.3);
        assert!(right.intersect(&left).is_none());
        let wrapped = Arc::around(-PI + 0.1, 0.3);
        assert!(left.intersect(&wrapped).is_some());
        assert!(wrapped.contains(PI - 0.1) && !wrapped.contains(0.0));
        assert!((longest_offset(None, 16.0, 16.0) - 16.0 * 2f64.sqrt()).abs() < 1e-12);
        let along_x = longest_offset(Some(&right), 16.0, 16.0);
        assert!((along_x - 16.0 / 0.3f64.cos()).abs() < 1e-9);
    }
}
