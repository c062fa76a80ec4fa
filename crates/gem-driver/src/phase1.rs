//! Phase 1 with a cache: M-AIRL's R0 is trained once for what it depends on — the objects,
//! the room, the demonstration, the phase-1 configuration, the seed (and the program's
//! version) — and stored in the run directory tree, `RUNS/<task>/mairl/seed<S>/r0-<key>/`,
//! where every later run and method of that task and seed finds it.
//!
//! The key is a stable hash (FNV-1a, 64 bits) of those inputs written canonically, as JSON,
//! and kept beside the weights (`inputs.json`), so that a cached R0 is used only for the very
//! same inputs (a hash collision is detected, not taken): an edited task file, or another task
//! of the same name, trains its own R0 beside the other's and never reads it.
//!
//! Two processes may need the same R0 at once (the experiment runs methods side by side): the
//! training and writing happen under a lock on the cache directory, and a process that waited
//! for it finds the other's R0 and loads it.

use crate::error::bad_input;
use crate::files::{read_text, write_atomic};
use crate::learner::MethodName;
use crate::run_dir::{FileLock, RunDir, Taken};
use crate::spec::ResolvedRun;
use anyhow::{Context, Result};
use gem_learn::mairl::{self, MairlConfig, RoundStats};
use gem_learn::nn::EdgeMlp;

use gem_learn::seed::{fnv1a64, Seeds};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use watchmove::state::state_json;
use watchmove::{Action, Demonstration, ObjectSpec, Scenario, WorldConfig};

/// What `mairl.json` records beside the checkpoint.
#[derive(Debug, Serialize, Deserialize)]
pub struct Phase1Record {
    /// The task it was trained for.
    pub task: String,
    /// The run seed.
    pub seed: u64,
    /// The full configuration.
    pub config: MairlConfig,
    /// Generator steps actually done.
    pub steps: usize,
    /// Wall time of the training, seconds.
    pub wall_s: f64,
    /// The training log.
    pub log: Vec<RoundStats>,
}

/// Everything R0 depends on, in the canonical form that is hashed into its key.
#[derive(Serialize)]
struct Inputs<'a> {
    program_version: &'static str,
    seed: u64,
    objects: &'a [ObjectSpec],
    world: &'a WorldConfig,
    demonstration: DemoInputs<'a>,
    mairl: &'a MairlConfig,
}

/// The demonstration as M-AIRL reads it: its states and, when known, its actions.
#[derive(Serialize)]
struct DemoInputs<'a> {
    states: Vec<serde_json::Value>,
    actions: Option<&'a [Action]>,
}

/// The cache of one R0: its directory, keyed by its inputs, and those inputs.
#[derive(Debug, Clone)]
pub struct Phase1Cache {
    dir: PathBuf,
    inputs: String,
}

impl Phase1Cache {
    /// R0's weights.
    pub const WEIGHTS: &'static str = "r0.safetensors";
    /// The training's record ([`Phase1Record`]), written last: it only ever sits beside
    /// complete weights.
    pub const RECORD: &'static str = "mairl.json";
    /// The hashed inputs, compared on load.
    pub const INPUTS: &'static str = "inputs.json";
    /// The lock held while R0 is trained and written.
    pub const LOCK: &'static str = "phase1.lock";

    /// The cache of the R0 trained on `scenario`'s objects and room from `demo` with `seed`
    /// and `config`, under `runs_dir`.
    pub fn of(
        runs_dir: &Path,
        scenario: &Scenario,
        demo: &Demonstration,
        seed: u64,
        config: &MairlConfig,
    ) -> Result<Self> {
        let inputs = Inputs {
            program_version: env!("CARGO_PKG_VERSION"),
            seed,
            objects: &scenario.objects,
            world: &scenario.world,
            demonstration: DemoInputs {
                states: demo.states.iter().map(state_json).collect(),
                actions: demo.actions.as_deref(),
            },
            mairl: config,
        };
        let inputs =
            serde_json::to_string_pretty(&inputs).context("cannot write the inputs of phase 1")?;
        let seed_dir = RunDir::of(
            runs_dir,
            &scenario.name,
            MethodName::Mairl.name(),
            None,
            seed,
        );
        let dir = seed_dir.join(format!("r0-{:016x}", fnv1a64(inputs.as_bytes())));
        Ok(Phase1Cache { dir, inputs })
    }

    /// The cache of the R0 `run` needs (planning its demonstration).
    pub fn for_run(run: &ResolvedRun) -> Result<Self> {
        let seed = run.config.seed;
        let demo = run
            .scenario
            .demonstration(seed)
            .with_context(|| format!("cannot plan the demonstration of `{}`", run.scenario.name))?;
        Self::of(&run.runs_dir, &run.scenario, &demo, seed, &run.config.mairl)
    }

