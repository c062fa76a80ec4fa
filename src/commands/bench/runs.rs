//! Whole runs: `gem run` of this very binary as a subprocess, its per-query timings read back
//! from its run directory.

use super::timing::median;
use super::Report;
use anyhow::{bail, Context, Result};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// A scratch directory removed when dropped.
struct ScratchDir(PathBuf);

impl ScratchDir {
    fn new() -> Result<Self> {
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
    let exe = std::env::current_exe().context("cannot find the gem binary")?;
    let scratch = ScratchDir::new()?;
    let started = Instant::now();
    let output = Command::new(&exe)
        .arg("run")
        .arg(task)
        .arg("--runs-dir")
        .arg(&scratch.0)
        .arg("--json")
        .args(extra)
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let wall_s = started.elapsed().as_secs_f64();
    if !output.status.success() {
        bail!(
            "`gem run {task}` failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let queries = scratch
        .0
        .join(task)
        .join("gem")
        .join("seed0")
        .join("queries.jsonl");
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
