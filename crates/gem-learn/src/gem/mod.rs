//! Phase 2 of GEM: active reward refinement with an oracle (the spec's Algorithm 1), and the
//! ablations of the benchmark as switches on the same loop.
//!
//! Setup: S_D = the demo states with targets R0(s_t); S+ = the last two demo states; S− = ∅; the
//! current hypothesis is the full graph without mappings with network R0; the query centre is
//! the final demo state. Each iteration (one query):
//!
//! 1. propose a change of the current hypothesis ([`crate::proposal::propose`]);
//! 2. fine-tune a copy of the current network under the proposal (regression on S_D, plus the
//!    ranking hinge of S+ over S− once S− is not empty; the proposal's mappings applied to every
//!    sampled state with fresh randomness);
//! 3. search the query: among feasible perturbations of the query centre, the argmax of
//!    R(s | G', θ') − λ·R(s | G, θ);
//! 4. ask the oracle: accept → the proposal (graph, network, query centre) becomes current and
//!    the query joins S_D (target r_T) and S+; reject → the query joins S−; skip → nothing.
//!
//! After every answer the loop picks the hypothesis used at test time (see
//! [`selection`](SelectionRule)): the paper's rule under [`Variant::Paper`], the
//! consistency-and-refit rule by default.
//!
//! The default variant departs from the paper's loop where a measured failure called for it
//! (each a switch of [`GemConfig`], all off under [`Variant::Paper`]): rewards read as the
//! demonstration's [`Progress`] in the query and goal objectives; rejected queries regressed
//! toward r_0 in the proposal fine-tune; unlabelled random layouts ranked below the positives
//! with a margin; query candidates drawn around translated copies of the query centre; the
//! consistency-and-refit test-time choice; and every tenth query a verification query (the
//! test's own goal search in a random layout, [`GemConfig::verify_every`]).
//!
//! The loop runs one query at a time — [`GemLoop::prepare`] computes the query,
//! [`GemLoop::resolve`] takes the answer — so that a caller can show a query to a person, log,
//! evaluate and checkpoint between queries; [`GemLoop::step`] does both with an [`Oracle`].
//! [`GemState`] is the whole state (serde), and a loop restored from it continues exactly as
//! the uninterrupted one: every random draw comes from a stream named after its stage and
//! indexed by the iteration (`gem.proposal`, `gem.finetune`, `gem.query`, `gem.select`).
//!
//! The loop never sees the goal: it gets the scenario's objects and room, the demonstration,
//! R0 and an oracle.

mod selection;
mod serde_defs;
mod training;

use std::fmt;
use std::str::FromStr;
use std::time::Instant;

use rand::Rng;
use serde::{Deserialize, Serialize};
use watchmove::sampler::{perturb_many, translate_within};
use watchmove::{Demonstration, Feasibility, ObjectSpec, Scenario, State};

pub use selection::{SelectionConfig, SelectionRule, TestChoice};
pub use training::{Evidence, EvidenceFit, LossSummary, Target};

use crate::evaluation::{
    choose_goal, GoalSearchConfig, GraphReward, Progress, ProgressReward, TestReward,
};
use crate::graph::Graph;
use crate::mappings::MappingConfig;
use crate::nn::{EdgeMlp, FineTuneConfig, NnError, Workspace};
use crate::oracle::{Answer, Oracle, OracleError, Query};
use crate::proposal::{propose, Proposal, ProposalConfig, ProposalScope};
use crate::seed::Seeds;
use serde_defs::network;
use training::{evidence_fit, fine_tune, observations, FitCache, Observed, Plan};

/// Stream of the proposals (substream per iteration).
pub const PROPOSAL_STREAM: &str = "gem.proposal";
/// Stream of the fine-tune's batch draws and mappings (substream per iteration).
pub const FINETUNE_STREAM: &str = "gem.finetune";
/// Stream of the query candidates (substream per iteration).
pub const QUERY_STREAM: &str = "gem.query";
/// Stream of the test-time choice's refits (substream per iteration; 0 = before any query).
pub const SELECT_STREAM: &str = "gem.select";
/// Stream of the verification queries' layouts and goal searches (substream per iteration).
pub const VERIFY_STREAM: &str = "gem.verify";
/// Stream of the background layouts (substream 0).
pub const BACKGROUND_STREAM: &str = "gem.background";
/// Stream of [`GemLoop::fit_hypothesis`].
pub const HYPOTHESIS_FIT_STREAM: &str = "gem.hypothesis_fit";
/// Adam steps of [`GemLoop::fit_hypothesis`]: the paper's fine-tune length. A network the loop
/// tests has had 1000 steps per accepted proposal on a warm start; from R0, the refit's own
/// 1000 steps leave the reward short of the demonstration's end (task 6 seed 0: its best is
/// 0.92 of it, and the goal search stops the pair 4.4–4.95 m apart where `distance(0, 1, 5.5)`
/// asks for 5–6 m), and 5000 do not (docs/results.md).
pub const HYPOTHESIS_FIT_STEPS: usize = 5000;

/// Which loop: the paper's exactly as written, or the default with the measured remedies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The paper's loop with the consistency-and-refit test-time choice.
    #[default]
    Gem,
    /// The paper's loop and test-time rule exactly as written.
    Paper,
}

