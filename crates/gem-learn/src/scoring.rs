//! The experimenter's side of test time: the score of a chosen goal state against the true
//! goal, the oracle line (the best score achievable), and the true hypothesis. Everything here
//! reads the task's [`Goal`]; the learner never calls it.
//!
//! R_eval = 1[goal holds, strict] − 0.02 · displacement of the chosen state, with lenient
//! success and the displacement reported beside it. The oracle line is the best R_eval
//! achievable: max over goal-satisfying feasible states of 1 − 0.02 · displacement, found by
//! sampling with the true relations and refining locally. The true hypothesis is the goal's
//! graph with every mapping its relations admit — handed to the learner's own pipeline, it
//! shows how close to the oracle line the reward and goal search come when the hypothesis is
//! not what is missing.

use rand::Rng;
use serde::{Deserialize, Serialize};
use watchmove::reach::{self, SearchConfig};
use watchmove::{Feasibility, Goal, RelationKind, Scenario, State};

use crate::goal_search::{choose_goal, GoalChoice, GoalSearchConfig};
use crate::graph::{Graph, GraphError, Mappings};
use crate::reward::TestReward;

/// Stream of the goal choices scored after each query (substream: the query's index, from 0).
pub const EVALUATION_STREAM: &str = "evaluation";
/// Stream of the oracle line's search (substream: the test layout's index).
pub const ORACLE_LINE_STREAM: &str = "oracle-line";
/// Stream of the goal search with the true hypothesis (substream 0).
pub const TRUE_HYPOTHESIS_STREAM: &str = "eval.true_hypothesis";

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

/// Stream of the random layouts of the final evaluation (substream 0) and of their goal
/// searches and oracle lines (substream k + 1 for layout k).
pub const RANDOM_LAYOUTS_STREAM: &str = "eval.random_layouts";

/// How far from its chosen pose the expert stops each object when it carries out a goal (m):
/// the tolerance of goal-only demonstrations.
pub const EXECUTION_TOLERANCE: f64 = watchmove::task::GOAL_MOVE_TOLERANCE;

/// The chosen goal carried out: the expert drives the objects from the layout to the chosen
/// state with the real dynamics, and the strict goal judges the state actually reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    /// The trajectory, when the expert got there.
    pub trajectory: Option<watchmove::Demonstration>,
    /// The score of the state reached (a failure to reach it scores as the layout: no
    /// success, the displacement of the objects as far as they got is not counted).
    pub score: Score,
    /// Why the expert could not reach the chosen state, if it could not.
    pub failure: Option<String>,
}

/// Carries out `chosen` from `layout` (see [`Execution`]); `seed` breaks the expert's ties.
pub fn execute(
    scenario: &Scenario,
    goal: &Goal,
    layout: &State,
    chosen: &State,
    displacement_weight: f64,
    seed: u64,
) -> Execution {
    let driven = watchmove::planner::drive_to(
        &scenario.objects,
        scenario.world,
        layout,
        chosen,
        EXECUTION_TOLERANCE,
        seed,
        &watchmove::planner::PlannerConfig::default(),
    );
    match driven {
        Ok(trajectory) => Execution {
            score: score(goal, layout, trajectory.last(), displacement_weight),
            trajectory: Some(trajectory),
            failure: None,
        },
        Err(e) => Execution {
            score: Score {
                r_eval: 0.0,
                success: false,
                lenient_success: false,
                displacement: 0.0,
            },
            trajectory: None,
            failure: Some(e.to_string()),
        },
    }
}

/// The final goal choice scored on random layouts as well as on the task's own: how often
/// the learned goal holds wherever the objects start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RandomLayouts {
    /// Layouts scored.
    pub count: usize,
    /// Layouts drawn and skipped because the goal already held in them: a state the learner
    /// need not move says nothing of what it learned (task files warn of such test layouts).
    #[serde(default)]
    pub already_satisfied: usize,
    /// Fraction of them in which the chosen state satisfies the goal (strict).
    pub success_rate: f64,
    /// Mean R_eval over them.
    pub r_eval: f64,
    /// Mean oracle line over the same layouts (layouts with no oracle line left out).
    pub oracle_r_eval: f64,
}

/// How many draws each random layout may take before the evaluation settles for fewer: a goal
/// that holds almost everywhere (two objects merely farther apart than 2 m) still ends.
const DRAWS_PER_RANDOM_LAYOUT: usize = 50;

/// Up to `count` uniformly random feasible layouts from `seeds`' [`RANDOM_LAYOUTS_STREAM`]
/// in which the goal does not already hold, and how many draws were skipped because it did.
pub fn random_layouts(
    scenario: &Scenario,
    goal: &Goal,
    count: usize,
    seeds: &crate::seed::Seeds,
) -> (Vec<State>, usize) {
    let feasibility = scenario.feasibility();
    let mut rng = seeds.substream(RANDOM_LAYOUTS_STREAM, 0);
    let mut layouts: Vec<State> = Vec::with_capacity(count);
    let mut already_satisfied = 0;
    for _ in 0..count * DRAWS_PER_RANDOM_LAYOUT {
        if layouts.len() == count {
            break;
        }
        match watchmove::sampler::uniform(&feasibility, &scenario.train, &mut rng) {
            Some(layout) if goal.holds(&layout) => already_satisfied += 1,
            Some(layout) => layouts.push(layout),
            None => {}
        }
    }
    (layouts, already_satisfied)
}

