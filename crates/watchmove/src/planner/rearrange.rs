//! The re-arranging expert: brings every object to its target when the greedy expert cannot —
//! far targets with objects in the way, a target another object sits on, pushes that undo
//! earlier moves.
//!
//! Every object has a target: an object with moves its last move's, any other its start (to
//! within [`DEFAULT_MOVE_TOLERANCE`]; such a bystander yields: when it sits on another's target
//! it is moved out of the way for good). The expert places the objects one at a time. The next
//! is the first, in the moves' order (bystanders last), whose target is free; when every
//! remaining target is occupied, the occupant of the first is moved to the nearest spot that
//! overlaps nothing and keeps clear of every target (an object with moves comes back later). An
//! object is driven down its [`Field`] — routes round the others, dearest round the objects in
//! place — taking at every step the translation that lowers the field's value most net of how
//! far it pushes the others (an object in place costs four times the distance it is pushed),
//! with fine positioning near the target. After each placement an object knocked off its target
//! is pending again, so a push is undone and a later move never breaks an earlier one. Other
//! orders of the moves are tried when one fails; the first success is the plan.

use super::config::{DemoMove, PlannerConfig, DEFAULT_MOVE_TOLERANCE};
use super::error::PlanError;
use super::field::{Field, Obstacle};
use super::steps::{distance_to, fine_steps};
use crate::action::{Action, Move};
use crate::demo::Demonstration;
use crate::feasibility::Feasibility;
use crate::physics::Dynamics;
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Cost per metre of pushing an object with moves that is in place.
const PLACED_PUSH: f64 = 4.0;
/// Cost per metre of pushing a bystander that is in place.
const BYSTANDER_PUSH: f64 = 1.5;
/// Cost per metre of pushing an object that is off its target anyway.
const PENDING_PUSH: f64 = 0.3;
/// Field weights (see [`Obstacle::weight`]) of the same three kinds of object.
const PLACED_WEIGHT: f64 = 40.0;
const BYSTANDER_WEIGHT: f64 = 15.0;
const PENDING_WEIGHT: f64 = 5.0;
/// The field is rebuilt once another object has moved this far since it was built.
const STALE_FIELD: f64 = 0.25;
/// Spacing of the spots tried when an object is moved out of the way.
const PARKING_SPACING: f64 = 0.5;
/// How close an object moved out of the way comes to its spot (m).
const PARKING_TOLERANCE: f64 = 0.3;
/// Gap between a parked object, anywhere within its tolerance of the spot, and any target (m).
const PARKING_GAP: f64 = 0.3;
/// How many orders of the moves are tried.
const ORDERS: usize = 4;

/// Where one object must end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Target {
    /// The centre to reach.
    pub to: [f64; 2],
    /// Within this distance.
    pub within: f64,
    /// A bystander's start, which it leaves when it is in the way.
    pub yields: bool,
}

/// Every object's target: `finals` (one move per object) for the objects with moves, the
/// start for the others.
pub(super) fn targets(init: &State, finals: &[DemoMove]) -> Vec<Target> {
    (0..init.len())
        .map(|object| match finals.iter().find(|m| m.object == object) {
            Some(m) => Target {
                to: m.to,
                within: m.within,
                yields: false,
            },
            None => Target {
                to: init.poses[object].position(),
                within: DEFAULT_MOVE_TOLERANCE,
                yields: true,
            },
        })
        .collect()
}

/// Whether every object of `state` is within its tolerance of its target.
pub(super) fn all_in_place(state: &State, targets: &[Target]) -> bool {
    targets
        .iter()
        .enumerate()
        .all(|(object, t)| distance_to(state, object, t.to) < t.within)
}

/// The cost of the step from `from` to `to` for `object`: the field's value at its new centre
/// plus what the step pushes the others, by `pushes` per metre.
fn step_cost(field: &Field, pushes: &[f64], object: usize, from: &State, to: &State) -> f64 {
    let pushed: f64 = pushes
        .iter()
        .enumerate()
        .map(|(k, w)| w * from.poses[k].distance(&to.poses[k]))
        .sum();
    field.value(to.poses[object].position()) + pushed
}

