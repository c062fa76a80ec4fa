//! `watchmove._core.Env`: one Watch&Move environment, stepped in Rust.

use crate::config::EnvConfig;
use crate::convert::{
    flat_action, observation_array, observation_bounds, render_array, state_error,
    state_from_array, state_to_array,
};
use numpy::{PyArray2, PyArray3, PyReadonlyArrayDyn, ToPyArray};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use watchmove::env::{StateCheck, WatchMoveEnv};

/// One Watch&Move environment (the native core of `watchmove.WatchMoveEnv`).
///
/// `task` is a built-in task name (`"task5"` or `"5"`), or give `task_file`. `start` is where
/// `reset` puts the objects: `"train"` (the task's train layout), `"random"` (a uniformly random
/// feasible layout from the reset seed's stream) or `"testK"` (the K-th test layout).
/// `goal_reward=True` — for the task's owner, never a learner — makes the reward 1.0 and
/// `terminated` true in states that satisfy the task's goal (evaluated here; the goal itself is
/// not exposed); otherwise the reward is 0.0 and episodes never terminate. With
/// `max_episode_steps` the environment reports truncation itself; without, never.
#[pyclass(module = "watchmove._core", name = "Env")]
pub struct Env {
    config: EnvConfig,
    env: WatchMoveEnv,
    was_reset: bool,
}

#[pymethods]
impl Env {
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
    ) -> PyResult<Self> {
        let config = EnvConfig::new(
            py,
            task,
            task_file,
            start,
            goal_reward,
            max_episode_steps,
            render_width,
        )?;
        let env = config.build();
        Ok(Env {
            config,
            env,
            was_reset: false,
        })
    }

    /// Starts an episode and returns its `(N, 13)` float32 observation. A `seed` re-seeds the
    /// random stream of `start="random"`; without one the stream continues. `state`, an
    /// `(N, 3)` array of `[x, y, angle]`, starts the episode there instead (it must be
    /// feasible). On an error nothing changes.
    #[pyo3(signature = (seed=None, state=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        state: Option<PyReadonlyArrayDyn<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let objects = self.env.objects().len();
        let observation = match state {
            Some(array) => {
                let state = state_from_array(&array, objects)?;
                let observation = self.env.reset_to(&state).map_err(state_error)?;
                if let Some(seed) = seed {
                    self.env.seed(seed);
                }
                observation_array(py, objects, |out| {
                    out.copy_from_slice(&observation);
                    Ok(())
                })?
            }
            None => observation_array(py, objects, |out| {
                self.env.reset_into(seed, out);
                Ok(())
            })?,
        };
        self.was_reset = true;
        Ok(observation)
    }

    /// Applies the flat action `object * 11 + move` and returns `(observation, reward,
    /// terminated, truncated)`. An out-of-range action raises `ValueError` and changes nothing.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, f64, bool, bool)> {
        if !self.was_reset {
            return Err(PyRuntimeError::new_err(
                "call reset() before step(): the episode has not started",
            ));
        }
        let objects = self.env.objects().len();
        let action = flat_action(action, objects)?;
        let mut signals = None;
        let observation = observation_array(py, objects, |out| {
            let stepped = self
                .env
                .step_into(action, out)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            signals = Some(stepped);
            Ok(())
        })?;
        let signals =
            signals.ok_or_else(|| PyRuntimeError::new_err("the step wrote no observation"))?;
        Ok((
            observation,
            signals.reward,
            signals.terminated,
            signals.truncated,
        ))
    }

    /// The current state: an `(N, 3)` float64 array of `[x, y, angle]` (metres, radians,
    /// unwrapped) per object.
    fn get_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        state_to_array(py, self.env.state_ref())
    }

    /// Moves the objects to `state` (`(N, 3)` or `(N, 2)`), at rest; the episode's step count
    /// is kept, so a one-step look-ahead can step and come back. `strict=True` requires a
    /// feasible state (centres in the sampling bounds and apart, no overlap); `strict=False`
    /// only finite poses with centres inside the walls — any state the environment can reach,
    /// such as objects in contact. A refused state raises `ValueError` and changes nothing.
    #[pyo3(signature = (state, strict=true))]
    fn set_state(&mut self, state: PyReadonlyArrayDyn<'_, f64>, strict: bool) -> PyResult<()> {
        let state = state_from_array(&state, self.env.objects().len())?;
        let check = if strict {
            StateCheck::Feasible
        } else {
            StateCheck::InsideWalls
        };
        self.env.set_state(&state, check).map_err(state_error)
    }

    /// An `(H, W, 3)` uint8 picture of the current state, drawn as `gem show` draws, `width`
    /// pixels wide (default: the environment's `render_width`), with an optional caption line.
    #[pyo3(signature = (width=None, caption=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: Option<u32>,
        caption: Option<String>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        render_array(
            py,
            &self.config.scenario,
            self.env.state_ref(),
            width.unwrap_or(self.config.render_width),
            caption,
        )
    }

    /// `(low, high)`: the observation space's bounds, two `(N, 13)` float32 arrays.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>) {
        let (low, high) = observation_bounds(&self.env);
        (low.to_pyarray(py), high.to_pyarray(py))
    }

    /// The task's name.
    #[getter]
    fn task_name(&self) -> &str {
        &self.config.scenario.name
    }

    /// The task's one-line description, if it has one.
    #[getter]
    fn description(&self) -> Option<&str> {
        self.config.scenario.description.as_deref()
    }

    /// The objects in index order, as `(shape, colour, size)`.
    #[getter]
    fn objects(&self) -> Vec<(&'static str, &'static str, f64)> {
        object_list(&self.config)
    }

    /// Number of objects N.
    #[getter]
    fn num_objects(&self) -> usize {
        self.env.objects().len()
    }

    /// Number of discrete actions, 11 N.
    #[getter]
    fn num_actions(&self) -> usize {
        self.env.action_space_size()
    }

    /// The room's walls, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn walls(&self) -> (f64, f64, f64, f64) {
        rect(self.config.scenario.world.walls)
    }

    /// The sampling bounds feasible centres lie in, `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn bounds(&self) -> (f64, f64, f64, f64) {
        rect(self.config.scenario.world.bounds)
    }

    /// Steps taken since the last reset.
    #[getter]
    fn elapsed_steps(&self) -> usize {
        self.env.elapsed_steps()
    }

    /// The episode length after which `truncated` is reported, or `None` for never.
    #[getter]
    fn max_episode_steps(&self) -> Option<usize> {
        self.config.max_episode_steps()
    }

    /// Whether the goal decides reward and termination (`goal_reward=True`).
    #[getter]
    fn goal_reward(&self) -> bool {
        self.config.goal_reward()
    }

    /// Default width of `render()` in pixels.
    #[getter]
    fn render_width(&self) -> u32 {
        self.config.render_width
    }
}

/// The objects of a configuration as `(shape, colour, size)`.
pub fn object_list(config: &EnvConfig) -> Vec<(&'static str, &'static str, f64)> {
    config
        .scenario
        .objects
        .iter()
        .map(|o| (o.shape.name(), o.color.name(), o.size))
        .collect()
}

fn rect(r: watchmove::Rect) -> (f64, f64, f64, f64) {
    (r.x_min, r.y_min, r.x_max, r.y_max)
}
