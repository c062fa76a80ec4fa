//! Phase 1: M-AIRL's rounds and its whole 500 000-step phase.

use super::options::Repetitions;
use super::report::Report;
use super::timing::timed;
use super::workload::{builtin_scenario, BENCH_SEED};
use anyhow::{Context, Result};
use gem_learn::mairl::{self, MairlConfig};
use gem_learn::seed::Seeds;
use std::ops::ControlFlow;

/// M-AIRL on task 5: the first rounds (256 generator steps and 4 discriminator updates each)
/// and, unless quick, the whole 500 000-step phase.
pub(super) fn bench(reps: &Repetitions, quick: bool, report: &mut Report) -> Result<()> {
    let scenario = builtin_scenario("task5")?;
    let demo = scenario
        .demonstration(BENCH_SEED)
        .context("task-5 demonstration")?;
    let train = |config: &MairlConfig| -> Result<()> {
        mairl::train(
            &scenario.objects,
            scenario.world,
            &demo,
            config,
            &Seeds::new(BENCH_SEED),
            &mut |_| ControlFlow::Continue(()),
        )
        .context("M-AIRL")?;
        Ok(())
    };
    const ROUNDS: usize = 8;
    let short = MairlConfig::with_steps(ROUNDS * MairlConfig::default().round_steps);
    let seconds = timed(reps.finetune, || train(&short))?;
    report.add(
        "mairl_round_ms",
        seconds / ROUNDS as f64 * 1e3,
        None,
        "one M-AIRL round (256 steps + 4 updates), mean of the first 8 (cold cache), task 5",
    );
    if quick {
        report.skip("mairl_phase_s", "--quick");
        return Ok(());
    }
    let full = MairlConfig::default();
    let seconds = timed(1, || train(&full))?;
    report.add(
        "mairl_phase_s",
        seconds,
        Some(60.0),
        "the M-AIRL phase, 500 000 steps, task 5",
    );
    // The first rounds fill the successor cache; later ones mostly read it, so the phase's mean
    // round is cheaper than the first rounds' and the two figures do not multiply up.
    report.add(
        "mairl_phase_round_ms",
        seconds / full.rounds() as f64 * 1e3,
        None,
        "the same phase's mean round (phase time / 1954 rounds)",
    );
    Ok(())
}
