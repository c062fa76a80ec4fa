//! `gem run`: one full run through the run driver ([`Driver`]) with the simulated oracle —
//! phase 1 (M-AIRL, cached per task × seed), then the method's queries, evaluated after every
//! one, written to a run directory `RUNS/<task>/<method>/seed<S>/` that `--resume` continues
//! from its last completed query.
//!
//! `--manifest FILE --index K` runs line K of an experiment's manifest; such a run resumes what
//! is there and does nothing when the run is already complete, so a scheduler may start it
//! again after any failure.

use super::options::{EvaluationOptions, OracleOptions, RunOptions, TuningOptions};
use crate::experiment::manifest;
use crate::files::{print_json, read_text};
use anyhow::{Context, Result};
use gem_driver::{resolve, Driver, Finished, ResolvedRun, RunStatus, Start};
use gem_learn::oracle::SimulatedOracle;
use gem_learn::seed::Seeds;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Run a method on a task with the simulated oracle, evaluating after every query.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  gem run task5\n  gem run task1 --method gem-paper --seed 2 --json\n  \
                        gem run task5 --resume   # continue an interrupted run\n  \
                        gem run --manifest runs/manifest.jsonl --index $SLURM_ARRAY_TASK_ID"
)]
pub struct Args {
    /// A built-in task: `task1` … `task9`, or `1` … `9`.
    #[arg(
        value_name = "TASK",
        required_unless_present_any = ["task_file", "manifest"]
    )]
    task: Option<String>,
    /// A task file (TOML, see docs/task-format.md) instead of a built-in task.
    #[arg(long, value_name = "PATH", conflicts_with = "task")]
    task_file: Option<PathBuf>,
    #[command(flatten)]
    run: RunOptions,
    /// Continue the run in its directory from its last completed query.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    tuning: TuningOptions,
    #[command(flatten)]
    oracle: OracleOptions,
    #[command(flatten)]
    evaluation: EvaluationOptions,
    /// Run line K (from 0) of a manifest written by `gem experiment --plan`; the line says
    /// everything else. A complete run is left as it is, an interrupted one resumed.
    #[arg(
        long,
        value_name = "FILE",
        requires = "index",
        conflicts_with_all = [
            "task", "task_file", "method", "seed", "queries", "runs_dir", "resume",
            "mairl_steps", "finetune_steps", "edge_input", "oracle", "eval_layouts"
        ]
    )]
    manifest: Option<PathBuf>,
    /// The line of `--manifest` to run (e.g. `$SLURM_ARRAY_TASK_ID`).
    #[arg(long, value_name = "K", requires = "manifest")]
    index: Option<usize>,
    /// Print one JSON summary on stdout (no progress bar).
    #[arg(long)]
    json: bool,
}

/// Runs `gem run`.
pub fn run(args: Args) -> Result<()> {
    if let (Some(path), Some(index)) = (&args.manifest, args.index) {
        let spec = manifest::entry(path, index)?;
        let resolved = resolve(&spec)?;
        if resolved.status()? == RunStatus::Complete {
            return report_complete(&resolved, args.json);
        }
        return execute(resolved, Start::Resume, args.json);
    }
    let oracle = args.oracle.oracle.unwrap_or_default();
    let spec = args.run.spec(
        args.task,
        args.task_file,
        args.tuning.tuning(),
        oracle,
        args.evaluation,
    )?;
    let start = if args.resume {
        Start::Resume
    } else {
        Start::Fresh
    };
    execute(resolve(&spec)?, start, args.json)
}

/// A complete run's summary again, without redoing anything.
fn report_complete(run: &ResolvedRun, json: bool) -> Result<()> {
    let path = run.dir.summary();
    let summary: serde_json::Value = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{} is damaged", path.display()))?;
    if json {
        print_json(&summary);
    } else {
        println!("{} is already complete", run.dir.display());
    }
    Ok(())
}

/// Runs (or resumes) one resolved run to the end of its budget with the simulated oracle.
fn execute(run: ResolvedRun, start: Start, json: bool) -> Result<()> {
    let seeds = Seeds::new(run.config.seed);
    let mut oracle = SimulatedOracle::with_spec(run.goal.clone(), run.config.oracle, seeds);
    let mut driver = Driver::open(run, start, json)?;
    let bar = progress_bar(json, driver.budget(), driver.answered());
    while !driver.done() {
        let m = driver.step(&mut oracle)?;
        bar.set_position(m.queries as u64);
        bar.set_message(format!(
            "accepted {} rejected {}  graph {}  R_eval {:+.3}",
            m.accepted,
            m.queries - m.accepted,
            m.graph,
            m.r_eval
        ));
    }
    bar.finish_and_clear();
    let Finished { summary, .. } = driver.finish()?;
    if json {
        print_json(&serde_json::to_value(&summary)?);
        return Ok(());
    }
    println!(
        "{} {} seed {}: {} queries, {} accepted, graph {}",
        summary.task,
        summary.method,
        summary.seed,
        summary.queries,
        summary.accepted,
        summary.graph_text.as_deref().unwrap_or("none")
    );
    println!(
        "R_eval {:+.3} (oracle {:+.3}), success {}, lenient {}, displacement {:.2}, {:.1} s",
        summary.r_eval,
        summary.oracle_r_eval,
        summary.success,
        summary.lenient_success,
        summary.displacement,
        summary.wall_s
    );
    let executed = &summary.executed;
    println!(
        "carried out by the expert: R_eval {:+.3}, success {}, displacement {:.2}{}",
        executed.r_eval,
        executed.success,
        executed.displacement,
        executed
            .failures
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.as_ref().map(|f| format!("; test {i}: {f}")))
            .collect::<String>()
    );
    if let Some(random) = &summary.random_layouts {
        println!(
            "on {} random layouts: solved {:.0} %, R_eval {:+.3} (oracle {:+.3})",
            random.count,
            100.0 * random.success_rate,
            random.r_eval,
            random.oracle_r_eval
        );
    }
    if let Some(truth) = &summary.true_hypothesis {
        println!(
            "with the true hypothesis {}: R_eval {:+.3}, success {}",
            truth.graph_text, truth.r_eval, truth.success
        );
    }
    println!("run directory: {}", driver.run.dir.display());
    Ok(())
}

fn progress_bar(hidden: bool, budget: usize, done: usize) -> ProgressBar {
    let bar = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(budget as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "query {pos}/{len} {bar:25} {per_sec} {elapsed_precise}  {msg}",
        )
        .expect("static template"),
    );
    bar.set_position(done as u64);
    bar
}
