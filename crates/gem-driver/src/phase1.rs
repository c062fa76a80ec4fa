//! Phase 1 with a cache: M-AIRL's R0 is trained once per task × seed (and configuration) and
//! stored in the run directory tree, `RUNS/<task>/mairl/seed<S>/`, where every later run and
//! method of that task and seed finds it.

use crate::files::{read_text, write_atomic};
use anyhow::{Context, Result};
use gem_learn::mairl::{self, MairlConfig, RoundStats};
use gem_learn::nn::EdgeMlp;
use gem_learn::seed::Seeds;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use watchmove::{Demonstration, Scenario};

/// What `mairl.json` records beside the checkpoint.
#[derive(Debug, Serialize, Deserialize)]
pub struct Phase1Record {
    /// The task it was trained for.
    pub task: String,
    /// The run seed.
    pub seed: u64,
    /// The full configuration (a cached R0 is reused only for the same one).
    pub config: MairlConfig,
    /// Generator steps actually done.
    pub steps: usize,
    /// Wall time of the training, seconds.
    pub wall_s: f64,
    /// The training log.
    pub log: Vec<RoundStats>,
}

/// The cache directory of a task × seed.
pub fn cache_dir(runs_dir: &Path, task: &str, seed: u64) -> PathBuf {
    runs_dir
        .join(task)
        .join("mairl")
        .join(format!("seed{seed}"))
}

/// R0 for this task and seed: loaded from the cache when it holds one trained with the same
/// configuration, else trained (with a progress bar unless `quiet`) and stored.
pub fn reward(
    runs_dir: &Path,
    scenario: &Scenario,
    demo: &Demonstration,
    seed: u64,
    config: &MairlConfig,
    quiet: bool,
) -> Result<EdgeMlp<f32>> {
    let dir = cache_dir(runs_dir, &scenario.name, seed);
    let (record_path, weights_path) = (dir.join("mairl.json"), dir.join("r0.safetensors"));
    if let Some(net) = load_cached(&record_path, &weights_path, config)? {
        return Ok(net);
    }
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(config.rounds() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "M-AIRL {bar:30} {pos}/{len} rounds {elapsed_precise} (eta {eta}) {msg}",
        )
        .expect("static template"),
    );
    let mut progress = |stats: &RoundStats| {
        bar.set_position(stats.round as u64 + 1);
        bar.set_message(format!(
            "D acc expert {:.2} generated {:.2}",
            stats.expert_accuracy, stats.generated_accuracy
        ));
        ControlFlow::Continue(())
    };
    let result = mairl::train(
        &scenario.objects,
        scenario.world,
        demo,
        config,
        &Seeds::new(seed),
        &mut progress,
    )
    .context("M-AIRL failed")?;
    bar.finish_and_clear();
    let record = Phase1Record {
        task: scenario.name.clone(),
        seed,
        config: *config,
        steps: result.steps,
        wall_s: result.profile.total.as_secs_f64(),
        log: result.log.clone(),
    };
    // Weights first, record last: a record only ever sits beside complete weights.
    write_atomic(&weights_path, &result.reward.to_safetensors()?)?;
    write_atomic(
        &record_path,
        serde_json::to_string_pretty(&record)?.as_bytes(),
    )?;
    Ok(result.reward)
}

fn load_cached(
    record_path: &Path,
    weights_path: &Path,
    config: &MairlConfig,
) -> Result<Option<EdgeMlp<f32>>> {
    if !record_path.exists() {
        return Ok(None);
    }
    let record: Phase1Record = serde_json::from_str(&read_text(record_path)?)
        .with_context(|| format!("{} is not an M-AIRL record", record_path.display()))?;
    if record.config != *config {
        return Ok(None);
    }
    let bytes = std::fs::read(weights_path)
        .with_context(|| format!("cannot read {}", weights_path.display()))?;
    let net = EdgeMlp::from_safetensors(&bytes)
        .with_context(|| format!("{} is not a reward network", weights_path.display()))?;
    Ok(Some(net))
}