/// How queries are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QueryMode {
    /// Propose, fine-tune, search the query that separates new from old (GEM).
    #[default]
    Search,
    /// A uniformly random feasible state; the hypothesis stays the full graph without mappings
    /// and the network is fine-tuned on the evidence after every answer (`random-query`).
    Random,
}

/// The methods of the benchmark that this loop runs (the spec's table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The default GEM.
    Gem,
    /// The paper's loop exactly (`--variant paper`).
    GemPaper,
    /// λ = 0 in the query objective.
    GemNoPrev,
    /// Only mapping proposals; the graph stays fully connected.
    GemFullGraph,
    /// Only graph proposals; no mapping flag is ever set (the global shift stays).
    GemNoMappings,
    /// Uniformly random queries, full graph, no mappings, same losses.
    RandomQuery,
}

impl Method {
    /// Every method, in the spec's order.
    pub const ALL: [Method; 6] = [
        Method::Gem,
        Method::GemPaper,
        Method::GemNoPrev,
        Method::GemFullGraph,
        Method::GemNoMappings,
        Method::RandomQuery,
    ];

    /// The method's name on the command line and in run directories.
    pub fn name(self) -> &'static str {
        match self {
            Method::Gem => "gem",
            Method::GemPaper => "gem-paper",
            Method::GemNoPrev => "gem-no-prev",
            Method::GemFullGraph => "gem-full-graph",
            Method::GemNoMappings => "gem-no-mappings",
            Method::RandomQuery => "random-query",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                format!(
                    "unknown method {s:?} (expected one of: {})",
                    names.join(", ")
                )
            })
    }
}

/// Settings of the loop; the defaults are the spec's numbers and the default variant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GemConfig {
    /// Which loop (recorded for logs; the settings below are what acts).
    pub variant: Variant,
    /// Updates of each proposal's fine-tune (1000; the paper's 5000). Why fewer: the fine-tune
    /// starts from the current network, the test network is refitted on all the evidence after
    /// every answer anyway, and at 1000 the default with its test-time cap solved more seed-0
    /// tasks than at 5000 with the old cap (7 of 8 against 5) at a fifth of the cost per query
    /// (`docs/results.md`).
    pub finetune_steps: usize,
    /// Optimiser, clipping and ranking margin of the proposal fine-tune (lr 3e-4, clip 1, 0).
    pub finetune: FineTuneConfig,
    /// States from S_D per update (16).
    pub regression_batch: usize,
    /// Positives and negatives per update once S− is not empty (16 each).
    pub ranking_batch: usize,
    /// The equivalence mappings Φ.
    pub mapping: MappingConfig,
    /// Probability of a mapping toggle; `None` = the spec's (0.2 for ≤ 3 objects, else 0.5).
    pub q_type: Option<f64>,
    /// Probability of removing rather than adding an edge (0.5).
    pub q_remove: f64,
    /// Which kinds of change proposals make.
    pub proposal_scope: ProposalScope,
    /// How queries are made.
    pub query_mode: QueryMode,
    /// Feasible candidates per query search (1000).
    pub query_candidates: usize,
    /// Each object's centre moves by U(−r, r) per axis in a query candidate (6).
    pub query_radius: f64,
    /// Weight λ of the old reward in the query objective (0.2).
    pub lambda: f64,
    /// Whether each query candidate is drawn around a copy of the query centre translated as
    /// a whole (GEM's global-shift equivalence, up to the mapping's `max_shift`, kept in the
    /// room) rather than around the centre itself (the paper's). Why: every label then lands
    /// in one corner of the room, and the network extrapolates wildly in the test layouts.
    pub translate_queries: bool,
    /// How many of the last demo states start S+ (2; the paper's text says 1).
    pub initial_positives: usize,
    /// Whether the query and goal objectives read rewards as the demonstration's
    /// [`Progress`] (0 at its start, 1 at its end; capped at 1 in the query objective and at
    /// [`GemConfig::goal_progress_cap`] in the goal search) rather than raw (the paper's).
    pub progress_rewards: bool,
    /// The progress the test-time goal search asks for before it stops trading reward for
    /// displacement (1.5; the query objective keeps 1). Why not 1, the demo's own end: the
    /// search takes the cheapest of 10 000+ candidates the reward rates a goal, so it lands
    /// where the network errs on the generous side — just outside a narrow relation (a
    /// direction at 26° where 18° is allowed) — and a state the network rates above the
    /// demonstration's end lies deeper inside what it has learned, at the price of a little
    /// more displacement.
    pub goal_progress_cap: f32,
    /// Rejected queries per proposal fine-tune update regressed toward R0 of the demo's first
    /// state (0 in the paper: there S− enters only the ranking loss, and the network's values
    /// on states like the rejected ones stay free to spike).
    pub negative_regression_batch: usize,
    /// Uniformly random feasible layouts drawn once per run as unlabelled background (0 in
    /// the paper). Why: with labels only around the demonstration the network's values
    /// elsewhere are free, and the test-time argmax finds states that score like goals while
    /// breaking every relation; goals are a tiny fraction of the room (≈ 0.1 % of random
    /// states), so ranking every positive above random states is nearly always right.
    pub background_states: usize,
    /// Of the [`GemConfig::ranking_batch`] pairs per update, how many rank a positive above
    /// a background state rather than above a rejected query (all of them while S− is empty).
    pub background_pairs: usize,
    /// Margin of the ranking hinge, in units of |r_T − r_0| (0.5; the paper's fine-tune has
    /// none, `finetune.ranking_margin` = 0, which is used when this is 0).
    pub ranking_margin: f64,
    /// Every how many queries one verifies the test-time reward instead of testing a proposal
    /// (10; 0 = never, the paper's). Why: the goal search exploits wherever the reward is too
    /// generous — it picks the cheapest state the reward calls a goal, usually at the blurred
    /// edge of a relation, or one where a wrong graph's edges hold and the missing relation
    /// does not — and no proposal query looks there, because proposals perturb a state that
    /// already satisfies the goal. A verification query runs that very search in a random
    /// layout and asks the oracle about its pick: a reject lands in S− exactly where the test
    /// would fail (and makes a wrong graph inconsistent), an accept in S+ where the reward is
    /// right. Measured on tasks 1–8 × seeds 0–2 (`docs/results.md`).
    pub verify_every: usize,
    /// The goal search of verification queries (the test's).
    pub verification_search: GoalSearchConfig,
    /// The test-time choice of hypothesis.
    pub selection: SelectionConfig,
}

