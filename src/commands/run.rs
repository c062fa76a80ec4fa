//! `gem run`: one full run — phase 1 (M-AIRL, cached per task × seed), then the method's query
//! loop with the simulated oracle, evaluated after every query, written to a run directory
//! `RUNS/<task>/<method>/seed<S>/` that `--resume` continues from its last completed query.
//!
//! Every method goes through the same code: [`Learner`] is the only place that knows which
//! method runs. `--manifest FILE --index K` runs line K of an experiment's manifest; such a run
//! resumes what is there and does nothing when the run is already complete, so a scheduler may
//! start it again after any failure.

use super::state_json;
use crate::error::bad_input;
use crate::experiment::manifest::{self, RunSpec};
use crate::files::{print_json, read_text, write_atomic};
use crate::learner::{parse_edge_input, Learner, MethodConfig, MethodName, Step};
use crate::phase1;
use anyhow::{Context, Result};
use gem_learn::evaluation::{self, GoalSearchConfig, OracleLine, OracleLineConfig};
use gem_learn::gem::GemConfig;
use gem_learn::graph::Graph;
use gem_learn::mairl::MairlConfig;
use gem_learn::nn::{EdgeInput, EdgeMlp};
use gem_learn::oracle::{Answer, SimulatedOracle};
use gem_learn::request::RequestConfig;
use gem_learn::seed::Seeds;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;
use watchmove::render::{render_png, EdgeMark, Frame, Scene};
use watchmove::{planner, Goal, Scenario, State};

/// Width of the run's pictures, in pixels.
const PICTURE_PX: u32 = 480;

/// Queries of a task whose file names no budget.
pub const DEFAULT_BUDGET: usize = 30;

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
    /// The method: mairl, gem, gem-paper, gem-no-prev, gem-full-graph, gem-no-mappings,
    /// random-query, request.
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
    /// Adam updates per proposal fine-tune (GEM: default 1000, gem-paper 5000) or of
    /// ReQueST's pre-training (default 1000); smaller for quick looks.
    #[arg(long)]
    finetune_steps: Option<usize>,
    /// What the reward networks' first layer reads of two objects' centres: `bounded`
    /// (their offset capped at 10 m, and no orientation: the default), `offset` (the same
    /// uncapped), `relative` (their offset and the orientations) or `absolute` (everything as
    /// it is: the spec's network).
    #[arg(long, value_name = "INPUT", value_parser = parse_edge_input)]
    edge_input: Option<EdgeInput>,
    /// Run line K (from 0) of a manifest written by `gem experiment --plan`; the line says
    /// everything else. A complete run is left as it is, an interrupted one resumed.
    #[arg(
        long,
        value_name = "FILE",
        requires = "index",
        conflicts_with_all = [
            "task", "task_file", "method", "seed", "queries", "runs_dir", "resume",
            "mairl_steps", "finetune_steps", "edge_input"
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

/// The resolved configuration, written to `config.toml`.
#[derive(Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct RunConfig {
    /// The version of `gem` that made the run.
    pub program_version: String,
    /// The task's name.
    pub task: String,
    /// The method's name.
    pub method: String,
    /// The run seed.
    pub seed: u64,
    /// The budget of queries.
    pub queries: usize,
    /// Phase 1.
    pub mairl: MairlConfig,
    /// The GEM loop's settings (GEM methods only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gem: Option<GemConfig>,
    /// ReQueST's settings (`request` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request: Option<RequestConfig>,
    /// The test-time goal search.
    pub goal_search: GoalSearchConfig,
}

/// One evaluation point, a line of `metrics.csv` and part of a line of `queries.jsonl`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Queries so far, this one included.
    pub queries: usize,
    /// The oracle's answer; `None` for a method that asks nothing.
    pub answer: Option<Answer>,
    /// Accepts so far.
    pub accepted: usize,
    /// The method's current hypothesis.
    pub graph: String,
    /// The graph (and mappings) used at test time; `None` for a method without one.
    pub test_graph: Option<Graph>,
    /// R_eval of this point's goal choice.
    pub r_eval: f64,
    /// Whether the goal holds there (strict).
    pub success: bool,
    /// Whether the goal holds there (lenient).
    pub lenient_success: bool,
    /// Displacement of the chosen state from the layout.
    pub displacement: f64,
    /// Wall time of the run so far, seconds (resumed runs add up their sessions).
    pub wall_s: f64,
}