/// Chooses and scores a goal state in `count` uniformly random feasible layouts drawn from
/// `seeds`' [`RANDOM_LAYOUTS_STREAM`] in which the goal does not already hold, and computes
/// their oracle lines.
pub fn evaluate_random_layouts(
    scenario: &Scenario,
    goal: &Goal,
    reward: &dyn TestReward,
    config: &GoalSearchConfig,
    count: usize,
    seeds: &crate::seed::Seeds,
) -> RandomLayouts {
    let feasibility = scenario.feasibility();
    let (layouts, already_satisfied) = random_layouts(scenario, goal, count, seeds);
    let (mut solved, mut r_eval, mut oracle, mut lines) = (0usize, 0.0, 0.0, 0usize);
    for (k, layout) in layouts.iter().enumerate() {
        let mut rng = seeds.substream(RANDOM_LAYOUTS_STREAM, k as u64 + 1);
        let choice = choose_goal(
            reward,
            &scenario.objects,
            &feasibility,
            layout,
            config,
            &mut rng,
        );
        let s = score(goal, layout, &choice.state, config.displacement_weight);
        solved += usize::from(s.success);
        r_eval += s.r_eval;
        if let Some(line) = oracle_line(
            goal,
            &feasibility,
            layout,
            &OracleLineConfig::default(),
            &mut rng,
        ) {
            oracle += line.r_eval;
            lines += 1;
        }
    }
    let n = layouts.len().max(1) as f64;
    RandomLayouts {
        count: layouts.len(),
        already_satisfied,
        success_rate: solved as f64 / n,
        r_eval: r_eval / n,
        oracle_r_eval: if lines == 0 {
            f64::NAN
        } else {
            oracle / lines as f64
        },
    }
}

/// Settings of the oracle-line search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OracleLineConfig {
    /// The search for the least-displacement goal state ([`watchmove::reach`]).
    pub search: SearchConfig,
    /// Weight of the displacement (0.02).
    pub displacement_weight: f64,
}

impl Default for OracleLineConfig {
    fn default() -> Self {
        OracleLineConfig {
            search: SearchConfig::default(),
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

/// The oracle line of `layout`: the least-displacement goal-satisfying feasible state
/// ([`reach::goal_state`]: moving every non-empty subset of the goal's objects, refining
/// locally, and building states relation by relation where sampling finds none). `None` when
/// no state is found. The layout itself counts when it already satisfies the goal.
pub fn oracle_line<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    layout: &State,
    config: &OracleLineConfig,
    rng: &mut R,
) -> Option<OracleLine> {
    let reached = reach::goal_state(goal, feasibility, layout, 0.0, &config.search, rng).ok()?;
    Some(OracleLine {
        r_eval: 1.0 - config.displacement_weight * reached.displacement,
        state: reached.state,
        displacement: reached.displacement,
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

/// The true hypothesis as `state` plays it: among look-alikes, the objects that satisfy the
/// goal's relations there take the goal's parts (a demonstration may end with the other red
/// ball left of the box). Without look-alikes, or when `state` satisfies nothing, it is
/// [`true_hypothesis`].
pub fn played_true_hypothesis(goal: &Goal, state: &State) -> Result<Graph, GraphError> {
    let Some(relabelling) = goal.verdict(state).relabelling else {
        return true_hypothesis(goal, state.len());
    };
    let played: Vec<watchmove::Relation> = goal
        .relations()
        .iter()
        .map(|r| watchmove::Relation {
            kind: r.kind,
            a: relabelling.get(r.a).copied().unwrap_or(r.a),
            b: relabelling.get(r.b).copied().unwrap_or(r.b),
        })
        .collect();
    true_hypothesis(&Goal::new(played), state.len())
}

/// How often queries land in the goal when the hypothesis they test is the true one: the
/// experimenter's check that a reject of a constructed query falsifies the change it tests.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ProbeAgreement {
    /// States built by the true hypothesis' own invariances
    /// ([`crate::inquiry::construct::keeping_probes`]).
    pub constructed: usize,
    /// Of those, the goal states.
    pub constructed_in_goal: usize,
    /// States drawn as the perturbation loop draws its query candidates (every object moved
    /// by U(−6, 6) per axis around a copy of the reference translated by up to 10 m).
    pub perturbed: usize,
    /// Of those, the goal states.
    pub perturbed_in_goal: usize,
}

/// [`ProbeAgreement`] of `goal` from `reference` (the demonstration's end): `draws` fresh
/// states of each of the true hypothesis' probes, and as many perturbations.
pub fn probe_agreement<R: Rng + ?Sized>(
    goal: &Goal,
    feasibility: &Feasibility,
    reference: &State,
    draws: usize,
    rng: &mut R,
) -> Result<ProbeAgreement, GraphError> {
    use crate::inquiry::construct::keeping_probes;
    let truth = played_true_hypothesis(goal, reference)?;
    let mut agreement = ProbeAgreement::default();
    for probe in keeping_probes(&truth) {
        for _ in 0..draws {
            if let Some(state) = probe.build(reference, feasibility, rng) {
                agreement.constructed += 1;
                agreement.constructed_in_goal += usize::from(goal.holds(&state));
            }
        }
    }
    let movable: Vec<usize> = (0..reference.len()).collect();
    let bounds = feasibility.world().bounds;
    for _ in 0..agreement.constructed.max(draws) {
        let origin = watchmove::sampler::translate_within(&bounds, reference, 10.0, rng);
        for state in watchmove::sampler::perturb_many(feasibility, &origin, &movable, 6.0, 1, rng) {
            agreement.perturbed += 1;
            agreement.perturbed_in_goal += usize::from(goal.holds(&state));
        }
    }
    Ok(agreement)
}
