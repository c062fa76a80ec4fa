//! `watchmove._core.VectorEnv`: many Watch&Move environments stepped together on Rust threads,
//! with Gymnasium's next-step autoreset, the GIL released while they step.

use crate::config::EnvConfig;
use crate::convert::{flat_action, state_to_array};
use numpy::ndarray::Array3;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use watchmove::env::{StepSignals, WatchMoveEnv};
use watchmove::OBS_PER_OBJECT;

/// One sub-environment and whether its last step ended the episode (then the next step resets
/// it instead of stepping: Gymnasium's next-step autoreset).
struct Lane {
    env: WatchMoveEnv,
    done: bool,
}

impl Lane {
    /// One sub-environment's part of a batch step.
    fn advance(&mut self, action: usize, out: &mut [f32]) -> StepSignals {
        if self.done {
            self.done = false;
            self.env.reset_into(None, out);
            return StepSignals {
                reward: 0.0,
                terminated: false,
                truncated: false,
            };
        }
        match self.env.step_into(action, out) {
            Ok(signals) => {
                self.done = signals.terminated || signals.truncated;
                signals
            }
            // Unreachable: the batch's actions are checked before any lane moves.
            Err(_) => StepSignals {
                reward: f64::NAN,
                terminated: false,
                truncated: false,
            },
        }
    }
}

/// One thread's share of a batch step: a run of sub-environments and their slices of the
/// batch's actions and outputs.
struct Part<'a> {
    obs_size: usize,
    lanes: &'a mut [Lane],
    out: &'a mut [f32],
    signals: &'a mut [StepSignals],
    actions: &'a [usize],
}

impl Part<'_> {
    fn advance(self) {
        for (((lane, out), signal), &action) in self
            .lanes
            .iter_mut()
            .zip(self.out.chunks_mut(self.obs_size))
            .zip(self.signals.iter_mut())
            .zip(self.actions)
        {
            *signal = lane.advance(action, out);
        }
    }
}