impl Default for GemConfig {
    fn default() -> Self {
        GemConfig {
            variant: Variant::Gem,
            finetune_steps: 1000,
            finetune: FineTuneConfig::default(),
            regression_batch: 16,
            ranking_batch: 16,
            mapping: MappingConfig::default(),
            q_type: None,
            q_remove: 0.5,
            proposal_scope: ProposalScope::All,
            query_mode: QueryMode::Search,
            query_candidates: 1000,
            query_radius: 6.0,
            lambda: 0.2,
            translate_queries: true,
            initial_positives: 2,
            progress_rewards: true,
            goal_progress_cap: 1.5,
            negative_regression_batch: 16,
            background_states: 2000,
            background_pairs: 8,
            ranking_margin: 0.5,
            verify_every: 10,
            verification_search: GoalSearchConfig::default(),
            selection: SelectionConfig::default(),
        }
    }
}

impl GemConfig {
    /// The paper's loop and test-time rule exactly as written.
    pub fn paper() -> Self {
        GemConfig {
            variant: Variant::Paper,
            finetune_steps: 5000,
            progress_rewards: false,
            negative_regression_batch: 0,
            translate_queries: false,
            background_states: 0,
            ranking_margin: 0.0,
            verify_every: 0,
            selection: SelectionConfig::paper(),
            ..GemConfig::default()
        }
    }

    /// The settings of `method`: the ablations are switches on the default loop.
    pub fn for_method(method: Method) -> Self {
        let default = GemConfig::default();
        match method {
            Method::Gem => default,
            Method::GemPaper => GemConfig::paper(),
            Method::GemNoPrev => GemConfig {
                lambda: 0.0,
                ..default
            },
            Method::GemFullGraph => GemConfig {
                proposal_scope: ProposalScope::MappingsOnly,
                ..default
            },
            Method::GemNoMappings => GemConfig {
                proposal_scope: ProposalScope::GraphOnly,
                ..default
            },
            // Its queries are all random: no verification query either.
            Method::RandomQuery => GemConfig {
                query_mode: QueryMode::Random,
                verify_every: 0,
                ..default
            },
        }
    }

    /// The proposal distribution for `num_objects` objects.
    pub fn proposal_config(&self, num_objects: usize) -> ProposalConfig {
        let mut config = ProposalConfig::for_objects(num_objects).with_scope(self.proposal_scope);
        if let Some(q_type) = self.q_type {
            config.q_type = q_type;
        }
        config.q_remove = self.q_remove;
        config
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), GemError> {
        let bad = |what: &str| Err(GemError::InvalidConfig(what.to_string()));
        let probability = |p: f64| (0.0..=1.0).contains(&p);
        if self.regression_batch == 0 {
            return bad("regression_batch must be positive");
        }
        if self.query_candidates == 0 {
            return bad("query_candidates must be positive");
        }
        if !(self.query_radius.is_finite() && self.query_radius > 0.0) {
            return bad("query_radius must be positive");
        }
        if !(self.goal_progress_cap.is_finite() && self.goal_progress_cap > 0.0) {
            return bad("goal_progress_cap must be positive");
        }
        if !self.lambda.is_finite() {
            return bad("lambda must be finite");
        }
        if !probability(self.q_remove) || !self.q_type.is_none_or(probability) {
            return bad("q_type and q_remove are probabilities");
        }
        if self.initial_positives == 0 {
            return bad("initial_positives must be at least 1");
        }
        let s = &self.selection;
        if !(0.0..=1.0).contains(&s.max_violation_rate) {
            return bad("selection.max_violation_rate is a fraction");
        }
        if !(s.refit_margin.is_finite() && s.refit_margin >= 0.0) {
            return bad("selection.refit_margin must be non-negative");
        }
        Ok(())
    }
}

