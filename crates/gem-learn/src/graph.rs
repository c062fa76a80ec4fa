//! Graph hypotheses: an undirected graph over the objects of a scenario, with per-edge
//! equivalence-mapping flags.
//!
//! The reward of a state is the mean of the edge network over [`Graph::ordered_pairs`], so this
//! type fixes the order in which pairs are evaluated. Flags of a removed edge are remembered and
//! come back when the edge is re-added ("a removed edge keeps its mapping flags").
//! Equality, hashing and ordering look only at the hypothesis itself — the object count, the
//! current edges and their flags — never at the remembered flags of absent edges.

use serde::{de, Deserialize, Deserializer, Serialize, Serializer};
use std::cmp::Ordering;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::hash::{Hash, Hasher};
use std::str::FromStr;

/// An undirected edge `(i, j)`, always stored with `i < j`.
pub type Edge = (usize, usize);

/// The edge between `a` and `b` in canonical order (`i < j`).
///
/// # Panics
/// If `a == b`: an object has no edge to itself.
pub fn edge(a: usize, b: usize) -> Edge {
    assert_ne!(a, b, "an edge joins two different objects");
    (a.min(b), a.max(b))
}

/// One kind of equivalence mapping an edge can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MappingKind {
    /// The mover may be rotated about its partner.
    Rotation,
    /// The partner-to-mover vector may be rescaled.
    Scale,
}

impl MappingKind {
    /// Both kinds, in the order proposals draw from.
    pub const ALL: [MappingKind; 2] = [MappingKind::Rotation, MappingKind::Scale];

    /// The name used in run logs: `"rotation"` or `"scale"`.
    pub fn name(self) -> &'static str {
        match self {
            MappingKind::Rotation => "rotation",
            MappingKind::Scale => "scale",
        }
    }

    /// The short name used by [`Graph`]'s `Display`: `"rot"` or `"scale"`.
    pub fn short_name(self) -> &'static str {
        match self {
            MappingKind::Rotation => "rot",
            MappingKind::Scale => "scale",
        }
    }
}

impl fmt::Display for MappingKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MappingKind {
    type Err = GraphError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MappingKind::ALL
            .into_iter()
            .find(|kind| kind.name() == s)
            .ok_or_else(|| GraphError::UnknownMapping(s.to_string()))
    }
}

impl Serialize for MappingKind {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for MappingKind {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(de::Error::custom)
    }
}

/// The mapping flags of one edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Mappings {
    /// Rotation of the mover about its partner.
    pub rotation: bool,
    /// Rescaling of the partner-to-mover vector.
    pub scale: bool,
}

impl Mappings {
    /// No flags.
    pub const NONE: Mappings = Mappings {
        rotation: false,
        scale: false,
    };

    /// Number of set flags (0, 1 or 2).
    pub fn count(self) -> usize {
        usize::from(self.rotation) + usize::from(self.scale)
    }

    /// Whether no flag is set.
    pub fn is_empty(self) -> bool {
        self.count() == 0
    }

    /// Whether the flag of `kind` is set.
    pub fn has(self, kind: MappingKind) -> bool {
        match kind {
            MappingKind::Rotation => self.rotation,
            MappingKind::Scale => self.scale,
        }
    }

    /// These flags with `kind` set to `on`.
    pub fn with(mut self, kind: MappingKind, on: bool) -> Self {
        match kind {
            MappingKind::Rotation => self.rotation = on,
            MappingKind::Scale => self.scale = on,
        }
        self
    }

    /// These flags with `kind` flipped.
    pub fn toggled(self, kind: MappingKind) -> Self {
        self.with(kind, !self.has(kind))
    }

    /// The set kinds, rotation first.
    pub fn kinds(self) -> impl Iterator<Item = MappingKind> {
        MappingKind::ALL
            .into_iter()
            .filter(move |&kind| self.has(kind))
    }

    /// The names of the set kinds, as written in run logs.
    pub fn names(self) -> Vec<&'static str> {
        self.kinds().map(MappingKind::name).collect()
    }
}

/// Why a graph could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GraphError {
    /// An edge names an object outside `0..num_objects`.
    #[error("edge {0}-{1} names an object outside 0..{2}")]
    ObjectOutOfRange(usize, usize, usize),
    /// An edge joins an object to itself.
    #[error("edge {0}-{0} joins an object to itself")]
    SelfLoop(usize),
    /// A mapping name other than "rotation" or "scale".
    #[error("unknown mapping {0:?} (expected rotation or scale)")]
    UnknownMapping(String),
    /// An edge key of the mapping table is not of the form "i-j".
    #[error("bad edge key {0:?} (expected \"i-j\")")]
    BadEdgeKey(String),
    /// Mapping flags given for a pair that is not an edge of the graph.
    #[error("mappings given for {0}-{1}, which is not an edge")]
    MappingsOnMissingEdge(usize, usize),
}