    /// The cache's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Whether R0 is there, complete, for these inputs.
    pub fn is_cached(&self) -> bool {
        self.dir.join(Self::RECORD).exists()
            && read_text(&self.dir.join(Self::INPUTS)).is_ok_and(|text| text == self.inputs)
    }

    /// R0 from the cache, if it holds it.
    fn load(&self) -> Result<Option<EdgeMlp<f32>>> {
        if !self.dir.join(Self::RECORD).exists() {
            return Ok(None);
        }
        let inputs_path = self.dir.join(Self::INPUTS);
        if read_text(&inputs_path)? != self.inputs {
            return Err(bad_input(format!(
                "{} was trained on other inputs than this run's (phase 1's key collides, or \
                 the file was edited): remove {} to train R0 again",
                inputs_path.display(),
                self.dir.display()
            )));
        }
        let weights_path = self.dir.join(Self::WEIGHTS);
        let bytes = std::fs::read(&weights_path)
            .with_context(|| format!("cannot read {}", weights_path.display()))?;
        let net = EdgeMlp::from_safetensors(&bytes)
            .with_context(|| format!("{} is not a reward network", weights_path.display()))?;
        Ok(Some(net))
    }

    /// Stores a trained R0: the weights and the inputs first, the record last.
    fn store(&self, record: &Phase1Record, reward: &EdgeMlp<f32>) -> Result<()> {
        write_atomic(&self.dir.join(Self::WEIGHTS), &reward.to_safetensors()?)?;
        write_atomic(&self.dir.join(Self::INPUTS), self.inputs.as_bytes())?;
        write_atomic(
            &self.dir.join(Self::RECORD),
            serde_json::to_string_pretty(record)?.as_bytes(),
        )
    }

    /// Takes the cache's lock, waiting (and saying so unless `quiet`) while another process
    /// trains this R0.
    fn lock(&self, quiet: bool) -> Result<Option<std::fs::File>> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("cannot create directory {}", self.dir.display()))?;
        let path = self.dir.join(Self::LOCK);
        let taken = match FileLock::try_take(&path)? {
            Taken::Busy(holder) => {
                if !quiet {
                    eprintln!(
                        "waiting for another process{holder} to finish training R0 in {}",
                        self.dir.display()
                    );
                }
                FileLock::take(&path)?
            }
            taken => taken,
        };
        Ok(match taken {
            Taken::Held(file) => Some(file),
            // On a file system without locks, as before: two trainings write the same bits.
            Taken::Unsupported(_) | Taken::Busy(_) => None,
        })
    }
}

/// R0 for this scenario, demonstration and seed: loaded from the cache when it holds one
/// trained on the same inputs, else trained (with a progress bar unless `quiet`) and stored.
pub fn reward(
    runs_dir: &Path,
    scenario: &Scenario,
    demo: &Demonstration,
    seed: u64,
    config: &MairlConfig,
    quiet: bool,
) -> Result<EdgeMlp<f32>> {
    let cache = Phase1Cache::of(runs_dir, scenario, demo, seed, config)?;
    if let Some(net) = cache.load()? {
        return Ok(net);
    }
    let _lock = cache.lock(quiet)?;
    // Another process may have trained it while this one waited.
    if let Some(net) = cache.load()? {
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
    cache.store(&record, &result.reward)?;
    Ok(result.reward)
}

#[cfg(test)]
mod tests {
    use super::*;
    use watchmove::task::builtin;

    #[test]
    fn the_key_follows_the_inputs_and_not_the_name() {
        let runs = Path::new("runs");
        let task = builtin("task9").expect("built-in");
        let scenario = &task.scenario;
        let demo = scenario.demonstration(0).expect("plans");
        let config = MairlConfig::default();
        let key = |s: &Scenario, d: &Demonstration, seed: u64, c: &MairlConfig| {
            let cache = Phase1Cache::of(runs, s, d, seed, c).expect("key");
            let name = cache.dir().file_name().expect("name");
            (cache.dir().parent().map(Path::to_path_buf), name.to_owned())
        };
        let base = key(scenario, &demo, 0, &config);
        assert_eq!(base.0.as_deref(), Some(Path::new("runs/task9/mairl/seed0")));
        assert_eq!(key(scenario, &demo, 0, &config), base, "stable");
        let mut moved = scenario.clone();
        moved.objects[0].size *= 1.1;
        assert_ne!(key(&moved, &demo, 0, &config).1, base.1, "objects");
        let mut shorter = demo.clone();
        shorter.states.pop();
        if let Some(actions) = &mut shorter.actions {
            actions.pop();
        }
        assert_ne!(
            key(scenario, &shorter, 0, &config).1,
            base.1,
            "demonstration"
        );
        let other_config = MairlConfig {
            generator_steps: config.generator_steps + 1,
            ..config
        };
        assert_ne!(key(scenario, &demo, 0, &other_config).1, base.1, "config");
        assert_ne!(key(scenario, &demo, 1, &config).1, base.1, "seed");
    }
}
