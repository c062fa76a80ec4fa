//! `gem tasks`: the built-in tasks; `gem tasks generate`: random task files.

use crate::error::bad_input;
use crate::files::{print_json, write_atomic};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::PathBuf;
use watchmove::generate::{generate, GeneratorConfig};
use watchmove::task;

/// List the built-in tasks: name, objects, goal size and query budget; or generate task files.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  gem tasks\n  gem tasks --json\n  gem tasks generate --count 20 --seed 7 --out generated/"
)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    Generate(GenerateArgs),
    Probes(ProbesArgs),
}

/// How often the default loop's constructed queries are goal states when the hypothesis they
/// are built from is the task's true one, against the perturbation loop's query candidates
/// (the experimenter's check: it reads the goal).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  gem tasks probes --tasks 1-8 --seeds 6\n  gem tasks probes --task-dir suites/dev --json"
)]
struct ProbesArgs {
    /// Built-in tasks: numbers, names and ranges (`1-8`).
    #[arg(long, default_value = "1-8")]
    tasks: String,
    /// Every task file (`*.toml`) of DIR instead of built-in tasks.
    #[arg(long, value_name = "DIR")]
    task_dir: Option<PathBuf>,
    /// Demonstrations of seeds 0..N per task.
    #[arg(long, default_value_t = 6)]
    seeds: u64,
    /// Fresh states per probe.
    #[arg(long, default_value_t = 10)]
    draws: usize,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Write random goal-only task files (docs/task-format.md): random objects (look-alikes
/// allowed), a train and several test layouts, a goal of 1-3 relations that none of the
/// layouts satisfies, with a demonstration the expert plans from the goal. The same seed
/// writes the same bytes.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  gem tasks generate --count 20 --seed 7 --out generated/\n  gem demo --task-file generated/gen-7-000.toml"
)]
struct GenerateArgs {
    /// How many task files.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// The seed; task i of a seed is the same whatever the count.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Objects per task: `N` or `MIN-MAX`.
    #[arg(long, default_value = "3-5", value_parser = parse_range)]
    objects: (usize, usize),
    /// Test layouts per task.
    #[arg(long, default_value_t = 3)]
    tests: usize,
    /// Directory for the task files (`<name>.toml`).
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// `N` or `MIN-MAX`.
fn parse_range(text: &str) -> Result<(usize, usize), String> {
    let number = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{text}` is not N or MIN-MAX"))
    };
    match text.split_once('-') {
        Some((lo, hi)) => Ok((number(lo)?, number(hi)?)),
        None => number(text).map(|n| (n, n)),
    }
}

/// Runs `gem tasks`.
pub fn run(args: Args) -> Result<()> {
    match args.command {
        Some(Command::Generate(generate_args)) => run_generate(generate_args),
        Some(Command::Probes(probes_args)) => run_probes(probes_args),
        None => list(args.json),
    }
}

fn run_generate(args: GenerateArgs) -> Result<()> {
    let config = GeneratorConfig {
        objects: args.objects,
        tests: args.tests,
        ..GeneratorConfig::default()
    };
    config
        .validate()
        .map_err(|e| bad_input(format!("--objects/--tests: {e}")))?;
    let mut written = Vec::with_capacity(args.count);
    for index in 0..args.count {
        let task = generate(args.seed, index, &config)?;
        let path = args.out.join(format!("{}.toml", task.name()));
        write_atomic(&path, task.to_toml().as_bytes())
            .with_context(|| format!("task {index} of seed {}", args.seed))?;
        if !args.json {
            println!("{}", path.display());
        }
        written.push(path.display().to_string());
    }
    if args.json {
        print_json(&json!({ "seed": args.seed, "files": written }));
    }
    Ok(())
}

fn list(json: bool) -> Result<()> {
    let mut rows = Vec::new();
    for name in task::builtin_names() {
        let task = task::builtin(name)?;
        let s = &task.scenario;
        let objects: Vec<String> = s
            .objects
            .iter()
            .map(|o| format!("{}/{}", o.shape, o.color))
            .collect();
        rows.push((
            name.to_string(),
            objects,
            task.goal().relations().len(),
            s.budget,
            s.description.clone().unwrap_or_default(),
        ));
    }
    if json {
        let tasks: Vec<_> = rows
            .iter()
            .map(|(name, objects, goal, budget, description)| {
                json!({"name": name, "objects": objects, "goal_relations": goal,
                       "budget": budget, "description": description})
            })
            .collect();
        print_json(&json!({ "tasks": tasks }));
        return Ok(());
    }
    println!(
        "{:<7} {:<62} {:>4} {:>6}  description",
        "task", "objects", "goal", "budget"
    );
    for (name, objects, goal, budget, description) in rows {
        let budget = budget.map_or("-".to_string(), |b| b.to_string());
        println!(
            "{:<7} {:<62} {:>4} {:>6}  {}",
            name,
            objects.join(" "),
            goal,
            budget,
            description
        );
    }
    Ok(())
}

fn run_probes(args: ProbesArgs) -> Result<()> {
    use gem_learn::scoring::{probe_agreement, ProbeAgreement};
    use gem_learn::seed::Seeds;
    let tasks = crate::experiment::plan::task_args(&args.tasks, args.task_dir.as_deref())?;
    let mut rows = Vec::new();
    let mut total = ProbeAgreement::default();
    for arg in tasks {
        let task = arg.source()?.load()?.task;
        let (scenario, goal) = task.into_parts();
        let feasibility = scenario.feasibility();
        let mut sum = ProbeAgreement::default();
        for seed in 0..args.seeds {
            let demo = scenario
                .demonstration(seed)
                .with_context(|| format!("{}: no demonstration", scenario.name))?;
            let mut rng = Seeds::new(seed).substream("tasks.probes", 0);
            let a = probe_agreement(&goal, &feasibility, demo.last(), args.draws, &mut rng)
                .with_context(|| format!("{}: its goal names a missing object", scenario.name))?;
            sum.constructed += a.constructed;
            sum.constructed_in_goal += a.constructed_in_goal;
            sum.perturbed += a.perturbed;
            sum.perturbed_in_goal += a.perturbed_in_goal;
        }
        total.constructed += sum.constructed;
        total.constructed_in_goal += sum.constructed_in_goal;
        total.perturbed += sum.perturbed;
        total.perturbed_in_goal += sum.perturbed_in_goal;
        rows.push((scenario.name.clone(), sum));
    }
    let rate = |hit: usize, all: usize| hit as f64 / all.max(1) as f64;
    if args.json {
        let tasks: Vec<_> = rows
            .iter()
            .map(|(name, a)| json!({"task": name, "agreement": a}))
            .collect();
        print_json(&json!({
            "tasks": tasks,
            "total": total,
            "constructed_rate": rate(total.constructed_in_goal, total.constructed),
            "perturbed_rate": rate(total.perturbed_in_goal, total.perturbed),
        }));
        return Ok(());
    }
    println!(
        "{:<16} {:>22} {:>22}",
        "task", "constructed in goal", "perturbed in goal"
    );
    for (name, a) in rows
        .iter()
        .chain(std::iter::once(&("all".to_string(), total)))
    {
        println!(
            "{:<16} {:>10} of {:>5} {:>4.0} % {:>9} of {:>5} {:>4.0} %",
            name,
            a.constructed_in_goal,
            a.constructed,
            100.0 * rate(a.constructed_in_goal, a.constructed),
            a.perturbed_in_goal,
            a.perturbed,
            100.0 * rate(a.perturbed_in_goal, a.perturbed),
        );
    }
    Ok(())
}
