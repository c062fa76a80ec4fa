//! `watchmove._core.SimulatedOracle`: the simulated oracle of `gem run`, as a Python callable
//! that answers a query True, False or None.

use crate::query::Query;
use crate::task::Goal;
use gem_learn::oracle::{Answer, OracleSpec, SimulatedOracle as Simulated};
use gem_learn::seed::Seeds;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The experimenter's simulated oracle for a task's goal: `oracle(query)` is `True` (accept),
/// `False` (reject) or `None` (skip), exactly as `gem run --oracle SPEC --seed SEED` answers
/// the same query.
#[pyclass(module = "watchmove._core", name = "SimulatedOracle", frozen)]
pub struct SimulatedOracle(Simulated);

#[pymethods]
impl SimulatedOracle {
    /// `spec` is `gem run --oracle`'s: `"exact"` (the strict goal, never wrong), `"lenient"`,
    /// `"mistakes:P"`, `"skips:P"`, `"boundary[:β]"`, `"myopic:K"` or several joined by
    /// commas; a noisy one draws from `seed`'s streams, by the query's index.
    #[new]
    #[pyo3(signature = (goal, spec="exact", seed=0))]
    fn new(goal: &Bound<'_, Goal>, spec: &str, seed: u64) -> PyResult<Self> {
        let spec = parse_spec(spec)?;
        Ok(SimulatedOracle(Simulated::with_spec(
            goal.get().goal.clone(),
            spec,
            Seeds::new(seed),
        )))
    }

    /// The answer to `query`.
    fn __call__(&self, query: &Bound<'_, Query>) -> Option<bool> {
        let query = query.get();
        verdict(self.0.answer_state(query.index(), query.state_ref()))
    }

    /// The spec, in its canonical form (`"boundary:4,mistakes:0.05"`).
    #[getter]
    fn spec(&self) -> String {
        self.0.spec().to_string()
    }

    fn __repr__(&self) -> String {
        format!("SimulatedOracle(spec={:?})", self.spec())
    }
}

/// An oracle spec from its text, or a `ValueError` listing the forms.
pub fn parse_spec(text: &str) -> PyResult<OracleSpec> {
    text.parse().map_err(PyValueError::new_err)
}

/// An answer as Python sees it: True (accept), False (reject), None (skip).
pub fn verdict(answer: Answer) -> Option<bool> {
    match answer {
        Answer::Accept => Some(true),
        Answer::Reject => Some(false),
        Answer::Skip => None,
    }
}

/// The answer Python gave.
pub fn answer_of(verdict: Option<bool>) -> Answer {
    match verdict {
        Some(true) => Answer::Accept,
        Some(false) => Answer::Reject,
        None => Answer::Skip,
    }
}
