//! `gem run`: one full run — phase 1 (M-AIRL, cached per task × seed), then the method's query
//! loop with the simulated oracle, evaluated after every query, written to a run directory
//! `RUNS/<task>/<method>/seed<S>/` that `--resume` continues from its last completed query.

use super::state_json;
use crate::error::bad_input;
use crate::files::{print_json, read_text, write_atomic};
use crate::phase1;
use crate::task_arg::TaskArg;
use anyhow::{Context, Result};
use gem_learn::evaluation::{self, GoalSearchConfig, GraphReward, OracleLine, OracleLineConfig};
use gem_learn::gem::{GemConfig, GemLoop, GemState, IterationRecord, Method};
use gem_learn::mairl::MairlConfig;
use gem_learn::oracle::{Answer, SimulatedOracle};
use gem_learn::seed::Seeds;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use watchmove::render::{render_png, EdgeMark, Frame, Scene};
use watchmove::{planner, Goal, Scenario, State};

/// Width of the run's pictures, in pixels.
const PICTURE_PX: u32 = 480;

/// Run a method on a task with the simulated oracle, evaluating after every query.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  gem run task5\n  gem run task1 --method gem-paper --seed 2 --json\n  \
                        gem run task5 --resume   # continue an interrupted run"
)]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// The method: gem, gem-paper, gem-no-prev, gem-full-graph, gem-no-mappings, random-query.
    #[arg(long, default_value = "gem")]
    method: String,
    /// The run seed (it determines everything).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of queries (default: the task's budget).
    #[arg(long)]
    queries: Option<usize>,
    /// Root of the run directories.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Continue the run in its directory from its last completed query.
    #[arg(long)]
    resume: bool,
    /// Generator steps of phase 1 (default 500 000; smaller for quick looks).
    #[arg(long)]
    mairl_steps: Option<usize>,
    /// Adam updates per proposal fine-tune (default 5000; smaller for quick looks).
    #[arg(long)]
    finetune_steps: Option<usize>,
    /// Print one JSON summary on stdout (no progress bar).
    #[arg(long)]
    json: bool,
}

/// The resolved configuration, written to `config.toml`.
#[derive(Debug, Serialize, serde::Deserialize, PartialEq)]
struct RunConfig {
    program_version: String,
    task: String,
    method: String,
    seed: u64,
    queries: usize,
    mairl: MairlConfig,
    gem: GemConfig,
    goal_search: GoalSearchConfig,
}

/// One evaluation point, a line of `metrics.csv` and part of a line of `queries.jsonl`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
struct Metrics {
    queries: usize,
    answer: Answer,
    accepted: usize,
    graph: String,
    test_graph: String,
    r_eval: f64,
    success: bool,
    lenient_success: bool,
    displacement: f64,
    wall_s: f64,
}

struct RunDir {
    root: PathBuf,
}

impl RunDir {
    fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
}

