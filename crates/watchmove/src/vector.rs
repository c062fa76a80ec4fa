//! Many [`WatchMoveEnv`]s stepped as one batch, as a Gymnasium vector environment: every step
//! moves all of them on a few threads, an episode that ended restarts on the next step
//! (Gymnasium's next-step autoreset), and a reset seeds each environment.
//!
//! Each environment is stepped exactly as it would be alone, so a batch is the same, bit for
//! bit, on any number of threads, and equal to stepping the environments one by one. The
//! Python bindings' `WatchMoveVectorEnv` is this type behind NumPy arrays.

use crate::env::{InvalidAction, StepSignals, WatchMoveEnv};

/// How [`VectorEnv::reset`] seeds the environments' random streams (which
/// [`StartLayout::Random`](crate::env::StartLayout::Random) draws from).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seeds<'a> {
    /// No seed: every stream continues where it was.
    Continue,
    /// Environment `i` gets `seed + i`, as Gymnasium's `SyncVectorEnv` seeds, so that it
    /// follows a single environment reset with that seed.
    From(u64),
    /// One seed per environment, in order.
    Each(&'a [u64]),
}

/// What one batch step gives, per environment in index order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchStep {
    /// The observations after the step, `num_envs × observation_size` floats, environment
    /// after environment.
    pub observations: Vec<f32>,
    /// Each environment's reward (0 on the step that reset it).
    pub rewards: Vec<f64>,
    /// Whether each environment's termination predicate holds at its new state.
    pub terminated: Vec<bool>,
    /// Whether each environment reached its `max_episode_steps`.
    pub truncated: Vec<bool>,
}

impl BatchStep {
    /// A zeroed batch for `num_envs` environments of `observation_size` floats each.
    pub fn new(num_envs: usize, observation_size: usize) -> Self {
        BatchStep {
            observations: vec![0.0; num_envs * observation_size],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
        }
    }

    /// Gives the buffers these sizes, reallocating only if they differ (for
    /// [`VectorEnv::step_into`] on a caller's batch of any size).
    fn fit(&mut self, num_envs: usize, observation_size: usize) {
        self.observations.resize(num_envs * observation_size, 0.0);
        self.rewards.resize(num_envs, 0.0);
        self.terminated.resize(num_envs, false);
        self.truncated.resize(num_envs, false);
    }
}

/// Why a [`VectorEnv`] call was refused; nothing changed.
#[derive(Debug, thiserror::Error)]
pub enum VectorError {
    /// A vector environment of no environments.
    #[error("num_envs must be at least 1")]
    NoEnvironments,
    /// `threads` was 0.
    #[error("threads must be at least 1")]
    NoThreads,
    /// An environment whose observations differ in length from the first one's, so that the
    /// batch would not be a rectangle.
    #[error(
        "sub-environment {index} has observations of {got} floats, sub-environment 0 of \
         {expected}: a batch needs the same number of objects in each"
    )]
    MismatchedEnvironments {
        /// The environment that differs.
        index: usize,
        /// Sub-environment 0's observation size.
        expected: usize,
        /// This environment's observation size.
        got: usize,
    },
    /// The operating system refused the step threads.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    /// A step before the first reset.
    #[error("call reset() before step(): the episodes have not started")]
    NotStarted,
    /// Not one action per environment.
    #[error("{given} actions for {expected} sub-environments")]
    ActionCount {
        /// Actions given.
        given: usize,
        /// Environments in the batch.
        expected: usize,
    },
    /// An action outside its environment's action space.
    #[error("actions[{index}]: {error}")]
    InvalidAction {
        /// The environment whose action it is.
        index: usize,
        /// The action and the action space.
        error: InvalidAction,
    },
    /// Not one seed per environment.
    #[error("{given} seeds for {expected} sub-environments")]
    SeedCount {
        /// Seeds given.
        given: usize,
        /// Environments in the batch.
        expected: usize,
    },
    /// [`Seeds::From`] a seed so large that `seed + i` is not a `u64`.
    #[error("seed {seed} + {last} does not fit in 64 bits")]
    SeedOverflow {
        /// The base seed.
        seed: u64,
        /// The last environment's index.
        last: usize,
    },
}