/// Why the loop could not go on.
#[derive(Debug, thiserror::Error)]
pub enum GemError {
    /// A setting is out of range.
    #[error("invalid GEM configuration: {0}")]
    InvalidConfig(String),
    /// The inputs do not fit together (object counts, an empty demonstration, …).
    #[error("GEM inputs do not fit: {0}")]
    Mismatch(String),
    /// Training diverged.
    #[error("fine-tune failed: {0}")]
    Nn(#[from] NnError),
    /// The oracle gave no answer.
    #[error(transparent)]
    Oracle(#[from] OracleError),
    /// [`GemLoop::resolve`] without a prepared query.
    #[error("no query is waiting for an answer")]
    NoPendingQuery,
}

/// An accepted hypothesis with its networks.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Hypothesis {
    /// Graph and mappings.
    pub graph: Graph,
    /// The query whose accept added it; `None` for the initial full graph with R0.
    pub accepted_at: Option<usize>,
    /// The latest query that accepted it (several when duplicates are merged).
    pub last_accepted_at: Option<usize>,
    /// How many queries accepted it.
    pub accepts: usize,
    /// The network fine-tuned under it when it was accepted (R0 for the initial one); with
    /// merged duplicates, the accept's network that explained the evidence best.
    #[serde(with = "network")]
    pub network: EdgeMlp<f32>,
    /// The latest refit on the evidence that explained it at least as well (default variant).
    #[serde(with = "network::option")]
    pub refit: Option<EdgeMlp<f32>>,
    /// Labels (|S_D| + |S−|) its test network was last fitted on.
    pub fitted_on: usize,
}

impl Hypothesis {
    /// The network used at test time: the refit if there is one, else the stored network.
    pub fn test_network(&self) -> &EdgeMlp<f32> {
        self.refit.as_ref().unwrap_or(&self.network)
    }
}

/// The query search's scores of the chosen query.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct QueryScores {
    /// R(s | G', θ') of the query.
    pub new_reward: f32,
    /// R(s | G, θ) of the query.
    pub old_reward: f32,
    /// The objective new − λ·old.
    pub objective: f32,
    /// Feasible candidates the search compared.
    pub candidates: usize,
}

/// Wall-clock seconds spent in each stage of an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Proposal fine-tune (for random queries: the fine-tune after the answer).
    pub finetune_s: f64,
    /// Candidate sampling and scoring.
    pub query_s: f64,
    /// The test-time choice, refits included.
    pub selection_s: f64,
    /// The whole iteration (the oracle's thinking time excluded).
    pub total_s: f64,
}

/// A query computed and waiting for its answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PendingQuery {
    /// What the oracle is shown.
    pub query: Query,
    /// The change it tests (`None` for random and verification queries, or when no change
    /// was possible).
    pub proposal: Option<Proposal>,
    /// Whether it verifies the test-time reward rather than testing a proposal.
    #[serde(default)]
    pub verification: bool,
    /// The network fine-tuned under the proposal.
    #[serde(with = "network")]
    pub network: EdgeMlp<f32>,
    /// Scores of the query.
    pub scores: QueryScores,
    /// Losses of the proposal's fine-tune.
    pub losses: LossSummary,
    /// Time spent so far.
    pub timings: Timings,
}

/// Everything one iteration did, for `queries.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Index of the query, from 0.
    pub iteration: usize,
    /// The change tested.
    pub proposal: Option<Proposal>,
    /// Whether the query verified the test-time reward (its goal search in a random layout).
    #[serde(default)]
    pub verification: bool,
    /// The current hypothesis before the answer.
    pub previous: Graph,
    /// The hypothesis the query tested.
    pub proposed: Graph,
    /// The query state.
    pub query: State,
    /// Its scores in the search.
    pub scores: QueryScores,
    /// The oracle's answer.
    pub answer: Answer,
    /// The current hypothesis after the answer (the accepted graph and mappings).
    pub accepted: Graph,
    /// Losses of the iteration's fine-tune.
    pub losses: LossSummary,
    /// The test-time choice after the answer.
    pub test_choice: TestChoice,
    /// |S+| after the answer.
    pub positives: usize,
    /// |S−| after the answer.
    pub negatives: usize,
    /// Accepted hypotheses after the answer (the initial one included).
    pub hypotheses: usize,
    /// Where the time went.
    pub timings: Timings,
}

/// The whole state of a run's phase 2 (serde), from which [`GemLoop::from_state`] continues.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GemState {
    /// The run seed the streams derive from.
    pub run_seed: u64,
    /// Objects of the scenario (checked on restore).
    pub num_objects: usize,
    /// Queries answered (skips included).
    pub iteration: usize,
    /// The labelled states.
    pub evidence: Evidence,
    /// The current hypothesis (the loop's, which proposals change).
    pub current_graph: Graph,
    /// The current network.
    #[serde(with = "network")]
    pub current_network: EdgeMlp<f32>,
    /// Every accepted hypothesis, the initial one first: the candidates of the test-time choice.
    pub hypotheses: Vec<Hypothesis>,
    /// The state query candidates are drawn around.
    pub query_centre: State,
    /// The state whose angles the background layouts keep (the demo's last), so that a
    /// restored loop regenerates the very same background.
    pub background_template: State,
    /// The hypothesis used at test time.
    pub test_choice: TestChoice,
    /// A query computed and not answered yet.
    pub pending: Option<PendingQuery>,
}

impl GemState {
    fn labels(&self) -> usize {
        self.evidence.regression.len() + self.evidence.negatives.len()
    }
}

/// The GEM loop of one run.
pub struct GemLoop {
    config: GemConfig,
    seeds: Seeds,
    objects: Vec<ObjectSpec>,
    feasibility: Feasibility,
    /// Observations of the background layouts (a function of the seed, so not in the state).
    background: Vec<f32>,
    state: GemState,
    /// Evidence rewards of the archived networks (derived data, not part of the state).
    fit_cache: FitCache,
}

