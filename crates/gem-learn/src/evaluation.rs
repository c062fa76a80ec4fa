//! Test time: the learner picks a goal state in a test layout with its reward, the experimenter
//! scores that state against the true goal, and the oracle line says what was achievable.
//!
//! Goal choice (learner side, no goal): from the test layout, feasible candidates in which every
//! object that has an edge in the graph moves by U(−10, 10) per axis; the argmax of
//! R(s | G) − 0.02 · Σ|p_i − p_i⁰|, then (by default) a few rounds of resampling around the best
//! with a shrinking radius, because the goal regions are narrow (close < 2.5, directions within
//! ±18°) and one random argmax flips between success and failure from draw to draw.
//!
//! Score (experimenter side): R_eval = 1[goal holds, strict] − 0.02 · displacement of the same
//! chosen state, with lenient success and the displacement reported beside it. Oracle line:
//! the best R_eval achievable, max over goal-satisfying feasible states of 1 − 0.02 ·
//! displacement, found by sampling with the true relations and refining locally. True
//! hypothesis: the goal's graph with every mapping its relations admit — what the experimenter
//! hands the learner's own pipeline to see how close to the oracle line it could come had
//! the loop found it.

use rand::Rng;
use serde::{Deserialize, Serialize};
use watchmove::sampler::perturb_many;
use watchmove::{Feasibility, Goal, ObjectSpec, RelationKind, Scenario, State};

use crate::gem::rewards;
use crate::graph::{Graph, GraphError, Mappings};
use crate::nn::EdgeMlp;

/// Stream of the goal choice's candidates (the caller indexes it, e.g. by iteration).
pub const GOAL_STREAM: &str = "eval.goal";
/// Stream of the oracle line's search.
pub const ORACLE_LINE_STREAM: &str = "eval.oracle_line";
/// Stream of the goal search with the true hypothesis.
pub const TRUE_HYPOTHESIS_STREAM: &str = "eval.true_hypothesis";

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

/// Settings of the goal choice; the defaults are the spec's plus the local refinement.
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

/// What the learner scores goal candidates with at test time: GEM's graph reward, or another
/// method's (ReQueST's classifier ensemble). The experimenter's side never needs more.
pub trait TestReward: Sync {
    /// The objects the goal search may move.
    fn movable_objects(&self) -> Vec<usize>;
    /// The reward of each of `states`.
    fn rewards(&self, objects: &[ObjectSpec], states: &[State]) -> Vec<f32>;
}

/// GEM's test reward: a network on a graph with its mappings; only objects with an edge move.
#[derive(Debug, Clone, Copy)]
pub struct GraphReward<'a> {
    /// The network.
    pub net: &'a EdgeMlp<f32>,
    /// The graph it is read on.
    pub graph: &'a Graph,
}

impl TestReward for GraphReward<'_> {
    fn movable_objects(&self) -> Vec<usize> {
        objects_with_edges(self.graph)
    }

    fn rewards(&self, objects: &[ObjectSpec], states: &[State]) -> Vec<f32> {
        rewards(self.net, objects, self.graph, states)
    }
}

/// Rewards read in units of the demonstration's progress: R0's value at the demo's first state
/// is 0, at its last state 1, and everything above 1 counts as 1.
///
/// Why: the raw reward spans tens of units along a demonstration (task-dependent), so the
/// 0.02 · displacement of the goal objective and the λ of the query objective mean nothing
/// against it, and a network's extrapolation above the goal level (spikes of 5–10 × r_T on
/// unseen states) wins every argmax. In progress units "satisfies the goal" is 1 on every task,
/// and among the states the reward considers goals the cheapest one wins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The reward of the demo's first state.
    pub start: f32,
    /// The reward of the demo's last state.
    pub goal: f32,
    /// Progress values above this are read as this (1 = the demo's end).
    pub cap: f32,
}

impl Progress {
    /// The progress of a reward `r`, at most 1; the raw reward if the demonstration shows no
    /// progress (an uninformative R0), where no scale can be read off.
    pub fn of(&self, r: f32) -> f32 {
        let span = self.goal - self.start;
        if span > 1e-3 {
            ((r - self.start) / span).min(self.cap)
        } else {
            r
        }
    }
}

