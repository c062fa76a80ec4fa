//! `watchmove._core.EnvConfig`: what a Python caller asks for when making an environment —
//! which task, where episodes start, whether the goal decides reward and termination — loaded
//! and checked once, then shared by the single and the vector environment, which build their
//! [`WatchMoveEnv`]s from it.

use crate::convert::{observation_bounds, rect, render_array};
use crate::task::{load, object_tuples};
use numpy::{PyArray2, PyArray3, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;
use watchmove::env::{StartLayout, WatchMoveEnv};
use watchmove::{Goal, Scenario, State, ACTIONS_PER_OBJECT};

/// A loaded task and the options of the environments made from it.
///
/// `task` is a built-in task name (`"task5"` or `"5"`), or give `task_file`. `start` is where
/// `reset` puts the objects: `"train"` (the task's train layout), `"random"` (a uniformly random
/// feasible layout from the reset seed's stream) or `"testK"` (the K-th test layout).
/// `goal_reward=True` — for the task's owner, never a learner — makes the reward 1.0 and
/// `terminated` true in states that satisfy the task's goal (evaluated in Rust; the goal itself
/// is never exposed); otherwise the reward is 0.0 and episodes never terminate. With
/// `max_episode_steps` the environment reports truncation itself; without, never.
#[pyclass(module = "watchmove._core", name = "EnvConfig", frozen)]
pub struct EnvConfig {
    /// What the learner may see.
    scenario: Scenario,
    /// The goal, only when the task's owner asked for the goal reward.
    goal: Option<Goal>,
    start: StartLayout,
    /// `None`: never report truncation (a Gymnasium `TimeLimit` wrapper does it).
    max_episode_steps: Option<usize>,
    render_width: u32,
}

#[pymethods]
impl EnvConfig {
    #[new]
    #[pyo3(signature = (task=None, *, task_file=None, start="train", goal_reward=false,
                        max_episode_steps=None, render_width=640))]
    fn new(
        py: Python<'_>,
        task: Option<&str>,
        task_file: Option<&str>,
        start: &str,
        goal_reward: bool,
        max_episode_steps: Option<usize>,
        render_width: u32,
    ) -> PyResult<EnvConfig> {
        let task = load(py, task, task_file.map(PathBuf::from))?;
        if max_episode_steps == Some(0) {
            return Err(PyValueError::new_err(
                "max_episode_steps must be at least 1",
            ));
        }
        if !(64..=4096).contains(&render_width) {
            return Err(PyValueError::new_err(format!(
                "render_width {render_width} is outside the supported 64..=4096 pixels"
            )));
        }
        let (scenario, goal) = task.into_parts();
        let start = start_layout(&scenario, start)?;
        Ok(EnvConfig {
            scenario,
            goal: goal_reward.then_some(goal),
            start,
            max_episode_steps,
            render_width,
        })
    }

    /// `(low, high)`: the observation space's bounds, two `(N, 13)` float32 arrays.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>) {
        let (low, high) = observation_bounds(&self.scenario);
        (low.to_pyarray(py), high.to_pyarray(py))
    }

    /// The task's name.
    #[getter]
    fn task_name(&self) -> &str {
        &self.scenario.name
    }

    /// The task's one-line description, if it has one.
    #[getter]
    fn description(&self) -> Option<&str> {
        self.scenario.description.as_deref()
    }

    /// The objects in index order, as `(shape, colour, size)`.
    #[getter]
    fn objects(&self) -> Vec<(&'static str, &'static str, f64)> {
        object_tuples(&self.scenario)
    }

    /// Number of objects N.
    #[getter]
    pub fn num_objects(&self) -> usize {
        self.scenario.objects.len()
    }

    /// Number of discrete actions, 11 N.
    #[getter]
    fn num_actions(&self) -> usize {
        self.num_objects() * ACTIONS_PER_OBJECT
    }

    /// The room's walls, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn walls(&self) -> (f64, f64, f64, f64) {
        rect(self.scenario.world.walls)
    }

    /// The sampling bounds feasible centres lie in, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn bounds(&self) -> (f64, f64, f64, f64) {
        rect(self.scenario.world.bounds)
    }

    /// The episode length after which `truncated` is reported, or `None` for never.
    #[getter]
    fn max_episode_steps(&self) -> Option<usize> {
        self.max_episode_steps
    }

    /// Whether the goal decides reward and termination (`goal_reward=True`).
    #[getter]
    fn goal_reward(&self) -> bool {
        self.goal.is_some()
    }

    /// Default width of rendered pictures, in pixels.
    #[getter]
    pub fn render_width(&self) -> u32 {
        self.render_width
    }
}

impl EnvConfig {
    /// What the learner may see: objects, room, layouts.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// An `(H, W, 3)` uint8 picture of `state`, `width` pixels wide (default: `render_width`).
    pub fn render<'py>(
        &self,
        py: Python<'py>,
        state: &State,
        width: Option<u32>,
        caption: Option<String>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        render_array(
            py,
            &self.scenario,
            state,
            width.unwrap_or(self.render_width),
            caption,
        )
    }

    /// A fresh environment of this configuration (not yet reset).
    pub fn build(&self) -> WatchMoveEnv {
        let env = WatchMoveEnv::new(&self.scenario)
            .with_start(self.start.clone())
            .with_max_episode_steps(self.max_episode_steps.unwrap_or(usize::MAX));
        match &self.goal {
            None => env,
            Some(goal) => {
                let (for_reward, for_termination) = (goal.clone(), goal.clone());
                env.with_reward(Box::new(
                    move |s: &State| {
                        if for_reward.holds(s) {
                            1.0
                        } else {
                            0.0
                        }
                    },
                ))
                .with_termination(Box::new(move |s: &State| for_termination.holds(s)))
            }
        }
    }
}

/// `train`, `random`, or `testK` (the K-th test layout; `test` is `test0`).
fn start_layout(scenario: &Scenario, start: &str) -> PyResult<StartLayout> {
    let tests = scenario.tests.len();
    let test_index = match start {
        "train" => return Ok(StartLayout::Fixed(scenario.train.clone())),
        "random" => return Ok(StartLayout::Random),
        "test" => Some(0),
        other => other
            .strip_prefix("test")
            .and_then(|k| k.parse::<usize>().ok()),
    };
    match test_index {
        Some(k) if k < tests => Ok(StartLayout::Fixed(scenario.tests[k].clone())),
        _ => Err(PyValueError::new_err(format!(
            "start {start:?} is not one of \"train\", \"random\", \"test0\" .. \"test{}\" \
             (task `{}` has {tests} test layout{})",
            tests.saturating_sub(1),
            scenario.name,
            if tests == 1 { "" } else { "s" }
        ))),
    }
}