impl GemLoop {
    /// A new run from the demonstration and R0 (the phase-1 reward on the full graph).
    pub fn new(
        scenario: &Scenario,
        demo: &Demonstration,
        r0: &EdgeMlp<f32>,
        config: GemConfig,
        seeds: Seeds,
    ) -> Result<Self, GemError> {
        config.validate()?;
        let objects = scenario.objects.clone();
        if demo.is_empty() {
            return Err(GemError::Mismatch("the demonstration has no state".into()));
        }
        if objects.len() < 2 {
            return Err(GemError::Mismatch("GEM needs at least two objects".into()));
        }
        if let Some(bad) = demo.states.iter().find(|s| s.len() != objects.len()) {
            return Err(GemError::Mismatch(format!(
                "a demo state has {} objects, the scenario {}",
                bad.len(),
                objects.len()
            )));
        }
        let full = Graph::full(objects.len());
        let targets = rewards(r0, &objects, &full, &demo.states);
        let regression: Vec<Target> = demo
            .states
            .iter()
            .zip(&targets)
            .map(|(state, &target)| Target {
                state: state.clone(),
                target,
            })
            .collect();
        let first = config.initial_positives.min(demo.states.len());
        let evidence = Evidence {
            positives: demo.states[demo.states.len() - first..].to_vec(),
            negatives: Vec::new(),
            initial_target: targets[0],
            final_target: targets[targets.len() - 1],
            regression,
        };
        let initial = Hypothesis {
            graph: full.clone(),
            accepted_at: None,
            last_accepted_at: None,
            accepts: 0,
            network: r0.clone(),
            refit: None,
            fitted_on: evidence.regression.len(),
        };
        let state = GemState {
            run_seed: seeds.run_seed(),
            num_objects: objects.len(),
            iteration: 0,
            evidence,
            current_graph: full.clone(),
            current_network: r0.clone(),
            hypotheses: vec![initial],
            query_centre: demo.last().clone(),
            background_template: demo.last().clone(),
            test_choice: TestChoice {
                hypothesis: 0,
                graph: full,
                accepted_at: None,
                refitted: false,
                fit: EvidenceFit::default(),
                consistent: true,
                refits_run: 0,
                refits_kept: 0,
                refit_losses: None,
            },
            pending: None,
        };
        let feasibility = scenario.feasibility();
        let background = background(&config, &seeds, &feasibility, &objects, demo.last());
        let mut gem = GemLoop {
            config,
            seeds,
            feasibility,
            objects,
            background,
            state,
            fit_cache: FitCache::default(),
        };
        gem.state.test_choice = gem.choose_test_hypothesis(0)?;
        Ok(gem)
    }

    /// A run restored from its state (the scenario must be the run's).
    pub fn from_state(
        scenario: &Scenario,
        config: GemConfig,
        state: GemState,
    ) -> Result<Self, GemError> {
        config.validate()?;
        if state.num_objects != scenario.objects.len() {
            return Err(GemError::Mismatch(format!(
                "the state is of {} objects, the scenario has {}",
                state.num_objects,
                scenario.objects.len()
            )));
        }
        if state.hypotheses.is_empty()
            || state.test_choice.hypothesis >= state.hypotheses.len()
            || state.current_graph.num_objects() != state.num_objects
        {
            return Err(GemError::Mismatch(
                "the state's hypotheses are inconsistent".into(),
            ));
        }
        let seeds = Seeds::new(state.run_seed);
        let feasibility = scenario.feasibility();
        let template = &state.background_template;
        let background = background(&config, &seeds, &feasibility, &scenario.objects, template);
        Ok(GemLoop {
            config,
            seeds,
            objects: scenario.objects.clone(),
            feasibility,
            background,
            state,
            fit_cache: FitCache::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &GemConfig {
        &self.config
    }

    /// The whole state, for a checkpoint.
    pub fn state(&self) -> &GemState {
        &self.state
    }

    /// The state, consuming the loop.
    pub fn into_state(self) -> GemState {
        self.state
    }

    /// Queries answered so far.
    pub fn iteration(&self) -> usize {
        self.state.iteration
    }

    /// The current hypothesis.
    pub fn current_graph(&self) -> &Graph {
        &self.state.current_graph
    }

    /// The current network.
    pub fn current_network(&self) -> &EdgeMlp<f32> {
        &self.state.current_network
    }

    /// The test-time choice after the last answer.
    pub fn test_choice(&self) -> &TestChoice {
        &self.state.test_choice
    }

    /// The graph and network to use at test time.
    pub fn test_reward(&self) -> (&Graph, &EdgeMlp<f32>) {
        let h = &self.state.hypotheses[self.state.test_choice.hypothesis];
        (&h.graph, h.test_network())
    }

    /// The reward the test-time goal search maximises: the test hypothesis' network on its
    /// graph, read as progress capped at [`GemConfig::goal_progress_cap`] when
    /// [`GemConfig::progress_rewards`] is on.
    pub fn goal_reward(&self) -> Box<dyn TestReward + '_> {
        let (graph, net) = self.test_reward();
        self.goal_reward_of(graph, net)
    }

    /// The goal search's reward for any hypothesis and network, read as [`GemLoop::goal_reward`]
    /// reads the test hypothesis'.
    pub fn goal_reward_of<'a>(
        &'a self,
        graph: &'a Graph,
        net: &'a EdgeMlp<f32>,
    ) -> Box<dyn TestReward + 'a> {
        let reward = GraphReward { net, graph };
        if self.config.progress_rewards {
            Box::new(ProgressReward {
                reward,
                progress: Progress {
                    cap: self.config.goal_progress_cap,
                    ..self.progress()
                },
            })
        } else {
            Box::new(reward)
        }
    }

