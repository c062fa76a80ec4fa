//! `watchmove._core.Env`: one Watch&Move environment, stepped in Rust.

use crate::config::EnvConfig;
use crate::convert::{
    flat_action, observation_array, state_error, state_from_array, state_to_array,
};
use numpy::{PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use watchmove::env::{StateCheck, WatchMoveEnv};

/// One Watch&Move environment of `config` (the native core of `watchmove.WatchMoveEnv`).
#[pyclass(module = "watchmove._core", name = "Env")]
pub struct Env {
    config: Py<EnvConfig>,
    env: WatchMoveEnv,
    was_reset: bool,
}

#[pymethods]
impl Env {
    #[new]
    fn new(config: Bound<'_, EnvConfig>) -> Self {
        Env {
            env: config.get().build(),
            config: config.unbind(),
            was_reset: false,
        }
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
        self.config
            .get()
            .render(py, self.env.state_ref(), width, caption)
    }

    /// The configuration this environment was made from (task, options, spaces).
    #[getter]
    fn config(&self, py: Python<'_>) -> Py<EnvConfig> {
        self.config.clone_ref(py)
    }

    /// Steps taken since the last reset.
    #[getter]
    fn elapsed_steps(&self) -> usize {
        self.env.elapsed_steps()
    }
}
