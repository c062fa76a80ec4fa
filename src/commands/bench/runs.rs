//! Whole runs: `gem run` of this very binary as a subprocess, its per-query timings read back
//! from its run directory.

use super::report::Report;
use super::timing::median;
use anyhow::{bail, Context, Result};
use gem_driver::RunDir;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use watchmove::generate::{generate, GeneratorConfig};

/// A scratch directory removed when dropped.
pub(super) struct ScratchDir(pub(super) PathBuf);

impl ScratchDir {
    /// A new empty directory under the system's temporary directory, named after this
    /// process and the clock so that concurrent benches do not share it.
    pub(super) fn new() -> Result<Self> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let path = std::env::temp_dir().join(format!("gem-bench-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        Ok(ScratchDir(path))
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What a `gem run` subprocess took.
struct RunTiming {
    wall_s: f64,
    /// `timings.total_s` of every query, in order.
    iterations_s: Vec<f64>,
}

/// Runs `gem run TASK` of this binary into a fresh runs directory and reads the per-query
/// timings back from its `queries.jsonl`.
fn timed_run(task: &str, extra: &[&str]) -> Result<RunTiming> {
    timed_run_of(&[task], task, extra)
}

/// Runs `gem run <task_args>` (a built-in task's name, or `--task-file PATH`) of the task
/// named `name` into a fresh runs directory, as [`timed_run`] does.
fn timed_run_of(task_args: &[&str], name: &str, extra: &[&str]) -> Result<RunTiming> {
    let exe = std::env::current_exe().context("cannot find the gem binary")?;
    let scratch = ScratchDir::new()?;
    let started = Instant::now();
    let output = Command::new(&exe)
        .arg("run")
        .args(task_args)
        .arg("--runs-dir")
        .arg(&scratch.0)
        .arg("--json")
        .args(extra)
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let wall_s = started.elapsed().as_secs_f64();
    if !output.status.success() {
        bail!(
            "`gem run {name}` failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    // `gem run`'s default method and seed.
    let queries = RunDir::of(&scratch.0, name, "gem", None, 0).queries();
    Ok(RunTiming {
        wall_s,
        iterations_s: iteration_times(&queries)?,
    })
}

/// `record.timings.total_s` of every line of a run's `queries.jsonl`.
fn iteration_times(path: &Path) -> Result<Vec<f64>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .map(|line| {
            let value: Value = serde_json::from_str(line)
                .with_context(|| format!("{}: not JSON", path.display()))?;
            value["record"]["timings"]["total_s"]
                .as_f64()
                .with_context(|| {
                    format!("{}: a line without record.timings.total_s", path.display())
                })
        })
        .collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

pub(super) fn bench(quick: bool, report: &mut Report) -> Result<()> {
    // Quick: a short phase 1 and a few queries (after the first rejection the fine-tune batch
    // has its ranking half, so the early queries are cheaper than the run's mean).
    let task8_extra: &[&str] = if quick {
        &["--queries", "3", "--mairl-steps", "2560"]
    } else {
        &[]
    };
    let task8 = timed_run("task8", task8_extra)?;
    let (what, target) = if quick {
        (
            "one GEM query iteration, mean over 3 queries of task 8 (quick)",
            Some(0.3),
        )
    } else {
        (
            "one GEM query iteration, mean over a whole task-8 run",
            Some(0.3),
        )
    };
    report.add("gem_iteration_s", mean(&task8.iterations_s), target, what);
    let mut sorted = task8.iterations_s.clone();
    report.add(
        "gem_iteration_median_s",
        median(&mut sorted),
        None,
        "the same, median",
    );
    report.add(
        "run_task8_s",
        task8.wall_s,
        None,
        if quick {
            "that task-8 run end to end (quick: 3 queries, short phase 1)"
        } else {
            "that task-8 run end to end, default budget"
        },
    );
    if quick {
        report.skip("run_task5_s", "--quick");
        return Ok(());
    }
    let task5 = timed_run("task5", &[])?;
    report.add(
        "run_task5_s",
        task5.wall_s,
        Some(120.0),
        "`gem run task5` end to end, default budget, phase 1 included",
    );
    report.add(
        "gem_iteration_task5_s",
        mean(&task5.iterations_s),
        None,
        "one GEM query iteration, mean over that task-5 run",
    );
    Ok(())
}

/// Seed of the generated tasks the scaling figures are measured on.
const SCALING_SEED: u64 = 7;
/// Queries of each scaling run (past the cheap first ones, short of a whole budget).
const SCALING_QUERIES: usize = 40;

/// How the cost grows with the task: the mean GEM iteration on a generated task of 3 to 8
/// objects (3 to 28 pairs), and phase 1 on a demonstration of about 100 steps.
pub(super) fn bench_scaling(quick: bool, report: &mut Report) -> Result<()> {
    let scratch = ScratchDir::new()?;
    let queries = if quick { 6 } else { SCALING_QUERIES };
    for objects in 3..=8 {
        let config = GeneratorConfig {
            objects: (objects, objects),
            ..GeneratorConfig::default()
        };
        let task = generate(SCALING_SEED, 0, &config)
            .with_context(|| format!("a generated task of {objects} objects"))?;
        let path = scratch.0.join(format!("{}.toml", task.name()));
        std::fs::write(&path, task.to_toml())
            .with_context(|| format!("cannot write {}", path.display()))?;
        let file = path.to_string_lossy().into_owned();
        let run = timed_run_of(
            &["--task-file", &file],
            task.name(),
            &[
                "--queries",
                &queries.to_string(),
                // Phase 1's quality barely moves an iteration's cost; its time is below.
                "--mairl-steps",
                "20000",
                "--eval-layouts",
                "0",
            ],
        )?;
        let (key, target): (&'static str, Option<f64>) = match objects {
            3 => ("gem_iteration_3obj_s", None),
            4 => ("gem_iteration_4obj_s", None),
            5 => ("gem_iteration_5obj_s", None),
            6 => ("gem_iteration_6obj_s", Some(0.6)),
            7 => ("gem_iteration_7obj_s", None),
            _ => ("gem_iteration_8obj_s", None),
        };
        let what = match objects {
            3 => "one GEM iteration, generated task of 3 objects (3 pairs), mean of a short run",
            4 => "the same, 4 objects (6 pairs)",
            5 => "the same, 5 objects (10 pairs)",
            6 => "the same, 6 objects (15 pairs)",
            7 => "the same, 7 objects (21 pairs)",
            _ => "the same, 8 objects (28 pairs)",
        };
        report.add(key, mean(&run.iterations_s), target, what);
    }
    if quick {
        report.skip("mairl_phase_100steps_s", "--quick");
        return Ok(());
    }
    let (scenario, steps) = task_with_demo_near(100)?;
    let demo = scenario
        .demonstration(0)
        .context("the demonstration of the phase-1 task")?;
    let started = Instant::now();
    gem_learn::mairl::train(
        &scenario.objects,
        scenario.world,
        &demo,
        &gem_learn::mairl::MairlConfig::default(),
        &gem_learn::seed::Seeds::new(0),
        &mut |_| std::ops::ControlFlow::Continue(()),
    )
    .context("M-AIRL")?;
    let seconds = started.elapsed().as_secs_f64();
    report.add(
        "mairl_phase_100steps_s",
        seconds,
        None,
        match steps {
            90..=110 => "the M-AIRL phase (500 000 steps) on a generated task's ~100-step demo",
            _ => "the M-AIRL phase (500 000 steps) on the generated demo nearest 100 steps",
        },
    );
    Ok(())
}

/// The first generated task (seed [`SCALING_SEED`], 4 objects) whose demonstration is within
/// 10 steps of `steps` (or the nearest of the first 40), and its length.
fn task_with_demo_near(steps: usize) -> Result<(watchmove::Scenario, usize)> {
    let config = GeneratorConfig {
        objects: (4, 4),
        ..GeneratorConfig::default()
    };
    let mut nearest: Option<(usize, watchmove::Scenario)> = None;
    for index in 0..40 {
        let Ok(task) = generate(SCALING_SEED, index, &config) else {
            continue;
        };
        let scenario = task.scenario;
        let Ok(demo) = scenario.demonstration(0) else {
            continue;
        };
        let length = demo.len();
        if length.abs_diff(steps) <= 10 {
            return Ok((scenario, length));
        }
        if nearest
            .as_ref()
            .is_none_or(|(best, _)| length.abs_diff(steps) < best.abs_diff(steps))
        {
            nearest = Some((length, scenario));
        }
    }
    nearest
        .map(|(length, scenario)| (scenario, length))
        .context("no generated task could be demonstrated")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iteration_times_read_every_query_line() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("queries.jsonl");
        std::fs::write(
            &path,
            "{\"record\":{\"timings\":{\"total_s\":0.25}}}\n{\"record\":{\"timings\":{\"total_s\":0.5}}}\n",
        )
        .expect("write");
        assert_eq!(iteration_times(&path).expect("times"), vec![0.25, 0.5]);
        std::fs::write(&path, "{\"record\":{}}\n").expect("write");
        assert!(iteration_times(&path).is_err());
    }
}