/// Plans from `init` so that every object ends at its target (see [`targets`]); `finals` give
/// the order of the moved objects.
pub(super) fn plan(
    dynamics: &mut Dynamics,
    objects: &[ObjectSpec],
    world: WorldConfig,
    init: &State,
    finals: &[DemoMove],
    seed: u64,
    config: &PlannerConfig,
) -> Result<Demonstration, PlanError> {
    let feasibility = Feasibility::new(objects, world);
    check_targets(&feasibility, init, finals)?;
    let mut first_error = None;
    for (k, order) in orders(init, finals).into_iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1 + k as u64);
        let mut expert = Expert {
            dynamics: &mut *dynamics,
            feasibility: &feasibility,
            world,
            config,
            targets: targets(init, finals),
            rng,
            states: vec![init.clone()],
            actions: Vec::new(),
        };
        match expert.run(&order) {
            Ok(()) => {
                return Ok(Demonstration {
                    states: expert.states,
                    actions: Some(expert.actions),
                })
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    Err(first_error.unwrap_or(PlanError::TooLong(config.max_steps)))
}

/// Two targets that overlap make every plan fail: say so at once.
fn check_targets(
    feasibility: &Feasibility,
    init: &State,
    finals: &[DemoMove],
) -> Result<(), PlanError> {
    let mut at_targets = init.clone();
    for m in finals {
        at_targets.poses[m.object].x = m.to[0];
        at_targets.poses[m.object].y = m.to[1];
    }
    for (k, m) in finals.iter().enumerate() {
        for n in &finals[k + 1..] {
            let (a, b) = (m.object.min(n.object), m.object.max(n.object));
            if feasibility.check_pair(&at_targets, a, b).is_err() {
                return Err(PlanError::TargetsOverlap {
                    a: m.object,
                    b: n.object,
                    targets: [m.to, n.to],
                });
            }
        }
    }
    Ok(())
}

/// The orders of objects to try: the moves as given, farthest first, nearest first, reversed
/// (without repeats); bystanders follow in index order.
fn orders(init: &State, finals: &[DemoMove]) -> Vec<Vec<usize>> {
    let given: Vec<usize> = finals.iter().map(|m| m.object).collect();
    let by_distance = |far_first: bool| {
        let mut o: Vec<&DemoMove> = finals.iter().collect();
        o.sort_by(|a, b| {
            let (da, db) = (
                distance_to(init, a.object, a.to),
                distance_to(init, b.object, b.to),
            );
            if far_first {
                db.total_cmp(&da)
            } else {
                da.total_cmp(&db)
            }
        });
        o.into_iter().map(|m| m.object).collect::<Vec<_>>()
    };
    let mut reversed = given.clone();
    reversed.reverse();
    let (far, near) = (by_distance(true), by_distance(false));
    let bystanders: Vec<usize> = (0..init.len()).filter(|o| !given.contains(o)).collect();
    let mut all: Vec<Vec<usize>> = Vec::new();
    for mut o in [given, far, near, reversed] {
        o.extend(&bystanders);
        if !all.contains(&o) {
            all.push(o);
        }
    }
    all.truncate(ORDERS);
    all
}

struct Expert<'a> {
    dynamics: &'a mut Dynamics,
    feasibility: &'a Feasibility,
    world: WorldConfig,
    config: &'a PlannerConfig,
    /// Per object.
    targets: Vec<Target>,
    rng: ChaCha8Rng,
    states: Vec<State>,
    actions: Vec<Action>,
}

