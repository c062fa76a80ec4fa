//! `watchmove._core.Query` and `Graph`: what the learner shows an oracle — the query state with
//! its context — and the graph hypotheses it holds, as read-only Python objects.

use crate::convert::{render_scene, state_to_array};
use gem_driver::edge_marks;
use gem_learn::graph::Graph as LearnedGraph;
use gem_learn::oracle::Query as LearnerQuery;
use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use std::collections::BTreeMap;
use watchmove::render::{Frame, Scene};
use watchmove::{ObjectSpec, State, WorldConfig};

/// A graph hypothesis: which object pairs the reward reads, and the equivalence mappings
/// (`"rotation"`, `"scale"`) each edge carries. `str(graph)` is the run logs' form,
/// `{0-1 scale, 1-2}`.
#[pyclass(module = "watchmove._core", name = "Graph", frozen)]
pub struct Graph(pub LearnedGraph);

#[pymethods]
impl Graph {
    /// The edges `(a, b)`, `a < b`, in order.
    #[getter]
    fn edges(&self) -> Vec<(usize, usize)> {
        self.0.edges().collect()
    }

    /// Every edge's mappings: `{(a, b): ("rotation", "scale")}`, an empty tuple for an edge
    /// without any.
    #[getter]
    fn mappings(&self) -> BTreeMap<(usize, usize), Vec<&'static str>> {
        self.0
            .edges_with_mappings()
            .map(|(edge, m)| (edge, m.names()))
            .collect()
    }

    /// Number of objects the graph is over.
    #[getter]
    fn num_objects(&self) -> usize {
        self.0.num_objects()
    }

    fn __len__(&self) -> usize {
        self.0.num_edges()
    }

    fn __str__(&self) -> String {
        self.0.to_string()
    }

    fn __repr__(&self) -> String {
        format!("Graph({})", self.0)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Graph>()
            .is_ok_and(|other| other.get().0 == self.0)
    }
}

/// One query of a run, waiting for its answer: the state to judge and what the learner
/// tests with it.
#[pyclass(module = "watchmove._core", name = "Query", frozen)]
pub struct Query {
    query: LearnerQuery,
    objects: Vec<ObjectSpec>,
    world: WorldConfig,
}

impl Query {
    /// The learner's query, with the scenario's objects and room to draw it.
    pub fn new(query: LearnerQuery, objects: Vec<ObjectSpec>, world: WorldConfig) -> Self {
        Query {
            query,
            objects,
            world,
        }
    }

    /// The state to judge.
    pub fn state_ref(&self) -> &State {
        &self.query.state
    }

    /// Index of the query in the run, from 0.
    pub fn index(&self) -> usize {
        self.query.iteration
    }
}

#[pymethods]
impl Query {
    /// The state to judge, `(N, 3)` float64: x, y (metres), angle (radians) per object (a new
    /// array on every access).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        state_to_array(py, &self.query.state)
    }

    /// Index of the query in the run, from 0.
    #[getter]
    fn iteration(&self) -> usize {
        self.query.iteration
    }

    /// The change the query tests, in words (`"remove 0-2"`), or `None` (random queries).
    #[getter]
    fn proposal(&self) -> Option<String> {
        self.query.proposal.clone()
    }

    /// The hypothesis the learner holds now.
    #[getter]
    fn current(&self) -> Graph {
        Graph(self.query.current.clone())
    }

    /// The hypothesis an accept would adopt.
    #[getter]
    fn proposed(&self) -> Graph {
        Graph(self.query.proposed.clone())
    }

    /// An `(H, W, 3)` uint8 picture of the query, `width` pixels wide, drawn as `gem run` draws
    /// its query pictures: the tested hypothesis's edges coloured by their mappings (black
    /// none, red rotation, blue scale, purple both), the frame amber (waiting) and the caption
    /// `query K: <proposal>`. `edges=False` leaves the edges out, as `gem serve` shows a person
    /// (so as not to hint at the learner's belief).
    #[pyo3(signature = (width=480, edges=true))]
    fn picture<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        edges: bool,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let caption = match &self.query.proposal {
            Some(proposal) => format!("query {}: {proposal}", self.query.iteration + 1),
            None => format!("query {}", self.query.iteration + 1),
        };
        let mut scene = Scene::new(&self.objects, &self.world, &self.query.state)
            .with_frame(Frame::Pending)
            .with_caption(caption);
        if edges {
            scene = scene.with_edges(edge_marks(&self.query.proposed));
        }
        render_scene(py, &scene, width)
    }

    fn __repr__(&self) -> String {
        let proposal = self.query.proposal.as_deref().unwrap_or("no proposal");
        format!(
            "<Query {} ({proposal}) of {} objects>",
            self.query.iteration,
            self.objects.len()
        )
    }
}