/// A test reward read as [`Progress`].
#[derive(Debug, Clone, Copy)]
pub struct ProgressReward<'a> {
    /// The raw reward.
    pub reward: GraphReward<'a>,
    /// Its scale.
    pub progress: Progress,
}

impl TestReward for ProgressReward<'_> {
    fn movable_objects(&self) -> Vec<usize> {
        self.reward.movable_objects()
    }

    fn rewards(&self, objects: &[ObjectSpec], states: &[State]) -> Vec<f32> {
        let mut values = self.reward.rewards(objects, states);
        for v in &mut values {
            *v = self.progress.of(*v);
        }
        values
    }
}

/// The objects with at least one edge in `graph`, sorted.
pub fn objects_with_edges(graph: &Graph) -> Vec<usize> {
    let mut objects: Vec<usize> = graph.edges().flat_map(|(i, j)| [i, j]).collect();
    objects.sort_unstable();
    objects.dedup();
    objects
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

/// The experimenter's score of a chosen state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// 1[goal holds, strict] − w · displacement.
    pub r_eval: f64,
    /// Whether the goal holds (strict relations).
    pub success: bool,
    /// Whether the goal holds with the lenient relations (reported, never the score).
    pub lenient_success: bool,
    /// Σ_i |p_i − p_i⁰| from the layout.
    pub displacement: f64,
}

/// Scores `chosen` in `layout` against the true goal.
pub fn score(goal: &Goal, layout: &State, chosen: &State, displacement_weight: f64) -> Score {
    let success = goal.holds(chosen);
    let displacement = chosen.displacement_from(layout);
    Score {
        r_eval: f64::from(u8::from(success)) - displacement_weight * displacement,
        success,
        lenient_success: goal.holds_lenient(chosen),
        displacement,
    }
}

/// One goal choice and its score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Index of the test layout in the scenario.
    pub layout: usize,
    /// Index of the draw (independent candidate sets) for that layout.
    pub draw: usize,
    /// The learner's choice.
    pub choice: GoalChoice,
    /// Its score.
    pub score: Score,
}

/// Goal choices and scores over every test layout and several draws, with their means.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Every trial, layout by layout, draw by draw.
    pub trials: Vec<Trial>,
    /// Mean R_eval over the trials.
    pub r_eval: f64,
    /// Fraction of trials in which the goal holds (strict).
    pub success_rate: f64,
    /// Fraction of trials in which the goal holds (lenient).
    pub lenient_success_rate: f64,
    /// Mean displacement.
    pub displacement: f64,
}

/// Chooses and scores a goal state in every test layout of `scenario`, `draws` times each (at
/// least once), drawing candidates from `rng` in that order.
pub fn evaluate<R: Rng + ?Sized>(
    scenario: &Scenario,
    goal: &Goal,
    reward: &dyn TestReward,
    config: &GoalSearchConfig,
    draws: usize,
    rng: &mut R,
) -> Evaluation {
    let feasibility = scenario.feasibility();
    let mut trials = Vec::new();
    for (layout_index, layout) in scenario.tests.iter().enumerate() {
        for draw in 0..draws.max(1) {
            let choice = choose_goal(reward, &scenario.objects, &feasibility, layout, config, rng);
            let score = score(goal, layout, &choice.state, config.displacement_weight);
            trials.push(Trial {
                layout: layout_index,
                draw,
                choice,
                score,
            });
        }
    }
    let n = trials.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Trial) -> f64| trials.iter().map(f).sum::<f64>() / n;
    Evaluation {
        r_eval: mean(&|t| t.score.r_eval),
        success_rate: mean(&|t| f64::from(u8::from(t.score.success))),
        lenient_success_rate: mean(&|t| f64::from(u8::from(t.score.lenient_success))),
        displacement: mean(&|t| t.score.displacement),
        trials,
    }
}

/// Settings of the oracle-line search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OracleLineConfig {
    /// Candidates per subset of the goal's objects and per radius.
    pub candidates: usize,
    /// Radii of the first search (each object of the subset moves by U(−r, r) per axis).
    pub radii: [f64; 4],
    /// Rounds of local refinement around the best goal-satisfying state.
    pub refine_rounds: usize,
    /// Candidates per refinement round.
    pub refine_candidates: usize,
    /// Radius factor per round.
    pub shrink: f64,
    /// Weight of the displacement (0.02).
    pub displacement_weight: f64,
}

