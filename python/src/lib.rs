//! `watchmove._core`: the one native module of the wheel, shared by its two Python packages.
//!
//! The environment half, a thin layer over the public API of the `watchmove` crate:
//! [`config::EnvConfig`] is a loaded task with its options, [`env::Env`] one environment of it,
//! [`vector::VectorEnv`] many of them stepped on Rust threads. The Gymnasium classes a user
//! meets (`watchmove.WatchMoveEnv`, `watchmove.WatchMoveVectorEnv`) are Python classes around
//! these, so that they inherit Gymnasium's own base classes; everything per step happens here.
//!
//! The learner half, over the run driver (`gem-driver`) that `gem run` uses: [`task::Task`]
//! (a task split into its public [`task::Scenario`] and an opaque [`task::Goal`]),
//! [`learner::Learner`] (one run, a query at a time), [`query::Query`] and [`query::Graph`]
//! (what it shows), [`oracle::SimulatedOracle`]. The `gem` Python package is its public face.
//!
//! The task's goal never crosses into Python: with `goal_reward=True` the reward and the
//! termination are evaluated in Rust, a `Goal` only judges states, and no method returns a
//! goal's relations.

mod config;
mod convert;
mod env;
mod learner;
mod oracle;
mod query;
mod task;
mod vector;

use pyo3::prelude::*;

/// The native core of `watchmove` and `gem`; use those packages rather than this module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TaskError", py.get_type::<task::TaskError>())?;
    m.add_class::<config::EnvConfig>()?;
    m.add_class::<env::Env>()?;
    m.add_class::<vector::VectorEnv>()?;
    m.add_function(wrap_pyfunction!(builtin_tasks, m)?)?;
    m.add_class::<task::Task>()?;
    m.add_class::<task::Scenario>()?;
    m.add_class::<task::Goal>()?;
    m.add_function(wrap_pyfunction!(task::load_task, m)?)?;
    m.add_class::<learner::Learner>()?;
    m.add_class::<query::Query>()?;
    m.add_class::<query::Graph>()?;
    m.add_class::<oracle::SimulatedOracle>()?;
    let methods: Vec<&str> = gem_driver::MethodName::ALL
        .map(gem_driver::MethodName::name)
        .to_vec();
    m.add("METHODS", methods)?;
    m.add("ACTIONS_PER_OBJECT", watchmove::ACTIONS_PER_OBJECT)?;
    m.add("OBS_PER_OBJECT", watchmove::OBS_PER_OBJECT)?;
    m.add(
        "DEFAULT_MAX_EPISODE_STEPS",
        watchmove::env::WatchMoveEnv::DEFAULT_MAX_EPISODE_STEPS,
    )?;
    m.add("MOVES", watchmove::Move::ALL.map(watchmove::Move::name))?;
    m.add("COLOURS", watchmove::Color::ALL.map(watchmove::Color::name))?;
    m.add("SHAPES", watchmove::Shape::ALL.map(watchmove::Shape::name))?;
    Ok(())
}

/// The names of the built-in tasks, in order: `["task1", ..., "task9"]`.
#[pyfunction]
fn builtin_tasks() -> Vec<&'static str> {
    watchmove::task::builtin_names().to_vec()
}