/// A graph hypothesis: which object pairs the reward looks at, and which mappings each carries.
#[derive(Debug, Clone)]
pub struct Graph {
    num_objects: usize,
    edges: BTreeSet<Edge>,
    /// Non-empty flags of current edges and, remembered, of removed ones.
    flags: BTreeMap<Edge, Mappings>,
}

impl Graph {
    /// A graph over `num_objects` objects with no edges.
    pub fn empty(num_objects: usize) -> Self {
        Graph {
            num_objects,
            edges: BTreeSet::new(),
            flags: BTreeMap::new(),
        }
    }

    /// The fully connected graph without mappings (the initial hypothesis).
    pub fn full(num_objects: usize) -> Self {
        let mut graph = Graph::empty(num_objects);
        graph.edges = all_edges(num_objects).collect();
        graph
    }

    /// A graph with the given edges (either order, duplicates allowed) and no mappings.
    pub fn from_edges(
        num_objects: usize,
        edges: impl IntoIterator<Item = (usize, usize)>,
    ) -> Result<Self, GraphError> {
        let mut graph = Graph::empty(num_objects);
        for (a, b) in edges {
            graph.edges.insert(checked_edge(num_objects, a, b)?);
        }
        Ok(graph)
    }

    /// Number of objects the graph is over.
    pub fn num_objects(&self) -> usize {
        self.num_objects
    }

    /// Number of current edges.
    pub fn num_edges(&self) -> usize {
        self.edges.len()
    }

    /// Whether there is no edge.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// Whether every pair of objects is joined.
    pub fn is_full(&self) -> bool {
        self.edges.len() == self.num_objects * self.num_objects.saturating_sub(1) / 2
    }

    /// Whether `{a, b}` is a current edge (either order).
    pub fn contains(&self, a: usize, b: usize) -> bool {
        a != b && self.edges.contains(&edge(a, b))
    }

    /// The current edges, sorted.
    pub fn edges(&self) -> impl ExactSizeIterator<Item = Edge> + '_ {
        self.edges.iter().copied()
    }

    /// The pairs of objects that are not joined, sorted.
    pub fn missing_edges(&self) -> impl Iterator<Item = Edge> + '_ {
        all_edges(self.num_objects).filter(|e| !self.edges.contains(e))
    }

    /// The ordered pairs the reward is the mean over: for each edge `(i, j)` in sorted order,
    /// `(i, j)` then `(j, i)`.
    pub fn ordered_pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.edges().flat_map(|(i, j)| [(i, j), (j, i)])
    }

    /// Number of ordered pairs (twice the number of edges).
    pub fn num_ordered_pairs(&self) -> usize {
        2 * self.edges.len()
    }

    /// The current edges with their flags, sorted.
    pub fn edges_with_mappings(&self) -> impl ExactSizeIterator<Item = (Edge, Mappings)> + '_ {
        self.edges.iter().map(|&e| (e, self.stored_flags(e)))
    }

    /// The flags of `{a, b}` if it is a current edge.
    pub fn mappings(&self, a: usize, b: usize) -> Option<Mappings> {
        self.contains(a, b).then(|| self.stored_flags(edge(a, b)))
    }

    /// Number of set flags over the current edges.
    pub fn mapping_count(&self) -> usize {
        self.edges_with_mappings().map(|(_, m)| m.count()).sum()
    }

    /// Adds `{a, b}`; its remembered flags, if any, come back. Returns whether it was missing.
    ///
    /// # Panics
    /// If `a == b` or either is not an object of the graph.
    pub fn add_edge(&mut self, a: usize, b: usize) -> bool {
        let e = self.expect_edge(a, b);
        self.edges.insert(e)
    }

    /// Removes `{a, b}`, remembering its flags. Returns whether it was present.
    pub fn remove_edge(&mut self, a: usize, b: usize) -> bool {
        a != b && self.edges.remove(&edge(a, b))
    }

    /// Sets the flags of the current edge `{a, b}`.
    ///
    /// # Panics
    /// If `{a, b}` is not a current edge: flags live on edges of the hypothesis.
    pub fn set_mappings(&mut self, a: usize, b: usize, mappings: Mappings) {
        assert!(self.contains(a, b), "{a}-{b} is not an edge of {self}");
        let e = edge(a, b);
        if mappings.is_empty() {
            self.flags.remove(&e);
        } else {
            self.flags.insert(e, mappings);
        }
    }

    /// Flips flag `kind` of the current edge `{a, b}`.
    ///
    /// # Panics
    /// If `{a, b}` is not a current edge.
    pub fn toggle_mapping(&mut self, a: usize, b: usize, kind: MappingKind) {
        let toggled = self.stored_flags(edge(a, b)).toggled(kind);
        self.set_mappings(a, b, toggled);
    }

    fn stored_flags(&self, e: Edge) -> Mappings {
        self.flags.get(&e).copied().unwrap_or_default()
    }

    fn expect_edge(&self, a: usize, b: usize) -> Edge {
        checked_edge(self.num_objects, a, b).unwrap_or_else(|err| panic!("{err}"))
    }
}

