//! The environment: an env step, the one-step look-ahead over every successor.

use super::options::Repetitions;
use super::report::Report;
use super::timing::median_per_call;
use super::workload::{builtin_scenario, BENCH_SEED};
use anyhow::{bail, Result};
use std::hint::black_box;
use watchmove::env::{StartLayout, WatchMoveEnv};
use watchmove::{Dynamics, ACTIONS_PER_OBJECT};

/// Env step (4 objects: task 7, episodes of the default 6 steps from random layouts, actions
/// striding through the action space; the resets are included) and the one-step look-ahead over
/// all 44 successors of the states those episodes visit, and of the crowded train layout, where
/// most moves push another object.
pub(super) fn bench(reps: &Repetitions, report: &mut Report) -> Result<()> {
    let scenario = builtin_scenario("task7")?;
    let objects = scenario.objects.len();
    let mut env = WatchMoveEnv::new(&scenario).with_start(StartLayout::Random);
    let actions = env.action_space_size();
    env.reset(Some(BENCH_SEED));
    let mut action = 0;
    let mut failure = None;
    let mut env_step = |env: &mut WatchMoveEnv| {
        // A fixed stride through the action space, so that every object and move is exercised.
        action = (action + 7) % actions;
        match env.step(action) {
            Ok(outcome) => {
                if outcome.truncated {
                    env.reset(None);
                }
                black_box(outcome);
            }
            Err(e) => failure = Some(e),
        }
    };
    let mut visited = Vec::new();
    for _ in 0..66 {
        env_step(&mut env);
        visited.push(env.state());
    }
    let seconds = median_per_call(reps.micro, || env_step(&mut env));
    if let Some(e) = failure {
        bail!("env step: {e}");
    }
    report.add(
        "env_step_us",
        seconds * 1e6,
        Some(10.0),
        "env step, 4 objects (task 7: 6-step episodes from random layouts, resets included)",
    );

    let mut dynamics = Dynamics::new(&scenario.objects, scenario.world);
    let all: Vec<usize> = (0..objects).collect();
    let mut next = visited.iter().cycle();
    let seconds = median_per_call(reps.micro, || {
        if let Some(state) = next.next() {
            black_box(dynamics.successors(state, &all));
        }
    });
    debug_assert_eq!(objects * ACTIONS_PER_OBJECT, 44);
    report.add(
        "lookahead44_ms",
        seconds * 1e3,
        Some(0.5),
        "one-step look-ahead, all 44 successors (4 objects x 11 actions), those layouts",
    );
    let seconds = median_per_call(reps.micro, || {
        black_box(dynamics.successors(&scenario.train, &all));
    });
    report.add(
        "lookahead44_crowded_ms",
        seconds * 1e3,
        None,
        "the same from task 7's crowded train layout (most moves push another object)",
    );
    Ok(())
}