/// Runs `gem run`.
pub fn run(args: Args) -> Result<()> {
    let task = args.task.load()?;
    let (scenario, goal) = task.into_parts();
    let method: Method = args.method.parse().map_err(bad_input)?;
    let budget = args.queries.or(scenario.budget).unwrap_or(30);
    let mut mairl = MairlConfig::default();
    if let Some(steps) = args.mairl_steps {
        mairl.generator_steps = steps;
    }
    let mut gem = GemConfig::for_method(method);
    if let Some(steps) = args.finetune_steps {
        gem.finetune_steps = steps;
    }
    let config = RunConfig {
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        task: scenario.name.clone(),
        method: method.name().to_string(),
        seed: args.seed,
        queries: budget,
        mairl,
        gem,
        goal_search: GoalSearchConfig::default(),
    };
    let dir = RunDir {
        root: args
            .runs_dir
            .join(&scenario.name)
            .join(method.name())
            .join(format!("seed{}", args.seed)),
    };
    let config_text = toml::to_string(&config).context("cannot write the configuration")?;
    let resuming = prepare_directory(&dir, &config_text, args.resume)?;

    let demo = planner::demonstration(&scenario, args.seed)
        .with_context(|| format!("cannot plan the demonstration of `{}`", scenario.name))?;
    let r0 = phase1::reward(
        &args.runs_dir,
        &scenario,
        &demo,
        args.seed,
        &config.mairl,
        args.json,
    )?;
    let seeds = Seeds::new(args.seed);
    let mut gem_loop = match resuming {
        Some(state) => GemLoop::from_state(&scenario, config.gem, state)?,
        None => GemLoop::new(&scenario, &demo, &r0, config.gem, seeds)?,
    };
    let mut history = read_history(&dir, gem_loop.iteration())?;
    let oracle_lines = oracle_lines(&dir, &scenario, &goal, args.seed)?;
    let oracle_r_eval = mean(oracle_lines.iter().map(|l| l.r_eval));
    let mut oracle = SimulatedOracle::new(goal.clone());

    let bar = progress_bar(args.json, budget, gem_loop.iteration());
    let started = Instant::now();
    let previous_wall = history.last().map_or(0.0, |(_, m)| m.wall_s);
    while gem_loop.iteration() < budget {
        let record = gem_loop.step(&mut oracle)?;
        let (graph, net) = gem_loop.test_reward();
        let mut eval_rng = Seeds::new(args.seed).substream("evaluation", record.iteration as u64);
        let evaluation = evaluation::evaluate(
            &scenario,
            &goal,
            &GraphReward { net, graph },
            &config.goal_search,
            1,
            &mut eval_rng,
        );
        let metrics = Metrics {
            queries: record.iteration + 1,
            answer: record.answer,
            accepted: accepted_count(&history) + usize::from(record.answer == Answer::Accept),
            graph: record.accepted.to_string(),
            test_graph: graph.to_string(),
            r_eval: evaluation.r_eval,
            success: evaluation.success_rate == 1.0,
            lenient_success: evaluation.lenient_success_rate == 1.0,
            displacement: evaluation.displacement,
            wall_s: previous_wall + started.elapsed().as_secs_f64(),
        };
        bar.set_position(metrics.queries as u64);
        bar.set_message(format!(
            "accepted {} rejected {}  graph {}  R_eval {:+.3}",
            metrics.accepted,
            metrics.queries - metrics.accepted,
            metrics.graph,
            metrics.r_eval
        ));
        write_query_picture(&dir, &scenario, &record)?;
        history.push((record, metrics));
        write_logs(&dir, &history)?;
        // The loop's state last: a run killed before this line redoes this query on resume.
        write_atomic(
            &dir.path("state.json"),
            serde_json::to_string(gem_loop.state())?.as_bytes(),
        )?;
    }
    bar.finish_and_clear();
    finish(
        &dir,
        &scenario,
        &demo,
        &gem_loop,
        &goal,
        &config,
        &history,
        oracle_r_eval,
        args.json,
    )
}

/// Checks the run directory: a fresh run needs it empty of a run; `--resume` needs the same
/// configuration. Returns the loop state to resume from.
fn prepare_directory(dir: &RunDir, config_text: &str, resume: bool) -> Result<Option<GemState>> {
    let config_path = dir.path("config.toml");
    let exists = config_path.exists();
    if exists && !resume {
        return Err(bad_input(format!(
            "{} already holds a run: pass --resume to continue it, or remove the directory",
            dir.root.display()
        )));
    }
    if exists {
        let previous = read_text(&config_path)?;
        if previous != config_text {
            return Err(bad_input(format!(
                "--resume: {} was run with another configuration",
                config_path.display()
            )));
        }
    } else {
        write_atomic(&config_path, config_text.as_bytes())?;
    }
    let state_path = dir.path("state.json");
    if !(resume && state_path.exists()) {
        return Ok(None);
    }
    let state: GemState = serde_json::from_str(&read_text(&state_path)?)
        .with_context(|| format!("{} is not a run state", state_path.display()))?;
    Ok(Some(state))
}

