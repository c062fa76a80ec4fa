//! `watchmove._core`: the native half of the `watchmove` Python package.
//!
//! A thin layer over the public API of the `watchmove` crate: [`config::EnvConfig`] is a loaded
//! task with its options, [`env::Env`] one environment of it, [`vector::VectorEnv`] many of them
//! stepped on Rust threads. The Gymnasium classes a user meets
//! (`watchmove.WatchMoveEnv`, `watchmove.WatchMoveVectorEnv`) are Python classes around these, so
//! that they inherit Gymnasium's own base classes; everything per step happens here.
//!
//! The task's goal never crosses into Python: with `goal_reward=True` the reward and the
//! termination are evaluated in Rust, and no method returns a goal's relations.

mod config;
mod convert;
mod env;
mod vector;

use pyo3::prelude::*;

/// Watch&Move's native core; use the `watchmove` package rather than this module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TaskError", py.get_type::<config::TaskError>())?;
    m.add_class::<config::EnvConfig>()?;
    m.add_class::<env::Env>()?;
    m.add_class::<vector::VectorEnv>()?;
    m.add_function(wrap_pyfunction!(builtin_tasks, m)?)?;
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
