//! `gem bench`: the performance suite of the spec, measured on this machine and printed as a
//! table or as one JSON object.
//!
//! Every in-process figure is the median of several repetitions in the thread's CPU time (wall
//! time for the parallel one), because the machines this runs on are often shared: CPU time
//! counts only this work, and a median shrugs off the odd disturbed repetition. Whole runs are
//! wall time. The
//! workloads are the real ones wherever the library exposes them: the environment and its
//! one-step model, the fine-tune update ([`FineTuner`]) fed by the equivalence mappings the GEM
//! loop applies, batched scoring, M-AIRL, and whole `gem run`s of this very binary (run as a
//! subprocess, whose per-query timings are read back from its run directory).

use crate::files::print_json;
use anyhow::{bail, Context, Result};
use gem_learn::graph::{Graph, Mappings};
use gem_learn::mairl::{self, MairlConfig};
use gem_learn::mappings::{mapped_observation_edge_features, MappingConfig, MappingDraw};
use gem_learn::nn::{
    EdgeBatch, EdgeMlp, EdgeMlpConfig, FineTuneConfig, FineTuner, Workspace, EDGE_FEATURES,
};
use gem_learn::seed::Seeds;
use serde_json::{json, Map, Value};
use std::hint::black_box;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use watchmove::state::write_observation;
use watchmove::task::{builtin, Scenario};
use watchmove::{
    env::{StartLayout, WatchMoveEnv},
    planner, sampler, Dynamics, Feasibility, State, ACTIONS_PER_OBJECT, OBS_PER_OBJECT,
};

/// Measure the performance suite: env step, look-ahead, fine-tune, scoring, M-AIRL, GEM
/// iterations and a whole run, against the spec's targets.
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
    /// The PyTorch comparison (needs the fine-tune part for the ratio).
    Torch,
}

/// Updates of one fine-tune, as in GEM's phase 2.
const FINETUNE_UPDATES: usize = 5000;
/// States per part of a fine-tune batch: regression states, positives, negatives.
const STATES_PER_GROUP: usize = 16;
/// Distinct pre-built batches the network-only fine-tune cycles through (the PyTorch script
/// does the same), so that it times the network and the optimiser alone.
const BATCH_POOL: usize = 32;
/// Seed of every random choice the benchmark makes, so that repetitions do the same work.
const BENCH_SEED: u64 = 0;

/// How many times each kind of figure is measured (the median is reported).
struct Repetitions {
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

/// One measured figure with the spec's target, in the unit its key names.
struct Figure {
    key: &'static str,
    value: f64,
    target: Option<f64>,
    what: &'static str,
}

/// The figures measured so far, in the order they are printed.
#[derive(Default)]
struct Report {
    figures: Vec<Figure>,
    skipped: Vec<(&'static str, String)>,
}

impl Report {
    fn add(&mut self, key: &'static str, value: f64, target: Option<f64>, what: &'static str) {
        progress(&format!("  {key} = {}", format_value(value)));
        self.figures.push(Figure {
            key,
            value,
            target,
            what,
        });
    }

    fn skip(&mut self, key: &'static str, why: impl Into<String>) {
        let why = why.into();
        progress(&format!("  {key} skipped: {why}"));
        self.skipped.push((key, why));
    }