    /// `start` fine-tuned under `graph` on all the evidence so far with the test choice's
    /// refit losses for [`HYPOTHESIS_FIT_STEPS`] steps, from a stream of its own.
    ///
    /// Why it exists: a hypothesis handed in from outside — the experimenter's true graph and
    /// mappings, with R0 as `start` — shows what this reward and goal search could reach had
    /// the loop found that hypothesis, which separates the loop's misses from the network's.
    pub fn fit_hypothesis(
        &self,
        graph: &Graph,
        start: &EdgeMlp<f32>,
    ) -> Result<EdgeMlp<f32>, GemError> {
        if graph.num_objects() != self.objects.len() {
            return Err(GemError::Mismatch(format!(
                "a hypothesis on {} objects for a scenario of {}",
                graph.num_objects(),
                self.objects.len()
            )));
        }
        let plan = Plan {
            steps: HYPOTHESIS_FIT_STEPS,
            ..selection::refit_plan(&self.config.selection, &self.plan(), &self.state.evidence)
        };
        let mut net = start.clone();
        let mut rng = self.seeds.substream(HYPOTHESIS_FIT_STREAM, 0);
        fine_tune(&mut net, graph, &self.observed(), &plan, &mut rng)?;
        Ok(net)
    }

    /// R0's scale along the demonstration.
    pub fn progress(&self) -> Progress {
        Progress {
            start: self.state.evidence.initial_target,
            goal: self.state.evidence.final_target,
            cap: 1.0,
        }
    }

    /// The query waiting for an answer, if any.
    pub fn pending(&self) -> Option<&PendingQuery> {
        self.state.pending.as_ref()
    }

    /// Computes the next query (proposal, fine-tune, search) unless one is already waiting,
    /// and returns it.
    pub fn prepare(&mut self) -> Result<&PendingQuery, GemError> {
        if self.state.pending.is_none() {
            let pending = self.compute_query()?;
            self.state.pending = Some(pending);
        }
        Ok(self.state.pending.as_ref().expect("just computed"))
    }

    /// Applies the answer to the waiting query, picks the test-time hypothesis again and
    /// returns the iteration's record.
    pub fn resolve(&mut self, answer: Answer) -> Result<IterationRecord, GemError> {
        let pending = self.state.pending.take().ok_or(GemError::NoPendingQuery)?;
        let start = Instant::now();
        let iteration = self.state.iteration;
        let previous = self.current_graph().clone();
        let query_state = pending.query.state.clone();
        let mut timings = pending.timings;
        let mut losses = pending.losses;
        let evidence = &mut self.state.evidence;
        match answer {
            Answer::Accept => {
                evidence.regression.push(Target {
                    state: query_state.clone(),
                    target: evidence.final_target,
                });
                evidence.positives.push(query_state.clone());
            }
            Answer::Reject => evidence.negatives.push(query_state.clone()),
            Answer::Skip => {}
        }
        let labels = self.state.labels();
        match self.config.query_mode {
            QueryMode::Search => {
                if answer == Answer::Accept && !pending.verification {
                    self.state.current_graph = pending.query.proposed.clone();
                    self.state.current_network = pending.network.clone();
                    self.state.query_centre = query_state.clone();
                    self.archive_accept(iteration, pending.query.proposed.clone(), pending.network);
                }
            }
            QueryMode::Random => {
                if answer != Answer::Skip {
                    let tuned_at = Instant::now();
                    let mut net = self.state.current_network.clone();
                    let observed = self.observed();
                    let mut rng = self.seeds.substream(FINETUNE_STREAM, iteration as u64);
                    losses = fine_tune(
                        &mut net,
                        &self.state.current_graph,
                        &observed,
                        &self.plan(),
                        &mut rng,
                    )?;
                    // The graph never changes: the one archived hypothesis follows the network.
                    let archived = &mut self.state.hypotheses[0];
                    archived.network = net.clone();
                    archived.refit = None;
                    archived.fitted_on = labels;
                    self.state.current_network = net;
                    timings.finetune_s += tuned_at.elapsed().as_secs_f64();
                }
            }
        }
        self.state.iteration += 1;
        let selected_at = Instant::now();
        if answer != Answer::Skip {
            self.state.test_choice = self.choose_test_hypothesis(self.state.iteration as u64)?;
        }
        timings.selection_s = selected_at.elapsed().as_secs_f64();
        timings.total_s += start.elapsed().as_secs_f64();
        Ok(IterationRecord {
            iteration,
            proposal: pending.proposal,
            verification: pending.verification,
            previous,
            proposed: pending.query.proposed,
            query: query_state,
            scores: pending.scores,
            answer,
            accepted: self.current_graph().clone(),
            losses,
            test_choice: self.state.test_choice.clone(),
            positives: self.state.evidence.positives.len(),
            negatives: self.state.evidence.negatives.len(),
            hypotheses: self.state.hypotheses.len(),
            timings,
        })
    }

    /// One whole iteration: prepare the query, ask `oracle`, resolve. When the oracle fails,
    /// the query stays pending (a later call asks again).
    pub fn step(&mut self, oracle: &mut dyn Oracle) -> Result<IterationRecord, GemError> {
        let answer = oracle.answer(&self.prepare()?.query)?;
        self.resolve(answer)
    }

