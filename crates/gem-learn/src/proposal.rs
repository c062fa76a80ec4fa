//! The proposal distribution over graph hypotheses (phase 2, step 1).
//!
//! With probability `q_type` toggle one mapping flag (a uniform current edge, a uniform kind);
//! otherwise change the graph: with probability `q_remove` — or when nothing can be added —
//! remove a uniform current edge, never the last one, else add a uniform missing edge. When the
//! graph can neither lose nor gain an edge (one edge over two objects) the proposal falls back to
//! a mapping toggle. Removed edges keep their flags for a later re-add ([`Graph`] remembers them).

use crate::graph::{Edge, Graph, MappingKind};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Which kinds of change a proposal may make (the ablations restrict it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProposalScope {
    /// Graph changes and mapping toggles (GEM).
    #[default]
    All,
    /// Only graph changes; no mapping flag is ever set (`gem-no-mappings`).
    GraphOnly,
    /// Only mapping toggles; the graph never changes (`gem-full-graph`).
    MappingsOnly,
}

/// Parameters of the proposal distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProposalConfig {
    /// Probability of a mapping toggle rather than a graph change.
    pub q_type: f64,
    /// Probability, given a graph change, of removing rather than adding an edge.
    pub q_remove: f64,
    /// Which kinds of change are allowed.
    pub scope: ProposalScope,
}

impl ProposalConfig {
    /// The paper's settings for a scenario of `num_objects` objects.
    pub fn for_objects(num_objects: usize) -> Self {
        ProposalConfig {
            q_type: default_q_type(num_objects),
            q_remove: 0.5,
            scope: ProposalScope::All,
        }
    }

    /// These settings restricted to `scope`.
    pub fn with_scope(self, scope: ProposalScope) -> Self {
        ProposalConfig { scope, ..self }
    }
}

/// The paper's `q_type`: 0.2 for three objects (or fewer), 0.5 for four or more.
pub fn default_q_type(num_objects: usize) -> f64 {
    if num_objects <= 3 {
        0.2
    } else {
        0.5
    }
}

/// One change to a hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Proposal {
    /// Flip flag `kind` of the current edge `edge`.
    ToggleMapping {
        /// The edge whose flag flips.
        edge: Edge,
        /// The flag that flips.
        kind: MappingKind,
    },
    /// Remove a current edge (its flags are remembered).
    RemoveEdge(Edge),
    /// Add a missing edge (with its remembered flags, if any).
    AddEdge(Edge),
}

impl Proposal {
    /// The edge the change is about.
    pub fn edge(&self) -> Edge {
        match *self {
            Proposal::ToggleMapping { edge, .. } => edge,
            Proposal::RemoveEdge(edge) | Proposal::AddEdge(edge) => edge,
        }
    }

    /// `graph` with this change made.
    pub fn apply(&self, graph: &Graph) -> Graph {
        let mut proposed = graph.clone();
        match *self {
            Proposal::ToggleMapping { edge: (i, j), kind } => proposed.toggle_mapping(i, j, kind),
            Proposal::RemoveEdge((i, j)) => {
                proposed.remove_edge(i, j);
            }
            Proposal::AddEdge((i, j)) => {
                proposed.add_edge(i, j);
            }
        }
        proposed
    }
}

impl fmt::Display for Proposal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Proposal::ToggleMapping { edge: (i, j), kind } => write!(f, "toggle {kind} on {i}-{j}"),
            Proposal::RemoveEdge((i, j)) => write!(f, "remove {i}-{j}"),
            Proposal::AddEdge((i, j)) => write!(f, "add {i}-{j}"),
        }
    }
}

/// A proposal and the hypothesis it leads to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Proposed {
    /// The change.
    pub change: Proposal,
    /// The current hypothesis with the change made.
    pub graph: Graph,
}

/// Draws a change to `current` from the proposal distribution.
///
/// Returns `None` only when `config.scope` allows no change at all: mapping toggles on a graph
/// without edges, or graph changes on one edge over two objects.
pub fn propose<R: Rng + ?Sized>(
    current: &Graph,
    config: &ProposalConfig,
    rng: &mut R,
) -> Option<Proposed> {
    let change = draw_change(current, config, rng)?;
    Some(Proposed {
        graph: change.apply(current),
        change,
    })
}

fn draw_change<R: Rng + ?Sized>(
    graph: &Graph,
    config: &ProposalConfig,
    rng: &mut R,
) -> Option<Proposal> {
    let toggle = match config.scope {
        // A graph without edges has no flag to toggle: it can only gain an edge.
        ProposalScope::All => chance(rng, config.q_type) && !graph.is_empty(),
        ProposalScope::GraphOnly => false,
        ProposalScope::MappingsOnly => true,
    };
    if toggle {
        return draw_toggle(graph, rng);
    }
    let removable: Vec<Edge> = if graph.num_edges() > 1 {
        graph.edges().collect()
    } else {
        Vec::new()
    };
    let addable: Vec<Edge> = graph.missing_edges().collect();
    let remove = match (removable.is_empty(), addable.is_empty()) {
        (false, false) => chance(rng, config.q_remove),
        (false, true) => true,
        (true, false) => false,
        (true, true) if config.scope == ProposalScope::All => return draw_toggle(graph, rng),
        (true, true) => return None,
    };
    Some(if remove {
        Proposal::RemoveEdge(pick(rng, &removable))
    } else {
        Proposal::AddEdge(pick(rng, &addable))
    })
}

fn draw_toggle<R: Rng + ?Sized>(graph: &Graph, rng: &mut R) -> Option<Proposal> {
    let edges: Vec<Edge> = graph.edges().collect();
    if edges.is_empty() {
        return None;
    }
    let edge = pick(rng, &edges);
    let kind = pick(rng, &MappingKind::ALL);
    Some(Proposal::ToggleMapping { edge, kind })
}

/// `true` with probability `p` (values outside [0, 1] saturate instead of panicking).
fn chance<R: Rng + ?Sized>(rng: &mut R, p: f64) -> bool {
    rng.gen::<f64>() < p
}

/// A uniform element of a non-empty slice. Draws a `u64` whatever the pointer width, so that a
/// seed proposes the same changes on every platform.
fn pick<T: Copy, R: Rng + ?Sized>(rng: &mut R, items: &[T]) -> T {
    items[rng.gen_range(0..items.len() as u64) as usize]
}
