//! The learner's test-time goal choice: from a layout, the feasible state its reward rates
//! highest net of displacement. It reads a [`TestReward`], never the task's goal.
//!
//! Candidates move every object that has an edge in the graph by U(−r, r) per axis; the argmax
//! of R(s) − w · Σ|p_i − p_i⁰| is taken, then (by default) refined by rounds of resampling
//! around the best with a shrinking radius, because goal regions are narrow (close < 2.5,
//! directions within ±18°) and one random argmax flips between success and failure from draw
//! to draw (docs/results.md).

use rand::Rng;
use serde::{Deserialize, Serialize};
use watchmove::sampler::perturb_many;
use watchmove::{Feasibility, ObjectSpec, State};

use crate::reward::TestReward;

/// How the search around the argmax refines it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refinement {
    /// The plain argmax over the candidates (the paper's).
    None,
    /// Rounds of candidates around the best so far, the radius multiplied by `shrink` each
    /// round (starting from `radius · shrink`); the best is kept when nothing beats it.
    Resample {
        /// Number of rounds.
        rounds: usize,
        /// Candidates per round.
        candidates: usize,
        /// Radius factor per round, in (0, 1).
        shrink: f64,
    },
}

/// Settings of the goal choice; the defaults are the paper's plus the local refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalSearchConfig {
    /// Candidates of the first search (10 000).
    pub candidates: usize,
    /// Each movable object's centre moves by U(−r, r) per axis (10).
    pub radius: f64,
    /// Weight of the displacement in the objective and in R_eval (0.02).
    pub displacement_weight: f64,
    /// Local refinement of the argmax.
    pub refinement: Refinement,
}

impl Default for GoalSearchConfig {
    fn default() -> Self {
        GoalSearchConfig {
            candidates: 10_000,
            radius: 10.0,
            displacement_weight: 0.02,
            refinement: Refinement::Resample {
                rounds: 6,
                candidates: 500,
                shrink: 0.5,
            },
        }
    }
}

impl GoalSearchConfig {
    /// The paper's search: the plain argmax.
    pub fn paper() -> Self {
        GoalSearchConfig {
            refinement: Refinement::None,
            ..GoalSearchConfig::default()
        }
    }
}

/// The goal state the learner picked in one test layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalChoice {
    /// The chosen state.
    pub state: State,
    /// R(s | G) there.
    pub reward: f32,
    /// The objective R − w · displacement there.
    pub objective: f64,
    /// Σ_i |p_i − p_i⁰| from the layout.
    pub displacement: f64,
    /// The objective of the plain argmax, before refinement.
    pub argmax_objective: f64,
    /// The objects that were allowed to move (those with an edge in the graph).
    pub movable: Vec<usize>,
    /// Candidates scored, refinement included.
    pub candidates: usize,
}

/// The learner's goal state for `layout` under `reward`.
pub fn choose_goal<R: Rng + ?Sized>(
    reward: &dyn TestReward,
    objects: &[ObjectSpec],
    feasibility: &Feasibility,
    layout: &State,
    config: &GoalSearchConfig,
    rng: &mut R,
) -> GoalChoice {
    let movable = reward.movable_objects();
    let weight = config.displacement_weight;
    let mut best = Best::new(layout.clone());
    let mut scored = 0;
    let search = |origin: &State, radius: f64, count: usize, best: &mut Best, rng: &mut R| {
        let candidates = perturb_many(feasibility, origin, &movable, radius, count, rng);
        let values = reward.rewards(objects, &candidates);
        best.offer(&candidates, &values, layout, weight);
        candidates.len()
    };
    let seeds = reward.seed_states(feasibility, layout);
    if !seeds.is_empty() {
        let values = reward.rewards(objects, &seeds);
        best.offer(&seeds, &values, layout, weight);
        scored += seeds.len();
    }
    if !movable.is_empty() {
        scored += search(layout, config.radius, config.candidates, &mut best, rng);
    }
    if scored == 0 {
        // Nothing may move, or no perturbation is feasible: the layout is the only choice.
        let values = reward.rewards(objects, std::slice::from_ref(layout));
        best.offer(std::slice::from_ref(layout), &values, layout, weight);
        scored = 1;
    }
    let argmax_objective = best.objective;
    if let Refinement::Resample {
        rounds,
        candidates,
        shrink,
    } = config.refinement
    {
        let mut radius = config.radius;
        for _ in 0..rounds {
            radius *= shrink;
            if movable.is_empty() || radius <= 0.0 {
                break;
            }
            let origin = best.state.clone();
            scored += search(&origin, radius, candidates, &mut best, rng);
        }
    }
    GoalChoice {
        displacement: best.state.displacement_from(layout),
        state: best.state,
        reward: best.reward,
        objective: best.objective,
        argmax_objective,
        movable,
        candidates: scored,
    }
}

/// The running argmax of the goal objective.
struct Best {
    state: State,
    reward: f32,
    objective: f64,
}

impl Best {
    fn new(state: State) -> Self {
        Best {
            state,
            reward: f32::NAN,
            objective: f64::NEG_INFINITY,
        }
    }

    /// Keeps the first strictly better candidate, so ties go to the earlier draw.
    fn offer(&mut self, candidates: &[State], rewards: &[f32], layout: &State, weight: f64) {
        for (state, &reward) in candidates.iter().zip(rewards) {
            let objective = f64::from(reward) - weight * state.displacement_from(layout);
            if objective > self.objective {
                self.objective = objective;
                self.reward = reward;
                self.state = state.clone();
            }
        }
    }
}