    /// Adds an accepted (graph, network) to the archive of test-time candidates. Under
    /// [`SelectionConfig::merge_duplicates`] a graph accepted before keeps one entry, whose
    /// network becomes the new one only if it explains the evidence at least as well.
    fn archive_accept(&mut self, iteration: usize, graph: Graph, network: EdgeMlp<f32>) {
        // Fine-tuned before this query's label existed.
        let fitted_on = self.state.labels() - 1;
        let existing = self
            .config
            .selection
            .merge_duplicates
            .then(|| self.state.hypotheses.iter().position(|h| h.graph == graph))
            .flatten();
        let Some(index) = existing else {
            self.state.hypotheses.push(Hypothesis {
                graph,
                accepted_at: Some(iteration),
                last_accepted_at: Some(iteration),
                accepts: 1,
                network,
                refit: None,
                fitted_on,
            });
            return;
        };
        let observed = self.observed();
        let margin = self.config.selection.refit_margin * self.state.evidence.reward_scale();
        let target = self.state.evidence.initial_target;
        let mut ws = Workspace::new();
        let h = &mut self.state.hypotheses[index];
        let cache = &mut self.fit_cache;
        let old_fit = evidence_fit(
            h.test_network(),
            &h.graph,
            &observed,
            margin,
            target,
            &mut ws,
            cache,
        );
        let new_fit = evidence_fit(
            &network, &h.graph, &observed, margin, target, &mut ws, cache,
        );
        h.accepts += 1;
        h.last_accepted_at = Some(iteration);
        if new_fit.at_least_as_good_as(&old_fit) {
            h.network = network;
            h.refit = None;
            h.fitted_on = fitted_on;
        }
    }

    fn plan(&self) -> Plan {
        let mut finetune = self.config.finetune;
        if self.config.ranking_margin > 0.0 {
            finetune.ranking_margin =
                self.config.ranking_margin * self.state.evidence.reward_scale();
        }
        Plan {
            steps: self.config.finetune_steps,
            regression: self.config.regression_batch,
            ranking: self.config.ranking_batch,
            negative_regression: self.config.negative_regression_batch,
            background_pairs: self.config.background_pairs,
            negative_target: self.state.evidence.initial_target,
            finetune,
            mapping: self.config.mapping,
        }
    }

    /// The evidence as observations, with the background.
    fn observed(&self) -> Observed {
        Observed::new(&self.state.evidence, &self.objects).with_background(&self.background)
    }

    fn compute_query(&self) -> Result<PendingQuery, GemError> {
        let start = Instant::now();
        let iteration = self.state.iteration;
        let verify = self.config.verify_every;
        if self.config.query_mode == QueryMode::Search
            && verify > 0
            && iteration % verify == verify - 1
        {
            return Ok(self.verification_query(start));
        }
        let current_graph = &self.state.current_graph;
        let (proposal, proposed, network, losses, finetune_s) = match self.config.query_mode {
            QueryMode::Search => {
                let mut rng = self.seeds.substream(PROPOSAL_STREAM, iteration as u64);
                let proposal_config = self.config.proposal_config(self.objects.len());
                let proposed = propose(current_graph, &proposal_config, &mut rng);
                let (proposal, graph) = match proposed {
                    Some(p) => (Some(p.change), p.graph),
                    // Nothing can change (one edge of two objects, graph-only): re-test it.
                    None => (None, current_graph.clone()),
                };
                let tuned_at = Instant::now();
                let mut net = self.state.current_network.clone();
                let observed = self.observed();
                let mut rng = self.seeds.substream(FINETUNE_STREAM, iteration as u64);
                let losses = fine_tune(&mut net, &graph, &observed, &self.plan(), &mut rng)?;
                (
                    proposal,
                    graph,
                    net,
                    losses,
                    tuned_at.elapsed().as_secs_f64(),
                )
            }
            QueryMode::Random => (
                None,
                current_graph.clone(),
                self.state.current_network.clone(),
                LossSummary::default(),
                0.0,
            ),
        };
        let searched_at = Instant::now();
        let mut rng = self.seeds.substream(QUERY_STREAM, iteration as u64);
        let (state, scores) = match self.config.query_mode {
            QueryMode::Search => self.search_query(&proposed, &network, &mut rng),
            QueryMode::Random => (self.random_query(&mut rng), QueryScores::default()),
        };
        let query_s = searched_at.elapsed().as_secs_f64();
        Ok(PendingQuery {
            query: Query {
                iteration,
                state,
                proposal: proposal.map(|p| p.to_string()),
                current: current_graph.clone(),
                proposed,
            },
            proposal,
            verification: false,
            network,
            scores,
            losses,
            timings: Timings {
                finetune_s,
                query_s,
                selection_s: 0.0,
                total_s: start.elapsed().as_secs_f64(),
            },
        })
    }

