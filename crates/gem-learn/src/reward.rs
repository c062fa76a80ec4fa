//! Rewards of states under a learned network, and the adapters the goal search reads them
//! through: GEM's graph reward, read raw or as the demonstration's progress.

use serde::{Deserialize, Serialize};
use watchmove::state::observations;
use watchmove::{Feasibility, ObjectSpec, State};

use crate::graph::Graph;
use crate::nn::{EdgeMlp, Workspace};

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

/// What the learner scores goal candidates with at test time: GEM's graph reward, or another
/// method's (ReQueST's classifier ensemble). The experimenter's side never needs more.
pub trait TestReward: Sync {
    /// The objects the goal search may move.
    fn movable_objects(&self) -> Vec<usize>;
    /// The reward of each of `states`.
    fn rewards(&self, objects: &[ObjectSpec], states: &[State]) -> Vec<f32>;
    /// States from `layout` that this reward knows it rates highest, offered to the goal
    /// search before its random candidates (a reward with a closed form can build them; a
    /// network cannot, and offers none).
    fn seed_states(&self, _feasibility: &Feasibility, _layout: &State) -> Vec<State> {
        Vec::new()
    }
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
/// is 0, at its last state 1, and everything above the cap counts as the cap. The raw reward's
/// scale is the task's, so a displacement weight or a λ means the same on every task only in
/// these units, and a network's spikes above the goal level cannot win every argmax
/// (docs/results.md).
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
