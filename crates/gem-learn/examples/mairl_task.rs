//! Runs phase 1 (M-AIRL) on a built-in task and prints how training went and how R0 ranks the
//! demonstration's states.
//!
//! ```text
//! cargo run --release -p gem-learn --example mairl_task -- task5 [--steps N] [--seed S]
//!     [--demo-seed S (default: the seed)] [--batch B] [--lr LR] [--updates U] [--clip NORM] [--log-points K] [--cache NODES]
//! ```

use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Instant;

use gem_learn::mairl::{train, MairlConfig, MairlResult};
use gem_learn::seed::Seeds;
use watchmove::{Dynamics, State};

struct Args {
    task: String,
    seed: u64,
    demo_seed: Option<u64>,
    config: MairlConfig,
    log_points: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut args = std::env::args().skip(1);
    let task = args
        .next()
        .ok_or("usage: mairl_task TASK [--steps N] [--seed S] …")?;
    let mut parsed = Args {
        task,
        seed: 0,
        demo_seed: None,
        config: MairlConfig::default(),
        log_points: 8,
    };
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--steps" => parsed.config.generator_steps = value.parse().map_err(|e| bad(&e))?,
            "--seed" => parsed.seed = value.parse().map_err(|e| bad(&e))?,
            "--demo-seed" => parsed.demo_seed = Some(value.parse().map_err(|e| bad(&e))?),
            "--batch" => parsed.config.generated_batch = Some(value.parse().map_err(|e| bad(&e))?),
            "--lr" => parsed.config.adam.lr = value.parse().map_err(|e| bad(&e))?,
            "--updates" => parsed.config.updates_per_round = value.parse().map_err(|e| bad(&e))?,
            "--log-points" => parsed.log_points = value.parse().map_err(|e| bad(&e))?,
            "--clip" => parsed.config.max_grad_norm = Some(value.parse().map_err(|e| bad(&e))?),
            "--cache" => parsed.config.cache_nodes = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    parsed.config.log_every = 1;
    Ok(parsed)
}

/// Ranks with ties averaged, from 1.
fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut out = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            out[k] = rank;
        }
        i = j + 1;
    }
    out
}

/// Spearman's rank correlation (Pearson on the ranks).
fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

fn mean(values: &[f32]) -> f64 {
    values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len() as f64
}

fn summarise(
    result: &MairlResult,
    scenario: &watchmove::Scenario,
    demo: &watchmove::Demonstration,
) {
    let objects = &scenario.objects;
    let r0 = result.rewards(objects, &demo.states);
    let (first, last) = (r0[0], r0[r0.len() - 1]);
    let time: Vec<f64> = (0..r0.len()).map(|t| t as f64).collect();
    let r0_f64: Vec<f64> = r0.iter().map(|&v| f64::from(v)).collect();
    let rho = spearman(&time, &r0_f64);

    // Every state at depth 1 and 2 of the generator's tree (what it can visit near the start).
    let mut dynamics = Dynamics::new(objects, scenario.world);
    let depth1: Vec<State> = dynamics
        .successors(demo.initial(), &result.active_objects)
        .into_iter()
        .map(|(_, s)| s)
        .collect();
    let depth2: Vec<State> = depth1
        .iter()
        .flat_map(|s| dynamics.successors(s, &result.active_objects))
        .map(|(_, s)| s)
        .collect();
    let near: Vec<State> = depth1.iter().chain(&depth2).cloned().collect();
    let near_r0 = result.rewards(objects, &near);
    let near_max = near_r0.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let below_final = near_r0.iter().filter(|&&v| v < last).count();
    println!(
        "R0: initial {first:.3}  final {last:.3}  final > initial: {}",
        last > first
    );
    println!(
        "R0 of the {} depth-1..2 states: mean {:.3}  max {near_max:.3}  below final: {:.1} %",
        near.len(),
        mean(&near_r0),
        100.0 * below_final as f64 / near.len() as f64
    );
    println!(
        "Spearman(R0, time) over the {} demo states: {rho:.3}",
        r0.len()
    );
    let shown: Vec<String> = r0.iter().map(|v| format!("{v:.2}")).collect();
    println!("R0 along the demo: {}", shown.join(" "));
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(args) => args,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::FAILURE;
        }
    };
    let task = match watchmove::task::builtin(&args.task) {
        Ok(task) => task,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let scenario = &task.scenario;
    let demo =
        match watchmove::planner::demonstration(scenario, args.demo_seed.unwrap_or(args.seed)) {
            Ok(demo) => demo,
            Err(e) => {
                eprintln!("planning the demonstration: {e}");
                return ExitCode::FAILURE;
            }
        };
    let moved: Vec<String> = demo
        .moving_objects()
        .into_iter()
        .map(|i| {
            format!(
                "{i} by {:.2}",
                demo.last().poses[i].distance(&demo.initial().poses[i])
            )
        })
        .collect();
    println!(
        "{}: {} objects, active (moved from start to end) [{}], demo of {} steps, budget {} steps",
        scenario.name,
        scenario.objects.len(),
        moved.join(", "),
        demo.len(),
        args.config.generator_steps
    );
    let start = Instant::now();
    let rounds = args.config.rounds();
    let every = (rounds / args.log_points.max(1)).max(1);
    let result = train(
        &scenario.objects,
        scenario.world,
        &demo,
        &args.config,
        &Seeds::new(args.seed),
        &mut |round| {
            if round.round % every == 0 || round.round == 1 || round.round == round.rounds {
                println!(
                    "round {:5}  steps {:7}  acc expert {:.2} generated {:.2}  bce {:.3}  \
                     g expert {:+.3} generated {:+.3}  terminal {:+.3}  ({:.1} s)",
                    round.round,
                    round.steps,
                    round.expert_accuracy,
                    round.generated_accuracy,
                    round.loss,
                    round.mean_g_expert,
                    round.mean_g_generated,
                    round.terminal_value,
                    start.elapsed().as_secs_f64()
                );
            }
            ControlFlow::Continue(())
        },
    );
    let result = match result {
        Ok(result) => result,
        Err(e) => {
            eprintln!("M-AIRL failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    let p = &result.profile;
    println!(
        "wall {:.2} s: successor sets {:.2} s ({} built, {} cache hits), policy scoring {:.2} s \
         ({} sets, {} edge rows), updates {:.2} s",
        p.total.as_secs_f64(),
        p.successors.as_secs_f64(),
        p.nodes_built,
        p.cache_hits,
        p.policy_scoring.as_secs_f64(),
        p.nodes_scored,
        p.edges_scored,
        p.updates.as_secs_f64()
    );
    summarise(&result, scenario, &demo);
    ExitCode::SUCCESS
}
