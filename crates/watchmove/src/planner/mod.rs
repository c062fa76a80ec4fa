//! The expert: carries out a task's demo moves with the environment's own dynamics and records
//! the demonstration; and drives objects from a layout to a given state ([`drive_to`]).
//!
//! Two planners, tried in order:
//! 1. The greedy expert, which planned the built-in tasks' shipped demonstrations. Each move
//!    drives one object towards its target: at every step it tries the eight translation moves
//!    through the one-step model and takes the one that brings the object closest, until the
//!    object is within the move's tolerance (`within`, 0.566 by default, as the original
//!    expert). When no single step helps, it looks for two or three steps that do (fine
//!    positioning, for tolerances below a step's length). When a later move pushes an earlier
//!    object off its target, the earlier move is carried out again, for up to
//!    [`PlannerConfig::max_rounds`] rounds.
//! 2. When the greedy expert gets stuck, runs too long or ends with an object off its target,
//!    the re-arranging expert (the private `rearrange` module) plans again from the start: it
//!    routes each object round the others, moves an object out of the way when it sits on a
//!    target, restores any object a push displaced, and tries other orders of the moves.
//!
//! A plan succeeds only when every object that has a move ends within its tolerance of its
//! last move's target and every other object within [`DEFAULT_MOVE_TOLERANCE`] of its start
//! (a push is undone); otherwise the error names the object, its target and where it got
//! stuck.
//!
//! A task's demonstration ([`crate::task::Scenario::demonstration`]) is planned here; the
//! planner knows nothing of tasks.

mod config;
mod error;
mod field;
mod rearrange;
mod steps;

use crate::action::{Action, Move};
use crate::demo::Demonstration;
use crate::physics::Dynamics;
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use config::{DemoMove, PlannerConfig, DEFAULT_MAX_STEPS, DEFAULT_MOVE_TOLERANCE};
pub use error::PlanError;
use steps::{distance_to, fine_steps};

/// Each moved object's last move (its final target), in the order of those last moves.
fn final_moves(moves: &[DemoMove]) -> Vec<DemoMove> {
    let mut finals: Vec<DemoMove> = Vec::new();
    for m in moves {
        finals.retain(|f| f.object != m.object);
        finals.push(*m);
    }
    finals
}

/// Plans the demonstration of `moves` from `init`: the greedy expert, then, if it fails, the
/// re-arranging one (see the module documentation). The seed only breaks ties between equally
/// good actions, so the same seed always gives the same demonstration.
pub fn plan_demo(
    objects: &[ObjectSpec],
    world: WorldConfig,
    init: &State,
    moves: &[DemoMove],
    seed: u64,
    config: &PlannerConfig,
) -> Result<Demonstration, PlanError> {
    for (index, m) in moves.iter().enumerate() {
        if m.object >= objects.len() {
            return Err(PlanError::BadObject {
                index,
                object: m.object,
                objects: objects.len(),
            });
        }
    }
    let mut dynamics = Dynamics::new(objects, world);
    let finals = final_moves(moves);
    let targets = rearrange::targets(init, &finals);
    if let Ok(demo) = greedy(&mut dynamics, init, moves, seed, config) {
        if rearrange::all_in_place(demo.last(), &targets) {
            return Ok(demo);
        }
    }
    rearrange::plan(&mut dynamics, objects, world, init, &finals, seed, config)
}

/// The greedy expert of the module documentation.
fn greedy(
    dynamics: &mut Dynamics,
    init: &State,
    moves: &[DemoMove],
    seed: u64,
    config: &PlannerConfig,
) -> Result<Demonstration, PlanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut states = vec![init.clone()];
    let mut actions = Vec::new();
    for _round in 0..config.max_rounds {
        let mut all_in_place = true;
        for m in moves {
            let current = states.last().expect("states start non-empty");
            if distance_to(current, m.object, m.to) < m.within {
                continue;
            }
            all_in_place = false;
            drive(dynamics, m, &mut states, &mut actions, &mut rng, config)?;
        }
        if all_in_place {
            break;
        }
    }
    Ok(Demonstration {
        states,
        actions: Some(actions),
    })
}

/// Drives one object greedily to its target, appending the steps taken.
fn drive(
    dynamics: &mut Dynamics,
    m: &DemoMove,
    states: &mut Vec<State>,
    actions: &mut Vec<Action>,
    rng: &mut ChaCha8Rng,
    config: &PlannerConfig,
) -> Result<(), PlanError> {
    let mut order = Move::TRANSLATIONS;
    loop {
        let current = states.last().expect("states start non-empty").clone();
        let distance = distance_to(&current, m.object, m.to);
        if distance < m.within {
            return Ok(());
        }
        if actions.len() >= config.max_steps {
            return Err(PlanError::TooLong(config.max_steps));
        }
        order.shuffle(rng);
        let best = order
            .iter()
            .map(|&kind| {
                let action = Action::new(m.object, kind);
                let next = dynamics.next_state(&current, action);
                (distance_to(&next, m.object, m.to), action, next)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .expect("eight candidate moves");
        if distance - best.0 >= config.min_progress {
            actions.push(best.1);
            states.push(best.2);
            continue;
        }
        let score = |s: &State| distance_to(s, m.object, m.to);
        match fine_steps(dynamics, &current, m.object, &score, config.min_progress) {
            Some(steps) => {
                for (action, state) in steps {
                    actions.push(action);
                    states.push(state);
                }
            }
            None => {
                return Err(PlanError::Stuck {
                    object: m.object,
                    target: m.to,
                    at: current.poses[m.object].position(),
                    distance,
                    blocked_by: None,
                })
            }
        }
    }
}

/// Moves that bring each of `objects` from its place in `from` to its place in `to` (centres;
/// angles are not targets), the farthest first, each to within `within`; objects already there
/// get a move too, so that the planner keeps them there.
pub fn moves_to(from: &State, to: &State, objects: &[usize], within: f64) -> Vec<DemoMove> {
    let mut moves: Vec<(f64, DemoMove)> = objects
        .iter()
        .map(|&object| {
            let target = to.poses[object].position();
            (
                distance_to(from, object, target),
                DemoMove {
                    object,
                    to: target,
                    within,
                },
            )
        })
        .collect();
    // Stable: equal distances keep the objects' order.
    moves.sort_by(|a, b| b.0.total_cmp(&a.0));
    moves.into_iter().map(|(_, m)| m).collect()
}

/// Drives every object from `from` to its centre in `target` with the real dynamics, each to
/// within `within`, and returns the trajectory (its last state is where the objects actually
/// are; angles end wherever the pushes leave them). The error says which object could not get
/// where, and why.
pub fn drive_to(
    objects: &[ObjectSpec],
    world: WorldConfig,
    from: &State,
    target: &State,
    within: f64,
    seed: u64,
    config: &PlannerConfig,
) -> Result<Demonstration, PlanError> {
    for state in [from, target] {
        if state.len() != objects.len() {
            return Err(PlanError::WrongCount {
                expected: objects.len(),
                got: state.len(),
            });
        }
    }
    let all: Vec<usize> = (0..objects.len()).collect();
    let moves = moves_to(from, target, &all, within);
    plan_demo(objects, world, from, &moves, seed, config)
}

/// The seed the shipped demonstrations of the built-in tasks were planned with.
pub const BUILTIN_DEMO_SEED: u64 = 0;
