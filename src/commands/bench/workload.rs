//! The tasks and layouts the benchmarks measure on, all from one seed.

use anyhow::{Context, Result};
use gem_learn::seed::Seeds;
use watchmove::task::{builtin, Scenario};
use watchmove::{sampler, State};

/// Seed of every random choice the benchmark makes, so that repetitions do the same work.
pub(super) const BENCH_SEED: u64 = 0;

pub(super) fn builtin_scenario(name: &str) -> Result<Scenario> {
    Ok(builtin(name)
        .with_context(|| format!("built-in task `{name}`"))?
        .scenario)
}

/// `count` feasible uniformly random layouts of the scenario (fewer if the room is crowded).
pub(super) fn random_layouts(scenario: &Scenario, count: usize, stream: u64) -> Vec<State> {
    let feasibility = scenario.feasibility();
    let mut rng = Seeds::new(BENCH_SEED).substream("bench.layouts", stream);
    (0..count)
        .filter_map(|_| sampler::uniform(&feasibility, &scenario.train, &mut rng))
        .collect()
}