/// The queries already logged, cut to the loop's completed iterations.
fn read_history(dir: &RunDir, completed: usize) -> Result<Vec<(IterationRecord, Metrics)>> {
    let path = dir.path("queries.jsonl");
    if completed == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    read_text(&path)?
        .lines()
        .take(completed)
        .map(|line| {
            let value: serde_json::Value = serde_json::from_str(line)?;
            let record = serde_json::from_value(value["record"].clone())?;
            let metrics = serde_json::from_value(value["metrics"].clone())?;
            Ok((record, metrics))
        })
        .collect::<Result<_, serde_json::Error>>()
        .with_context(|| format!("{} is damaged", path.display()))
}

fn accepted_count(history: &[(IterationRecord, Metrics)]) -> usize {
    history.last().map_or(0, |(_, m)| m.accepted)
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

/// The best achievable R_eval per test layout (the experimenter's reference), cached in the run
/// directory.
fn oracle_lines(
    dir: &RunDir,
    scenario: &Scenario,
    goal: &Goal,
    seed: u64,
) -> Result<Vec<OracleLine>> {
    let path = dir.path("oracle.json");
    if path.exists() {
        return serde_json::from_str(&read_text(&path)?)
            .with_context(|| format!("{} is damaged", path.display()));
    }
    let feasibility = scenario.feasibility();
    let lines: Vec<OracleLine> = scenario
        .tests
        .iter()
        .enumerate()
        .filter_map(|(i, layout)| {
            let mut rng = Seeds::new(seed).substream("oracle-line", i as u64);
            evaluation::oracle_line(
                goal,
                &feasibility,
                layout,
                &OracleLineConfig::default(),
                &mut rng,
            )
        })
        .collect();
    write_atomic(&path, serde_json::to_string_pretty(&lines)?.as_bytes())?;
    Ok(lines)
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

fn edge_marks(graph: &gem_learn::graph::Graph) -> Vec<EdgeMark> {
    graph
        .edges_with_mappings()
        .map(|((a, b), m)| EdgeMark::new(a, b, m.rotation, m.scale))
        .collect()
}

fn write_query_picture(dir: &RunDir, scenario: &Scenario, record: &IterationRecord) -> Result<()> {
    let frame = match record.answer {
        Answer::Accept => Frame::Accepted,
        Answer::Reject => Frame::Rejected,
        Answer::Skip => Frame::Pending,
    };
    let caption = format!(
        "query {}: {} {}",
        record.iteration + 1,
        record.answer.name(),
        record.proposed
    );
    let scene = Scene::new(&scenario.objects, &scenario.world, &record.query)
        .with_edges(edge_marks(&record.proposed))
        .with_frame(frame)
        .with_caption(caption);
    let path = dir.path(&format!("pictures/query_{:03}.png", record.iteration + 1));
    write_atomic(&path, &render_png(&scene, PICTURE_PX)?)
}

fn write_logs(dir: &RunDir, history: &[(IterationRecord, Metrics)]) -> Result<()> {
    let mut jsonl = String::new();
    let mut csv = String::from(
        "queries,answer,accepted,graph,test_graph,r_eval,success,lenient_success,displacement,wall_s\n",
    );
    for (record, m) in history {
        jsonl.push_str(&serde_json::to_string(
            &json!({ "record": record, "metrics": m }),
        )?);
        jsonl.push('\n');
        csv.push_str(&format!(
            "{},{},{},\"{}\",\"{}\",{},{},{},{},{:.3}\n",
            m.queries,
            m.answer.name(),
            m.accepted,
            m.graph,
            m.test_graph,
            m.r_eval,
            m.success,
            m.lenient_success,
            m.displacement,
            m.wall_s
        ));
    }
    write_atomic(&dir.path("queries.jsonl"), jsonl.as_bytes())?;
    write_atomic(&dir.path("metrics.csv"), csv.as_bytes())
}

#[allow(clippy::too_many_arguments)]
fn finish(
    dir: &RunDir,
    scenario: &Scenario,
    demo: &watchmove::Demonstration,
    gem_loop: &GemLoop,
    goal: &Goal,
    config: &RunConfig,
    history: &[(IterationRecord, Metrics)],
    oracle_r_eval: f64,
    json: bool,
) -> Result<()> {
    let (graph, net) = gem_loop.test_reward();
    write_atomic(&dir.path("accepted.safetensors"), &net.to_safetensors()?)?;
    let graph_scene = Scene::new(&scenario.objects, &scenario.world, demo.last())
        .with_edges(edge_marks(graph))
        .with_caption(format!("{} inferred graph {}", scenario.name, graph));
    write_atomic(
        &dir.path("pictures/graph.png"),
        &render_png(&graph_scene, PICTURE_PX)?,
    )?;
    let mut rng =
        Seeds::new(config.seed).substream("evaluation", history.len().saturating_sub(1) as u64);
    let evaluation = evaluation::evaluate(
        scenario,
        goal,
        &GraphReward { net, graph },
        &config.goal_search,
        1,
        &mut rng,
    );
    for trial in &evaluation.trials {
        let layout: &State = &scenario.tests[trial.layout];
        let scene = Scene::new(&scenario.objects, &scenario.world, &trial.choice.state)
            .with_ghost(layout)
            .with_edges(edge_marks(graph))
            .with_frame(if trial.score.success {
                Frame::Accepted
            } else {
                Frame::Rejected
            })
            .with_caption(format!(
                "test {}: R_eval {:+.3}",
                trial.layout, trial.score.r_eval
            ));
        let path = dir.path(&format!("pictures/test{}_goal.png", trial.layout));
        write_atomic(&path, &render_png(&scene, PICTURE_PX)?)?;
    }
    let last = history.last().map(|(_, m)| m.clone());
    let mappings: serde_json::Map<String, serde_json::Value> = graph
        .edges_with_mappings()
        .filter(|(_, m)| !m.is_empty())
        .map(|((a, b), m)| (format!("{a}-{b}"), json!(m.names())))
        .collect();
    let summary = json!({
        "task": config.task,
        "method": config.method,
        "seed": config.seed,
        "queries": history.len(),
        "accepted": accepted_count(history),
        "graph": graph.edges().map(|(a, b)| [a, b]).collect::<Vec<_>>(),
        "mappings": mappings,
        "r_eval": last.as_ref().map(|m| m.r_eval),
        "success": last.as_ref().map(|m| m.success),
        "lenient_success": last.as_ref().map(|m| m.lenient_success),
        "displacement": last.as_ref().map(|m| m.displacement),
        "oracle_r_eval": oracle_r_eval,
        "wall_s": last.as_ref().map(|m| m.wall_s),
        "goal_state": evaluation.trials.first().map(|t| state_json(&t.choice.state)),
        "curve": history.iter().map(|(_, m)| json!({"queries": m.queries, "r_eval": m.r_eval, "success": m.success})).collect::<Vec<_>>(),
    });
    write_atomic(
        &dir.path("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if json {
        print_json(&summary);
    } else {
        println!(
            "{} {} seed {}: {} queries, {} accepted, graph {}",
            config.task,
            config.method,
            config.seed,
            history.len(),
            accepted_count(history),
            graph
        );
        if let Some(m) = last {
            println!(
                "R_eval {:+.3} (oracle {:+.3}), success {}, lenient {}, displacement {:.2}, {:.1} s",
                m.r_eval, oracle_r_eval, m.success, m.lenient_success, m.displacement, m.wall_s
            );
        }
        println!("run directory: {}", dir.root.display());
    }
    Ok(())
}
