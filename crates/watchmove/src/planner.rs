//! The expert: carries out a task's demo moves with the environment's own dynamics, one object
//! at a time, and records the demonstration.
//!
//! Each move drives one object towards a target point greedily: at every step it tries the
//! eight translation moves through the one-step model and takes the one that brings the object
//! closest to its target, until the object is within the move's tolerance (`within`, 0.566 by
//! default, as the original expert) or no move helps. When a later
//! move pushes an earlier object off its target, the earlier move is carried out again.

use crate::action::{Action, Move};
use crate::demo::Demonstration;
use crate::physics::Dynamics;
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::task::{DemoMove, DemoSource, Scenario};
use crate::world::WorldConfig;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// How the expert plans.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// A step must bring the object at least this much closer to count as progress.
    pub min_progress: f64,
    /// Upper bound on the demonstration's length.
    pub max_steps: usize,
    /// How many times the whole move list may be revisited to put pushed objects back.
    pub max_rounds: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            min_progress: 1e-3,
            max_steps: 60,
            max_rounds: 3,
        }
    }
}

/// Why no demonstration could be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A move names an object that does not exist.
    #[error("demo move {index} names object {object}, the task has {objects}")]
    BadObject {
        /// Which move.
        index: usize,
        /// The object named.
        object: usize,
        /// Objects in the task.
        objects: usize,
    },
    /// The expert could not bring an object to its target.
    #[error(
        "could not move object {object} to ({:.2}, {:.2}): stuck at distance {distance:.3}",
        target[0],
        target[1]
    )]
    Stuck {
        /// The object.
        object: usize,
        /// Its target.
        target: [f64; 2],
        /// How far from it the object got.
        distance: f64,
    },
    /// The demonstration would exceed `max_steps`.
    #[error("the demonstration exceeds {0} steps")]
    TooLong(usize),
}

fn distance_to(state: &State, object: usize, target: [f64; 2]) -> f64 {
    let p = &state.poses[object];
    (p.x - target[0]).hypot(p.y - target[1])
}

/// Plans the demonstration of `moves` from `init`. The seed only breaks ties between equally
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
            drive(
                &mut dynamics,
                m,
                &mut states,
                &mut actions,
                &mut rng,
                config,
            )?;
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
        if distance - best.0 < config.min_progress {
            return Err(PlanError::Stuck {
                object: m.object,
                target: m.to,
                distance,
            });
        }
        actions.push(best.1);
        states.push(best.2);
    }
}

/// The seed the shipped demonstrations of the built-in tasks were planned with.
pub const BUILTIN_DEMO_SEED: u64 = 0;

/// A scenario's demonstration: the recorded one, or else planned from its moves with `seed`.
pub fn demonstration(scenario: &Scenario, seed: u64) -> Result<Demonstration, PlanError> {
    match &scenario.demo {
        DemoSource::Recorded(demo) => Ok(demo.clone()),
        DemoSource::Moves(moves) => plan_demo(
            &scenario.objects,
            scenario.world,
            &scenario.train,
            moves,
            seed,
            &PlannerConfig::default(),
        ),
    }
}
