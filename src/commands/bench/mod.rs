//! `gem bench`: the performance suite, measured on this machine and printed as a table or as
//! one JSON object. Each part is a module: the environment, the learner's inner loops (the
//! library's own fine-tune and scoring), M-AIRL, whole `gem run`s of this very binary, and the
//! PyTorch comparison.
//!
//! Every in-process figure is the median of several repetitions in the thread's CPU time (wall
//! time for the parallel one), because the machines this runs on are often shared: CPU time
//! counts only this work, and a median shrugs off the odd disturbed repetition. Whole runs are
//! wall time.

mod environment;
mod learning;
mod mairl;
mod runs;
mod timing;
mod torch;

use crate::files::print_json;
use anyhow::{Context, Result};
use gem_learn::seed::Seeds;
use serde_json::{json, Map, Value};
use std::path::PathBuf;
use std::time::Instant;
use watchmove::task::{builtin, Scenario};
use watchmove::{sampler, State};

/// Measure the performance suite: env step, look-ahead, fine-tune, scoring, M-AIRL, GEM
/// iterations and a whole run, against the project's targets (docs/performance.md).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  gem bench --quick          # under a minute: skips the M-AIRL phase and the task-5 run\n  \
                  gem bench --json           # the whole suite (several minutes), one JSON object\n  \
                  gem bench --threads 2      # the parallel figures"
)]
pub struct Args {
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Threads of the parallel pool (rayon) for this process and the runs it starts. The
    /// default, 1, keeps figures comparable across machines.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    threads: u16,
    /// Skip the M-AIRL phase and the whole task-5 run, and time GEM iterations on a short
    /// task-8 run: finishes in under a minute.
    #[arg(long)]
    quick: bool,
    /// The Python interpreter for the PyTorch comparison (skipped when it cannot import torch).
    #[arg(long, default_value = "python3")]
    python: PathBuf,
    /// The PyTorch comparison script (default: bench/finetune_torch.py of the source tree).
    #[arg(long)]
    torch_script: Option<PathBuf>,
    /// Only these parts of the suite (e.g. for profiling one of them).
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Part>,
}

/// The parts of the suite, in the order they run.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    /// Env step, look-ahead and physics step.
    Environment,
    /// The 5000-update fine-tunes.
    Finetune,
    /// Batched scoring of candidates.
    Scoring,
    /// M-AIRL rounds and phase.
    Mairl,
    /// Whole `gem run`s.
    Runs,
    /// The iteration at 3 to 6 objects, and phase 1 on a 100-step demonstration.
    Scaling,
    /// The PyTorch comparison (needs the fine-tune part for the ratio).
    Torch,
}

/// Seed of every random choice the benchmark makes, so that repetitions do the same work.
const BENCH_SEED: u64 = 0;

/// How many times each kind of figure is measured (the median is reported).
pub(super) struct Repetitions {
    micro: usize,
    finetune: usize,
}

impl Repetitions {
    fn new(quick: bool) -> Self {
        if quick {
            Repetitions {
                micro: 5,
                finetune: 3,
            }
        } else {
            Repetitions {
                micro: 9,
                finetune: 5,
            }
        }
    }
}

/// One measured figure with its target, in the unit its key names.
struct Figure {
    key: &'static str,
    value: f64,
    target: Option<f64>,
    what: &'static str,
}

/// The figures measured so far, in the order they are printed.
#[derive(Default)]
pub(super) struct Report {
    figures: Vec<Figure>,
    skipped: Vec<(&'static str, String)>,
}

impl Report {
    pub(super) fn add(
        &mut self,
        key: &'static str,
        value: f64,
        target: Option<f64>,
        what: &'static str,
    ) {
        progress(&format!("  {key} = {}", format_value(value)));
        self.figures.push(Figure {
            key,
            value,
            target,
            what,
        });
    }

    pub(super) fn skip(&mut self, key: &'static str, why: impl Into<String>) {
        let why = why.into();
        progress(&format!("  {key} skipped: {why}"));
        self.skipped.push((key, why));
    }

