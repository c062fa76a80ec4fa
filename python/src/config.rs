//! What a Python caller asks for when making an environment — which task, where episodes
//! start, whether the goal decides reward and termination — resolved into a
//! [`WatchMoveEnv`] builder. Shared by the single and the vector environment.

use pyo3::create_exception;
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use std::ffi::CString;
use std::path::Path;
use watchmove::env::{StartLayout, WatchMoveEnv};
use watchmove::task::{load_builtin, Loaded};
use watchmove::{Goal, Scenario, State, Task};

create_exception!(
    _core,
    TaskError,
    PyValueError,
    "A task could not be loaded (unknown built-in name, unreadable or malformed task file); the \
     message is the loader's, naming the file and the key."
);

/// A resolved environment configuration: everything needed to build identical environments.
pub struct EnvConfig {
    /// What the learner may see.
    pub scenario: Scenario,
    /// The goal, only when the task's owner asked for the goal reward.
    goal: Option<Goal>,
    start: StartLayout,
    /// `None`: never report truncation (a Gymnasium `TimeLimit` wrapper does it).
    max_episode_steps: Option<usize>,
    /// Default width of `render()` pictures, in pixels.
    pub render_width: u32,
}

impl EnvConfig {
    /// Loads the task and checks the options; warnings of the loader become Python warnings.
    pub fn new(
        py: Python<'_>,
        task: Option<&str>,
        task_file: Option<&str>,
        start: &str,
        goal_reward: bool,
        max_episode_steps: Option<usize>,
        render_width: u32,
    ) -> PyResult<EnvConfig> {
        let loaded = match (task, task_file) {
            (Some(name), None) => load_builtin(name),
            (None, Some(path)) => Task::load(Path::new(path)),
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
        }
        .map_err(|e| TaskError::new_err(e.to_string()))?;
        let Loaded { task, warnings } = loaded;
        for warning in warnings {
            let message = CString::new(warning).unwrap_or_default();
            PyErr::warn(py, &py.get_type::<PyUserWarning>(), &message, 1)?;
        }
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

    /// Whether the goal decides reward and termination.
    pub fn goal_reward(&self) -> bool {
        self.goal.is_some()
    }

    /// The episode length, if the environment truncates by itself.
    pub fn max_episode_steps(&self) -> Option<usize> {
        self.max_episode_steps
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