    fn value(&self, key: &str) -> Option<f64> {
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
        bench_environment(&reps, &mut report)?;
    }
    if wanted(Part::Finetune) {
        progress("fine-tune (5000 updates each)");
        bench_finetune(&reps, &mut report)?;
    }
    if wanted(Part::Scoring) {
        progress("scoring");
        bench_scoring(&reps, args.threads, &mut report)?;
    }
    if wanted(Part::Mairl) {
        progress("M-AIRL");
        bench_mairl(&reps, args.quick, &mut report)?;
    }
    if wanted(Part::Runs) {
        progress("GEM runs (this binary as a subprocess)");
        bench_runs(args.quick, &mut report)?;
    }
    if wanted(Part::Torch) {
        progress("PyTorch comparison");
        bench_torch(&args, &mut report);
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

/// The median of `reps` timings (seconds) of `f`, in the calling thread's CPU time where the
/// system reports it (Linux), so that other work on a shared machine distorts single-threaded
/// figures less; wall time elsewhere.
fn median_seconds(reps: usize, f: impl FnMut()) -> f64 {
    median_timed(reps, f, || {
        thread_cpu_seconds().unwrap_or_else(wall_seconds)
    })
}

/// [`median_seconds`] in wall time, for work spread over several threads.
fn median_wall_seconds(reps: usize, f: impl FnMut()) -> f64 {
    median_timed(reps, f, wall_seconds)
}

fn median_timed(reps: usize, mut f: impl FnMut(), clock: impl Fn() -> f64) -> f64 {
    let mut times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let start = clock();
            f();
            clock() - start
        })
        .collect();
    median(&mut times)
}

/// Seconds since the first call, on a monotonic clock.
fn wall_seconds() -> f64 {
    static EPOCH: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// CPU time of the calling thread, from `/proc/thread-self/schedstat` (nanoseconds on the CPU
/// come first).
fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(nanos as f64 * 1e-9)
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

fn builtin_scenario(name: &str) -> Result<Scenario> {
    Ok(builtin(name)
        .with_context(|| format!("built-in task `{name}`"))?
        .scenario)
}

/// `count` feasible uniformly random layouts of the scenario (fewer if the room is crowded).
fn random_layouts(scenario: &Scenario, count: usize, stream: u64) -> Vec<State> {
    let feasibility = scenario.feasibility();
    let mut rng = Seeds::new(BENCH_SEED).substream("bench.layouts", stream);
    (0..count)
        .filter_map(|_| sampler::uniform(&feasibility, &scenario.train, &mut rng))
        .collect()
}

/// Observations of `states`, one after another.
fn observations(states: &[State], scenario: &Scenario) -> Vec<f32> {
    let state_len = scenario.objects.len() * OBS_PER_OBJECT;
    let mut out = vec![0.0; states.len() * state_len];
    for (state, chunk) in states.iter().zip(out.chunks_exact_mut(state_len)) {
        write_observation(state, &scenario.objects, chunk);
    }
    out
}

/// Seconds per call of `f`: the median over `reps` repetitions of enough calls to fill about
/// [`MICRO_REP_SECONDS`] each (the kernel's CPU-time counter is only as fine as a scheduler tick).
fn median_per_call(reps: usize, mut f: impl FnMut()) -> f64 {
    let calibration = Instant::now();
    let mut calls = 0usize;
    while calibration.elapsed().as_secs_f64() < MICRO_REP_SECONDS / 4.0 {
        f();
        calls += 1;
    }
    let per_rep = calls * 4;
    median_seconds(reps, || {
        for _ in 0..per_rep {
            f();
        }
    }) / per_rep as f64
}

/// Length of one repetition of a micro-benchmark.
const MICRO_REP_SECONDS: f64 = 0.2;

/// Env step (4 objects: task 7, episodes of the default 6 steps from random layouts, actions
/// striding through the action space; the resets are included) and the one-step look-ahead over
/// all 44 successors of the states those episodes visit, and of the crowded train layout, where
/// most moves push another object.
fn bench_environment(reps: &Repetitions, report: &mut Report) -> Result<()> {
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

/// The evidence a fine-tune samples from, as observations: the demonstration's states (with a
/// rising regression target), positives (the last demo states) and negatives (random layouts).
struct EvidencePools {
    state_len: usize,
    regression: Vec<f32>,
    targets: Vec<f32>,
    positives: Vec<f32>,
    negatives: Vec<f32>,
}

impl EvidencePools {
    fn new(scenario: &Scenario) -> Result<Self> {
        let demo = planner::demonstration(scenario, BENCH_SEED)
            .with_context(|| format!("planning the demonstration of `{}`", scenario.name))?;
        let steps = demo.states.len();
        let targets = (0..steps)
            .map(|t| t as f32 / (steps.max(2) - 1) as f32)
            .collect();
        let positives = &demo.states[steps.saturating_sub(2)..];
        let negatives = random_layouts(scenario, 8, 1);
        if negatives.is_empty() {
            bail!("no feasible random layout of `{}`", scenario.name);
        }
        Ok(EvidencePools {
            state_len: scenario.objects.len() * OBS_PER_OBJECT,
            regression: observations(&demo.states, scenario),
            targets,
            positives: observations(positives, scenario),
            negatives: observations(&negatives, scenario),
        })
    }

    fn count(&self, pool: &[f32]) -> usize {
        pool.len() / self.state_len
    }

    fn state<'a>(&self, pool: &'a [f32], index: usize) -> &'a [f32] {
        &pool[index * self.state_len..(index + 1) * self.state_len]
    }
}

/// The graphs the fine-tune is timed on: every edge, or only {0, 1}; every edge carries both
/// mappings (the most work Φ can do).
fn bench_graphs(objects: usize) -> Result<[(&'static str, Graph); 2]> {
    let both = Mappings {
        rotation: true,
        scale: true,
    };
    let mut dense = Graph::full(objects);
    for edge in dense.edges().collect::<Vec<_>>() {
        dense.set_mappings(edge.0, edge.1, both);
    }
    let mut one_edge = Graph::from_edges(objects, [(0, 1)]).context("one-edge graph")?;
    one_edge.set_mappings(0, 1, both);
    Ok([("dense", dense), ("one_edge", one_edge)])
}

/// One fine-tune as GEM's phase 2 runs it: a fresh optimiser on a copy of the network, 5000
/// updates, each on 16 regression states, 16 positives and 16 negatives, every state mapped by
/// Φ with a fresh draw. The pool indices follow a fixed stride instead of a random pick (the
/// pick costs nothing measurable and the crate's RNG trait is not a dependency of the binary).
fn mapped_finetune(net: &EdgeMlp<f32>, graph: &Graph, pools: &EvidencePools) -> Result<()> {
    let mapping = MappingConfig::default();
    let pairs = graph.num_ordered_pairs();
    let per_state = pairs * EDGE_FEATURES;
    let mut net = net.clone();
    let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
    let mut rng = Seeds::new(BENCH_SEED).substream("bench.finetune", 0);
    let mut batch = EdgeBatch::<f32>::with_capacity(pairs, 3 * STATES_PER_GROUP);
    batch.features.resize(3 * STATES_PER_GROUP * per_state, 0.0);
    let mut targets = [0.0f32; STATES_PER_GROUP];
    let mut cursor = 0usize;
    for _ in 0..FINETUNE_UPDATES {
        let mut rows = batch.features.chunks_exact_mut(per_state);
        let mut write = |pool: &[f32]| -> usize {
            cursor = cursor.wrapping_add(7919);
            let index = cursor % pools.count(pool);
            let draw = MappingDraw::sample(&mapping, &mut rng);
            if let Some(out) = rows.next() {
                mapped_observation_edge_features(
                    pools.state(pool, index),
                    graph,
                    &draw,
                    &mapping,
                    out,
                );
            }
            index
        };
        for target in &mut targets {
            *target = pools.targets[write(&pools.regression)];
        }
        for _ in 0..STATES_PER_GROUP {
            write(&pools.positives);
        }
        for _ in 0..STATES_PER_GROUP {
            write(&pools.negatives);
        }
        tuner
            .step(&mut net, &batch, &targets, STATES_PER_GROUP)
            .context("fine-tune update")?;
    }
    black_box(&net);
    Ok(())
}

/// The same 5000 updates on a pool of pre-built (unmapped) batches: the network and the
/// optimiser alone, as the PyTorch script measures them.
fn network_finetune(net: &EdgeMlp<f32>, pool: &[EdgeBatch<f32>], targets: &[f32]) -> Result<()> {
    let mut net = net.clone();
    let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
    for batch in pool.iter().cycle().take(FINETUNE_UPDATES) {
        tuner
            .step(&mut net, batch, targets, STATES_PER_GROUP)
            .context("fine-tune update")?;
    }
    black_box(&net);
    Ok(())
}

fn timed(reps: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut failure = None;
    let seconds = median_seconds(reps, || {
        if let Err(e) = f() {
            failure = Some(e);
        }
    });
    match failure {
        Some(e) => Err(e),
        None => Ok(seconds),
    }
}

fn bench_finetune(reps: &Repetitions, report: &mut Report) -> Result<()> {
    let mut rng = Seeds::new(BENCH_SEED).substream("bench.network", 0);
    let net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).context("network")?;
    for (task, objects) in [("task8", 4), ("task5", 3)] {
        let scenario = builtin_scenario(task)?;
        if scenario.objects.len() != objects {
            bail!("`{task}` has {} objects", scenario.objects.len());
        }
        let pools = EvidencePools::new(&scenario)?;
        for (label, graph) in bench_graphs(objects)? {
            let (key, target, what): (&'static str, Option<f64>, &'static str) =
                match (objects, label) {
                    (4, "dense") => (
                        "finetune5k_dense_s",
                        Some(1.2),
                        "5000 fine-tune updates with mappings, 4 objects, dense graph",
                    ),
                    (4, _) => (
                        "finetune5k_one_edge_s",
                        Some(0.3),
                        "5000 fine-tune updates with mappings, 4 objects, one-edge graph",
                    ),
                    (_, "dense") => (
                        "finetune5k_dense_3obj_s",
                        None,
                        "5000 fine-tune updates with mappings, 3 objects, dense graph",
                    ),
                    _ => (
                        "finetune5k_one_edge_3obj_s",
                        None,
                        "5000 fine-tune updates with mappings, 3 objects, one-edge graph",
                    ),
                };
            let seconds = timed(reps.finetune, || mapped_finetune(&net, &graph, &pools))?;
            report.add(key, seconds, target, what);
        }
    }

    // Network and optimiser alone, for the PyTorch comparison.
    let scenario = builtin_scenario("task8")?;
    let layouts = random_layouts(&scenario, BATCH_POOL * 3 * STATES_PER_GROUP, 2);
    let observed = observations(&layouts, &scenario);
    let targets: Vec<f32> = (0..STATES_PER_GROUP)
        .map(|k| k as f32 / STATES_PER_GROUP as f32)
        .collect();
    let batch_len = 3 * STATES_PER_GROUP * scenario.objects.len() * OBS_PER_OBJECT;
    for (label, graph) in bench_graphs(scenario.objects.len())? {
        let pairs: Vec<(usize, usize)> = graph.ordered_pairs().collect();
        let pool: Vec<EdgeBatch<f32>> = observed
            .chunks_exact(batch_len)
            .map(|states| EdgeBatch::from_states(states, scenario.objects.len(), &pairs))
            .collect();
        let (key, what) = if label == "dense" {
            (
                "network_finetune5k_dense_s",
                "the same 5000 updates on pre-built batches (network + Adam only), dense",
            )
        } else {
            (
                "network_finetune5k_one_edge_s",
                "the same 5000 updates on pre-built batches (network + Adam only), one edge",
            )
        };
        let seconds = timed(reps.finetune, || network_finetune(&net, &pool, &targets))?;
        report.add(key, seconds, None, what);
    }
    Ok(())
}

/// Scoring query candidates (1000 perturbations of a layout) and goal candidates (10 000), 4
/// objects on the full graph, as the query search and the goal search do.
fn bench_scoring(reps: &Repetitions, threads: u16, report: &mut Report) -> Result<()> {
    let scenario = builtin_scenario("task8")?;
    let feasibility = Feasibility::new(&scenario.objects, scenario.world);
    let mut rng = Seeds::new(BENCH_SEED).substream("bench.scoring", 0);
    let net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).context("network")?;
    let objects = scenario.objects.len();
    let pairs: Vec<(usize, usize)> = Graph::full(objects).ordered_pairs().collect();
    let movable: Vec<usize> = (0..objects).collect();
    let mut ws = Workspace::new();
    for (count, key, target, what) in [
        (
            1000,
            "score1000_ms",
            2.0,
            "scoring 1000 query candidates, 4 objects, full graph",
        ),
        (
            10_000,
            "score10000_ms",
            20.0,
            "scoring 10 000 goal candidates, 4 objects, full graph",
        ),
    ] {
        let candidates = sampler::perturb_many(
            &feasibility,
            &scenario.train,
            &movable,
            6.0,
            count,
            &mut rng,
        );
        if candidates.len() < count {
            bail!("only {} feasible candidates of {count}", candidates.len());
        }
        let observed = observations(&candidates, &scenario);
        let mut rewards = vec![0.0f32; count];
        net.score_states(&observed, objects, &pairs, &mut ws, &mut rewards);
        let seconds = median_per_call(reps.micro, || {
            net.score_states(&observed, objects, &pairs, &mut ws, &mut rewards);
            black_box(&rewards);
        });
        report.add(key, seconds * 1e3, Some(target), what);
        if threads > 1 && count == 10_000 {
            let seconds = median_wall_seconds(reps.micro, || {
                net.score_states_parallel(&observed, objects, &pairs, &mut rewards);
                black_box(&rewards);
            });
            report.add(
                "score10000_parallel_ms",
                seconds * 1e3,
                None,
                "the 10 000 goal candidates on the thread pool",
            );
        }
    }
    Ok(())
}

/// M-AIRL on task 5: the first rounds (256 generator steps and 4 discriminator updates each)
/// and, unless quick, the whole 500 000-step phase.
fn bench_mairl(reps: &Repetitions, quick: bool, report: &mut Report) -> Result<()> {
    let scenario = builtin_scenario("task5")?;
    let demo = planner::demonstration(&scenario, BENCH_SEED).context("task-5 demonstration")?;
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
        "one M-AIRL round (256 steps + 4 updates), mean of the first 8, task 5",
    );
    if quick {
        report.skip("mairl_phase_s", "--quick");
        return Ok(());
    }
    let seconds = timed(1, || train(&MairlConfig::default()))?;
    report.add(
        "mairl_phase_s",
        seconds,
        Some(60.0),
        "the M-AIRL phase, 500 000 steps, task 5",
    );
    Ok(())
}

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