    pub(super) fn value(&self, key: &str) -> Option<f64> {
        self.figures.iter().find(|f| f.key == key).map(|f| f.value)
    }
}

/// Runs `gem bench`.
pub fn run(args: Args) -> Result<()> {
    // Before any pool exists: rayon's global pool reads this when it is first used, and the
    // `gem run` subprocesses inherit it.
    std::env::set_var("RAYON_NUM_THREADS", args.threads.to_string());
    let started = Instant::now();
    let load_before = load_average();
    let reps = Repetitions::new(args.quick);
    let mut report = Report::default();

    let wanted = |part: Part| args.only.is_empty() || args.only.contains(&part);
    if wanted(Part::Environment) {
        progress("environment");
        environment::bench(&reps, &mut report)?;
    }
    if wanted(Part::Finetune) {
        progress("fine-tune (5000 updates each)");
        learning::bench_finetune(&reps, &mut report)?;
    }
    if wanted(Part::Scoring) {
        progress("scoring");
        learning::bench_scoring(&reps, args.threads, &mut report)?;
    }
    if wanted(Part::Mairl) {
        progress("M-AIRL");
        mairl::bench(&reps, args.quick, &mut report)?;
    }
    if wanted(Part::Runs) {
        progress("GEM runs (this binary as a subprocess)");
        runs::bench(args.quick, &mut report)?;
    }
    if wanted(Part::Scaling) {
        progress("scaling: generated tasks of 3 to 6 objects");
        runs::bench_scaling(args.quick, &mut report)?;
    }
    if wanted(Part::Torch) {
        progress("PyTorch comparison");
        torch::bench(&args, &mut report);
    }

    let machine = json!({
        "cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "cpu": cpu_model(),
        "load_average_before": load_before,
        "load_average_after": load_average(),
    });
    if args.json {
        let mut object = Map::new();
        for figure in &report.figures {
            object.insert(figure.key.to_string(), json!(figure.value));
        }
        let targets: Map<String, Value> = report
            .figures
            .iter()
            .filter_map(|f| f.target.map(|t| (f.key.to_string(), json!(t))))
            .collect();
        let skipped: Map<String, Value> = report
            .skipped
            .iter()
            .map(|(key, why)| (key.to_string(), json!(why)))
            .collect();
        object.insert("targets".into(), Value::Object(targets));
        object.insert("skipped".into(), Value::Object(skipped));
        object.insert("threads".into(), json!(args.threads));
        object.insert("quick".into(), json!(args.quick));
        object.insert("machine".into(), machine);
        object.insert(
            "bench_wall_s".into(),
            json!(started.elapsed().as_secs_f64()),
        );
        print_json(&Value::Object(object));
    } else {
        print_table(&report);
        println!(
            "\n{} thread(s), {} core(s), load average {} before, {} after; {:.0} s in all",
            args.threads,
            machine["cores"],
            machine["load_average_before"],
            machine["load_average_after"],
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

fn progress(message: &str) {
    eprintln!("bench: {message}");
}

fn format_value(value: f64) -> String {
    if value >= 100.0 {
        format!("{value:.1}")
    } else if value >= 1.0 {
        format!("{value:.3}")
    } else {
        format!("{value:.4}")
    }
}

fn print_table(report: &Report) {
    println!(
        "{:<32} {:>12} {:>10}  {:<4} what",
        "figure", "measured", "target", ""
    );
    for f in &report.figures {
        let (target, verdict) = match f.target {
            Some(t) => (format_value(t), if f.value <= t { "ok" } else { "MISS" }),
            None => (String::from("-"), ""),
        };
        println!(
            "{:<32} {:>12} {:>10}  {:<4} {}",
            f.key,
            format_value(f.value),
            target,
            verdict,
            f.what
        );
    }
    for (key, why) in &report.skipped {
        println!("{key:<32} {:>12} {:>10}        {why}", "skipped", "");
    }
}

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

/// The 1-, 5- and 15-minute load averages (Linux), to record how busy the machine was.
fn load_average() -> Value {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|text| {
            let loads: Vec<f64> = text
                .split_whitespace()
                .take(3)
                .filter_map(|v| v.parse().ok())
                .collect();
            json!(loads)
        })
        .unwrap_or(Value::Null)
}

fn cpu_model() -> Value {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| json!(m.trim()))
        })
        .unwrap_or(Value::Null)
}