    /// The argmax of R(s | G', θ') − λ·R(s | G, θ) over feasible perturbations of the query
    /// centre (every object moved); the centre itself when no perturbation is feasible.
    fn search_query<R: Rng + ?Sized>(
        &self,
        graph: &Graph,
        network: &EdgeMlp<f32>,
        rng: &mut R,
    ) -> (State, QueryScores) {
        let centre = &self.state.query_centre;
        let movable: Vec<usize> = (0..self.objects.len()).collect();
        let radius = self.config.query_radius;
        let mut candidates = if self.config.translate_queries {
            let bounds = self.feasibility.world().bounds;
            let shift = self.config.mapping.max_shift;
            let mut candidates = Vec::with_capacity(self.config.query_candidates);
            for _ in 0..self.config.query_candidates {
                let origin = translate_within(&bounds, centre, shift, rng);
                candidates.extend(perturb_many(
                    &self.feasibility,
                    &origin,
                    &movable,
                    radius,
                    1,
                    rng,
                ));
            }
            candidates
        } else {
            perturb_many(
                &self.feasibility,
                centre,
                &movable,
                radius,
                self.config.query_candidates,
                rng,
            )
        };
        if candidates.is_empty() {
            candidates.push(centre.clone());
        }
        let new = rewards(network, &self.objects, graph, &candidates);
        let old = rewards(
            &self.state.current_network,
            &self.objects,
            &self.state.current_graph,
            &candidates,
        );
        let lambda = self.config.lambda as f32;
        let progress = self.progress();
        let read = |r: f32| {
            if self.config.progress_rewards {
                progress.of(r)
            } else {
                r
            }
        };
        let (best, objective) = new
            .iter()
            .zip(&old)
            .map(|(&n, &o)| read(n) - lambda * read(o))
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |(bi, bv), (i, v)| {
                if v > bv {
                    (i, v)
                } else {
                    (bi, bv)
                }
            });
        let scores = QueryScores {
            new_reward: new[best],
            old_reward: old[best],
            objective,
            candidates: candidates.len(),
        };
        (candidates.swap_remove(best), scores)
    }

    /// The test-time goal search in a uniformly random layout: its pick is the query.
    fn verification_query(&self, start: Instant) -> PendingQuery {
        let iteration = self.state.iteration;
        let mut rng = self.seeds.substream(VERIFY_STREAM, iteration as u64);
        let layout = self.random_query(&mut rng);
        let reward = self.goal_reward();
        let choice = choose_goal(
            reward.as_ref(),
            &self.objects,
            &self.feasibility,
            &layout,
            &self.config.verification_search,
            &mut rng,
        );
        let graph = self.test_reward().0.clone();
        let current = &self.state.current_graph;
        PendingQuery {
            query: Query {
                iteration,
                state: choice.state,
                proposal: Some(format!("verify the test reward on {graph}")),
                current: current.clone(),
                proposed: current.clone(),
            },
            proposal: None,
            verification: true,
            network: self.state.current_network.clone(),
            scores: QueryScores {
                new_reward: choice.reward,
                old_reward: choice.reward,
                objective: choice.objective as f32,
                candidates: choice.candidates,
            },
            losses: LossSummary::default(),
            timings: Timings {
                query_s: start.elapsed().as_secs_f64(),
                total_s: start.elapsed().as_secs_f64(),
                ..Timings::default()
            },
        }
    }

    /// A uniformly random feasible layout (a perturbation of the centre if none is found).
    fn random_query<R: Rng + ?Sized>(&self, rng: &mut R) -> State {
        let centre = &self.state.query_centre;
        watchmove::sampler::uniform(&self.feasibility, centre, rng)
            .unwrap_or_else(|| centre.clone())
    }

    fn choose_test_hypothesis(&mut self, index: u64) -> Result<TestChoice, GemError> {
        let observed = self.observed();
        let inputs = selection::ChoiceInputs {
            evidence: &self.state.evidence,
            observed: &observed,
            labels: self.state.labels(),
            base_plan: self.plan(),
        };
        let mut rng = self.seeds.substream(SELECT_STREAM, index);
        let choice = selection::choose(
            &mut self.state.hypotheses,
            &inputs,
            &self.config.selection,
            &mut self.fit_cache,
            &mut rng,
        )?;
        self.fit_cache.retain_used();
        Ok(choice)
    }
}

/// Observations of the run's background layouts: `config.background_states` uniformly random
/// feasible layouts of the scenario's objects (angles of `template`), from the seed alone.
fn background(
    config: &GemConfig,
    seeds: &Seeds,
    feasibility: &Feasibility,
    objects: &[ObjectSpec],
    template: &State,
) -> Vec<f32> {
    let mut rng = seeds.substream(BACKGROUND_STREAM, 0);
    let states: Vec<State> = (0..config.background_states)
        .filter_map(|_| watchmove::sampler::uniform(feasibility, template, &mut rng))
        .collect();
    observations(&states, objects)
}

/// Rewards R(s | graph) of `states` under `net` (0 for a graph without edges). Large sets are
/// scored on rayon's pool, with the same result as on one thread.
pub fn rewards(
    net: &EdgeMlp<f32>,
    objects: &[ObjectSpec],
    graph: &Graph,
    states: &[State],
) -> Vec<f32> {
    let mut out = vec![0.0f32; states.len()];
    let pairs: Vec<(usize, usize)> = graph.ordered_pairs().collect();
    if pairs.is_empty() || states.is_empty() {
        return out;
    }
    let observed = observations(states, objects);
    if states.len() >= PARALLEL_SCORING_MIN_STATES {
        net.score_states_parallel(&observed, objects.len(), &pairs, &mut out);
    } else {
        net.score_states(
            &observed,
            objects.len(),
            &pairs,
            &mut Workspace::new(),
            &mut out,
        );
    }
    out
}

/// Below this many states one thread scores faster than splitting the work.
const PARALLEL_SCORING_MIN_STATES: usize = 2048;