impl Default for OracleLineConfig {
    fn default() -> Self {
        OracleLineConfig {
            candidates: 2000,
            radii: [2.5, 5.0, 10.0, 16.0],
            refine_rounds: 10,
            refine_candidates: 400,
            shrink: 0.7,
            displacement_weight: 0.02,
        }
    }
}

/// The best achievable R_eval in one layout, and the state that achieves it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleLine {
    /// 1 − w · displacement of the best goal-satisfying state found.
    pub r_eval: f64,
    /// That state.
    pub state: State,
    /// Its displacement from the layout.
    pub displacement: f64,
}

/// The oracle line of `layout`: the least-displacement goal-satisfying feasible state found by
/// moving every non-empty subset of the goal's objects, then refining locally. `None` when no
/// sampled state satisfies the goal. The layout itself counts when it already satisfies it.
pub fn oracle_line<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    layout: &State,
    config: &OracleLineConfig,
    rng: &mut R,
) -> Option<OracleLine> {
    let objects = goal.objects();
    let mut best: Option<(f64, State, Vec<usize>)> = None;
    let consider =
        |candidates: Vec<State>, movable: &[usize], best: &mut Option<(f64, State, Vec<usize>)>| {
            for state in candidates {
                if !goal.holds(&state) {
                    continue;
                }
                let displacement = state.displacement_from(layout);
                if best.as_ref().is_none_or(|(d, _, _)| displacement < *d) {
                    *best = Some((displacement, state, movable.to_vec()));
                }
            }
        };
    if feasibility.is_feasible(layout) {
        consider(vec![layout.clone()], &objects, &mut best);
    }
    // Subsets as bit masks over the goal's objects (at most four objects in the benchmark).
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
            consider(candidates, &movable, &mut best);
        }
    }
    let (_, mut state, movable) = best.as_ref()?.clone();
    let mut displacement = state.displacement_from(layout);
    // Local refinement: around the best, from a radius on the order of its displacement.
    let mut radius = (displacement / movable.len().max(1) as f64).max(0.5);
    for _ in 0..config.refine_rounds {
        let mut round = None;
        let candidates = perturb_many(
            feasibility,
            &state,
            &movable,
            radius,
            config.refine_candidates,
            rng,
        );
        consider(candidates, &movable, &mut round);
        if let Some((d, s, _)) = round {
            if d < displacement {
                displacement = d;
                state = s;
            }
        }
        radius *= config.shrink;
    }
    Some(OracleLine {
        r_eval: 1.0 - config.displacement_weight * displacement,
        state,
        displacement,
    })
}

/// The mappings under which a pair satisfying `kind` keeps satisfying it, whatever the draw:
/// rotation keeps the distance of the two centres (close, distance, farther than), scaling
/// keeps the direction (right of, left of, above, below, diagonal).
pub fn admitted_mappings(kind: RelationKind) -> Mappings {
    let distance_only = matches!(
        kind,
        RelationKind::Close | RelationKind::Distance(_) | RelationKind::FartherThan(_)
    );
    Mappings {
        rotation: distance_only,
        scale: !distance_only,
    }
}

/// The true hypothesis of `goal` (experimenter side: it reads the goal): the goal's edges,
/// each with the mappings every relation on that pair admits (none when a pair carries both
/// a direction and a distance).
pub fn true_hypothesis(goal: &Goal, num_objects: usize) -> Result<Graph, GraphError> {
    let mut graph = Graph::from_edges(num_objects, goal.edges())?;
    for (a, b) in goal.edges() {
        let on_pair: Vec<Mappings> = goal
            .relations()
            .iter()
            .filter(|r| (r.a.min(r.b), r.a.max(r.b)) == (a, b))
            .map(|r| admitted_mappings(r.kind))
            .collect();
        let admitted = Mappings {
            rotation: on_pair.iter().all(|m| m.rotation),
            scale: on_pair.iter().all(|m| m.scale),
        };
        graph.set_mappings(a, b, admitted);
    }
    Ok(graph)
}
