//! `watchmove._core.Task`, `Scenario` and `Goal`: a loaded task split as the learner must see
//! it — the public [`Scenario`] (objects, room, layouts, demonstration) and an opaque [`Goal`]
//! handle that only the experimenter's side uses (a simulated oracle, the scoring of a run).
//! No method of either returns a goal's relations.

use crate::convert::{rect, state_from_array, state_to_array, states_to_array};
use numpy::{PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::create_exception;
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use std::ffi::CString;
use std::path::PathBuf;
use watchmove::task::{load_builtin, Loaded};
use watchmove::{State, Task as LoadedTask};

create_exception!(
    _core,
    TaskError,
    PyValueError,
    "A task could not be loaded (unknown built-in name, unreadable or malformed task file); the \
     message is the loader's, naming the file and the key."
);

/// The task named, or in the file given (exactly one of the two), its loader's warnings shown
/// as Python `UserWarning`s.
pub fn load(
    py: Python<'_>,
    task: Option<&str>,
    task_file: Option<PathBuf>,
) -> PyResult<LoadedTask> {
    let loaded = match (task, task_file) {
        (Some(name), None) => load_builtin(name),
        (None, Some(path)) => LoadedTask::load(&path),
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "give either a built-in task name or task_file, not both",
            ))
        }
        (None, None) => {
            return Err(PyValueError::new_err(
                "no task: give a built-in task name (e.g. \"task5\") or task_file=PATH",
            ))
        }
    };
    let Loaded { task, warnings } = loaded.map_err(|e| TaskError::new_err(e.to_string()))?;
    for warning in warnings {
        let message = CString::new(warning).unwrap_or_default();
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &message, 1)?;
    }
    Ok(task)
}

/// A loaded task: its public `scenario` and its opaque `goal`.
///
/// Hand a learner the task (the run driver keeps the goal on the experimenter's side, for the
/// evaluation after every query) or `task.scenario`; only an experimenter touches `task.goal`,
/// to build a simulated oracle or to check a state.
#[pyclass(module = "watchmove._core", name = "Task", frozen)]
pub struct Task {
    scenario: Py<Scenario>,
    goal: Py<Goal>,
}

#[pymethods]
impl Task {
    /// The public part: objects, room, layouts, demonstration.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> Py<Scenario> {
        self.scenario.clone_ref(py)
    }

    /// The goal, as an opaque handle (the experimenter's side only).
    #[getter]
    fn goal(&self, py: Python<'_>) -> Py<Goal> {
        self.goal.clone_ref(py)
    }

    /// The task's name.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.get().0.name
    }

    fn __repr__(&self) -> String {
        format!("<watchmove.Task {}>", self.name())
    }
}

impl Task {
    /// The whole task again, for the run driver.
    pub fn to_task(&self) -> LoadedTask {
        LoadedTask::new(self.scenario.get().0.clone(), self.goal.get().goal.clone())
    }

    /// The public part.
    pub fn scenario_ref(&self) -> &watchmove::Scenario {
        &self.scenario.get().0
    }
}

/// Loads a built-in task (`"task5"` or `"5"`) or a task file (`task_file=PATH`).
#[pyfunction]
#[pyo3(signature = (task=None, *, task_file=None))]
pub fn load_task(py: Python<'_>, task: Option<&str>, task_file: Option<PathBuf>) -> PyResult<Task> {
    let (scenario, goal) = load(py, task, task_file)?.into_parts();
    let goal = Goal {
        goal,
        task: scenario.name.clone(),
        objects: scenario.objects.len(),
    };
    Ok(Task {
        scenario: Py::new(py, Scenario(scenario))?,
        goal: Py::new(py, goal)?,
    })
}

/// What a learner may see of a task: its objects, room, layouts and demonstration.
#[pyclass(module = "watchmove._core", name = "Scenario", frozen)]
pub struct Scenario(pub watchmove::Scenario);

#[pymethods]
impl Scenario {
    /// The task's name.
    #[getter]
    fn name(&self) -> &str {
        &self.0.name
    }

    /// The task's one-line description, if it has one.
    #[getter]
    fn description(&self) -> Option<&str> {
        self.0.description.as_deref()
    }

    /// The objects in index order, as `(shape, colour, size)`.
    #[getter]
    fn objects(&self) -> Vec<(&'static str, &'static str, f64)> {
        object_tuples(&self.0)
    }

    /// Number of objects N.
    #[getter]
    fn num_objects(&self) -> usize {
        self.0.objects.len()
    }

    /// The room's walls, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn walls(&self) -> (f64, f64, f64, f64) {
        rect(self.0.world.walls)
    }

    /// The sampling bounds feasible centres lie in, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn bounds(&self) -> (f64, f64, f64, f64) {
        rect(self.0.world.bounds)
    }

    /// The train layout (where the demonstration starts), `(N, 3)`: x, y, angle per object.
    #[getter]
    fn train<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        state_to_array(py, &self.0.train)
    }

    /// The test layouts, each `(N, 3)`.
    #[getter]
    fn tests<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.0.tests.iter().map(|s| state_to_array(py, s)).collect()
    }

    /// The task's query budget, if its file sets one.
    #[getter]
    fn budget(&self) -> Option<usize> {
        self.0.budget
    }

    /// The expert demonstration's states, `(T + 1, N, 3)`: the recorded one, or the one the
    /// planner makes from the task's moves with `seed` (what a run of that seed watches).
    #[pyo3(signature = (seed=0))]
    fn demo<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let demo = py
            .detach(|| self.0.demonstration(seed))
            .map_err(|e| TaskError::new_err(format!("{}: {e}", self.0.name)))?;
        states_to_array(py, &demo.states, self.0.objects.len())
    }

    fn __repr__(&self) -> String {
        format!(
            "<watchmove.Scenario {}: {} objects, {} test layout(s)>",
            self.0.name,
            self.0.objects.len(),
            self.0.tests.len()
        )
    }
}

/// The objects of a scenario as `(shape, colour, size)` tuples.
pub fn object_tuples(scenario: &watchmove::Scenario) -> Vec<(&'static str, &'static str, f64)> {
    scenario
        .objects
        .iter()
        .map(|o| (o.shape.name(), o.color.name(), o.size))
        .collect()
}

/// A task's goal, opaque: it judges states but never shows its relations.
///
/// For the experimenter: `gem.SimulatedOracle(goal)` answers queries with it, and
/// `goal.holds(state)` is the exact oracle's verdict. A learner is never handed one.
#[pyclass(module = "watchmove._core", name = "Goal", frozen)]
pub struct Goal {
    /// The relations, never returned to Python.
    pub goal: watchmove::Goal,
    task: String,
    /// The task's number of objects, which a judged state must have.
    objects: usize,
}

#[pymethods]
impl Goal {
    /// Whether `state` (`(N, 3)` or `(N, 2)`) satisfies the goal, as the exact simulated
    /// oracle judges (the strict relations).
    fn holds(&self, state: PyReadonlyArrayDyn<'_, f64>) -> PyResult<bool> {
        Ok(self.goal.holds(&self.state(&state)?))
    }

    /// Whether `state` satisfies the goal with the lenient relations (the original evaluation
    /// code's wider directional relations).
    fn holds_lenient(&self, state: PyReadonlyArrayDyn<'_, f64>) -> PyResult<bool> {
        Ok(self.goal.holds_lenient(&self.state(&state)?))
    }

    fn __repr__(&self) -> String {
        format!("<watchmove.Goal of {} (hidden)>", self.task)
    }
}

impl Goal {
    fn state(&self, array: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<State> {
        state_from_array(array, self.objects)
    }
}