/// A run's directory.
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
}

/// A run spec resolved against its task: everything needed to start, check or collect it.
pub struct ResolvedRun {
    /// The task's scenario (what the learner sees).
    pub scenario: Scenario,
    /// The task's goal (the oracle's and the scorer's side only).
    pub goal: Goal,
    /// The method.
    pub method: MethodName,
    /// Its settings.
    pub method_config: MethodConfig,
    /// What `config.toml` holds.
    pub config: RunConfig,
    /// `config.toml`'s exact text.
    pub config_text: String,
    /// The run directory.
    pub dir: PathBuf,
    /// Root of the run directories (the phase-1 cache lives there too).
    pub runs_dir: PathBuf,
}

/// How far a run directory is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Nothing there yet.
    Fresh,
    /// Started with this configuration; `done` queries logged.
    Partial {
        /// Queries logged so far.
        done: usize,
    },
    /// Finished with this configuration.
    Complete,
    /// The directory holds a run of another configuration.
    Conflict,
}

/// Resolves `spec`: loads the task, fixes the budget and every setting.
pub fn resolve(spec: &RunSpec) -> Result<ResolvedRun> {
    let task = spec.task_arg()?.load()?;
    let (scenario, goal) = task.into_parts();
    let budget = spec.queries.or(scenario.budget).unwrap_or(DEFAULT_BUDGET);
    let mut mairl = MairlConfig::default();
    if let Some(steps) = spec.mairl_steps {
        mairl.generator_steps = steps;
    }
    let mut method_config = spec.method.config(spec.finetune_steps);
    if let Some(input) = spec.edge_input {
        mairl.network.input = input;
        if let MethodConfig::Request(request) = &mut method_config {
            request.network.input = input;
        }
    }
    let config = RunConfig {
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        task: scenario.name.clone(),
        method: spec.method.name().to_string(),
        seed: spec.seed,
        queries: budget,
        mairl,
        gem: method_config.gem(),
        request: method_config.request(),
        goal_search: GoalSearchConfig::default(),
    };
    let config_text = toml::to_string(&config).context("cannot write the configuration")?;
    let dir = spec
        .runs_dir
        .join(&scenario.name)
        .join(spec.method.name())
        .join(format!("seed{}", spec.seed));
    Ok(ResolvedRun {
        scenario,
        goal,
        method: spec.method,
        method_config,
        config,
        config_text,
        dir,
        runs_dir: spec.runs_dir.clone(),
    })
}

impl ResolvedRun {
    /// How far its directory is.
    pub fn status(&self) -> Result<RunStatus> {
        let config_path = self.dir.join("config.toml");
        if !config_path.exists() {
            return Ok(RunStatus::Fresh);
        }
        if read_text(&config_path)? != self.config_text {
            return Ok(RunStatus::Conflict);
        }
        let summary_path = self.dir.join("summary.json");
        if summary_path.exists() {
            let summary: serde_json::Value = serde_json::from_str(&read_text(&summary_path)?)
                .with_context(|| format!("{} is damaged", summary_path.display()))?;
            if summary["queries"].as_u64() == Some(self.config.queries as u64) {
                return Ok(RunStatus::Complete);
            }
        }
        Ok(RunStatus::Partial {
            done: logged_queries(&self.dir),
        })
    }
}