/// `num_envs` Watch&Move environments stepped together, with Gymnasium's next-step autoreset:
/// the step after an environment's episode ended (terminated or truncated) resets it instead,
/// ignores its action, and reports reward 0 and neither flag.
///
/// A step splits the batch into one contiguous run of environments per thread; the calling
/// thread steps the first run itself while the others go to a rayon pool of `threads - 1`
/// threads owned by this value.
pub struct VectorEnv {
    envs: Vec<WatchMoveEnv>,
    /// Per environment: whether its last step ended the episode, so its next step resets it.
    done: Vec<bool>,
    /// The threads beside the calling one; `None` with one thread.
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    observation_size: usize,
    /// Every environment's number of actions (equal observations mean equal object counts).
    action_space_size: usize,
    started: bool,
}

impl VectorEnv {
    /// `num_envs` environments, environment `i` made by `make(i)` (all with the same number of
    /// objects), stepped on `threads` threads (default: one per core; never more than
    /// `num_envs`). The environments start with the first [`VectorEnv::reset`].
    pub fn new(
        num_envs: usize,
        threads: Option<usize>,
        make: impl FnMut(usize) -> WatchMoveEnv,
    ) -> Result<Self, VectorError> {
        if num_envs == 0 {
            return Err(VectorError::NoEnvironments);
        }
        let threads = match threads {
            Some(0) => return Err(VectorError::NoThreads),
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
        .min(num_envs);
        let envs: Vec<WatchMoveEnv> = (0..num_envs).map(make).collect();
        let observation_size = envs[0].observation_size();
        let action_space_size = envs[0].action_space_size();
        if let Some((index, env)) = envs
            .iter()
            .enumerate()
            .find(|(_, env)| env.observation_size() != observation_size)
        {
            return Err(VectorError::MismatchedEnvironments {
                index,
                expected: observation_size,
                got: env.observation_size(),
            });
        }
        // The calling thread is one of the `threads`: the pool has the others.
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .thread_name(|i| format!("watchmove-vector-{i}"))
                    .build()?,
            )
        } else {
            None
        };
        Ok(VectorEnv {
            done: vec![false; num_envs],
            envs,
            pool,
            threads,
            observation_size,
            action_space_size,
            started: false,
        })
    }

    /// Number of environments in the batch.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Threads that step the batch, the calling one included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Length of one environment's observation: 13 per object.
    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// Number of flat actions of each environment: 11 per object.
    pub fn action_space_size(&self) -> usize {
        self.action_space_size
    }

    /// The environments, in index order (to read their states; stepping goes through the
    /// batch, which keeps the autoreset bookkeeping).
    pub fn envs(&self) -> &[WatchMoveEnv] {
        &self.envs
    }

    /// Resets every environment and returns the observations, `num_envs ×
    /// observation_size` floats. On an error nothing changes.
    pub fn reset(&mut self, seeds: Seeds<'_>) -> Result<Vec<f32>, VectorError> {
        let mut observations = Vec::new();
        self.reset_into(seeds, &mut observations)?;
        Ok(observations)
    }

    /// [`VectorEnv::reset`], writing the observations into `out` (resized to fit).
    pub fn reset_into(&mut self, seeds: Seeds<'_>, out: &mut Vec<f32>) -> Result<(), VectorError> {
        let count = self.envs.len();
        match seeds {
            Seeds::Each(seeds) if seeds.len() != count => {
                return Err(VectorError::SeedCount {
                    given: seeds.len(),
                    expected: count,
                })
            }
            Seeds::From(seed) if seed.checked_add(count as u64 - 1).is_none() => {
                return Err(VectorError::SeedOverflow {
                    seed,
                    last: count - 1,
                })
            }
            _ => {}
        }
        out.resize(count * self.observation_size, 0.0);
        for (k, (env, out)) in self
            .envs
            .iter_mut()
            .zip(out.chunks_exact_mut(self.observation_size))
            .enumerate()
        {
            let seed = match seeds {
                Seeds::Continue => None,
                // Checked above.
                Seeds::From(seed) => Some(seed + k as u64),
                Seeds::Each(seeds) => Some(seeds[k]),
            };
            env.reset_into(seed, out);
        }
        self.done.fill(false);
        self.started = true;
        Ok(())
    }

    /// Steps every environment with its flat action (`object * 11 + move`, one per
    /// environment); an environment whose previous step ended its episode is reset instead
    /// (next-step autoreset). Any wrong action is refused before anything moves.
    pub fn step(&mut self, actions: &[usize]) -> Result<BatchStep, VectorError> {
        let mut batch = BatchStep::new(self.envs.len(), self.observation_size);
        self.step_into(actions, &mut batch)?;
        Ok(batch)
    }

    /// [`VectorEnv::step`], writing into `batch` (resized to fit, so that a loop reuses one).
    pub fn step_into(
        &mut self,
        actions: &[usize],
        batch: &mut BatchStep,
    ) -> Result<(), VectorError> {
        if !self.started {
            return Err(VectorError::NotStarted);
        }
        let count = self.envs.len();
        if actions.len() != count {
            return Err(VectorError::ActionCount {
                given: actions.len(),
                expected: count,
            });
        }
        // Every environment has the same objects count (their observations are alike), so one
        // action space: the check need not touch the environments.
        let size = self.action_space_size;
        if let Some((index, &action)) = actions.iter().enumerate().find(|(_, &a)| a >= size) {
            return Err(VectorError::InvalidAction {
                index,
                error: InvalidAction { action, size },
            });
        }
        batch.fit(count, self.observation_size);

        // One contiguous run of environments per thread: a step costs microseconds, so finer
        // splitting would cost more in scheduling than it gains in balance.
        let run = count.div_ceil(self.threads);
        let obs_size = self.observation_size;
        let mut parts = self
            .envs
            .chunks_mut(run)
            .zip(self.done.chunks_mut(run))
            .zip(batch.observations.chunks_mut(run * obs_size))
            .zip(batch.rewards.chunks_mut(run))
            .zip(batch.terminated.chunks_mut(run))
            .zip(batch.truncated.chunks_mut(run))
            .zip(actions.chunks(run))
            .map(
                |((((((envs, done), observations), rewards), terminated), truncated), actions)| {
                    Part {
                        obs_size,
                        envs,
                        done,
                        observations,
                        rewards,
                        terminated,
                        truncated,
                        actions,
                    }
                },
            );
        match &self.pool {
            None => parts.for_each(Part::advance),
            // The calling thread steps the first run itself while the pool's threads step the
            // others: one wake-up fewer per batch than handing every run to the pool.
            Some(pool) => pool.in_place_scope(|scope| {
                let first = parts.next();
                for part in parts {
                    scope.spawn(move |_| part.advance());
                }
                if let Some(first) = first {
                    first.advance();
                }
            }),
        }
        Ok(())
    }
}

/// One thread's share of a batch step: a run of environments, their autoreset flags, and
/// their slices of the batch's actions and outputs.
struct Part<'a> {
    obs_size: usize,
    envs: &'a mut [WatchMoveEnv],
    done: &'a mut [bool],
    observations: &'a mut [f32],
    rewards: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    actions: &'a [usize],
}

impl Part<'_> {
    /// Steps (or autoresets) each environment of the run.
    fn advance(self) {
        for (k, (env, out)) in self
            .envs
            .iter_mut()
            .zip(self.observations.chunks_exact_mut(self.obs_size))
            .enumerate()
        {
            let signals = if self.done[k] {
                env.reset_into(None, out);
                StepSignals {
                    reward: 0.0,
                    terminated: false,
                    truncated: false,
                }
            } else {
                // The actions were checked before any environment moved.
                env.step_into(self.actions[k], out).unwrap_or(StepSignals {
                    reward: f64::NAN,
                    terminated: false,
                    truncated: false,
                })
            };
            self.done[k] = signals.terminated || signals.truncated;
            self.rewards[k] = signals.reward;
            self.terminated[k] = signals.terminated;
            self.truncated[k] = signals.truncated;
        }
    }
}