fn bench_runs(quick: bool, report: &mut Report) -> Result<()> {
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

/// Runs the PyTorch script, which prints a JSON object of its figures or
/// `{"skipped": reason}`; a missing interpreter or torch skips the comparison.
fn bench_torch(args: &Args, report: &mut Report) {
    let script = args.torch_script.clone().unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("bench")
            .join("finetune_torch.py")
    });
    let keys = [
        (
            "torch_finetune5k_dense_s",
            "network_finetune5k_dense_s",
            "torch_ratio_dense",
            "PyTorch (CPU), the same 5000 updates, dense",
        ),
        (
            "torch_finetune5k_one_edge_s",
            "network_finetune5k_one_edge_s",
            "torch_ratio_one_edge",
            "PyTorch (CPU), the same 5000 updates, one edge",
        ),
    ];
    let skip_all = |report: &mut Report, why: String| {
        for (key, ..) in keys {
            report.skip(key, why.clone());
        }
    };
    if !script.is_file() {
        skip_all(report, format!("no script at {}", script.display()));
        return;
    }
    // PyTorch takes many times as long as we do: quick times 500 updates and scales them.
    let (updates, reps) = if args.quick { (500, 1) } else { (5000, 1) };
    let output = Command::new(&args.python)
        .arg(&script)
        .arg("--json")
        .args(["--threads", &args.threads.to_string()])
        .args(["--updates", &updates.to_string()])
        .args(["--reps", &reps.to_string()])
        .output();
    let output = match output {
        Ok(output) if output.status.success() => output,
        Ok(output) => {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let last = stderr.lines().last().unwrap_or("").to_string();
            skip_all(report, format!("the script failed: {last}"));
            return;
        }
        Err(e) => {
            skip_all(report, format!("cannot run {}: {e}", args.python.display()));
            return;
        }
    };
    let parsed: Result<Value, _> = serde_json::from_slice(&output.stdout);
    let value = match parsed {
        Ok(value) => value,
        Err(e) => {
            skip_all(report, format!("the script's output is not JSON: {e}"));
            return;
        }
    };
    if let Some(why) = value.get("skipped").and_then(Value::as_str) {
        skip_all(report, why.to_string());
        return;
    }
    for (key, ours, ratio_key, what) in keys {
        let short_key = key.trim_start_matches("torch_");
        let Some(seconds) = value.get(short_key).and_then(Value::as_f64) else {
            report.skip(key, format!("the script reported no `{short_key}`"));
            continue;
        };
        report.add(key, seconds, None, what);
        if let Some(ours) = report.value(ours) {
            report.add(
                ratio_key,
                seconds / ours,
                None,
                "PyTorch's time / ours (above 1: we are faster)",
            );
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }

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