/// Queries logged in a run directory so far (0 when it has no log).
pub fn logged_queries(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .map(|text| text.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// Runs `gem run`.
pub fn run(args: Args) -> Result<()> {
    if let (Some(path), Some(index)) = (&args.manifest, args.index) {
        let spec = manifest::entry(path, index)?;
        let resolved = resolve(&spec)?;
        if resolved.status()? == RunStatus::Complete {
            return report_complete(&resolved, args.json);
        }
        return execute(resolved, true, args.json);
    }
    let spec = RunSpec {
        task: args.task,
        task_file: args.task_file,
        method: args.method.parse().map_err(bad_input)?,
        seed: args.seed,
        queries: args.queries,
        runs_dir: args.runs_dir,
        mairl_steps: args.mairl_steps,
        finetune_steps: args.finetune_steps,
        edge_input: args.edge_input,
    };
    execute(resolve(&spec)?, args.resume, args.json)
}

/// A complete run's summary again, without redoing anything.
fn report_complete(run: &ResolvedRun, json: bool) -> Result<()> {
    let path = run.dir.join("summary.json");
    let summary: serde_json::Value = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{} is damaged", path.display()))?;
    if json {
        print_json(&summary);
    } else {
        println!("{} is already complete", run.dir.display());
    }
    Ok(())
}

/// Runs (or resumes) one resolved run to the end of its budget.
fn execute(run: ResolvedRun, resume: bool, json: bool) -> Result<()> {
    let ResolvedRun {
        scenario,
        goal,
        method,
        method_config,
        config,
        config_text,
        dir,
        runs_dir,
    } = run;
    let dir = RunDir { root: dir };
    let budget = config.queries;
    let resuming = prepare_directory(&dir, &config_text, resume)?;

    let demo = planner::demonstration(&scenario, config.seed)
        .with_context(|| format!("cannot plan the demonstration of `{}`", scenario.name))?;
    let r0 = if method.uses_r0() {
        Some(phase1::reward(
            &runs_dir,
            &scenario,
            &demo,
            config.seed,
            &config.mairl,
            json,
        )?)
    } else {
        None
    };
    let mut learner = match resuming {
        Some(checkpoint) => Learner::restore(&method_config, &scenario, r0.as_ref(), &checkpoint)
            .with_context(|| format!("cannot resume {}", dir.root.display()))?,
        None => Learner::new(
            &method_config,
            &scenario,
            &demo,
            r0.as_ref(),
            Seeds::new(config.seed),
        )?,
    };
    let logged = read_history(&dir, learner.iteration())?;
    let mut logs = Logs::of(&logged)?;
    // The metrics so far; the records live on only as `logs`' text.
    let mut history: Vec<Metrics> = logged.into_iter().map(|(_, m)| m).collect();
    let oracle_lines = oracle_lines(&dir, &scenario, &goal, config.seed)?;
    let oracle_r_eval = mean(oracle_lines.iter().map(|l| l.r_eval));
    let mut oracle = SimulatedOracle::new(goal.clone());

    let bar = progress_bar(json, budget, learner.iteration());
    let started = Instant::now();
    let previous_wall = history.last().map_or(0.0, |m| m.wall_s);
    while learner.iteration() < budget {
        let step = learner.step(&mut oracle)?;
        let mut eval_rng = Seeds::new(config.seed).substream("evaluation", step.iteration as u64);
        let evaluation = evaluation::evaluate(
            &scenario,
            &goal,
            learner.test_reward().as_ref(),
            &config.goal_search,
            1,
            &mut eval_rng,
        );
        let metrics = Metrics {
            queries: step.iteration + 1,
            answer: step.answer,
            accepted: accepted_count(&history) + usize::from(step.answer == Some(Answer::Accept)),
            graph: step.current.to_string(),
            test_graph: learner.inferred_graph().cloned(),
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
        write_query_picture(&dir, &scenario, &step)?;
        logs.push(&step.record, &metrics)?;
        history.push(metrics);
        logs.write(&dir)?;
        // The loop's state last: a run killed before this line redoes this query on resume.
        write_atomic(&dir.path("state.json"), learner.checkpoint()?.as_bytes())?;
    }
    bar.finish_and_clear();
    finish(
        &dir,
        &scenario,
        &demo,
        &learner,
        &goal,
        &config,
        &history,
        oracle_r_eval,
        r0.as_ref(),
        json,
    )
}

/// Checks the run directory: a fresh run needs it empty of a run; `--resume` needs the same
/// configuration. Returns the learner's checkpoint to resume from.
fn prepare_directory(dir: &RunDir, config_text: &str, resume: bool) -> Result<Option<String>> {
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
    Ok(Some(read_text(&state_path)?))
}

/// The queries already logged (the method's record and the metrics), cut to the learner's
/// completed iterations.
fn read_history(dir: &RunDir, completed: usize) -> Result<Vec<(serde_json::Value, Metrics)>> {
    let path = dir.path("queries.jsonl");
    if completed == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    read_text(&path)?
        .lines()
        .take(completed)
        .map(|line| {
            let mut value: serde_json::Value = serde_json::from_str(line)?;
            let metrics = serde_json::from_value(value["metrics"].take())?;
            Ok((value["record"].take(), metrics))
        })
        .collect::<Result<_, serde_json::Error>>()
        .with_context(|| format!("{} is damaged", path.display()))
}

fn accepted_count(history: &[Metrics]) -> usize {
    history.last().map_or(0, |m| m.accepted)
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

pub(crate) fn edge_marks(graph: &gem_learn::graph::Graph) -> Vec<EdgeMark> {
    graph
        .edges_with_mappings()
        .map(|((a, b), m)| EdgeMark::new(a, b, m.rotation, m.scale))
        .collect()
}

fn write_query_picture(dir: &RunDir, scenario: &Scenario, step: &Step) -> Result<()> {
    let (Some(query), Some(answer)) = (&step.query, step.answer) else {
        return Ok(());
    };
    let frame = match answer {
        Answer::Accept => Frame::Accepted,
        Answer::Reject => Frame::Rejected,
        Answer::Skip => Frame::Pending,
    };
    let scene = Scene::new(&scenario.objects, &scenario.world, query)
        .with_edges(edge_marks(&step.tested))
        .with_frame(frame)
        .with_caption(format!("query {}: {}", step.iteration + 1, step.caption));
    let path = dir.path(&format!("pictures/query_{:03}.png", step.iteration + 1));
    write_atomic(&path, &render_png(&scene, PICTURE_PX)?)
}

/// `queries.jsonl` and `metrics.csv` as text, each query's lines rendered once when it is
/// logged: both files are rewritten (atomically) after every query, and rendering all of a
/// 300-query history again each time was a quadratic share of a run's time.
struct Logs {
    jsonl: String,
    csv: String,
}

impl Logs {
    /// The logs of `history`.
    fn of(history: &[(serde_json::Value, Metrics)]) -> Result<Self> {
        let mut logs = Logs {
            jsonl: String::new(),
            csv: String::from(
                "queries,answer,accepted,graph,test_graph,r_eval,success,lenient_success,displacement,wall_s\n",
            ),
        };
        for (record, metrics) in history {
            logs.push(record, metrics)?;
        }
        Ok(logs)
    }

    /// Adds one query's lines.
    fn push(&mut self, record: &serde_json::Value, m: &Metrics) -> Result<()> {
        self.jsonl.push_str(&serde_json::to_string(
            &json!({ "record": record, "metrics": m }),
        )?);
        self.jsonl.push('\n');
        self.csv.push_str(&format!(
            "{},{},{},\"{}\",\"{}\",{},{},{},{},{:.3}\n",
            m.queries,
            m.answer.map_or("none", Answer::name),
            m.accepted,
            m.graph,
            m.test_graph
                .as_ref()
                .map_or_else(|| "none".to_string(), Graph::to_string),
            m.r_eval,
            m.success,
            m.lenient_success,
            m.displacement,
            m.wall_s
        ));
        Ok(())
    }

    /// Writes both files.
    fn write(&self, dir: &RunDir) -> Result<()> {
        write_atomic(&dir.path("queries.jsonl"), self.jsonl.as_bytes())?;
        write_atomic(&dir.path("metrics.csv"), self.csv.as_bytes())
    }
}

#[allow(clippy::too_many_arguments)]
fn finish(
    dir: &RunDir,
    scenario: &Scenario,
    demo: &watchmove::Demonstration,
    learner: &Learner,
    goal: &Goal,
    config: &RunConfig,
    history: &[Metrics],
    oracle_r_eval: f64,
    r0: Option<&EdgeMlp<f32>>,
    json: bool,
) -> Result<()> {
    for (name, bytes) in learner.checkpoints()? {
        write_atomic(&dir.path(&name), &bytes)?;
    }
    let graph = learner.inferred_graph();
    let no_edges = Graph::empty(scenario.objects.len());
    let drawn = graph.unwrap_or(&no_edges);
    let caption = match graph {
        Some(graph) => format!("{} inferred graph {}", scenario.name, graph),
        None => format!(
            "{} {}: no graph (every pair is read)",
            scenario.name, config.method
        ),
    };
    let graph_scene = Scene::new(&scenario.objects, &scenario.world, demo.last())
        .with_edges(edge_marks(drawn))
        .with_caption(caption);
    write_atomic(
        &dir.path("pictures/graph.png"),
        &render_png(&graph_scene, PICTURE_PX)?,
    )?;
    let mut rng =
        Seeds::new(config.seed).substream("evaluation", history.len().saturating_sub(1) as u64);
    let evaluation = evaluation::evaluate(
        scenario,
        goal,
        learner.test_reward().as_ref(),
        &config.goal_search,
        1,
        &mut rng,
    );
    for trial in &evaluation.trials {
        let layout: &State = &scenario.tests[trial.layout];
        let scene = Scene::new(&scenario.objects, &scenario.world, &trial.choice.state)
            .with_ghost(layout)
            .with_edges(edge_marks(drawn))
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
    let last = history.last().cloned();
    let hypothesis = evaluation::true_hypothesis(goal, scenario.objects.len())
        .context("the task's goal names an object it does not have")?;
    let seeds = Seeds::new(config.seed);
    let true_line = learner
        .evaluate_hypothesis(&hypothesis, r0, scenario, goal, &config.goal_search, &seeds)?
        .map(|e| (e.r_eval, e.success_rate == 1.0));
    let with_true_hypothesis = true_line.map(|(r_eval, success)| {
        json!({
            "graph": edges_json(&hypothesis),
            "mappings": mappings_json(&hypothesis),
            "r_eval": r_eval,
            "success": success,
        })
    });
    let summary = json!({
        "task": config.task,
        "method": config.method,
        "seed": config.seed,
        "queries": history.len(),
        "accepted": accepted_count(history),
        "graph": graph.map(edges_json),
        "mappings": graph.map(mappings_json),
        "r_eval": last.as_ref().map(|m| m.r_eval),
        "success": last.as_ref().map(|m| m.success),
        "lenient_success": last.as_ref().map(|m| m.lenient_success),
        "displacement": last.as_ref().map(|m| m.displacement),
        "oracle_r_eval": oracle_r_eval,
        "true_hypothesis": with_true_hypothesis,
        "wall_s": last.as_ref().map(|m| m.wall_s),
        "goal_state": evaluation.trials.first().map(|t| state_json(&t.choice.state)),
        "curve": history.iter().map(|m| json!({"queries": m.queries, "r_eval": m.r_eval, "success": m.success})).collect::<Vec<_>>(),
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
            graph.map_or_else(|| "none".to_string(), Graph::to_string)
        );
        if let Some(m) = last {
            println!(
                "R_eval {:+.3} (oracle {:+.3}), success {}, lenient {}, displacement {:.2}, {:.1} s",
                m.r_eval, oracle_r_eval, m.success, m.lenient_success, m.displacement, m.wall_s
            );
        }
        if let Some((r_eval, success)) = true_line {
            println!(
                "with the true hypothesis {hypothesis}: R_eval {r_eval:+.3}, success {success}"
            );
        }
        println!("run directory: {}", dir.root.display());
    }
    Ok(())
}

/// A graph's edges as `[[a, b], ...]`.
fn edges_json(graph: &Graph) -> Vec<[usize; 2]> {
    graph.edges().map(|(a, b)| [a, b]).collect()
}

/// A graph's mapping flags as `{"a-b": ["rotation", "scale"]}`, edges without flags left out.
fn mappings_json(graph: &Graph) -> serde_json::Map<String, serde_json::Value> {
    graph
        .edges_with_mappings()
        .filter(|(_, m)| !m.is_empty())
        .map(|((a, b), m)| (format!("{a}-{b}"), json!(m.names())))
        .collect()
}
