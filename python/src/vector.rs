//! `watchmove._core.VectorEnv`: the `watchmove` crate's [`watchmove::vector::VectorEnv`] (the
//! batch on Rust threads, next-step autoreset, seeding) behind NumPy arrays, the GIL released
//! while a batch steps.

use crate::config::EnvConfig;
use crate::convert::{flat_action, state_to_array};
use numpy::ndarray::Array3;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::{PyOverflowError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyInt;
use watchmove::vector::{self, Seeds, VectorError};
use watchmove::OBS_PER_OBJECT;

/// `num_envs` Watch&Move environments of `config` (the native core of
/// `watchmove.WatchMoveVectorEnv`). `threads` Rust threads step them (default: one per core);
/// each batch step releases the GIL.
#[pyclass(module = "watchmove._core", name = "VectorEnv")]
pub struct VectorEnv {
    config: Py<EnvConfig>,
    envs: vector::VectorEnv,
}

#[pymethods]
impl VectorEnv {
    #[new]
    #[pyo3(signature = (config, num_envs, threads=None))]
    fn new(
        config: Bound<'_, EnvConfig>,
        num_envs: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let envs =
            vector::VectorEnv::new(num_envs, threads, |_| config.get().build()).map_err(error)?;
        Ok(VectorEnv {
            config: config.unbind(),
            envs,
        })
    }

    /// Resets every sub-environment and returns the `(num_envs, N, 13)` float32 observations.
    /// `seeds`, an int `s` (sub-environment `i` gets `s + i`) or one per sub-environment,
    /// re-seed their random streams; without, the streams continue.
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let each: Vec<u64>;
        let seeds = match seeds {
            None => Seeds::Continue,
            Some(seed) if seed.is_instance_of::<PyInt>() => Seeds::From(seed.extract()?),
            Some(seeds) => {
                each = seeds.extract()?;
                Seeds::Each(&each)
            }
        };
        let observations = self.envs.reset(seeds).map_err(error)?;
        self.observations(py, observations)
    }

    /// Steps every sub-environment with its action (`actions`: int64, one per
    /// sub-environment) and returns `(observations, rewards, terminations, truncations)`. A
    /// sub-environment whose previous step ended its episode is reset instead, its action
    /// ignored, and reports reward 0 and neither flag (next-step autoreset). Any action out of
    /// range raises `ValueError` before anything moves.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<(
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let given = actions.as_array();
        // A negative action becomes one out of range, which the batch refuses; its error is
        // then told with the action as given.
        let actions: Vec<usize> = given
            .iter()
            .map(|&a| usize::try_from(a).unwrap_or(usize::MAX))
            .collect();
        let envs = &mut self.envs;
        let batch = py.detach(|| envs.step(&actions)).map_err(|e| match e {
            VectorError::InvalidAction { index, .. } => {
                let objects = self.config.get().num_objects();
                match flat_action(given[index], objects) {
                    Err(reason) => {
                        PyValueError::new_err(format!("actions[{index}]: {}", reason.value(py)))
                    }
                    Ok(_) => error(e),
                }
            }
            e => error(e),
        })?;
        Ok((
            self.observations(py, batch.observations)?,
            PyArray1::from_vec(py, batch.rewards),
            PyArray1::from_vec(py, batch.terminated),
            PyArray1::from_vec(py, batch.truncated),
        ))
    }

    /// The current states, a `(num_envs, N, 3)` float64 array of `[x, y, angle]`.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let objects = self.config.get().num_objects();
        let envs = self.envs.envs();
        let mut flat = Vec::with_capacity(envs.len() * objects * 3);
        for env in envs {
            flat.extend(
                env.state_ref()
                    .poses
                    .iter()
                    .flat_map(|p| [p.x, p.y, p.angle]),
            );
        }
        let array = Array3::from_shape_vec((envs.len(), objects, 3), flat)
            .map_err(|e| PyRuntimeError::new_err(format!("states: {e}")))?;
        Ok(numpy::PyArray3::from_owned_array(py, array))
    }

    /// The current state of sub-environment `index`, `(N, 3)`.
    fn get_state_of<'py>(
        &self,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(state_to_array(py, self.env(index)?.state_ref()))
    }

    /// An `(H, W, 3)` uint8 picture of sub-environment `index`.
    #[pyo3(signature = (index, width=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        width: Option<u32>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let state = self.env(index)?.state_ref();
        self.config.get().render(py, state, width, None)
    }

    /// The configuration the sub-environments were made from (task, options, spaces).
    #[getter]
    fn config(&self, py: Python<'_>) -> Py<EnvConfig> {
        self.config.clone_ref(py)
    }

    /// Number of sub-environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.num_envs()
    }

    /// Rust threads that step the batch.
    #[getter]
    fn threads(&self) -> usize {
        self.envs.threads()
    }
}

impl VectorEnv {
    fn env(&self, index: usize) -> PyResult<&watchmove::env::WatchMoveEnv> {
        let envs = self.envs.envs();
        envs.get(index).ok_or_else(|| {
            PyValueError::new_err(format!(
                "sub-environment {index} does not exist: there are {}",
                envs.len()
            ))
        })
    }

    /// The batch's observations as a `(num_envs, N, 13)` array, without copying them.
    fn observations<'py>(
        &self,
        py: Python<'py>,
        flat: Vec<f32>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let shape = (
            self.envs.num_envs(),
            self.config.get().num_objects(),
            OBS_PER_OBJECT,
        );
        let array = Array3::from_shape_vec(shape, flat)
            .map_err(|e| PyRuntimeError::new_err(format!("observations: {e}")))?;
        Ok(PyArray3::from_owned_array(py, array))
    }
}

/// A refused batch call as the Python exception it raises: a call out of order or a failed
/// thread pool `RuntimeError`, a seed past 64 bits `OverflowError` (as for one sub-environment),
/// bad arguments `ValueError`.
fn error(error: VectorError) -> PyErr {
    let message = error.to_string();
    match error {
        VectorError::NotStarted | VectorError::ThreadPool(_) => PyRuntimeError::new_err(message),
        VectorError::SeedOverflow { .. } => PyOverflowError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}