/// `num_envs` Watch&Move environments of `config` (the native core of
/// `watchmove.WatchMoveVectorEnv`). `threads` Rust threads step them (default: one per core);
/// each batch step releases the GIL.
#[pyclass(module = "watchmove._core", name = "VectorEnv")]
pub struct VectorEnv {
    config: Py<EnvConfig>,
    lanes: Vec<Lane>,
    /// The threads beside the calling one; `None` when one thread was asked for.
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    was_reset: bool,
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
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let threads = match threads {
            Some(0) => return Err(PyValueError::new_err("threads must be at least 1")),
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
        .min(num_envs);
        // The calling thread is one of the `threads`: the pool has the others.
        let pool = if threads > 1 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads - 1)
                .thread_name(|i| format!("watchmove-vector-{i}"))
                .build()
                .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?;
            Some(pool)
        } else {
            None
        };
        let lanes = (0..num_envs)
            .map(|_| Lane {
                env: config.get().build(),
                done: false,
            })
            .collect();
        Ok(VectorEnv {
            config: config.unbind(),
            lanes,
            pool,
            threads,
            was_reset: false,
        })
    }

    /// Resets every sub-environment and returns the `(num_envs, N, 13)` float32 observations.
    /// `seeds`, one per sub-environment, re-seed their random streams; without, the streams
    /// continue.
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let count = self.lanes.len();
        if let Some(seeds) = &seeds {
            if seeds.len() != count {
                return Err(PyValueError::new_err(format!(
                    "{} seeds for {count} sub-environments",
                    seeds.len()
                )));
            }
        }
        let obs_size = self.observation_size();
        let mut observations = vec![0.0f32; count * obs_size];
        for (k, (lane, out)) in self
            .lanes
            .iter_mut()
            .zip(observations.chunks_exact_mut(obs_size))
            .enumerate()
        {
            lane.env.reset_into(seeds.as_ref().map(|s| s[k]), out);
            lane.done = false;
        }
        self.was_reset = true;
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
        if !self.was_reset {
            return Err(PyRuntimeError::new_err(
                "call reset() before step(): the episodes have not started",
            ));
        }
        let count = self.lanes.len();
        let objects = self.config.get().num_objects();
        let given = actions.as_array();
        if given.len() != count {
            return Err(PyValueError::new_err(format!(
                "{} actions for {count} sub-environments",
                given.len()
            )));
        }
        let actions = given
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                flat_action(a, objects)
                    .map_err(|e| PyValueError::new_err(format!("actions[{k}]: {}", e.value(py))))
            })
            .collect::<PyResult<Vec<usize>>>()?;

        let obs_size = self.observation_size();
        let mut observations = vec![0.0f32; count * obs_size];
        let mut signals = vec![
            StepSignals {
                reward: 0.0,
                terminated: false,
                truncated: false,
            };
            count
        ];
        let pool = self.pool.as_ref();
        // One contiguous run of sub-environments per thread: a step costs microseconds, so
        // finer splitting would cost more in scheduling than it gains in balance.
        let run = count.div_ceil(self.threads);
        let parts = self
            .lanes
            .chunks_mut(run)
            .zip(observations.chunks_mut(run * obs_size))
            .zip(signals.chunks_mut(run))
            .zip(actions.chunks(run))
            .map(|(((lanes, out), signals), actions)| Part {
                obs_size,
                lanes,
                out,
                signals,
                actions,
            });
        py.detach(|| match pool {
            None => parts.for_each(Part::advance),
            // The calling thread steps the first run itself while the pool's threads step the
            // others: one wake-up fewer per batch than handing every run to the pool.
            Some(pool) => pool.in_place_scope(|scope| {
                let mut parts = parts;
                let first = parts.next();
                for part in parts {
                    scope.spawn(move |_| part.advance());
                }
                if let Some(first) = first {
                    first.advance();
                }
            }),
        });

        let rewards: Vec<f64> = signals.iter().map(|s| s.reward).collect();
        let terminated: Vec<bool> = signals.iter().map(|s| s.terminated).collect();
        let truncated: Vec<bool> = signals.iter().map(|s| s.truncated).collect();
        Ok((
            self.observations(py, observations)?,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
        ))
    }

    /// The current states, a `(num_envs, N, 3)` float64 array of `[x, y, angle]`.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let objects = self.config.get().num_objects();
        let mut flat = Vec::with_capacity(self.lanes.len() * objects * 3);
        for lane in &self.lanes {
            flat.extend(
                lane.env
                    .state_ref()
                    .poses
                    .iter()
                    .flat_map(|p| [p.x, p.y, p.angle]),
            );
        }
        let array = Array3::from_shape_vec((self.lanes.len(), objects, 3), flat)
            .map_err(|e| PyRuntimeError::new_err(format!("states: {e}")))?;
        Ok(numpy::PyArray3::from_owned_array(py, array))
    }

    /// The current state of sub-environment `index`, `(N, 3)`.
    fn get_state_of<'py>(
        &self,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(state_to_array(py, self.lane(index)?.env.state_ref()))
    }

    /// An `(H, W, 3)` uint8 picture of sub-environment `index`.
    #[pyo3(signature = (index, width=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        width: Option<u32>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let state = self.lane(index)?.env.state_ref();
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
        self.lanes.len()
    }

    /// Rust threads that step the batch.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }
}

impl VectorEnv {
    fn observation_size(&self) -> usize {
        self.config.get().num_objects() * OBS_PER_OBJECT
    }

    fn lane(&self, index: usize) -> PyResult<&Lane> {
        self.lanes.get(index).ok_or_else(|| {
            PyValueError::new_err(format!(
                "sub-environment {index} does not exist: there are {}",
                self.lanes.len()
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
            self.lanes.len(),
            self.config.get().num_objects(),
            OBS_PER_OBJECT,
        );
        let array = Array3::from_shape_vec(shape, flat)
            .map_err(|e| PyRuntimeError::new_err(format!("observations: {e}")))?;
        Ok(PyArray3::from_owned_array(py, array))
    }
}