impl Expert<'_> {
    fn current(&self) -> &State {
        self.states.last().expect("states start non-empty")
    }

    fn in_place(&self, state: &State, object: usize) -> bool {
        let t = &self.targets[object];
        distance_to(state, object, t.to) < t.within
    }

    /// Places the objects in `order` until all are in place.
    fn run(&mut self, order: &[usize]) -> Result<(), PlanError> {
        let mut placed_before = vec![false; self.targets.len()];
        for _ in 0..4 * order.len() + 4 {
            let state = self.current().clone();
            let pending: Vec<usize> = order
                .iter()
                .copied()
                .filter(|&o| !self.in_place(&state, o))
                .collect();
            let Some(&first) = pending.first() else {
                return Ok(());
            };
            let (object, to, within) = self.next_placement(&state, &pending)?;
            let steps = self.actions.len();
            // An object going back to its target may not knock another off its own: two
            // objects that can only pass by pushing each other would trade places forever.
            let going_back = placed_before[object] && to == self.targets[object].to;
            placed_before[object] |= to == self.targets[object].to;
            self.drive(object, to, within, going_back)
                .map_err(|e| match e {
                    // Stuck while clearing the way: the object that needed the way is the one
                    // that could not get there.
                    PlanError::Stuck { .. } if object != first => {
                        self.stuck_against(&state, first, Some(object))
                    }
                    e => e,
                })?;
            if self.actions.len() == steps {
                // Already there, yet the way is not clear: nothing will change.
                return Err(self.stuck_against(self.current(), first, Some(object)));
            }
        }
        // Objects keep knocking each other off their targets.
        let state = self.current().clone();
        let first = order
            .iter()
            .copied()
            .find(|&o| !self.in_place(&state, o))
            .unwrap_or(order[0]);
        Err(self.stuck_against(&state, first, None))
    }

    /// The next object to drive, where to and how close: the first pending one whose target
    /// is free, else the occupant of the first pending target, out of the way.
    fn next_placement(
        &mut self,
        state: &State,
        pending: &[usize],
    ) -> Result<(usize, [f64; 2], f64), PlanError> {
        if let Some(&o) = pending.iter().find(|&&o| self.occupant(state, o).is_none()) {
            let t = self.targets[o];
            return Ok((o, t.to, t.within));
        }
        let first = pending[0];
        let occupant = self
            .occupant(state, first)
            .expect("every pending target is occupied");
        let Some(spot) = self.parking_spot(state, occupant) else {
            return Err(self.stuck_against(state, first, Some(occupant)));
        };
        if self.targets[occupant].yields {
            // A bystander's new place is where it is parked.
            self.targets[occupant].to = spot;
        }
        Ok((occupant, spot, PARKING_TOLERANCE))
    }

    /// The object that `object` would overlap at its target, the nearest one. Objects in
    /// place do not count: targets do not overlap, so `object` can come within its tolerance
    /// of its target beside them.
    fn occupant(&self, state: &State, object: usize) -> Option<usize> {
        let to = self.targets[object].to;
        let mut there = state.clone();
        there.poses[object].x = to[0];
        there.poses[object].y = to[1];
        (0..state.len())
            .filter(|&k| {
                k != object
                    && (self.targets[k].yields || !self.in_place(state, k))
                    && self
                        .feasibility
                        .check_pair(&there, object.min(k), object.max(k))
                        .is_err()
            })
            .min_by(|&a, &b| distance_to(state, a, to).total_cmp(&distance_to(state, b, to)))
    }

    /// The nearest spot for `object` that overlaps no other object and keeps clear of every
    /// other target.
    fn parking_spot(&self, state: &State, object: usize) -> Option<[f64; 2]> {
        let bounds = self.world.bounds;
        let here = state.poses[object].position();
        let radius = self.feasibility.bounding_radius(object);
        let nx = (bounds.width() / PARKING_SPACING) as usize;
        let ny = (bounds.height() / PARKING_SPACING) as usize;
        let mut there = state.clone();
        let mut best: Option<(f64, [f64; 2])> = None;
        for iy in 0..=ny {
            for ix in 0..=nx {
                let spot = [
                    bounds.x_min + ix as f64 * PARKING_SPACING,
                    bounds.y_min + iy as f64 * PARKING_SPACING,
                ];
                let d = (spot[0] - here[0]).hypot(spot[1] - here[1]);
                if best.is_some_and(|(b, _)| d >= b) {
                    continue;
                }
                let clear_of_targets = self.targets.iter().enumerate().all(|(k, t)| {
                    let gap = radius
                        + self.feasibility.bounding_radius(k)
                        + PARKING_GAP
                        + PARKING_TOLERANCE;
                    k == object || (spot[0] - t.to[0]).hypot(spot[1] - t.to[1]) > gap
                });
                if !clear_of_targets {
                    continue;
                }
                there.poses[object].x = spot[0];
                there.poses[object].y = spot[1];
                let clear = (0..state.len()).all(|k| {
                    k == object
                        || self
                            .feasibility
                            .check_pair(&there, object.min(k), object.max(k))
                            .is_ok()
                });
                if clear {
                    best = Some((d, spot));
                }
            }
        }
        best.map(|(_, spot)| spot)
    }

    /// What an obstacle weighs in `object`'s field, and what pushing it costs per metre.
    fn weights(&self, state: &State, k: usize) -> (f64, f64) {
        match (self.in_place(state, k), self.targets[k].yields) {
            (false, _) => (PENDING_WEIGHT, PENDING_PUSH),
            (true, true) => (BYSTANDER_WEIGHT, BYSTANDER_PUSH),
            (true, false) => (PLACED_WEIGHT, PLACED_PUSH),
        }
    }

    fn field(&self, state: &State, object: usize, to: [f64; 2]) -> Field {
        let obstacles: Vec<Obstacle> = (0..state.len())
            .filter(|&k| k != object)
            .map(|k| Obstacle {
                at: state.poses[k].position(),
                radius: self.feasibility.bounding_radius(k),
                weight: self.weights(state, k).0,
            })
            .collect();
        let spec = self.dynamics.objects()[object];
        Field::new(
            &self.world.walls,
            self.feasibility.bounding_radius(object),
            spec.shape.inner_radius(spec.size),
            to,
            &obstacles,
        )
    }

    /// What pushing each object by a metre costs in `state` (nothing for `object` itself).
    fn push_costs(&self, state: &State, object: usize) -> Vec<f64> {
        (0..state.len())
            .map(|k| {
                if k == object {
                    0.0
                } else {
                    self.weights(state, k).1
                }
            })
            .collect()
    }

    /// Drives `object` down its field until its centre is within `within` of `to`; with
    /// `keep_placed`, never by a step that pushes an object in place off its target.
    fn drive(
        &mut self,
        object: usize,
        to: [f64; 2],
        within: f64,
        keep_placed: bool,
    ) -> Result<(), PlanError> {
        let mut built_from = self.current().clone();
        let mut field = self.field(&built_from, object, to);
        let mut rebuilt_when_stuck = false;
        let mut order = Move::TRANSLATIONS;
        loop {
            let current = self.current().clone();
            if distance_to(&current, object, to) < within {
                return Ok(());
            }
            if self.actions.len() >= self.config.max_steps {
                return Err(PlanError::TooLong(self.config.max_steps));
            }
            let others_moved = (0..current.len())
                .filter(|&k| k != object)
                .any(|k| current.poses[k].distance(&built_from.poses[k]) > STALE_FIELD);
            if others_moved {
                built_from = current.clone();
                field = self.field(&built_from, object, to);
            }
            let pushes = self.push_costs(&current, object);
            let placed: Vec<usize> = (0..current.len())
                .filter(|&k| keep_placed && k != object && self.in_place(&current, k))
                .collect();
            let targets = &self.targets;
            let knocks_off = |next: &State| {
                placed
                    .iter()
                    .any(|&k| distance_to(next, k, targets[k].to) >= targets[k].within)
            };
            let score = |next: &State| {
                if knocks_off(next) {
                    f64::INFINITY
                } else {
                    step_cost(&field, &pushes, object, &current, next)
                }
            };
            let here = field.value(current.poses[object].position());
            order.shuffle(&mut self.rng);
            let mut best: Option<(f64, Action, State)> = None;
            for kind in order {
                let action = Action::new(object, kind);
                let next = self.dynamics.next_state(&current, action);
                let c = score(&next);
                if best.as_ref().is_none_or(|(b, _, _)| c < *b) {
                    best = Some((c, action, next));
                }
            }
            let (c, action, next) = best.expect("eight candidate moves");
            if here - c >= self.config.min_progress {
                self.actions.push(action);
                self.states.push(next);
                rebuilt_when_stuck = false;
                continue;
            }
            let min_progress = self.config.min_progress;
            if let Some(steps) = fine_steps(self.dynamics, &current, object, &score, min_progress) {
                for (action, state) in steps {
                    self.actions.push(action);
                    self.states.push(state);
                }
                rebuilt_when_stuck = false;
                continue;
            }
            if rebuilt_when_stuck {
                return Err(self.stuck_against(&current, object, None));
            }
            // The field may be out of date by less than the staleness limit: rebuild once.
            rebuilt_when_stuck = true;
            built_from = current.clone();
            field = self.field(&built_from, object, to);
        }
    }

    /// The error for `object` stuck short of its target in `state` because of `blocker` (when
    /// `None`, the object it presses against, if any).
    fn stuck_against(&self, state: &State, object: usize, blocker: Option<usize>) -> PlanError {
        let to = self.targets[object].to;
        PlanError::Stuck {
            object,
            target: to,
            at: state.poses[object].position(),
            distance: distance_to(state, object, to),
            blocked_by: blocker.or_else(|| self.touching(state, object)),
        }
    }

    /// The nearest object whose bounding disc touches `object`'s.
    fn touching(&self, state: &State, object: usize) -> Option<usize> {
        let d = |k: usize| state.poses[k].distance(&state.poses[object]);
        (0..state.len())
            .filter(|&k| k != object)
            .filter(|&k| {
                let reach = self.feasibility.bounding_radius(object)
                    + self.feasibility.bounding_radius(k)
                    + 0.1;
                d(k) < reach
            })
            .min_by(|&a, &b| d(a).total_cmp(&d(b)))
    }
}