fn all_edges(num_objects: usize) -> impl Iterator<Item = Edge> {
    (0..num_objects).flat_map(move |i| (i + 1..num_objects).map(move |j| (i, j)))
}

fn checked_edge(num_objects: usize, a: usize, b: usize) -> Result<Edge, GraphError> {
    if a == b {
        Err(GraphError::SelfLoop(a))
    } else if a >= num_objects || b >= num_objects {
        Err(GraphError::ObjectOutOfRange(a, b, num_objects))
    } else {
        Ok(edge(a, b))
    }
}

impl PartialEq for Graph {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Graph {}

impl Ord for Graph {
    fn cmp(&self, other: &Self) -> Ordering {
        self.num_objects
            .cmp(&other.num_objects)
            .then_with(|| self.edges_with_mappings().cmp(other.edges_with_mappings()))
    }
}

impl PartialOrd for Graph {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Hash for Graph {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.num_objects.hash(state);
        for entry in self.edges_with_mappings() {
            entry.hash(state);
        }
    }
}

/// `{0-1 rot, 0-2, 1-2 rot+scale}`.
impl fmt::Display for Graph {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("{")?;
        for (n, ((i, j), mappings)) in self.edges_with_mappings().enumerate() {
            if n > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{i}-{j}")?;
            for (k, kind) in mappings.kinds().enumerate() {
                f.write_str(if k == 0 { " " } else { "+" })?;
                f.write_str(kind.short_name())?;
            }
        }
        f.write_str("}")
    }
}

/// The run-log form: `{"objects": 3, "edges": [[0,1],[1,2]], "mappings": {"0-1": ["rotation"]},
/// "remembered": {"0-2": ["scale"]}}`. `mappings` lists only current edges with flags;
/// `remembered` (omitted when empty) holds the flags of removed edges, so a graph round-trips.
#[derive(Serialize, Deserialize)]
struct GraphRecord {
    objects: usize,
    edges: Vec<[usize; 2]>,
    #[serde(default)]
    mappings: BTreeMap<String, Vec<MappingKind>>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    remembered: BTreeMap<String, Vec<MappingKind>>,
}

fn edge_key((i, j): Edge) -> String {
    format!("{i}-{j}")
}

fn parse_edge_key(num_objects: usize, key: &str) -> Result<Edge, GraphError> {
    let bad = || GraphError::BadEdgeKey(key.to_string());
    let (a, b) = key.split_once('-').ok_or_else(bad)?;
    let a = a.trim().parse().map_err(|_| bad())?;
    let b = b.trim().parse().map_err(|_| bad())?;
    checked_edge(num_objects, a, b)
}

fn kinds_to_mappings(kinds: &[MappingKind]) -> Mappings {
    kinds
        .iter()
        .fold(Mappings::NONE, |m, &kind| m.with(kind, true))
}

impl TryFrom<GraphRecord> for Graph {
    type Error = GraphError;
    fn try_from(record: GraphRecord) -> Result<Self, GraphError> {
        let mut graph =
            Graph::from_edges(record.objects, record.edges.iter().map(|e| (e[0], e[1])))?;
        for (key, kinds) in &record.mappings {
            let e = parse_edge_key(graph.num_objects, key)?;
            if !graph.edges.contains(&e) {
                return Err(GraphError::MappingsOnMissingEdge(e.0, e.1));
            }
            graph.set_mappings(e.0, e.1, kinds_to_mappings(kinds));
        }
        for (key, kinds) in &record.remembered {
            let e = parse_edge_key(graph.num_objects, key)?;
            let mappings = kinds_to_mappings(kinds);
            // A current edge's flags are in `mappings`; remembered ones only matter for absent edges.
            if !graph.edges.contains(&e) && !mappings.is_empty() {
                graph.flags.insert(e, mappings);
            }
        }
        Ok(graph)
    }
}

impl From<&Graph> for GraphRecord {
    fn from(graph: &Graph) -> Self {
        let kinds_of = |m: Mappings| m.kinds().collect::<Vec<_>>();
        let (mappings, remembered) = graph
            .flags
            .iter()
            .partition::<BTreeMap<_, _>, _>(|(e, _)| graph.edges.contains(e));
        GraphRecord {
            objects: graph.num_objects,
            edges: graph.edges().map(|(i, j)| [i, j]).collect(),
            mappings: mappings
                .into_iter()
                .map(|(&e, &m)| (edge_key(e), kinds_of(m)))
                .collect(),
            remembered: remembered
                .into_iter()
                .map(|(&e, &m)| (edge_key(e), kinds_of(m)))
                .collect(),
        }
    }
}

impl Serialize for Graph {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        GraphRecord::from(self).serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Graph {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let record = GraphRecord::deserialize(deserializer)?;
        Graph::try_from(record).map_err(de::Error::custom)
    }
}
