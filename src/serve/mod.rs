//! `gem serve`: a person is the oracle. A local web server shows the demonstration, then each
//! query the learner computes, and takes the person's accept / reject / skip.
//!
//! Two threads of control share one [`Session`]: the learner runs on a plain thread (its steps
//! take seconds of CPU), the axum handlers on a small tokio runtime. The learner computes a
//! query, checkpoints itself with the query pending, and publishes it; the page polls
//! `GET /api/state`, shows the picture and posts the answer; the handler writes the answer to
//! `answers.jsonl` and only then hands it to the learner, which applies it and checkpoints again.
//!
//! So on disk an answer always exists before its effect, and a query before it is shown: a
//! restarted server restores the checkpoint, replays the answers logged after it, and shows the
//! pending query again — no answer lost, none asked for twice.

mod answers;
mod api;
mod clock;
mod curve;
mod learner;
mod pictures;
mod session;

use crate::commands::run::DEFAULT_BUDGET;
use crate::error::bad_input;
use crate::files::{read_text, write_atomic};
use crate::learner::{MethodConfig, MethodName};
use crate::phase1;
use answers::{AnswerLog, AnswerRecord};
use anyhow::{anyhow, bail, Context, Result};
use api::Shared;
use curve::Curve;
use gem_learn::evaluation::GoalSearchConfig;
use gem_learn::gem::GemConfig;
use gem_learn::mairl::MairlConfig;
use gem_learn::oracle::Answer;
use gem_learn::request::RequestConfig;
use learner::HumanLearner;
use serde::Serialize;
use serde_json::json;
use session::{Outcome, Session};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use watchmove::{planner, Demonstration, Goal, Scenario};

/// Everything `gem serve` was asked for.
pub struct Options {
    /// The task's objects, room, layouts and demonstration.
    pub scenario: Scenario,
    /// The task's goal: only to score the learned goal for the experimenter (the learner and the
    /// page never see it).
    pub goal: Goal,
    /// The method (one that asks queries).
    pub method: MethodName,
    /// The run seed.
    pub seed: u64,
    /// Number of queries; `None` = the task's budget ([`DEFAULT_BUDGET`] if it has none).
    pub queries: Option<usize>,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Root of the run directories.
    pub runs_dir: PathBuf,
    /// Who answers (part of the run directory's name).
    pub annotator: String,
    /// Generator steps of phase 1, if not the default.
    pub mairl_steps: Option<usize>,
    /// Updates per proposal fine-tune (ReQueST: of its pre-training), if not the default.
    pub finetune_steps: Option<usize>,
}

/// The resolved configuration of a session, written to `config.toml`; a restart must match it.
#[derive(Debug, Serialize)]
struct SessionConfig {
    program_version: String,
    task: String,
    method: String,
    seed: u64,
    queries: usize,
    annotator: String,
    mairl: MairlConfig,
    #[serde(skip_serializing_if = "Option::is_none")]
    gem: Option<GemConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    request: Option<RequestConfig>,
    goal_search: GoalSearchConfig,
}

/// The longest annotator name: it is part of a directory name.
const MAX_ANNOTATOR_LEN: usize = 40;

/// The run directory of a session: beside the simulated-oracle runs of the same method, never
/// inside one, so that removing a simulated run cannot remove a person's answers.
fn run_directory(
    runs_dir: &Path,
    task: &str,
    method: MethodName,
    annotator: &str,
    seed: u64,
) -> PathBuf {
    runs_dir
        .join(task)
        .join(method.name())
        .join(format!("human-{annotator}"))
        .join(format!("seed{seed}"))
}

/// Runs the server until Ctrl-C (or until the learner fails).
pub fn run(options: Options) -> Result<()> {
    check_annotator(&options.annotator)?;
    HumanLearner::check_method(options.method).map_err(bad_input)?;
    let scenario = options.scenario;
    let budget = options
        .queries
        .or(scenario.budget)
        .unwrap_or(DEFAULT_BUDGET);
    if budget == 0 {
        return Err(bad_input("--queries must be at least 1"));
    }
    let mut mairl = MairlConfig::default();
    if let Some(steps) = options.mairl_steps {
        mairl.generator_steps = steps;
    }
    let method_config = options.method.config(options.finetune_steps);
    let config = SessionConfig {
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        task: scenario.name.clone(),
        method: options.method.name().to_string(),
        seed: options.seed,
        queries: budget,
        annotator: options.annotator.clone(),
        mairl,
        gem: method_config.gem(),
        request: method_config.request(),
        goal_search: GoalSearchConfig::default(),
    };
    let dir = run_directory(
        &options.runs_dir,
        &scenario.name,
        options.method,
        &options.annotator,
        options.seed,
    );
    let config_text = toml::to_string(&config).context("cannot write the configuration")?;
    check_directory(&dir, &config_text)?;

    let demo = planner::demonstration(&scenario, options.seed)
        .with_context(|| format!("cannot plan the demonstration of `{}`", scenario.name))?;
    let log = AnswerLog::open(&dir.join("answers.jsonl"))?;
    let checkpoint_path = dir.join("state.json");
    let checkpoint = checkpoint_path
        .exists()
        .then(|| read_text(&checkpoint_path))
        .transpose()?;
    let resumed_answers = log.records().len();

    let (answers_tx, answers_rx) = mpsc::channel();
    let shared = Arc::new(Shared {
        session: Mutex::new(Session::new(
            log,
            answers_tx,
            options.annotator.clone(),
            budget,
        )),
        demo: pictures::DemoPictures::new(&scenario, &demo)?,
        info: json!({
            "task": scenario.name,
            "description": scenario.description,
            "method": config.method,
            "seed": config.seed,
            "annotator": config.annotator,
            "queries_total": budget,
            "demo_length": demo.len(),
            "objects": scenario.objects.len(),
            "tests": scenario.tests.len(),
            "legend": pictures::legend(),
        }),
        scenario: scenario.clone(),
    });

    let listener = std::net::TcpListener::bind(options.addr).map_err(|e| {
        anyhow!(
            "cannot listen on {}: {e} (try another --port)",
            options.addr
        )
    })?;
    listener.set_nonblocking(true)?;
    let local = listener.local_addr()?;
    println!(
        "gem serve: {} with {}, {budget} queries, annotator {}",
        scenario.name, config.method, config.annotator
    );
    println!("run directory: {}", dir.display());
    if resumed_answers > 0 {
        println!("resuming after {resumed_answers} answers");
    }
    // The URL last, on a line of its own: scripts and tests wait for it.
    println!("open http://{local}/");

    let (failure_tx, failure_rx) = tokio::sync::oneshot::channel::<anyhow::Error>();
    let job = LearnerJob {
        shared: Arc::clone(&shared),
        scenario,
        goal: options.goal,
        demo,
        config,
        method: options.method,
        method_config,
        runs_dir: options.runs_dir,
        dir,
        checkpoint,
        answers: answers_rx,
    };
    std::thread::Builder::new()
        .name("learner".into())
        .spawn(move || {
            if let Err(err) = job.run() {
                let _ = failure_tx.send(err);
            }
        })
        .context("cannot start the learner thread")?;

    serve_until_stopped(listener, api::router(shared), failure_rx)
}

/// Serves `router` on `listener` until Ctrl-C (a clean stop) or until the learner reports a
/// failure (returned as the error).
fn serve_until_stopped(
    listener: std::net::TcpListener,
    router: axum::Router,
    learner_failure: tokio::sync::oneshot::Receiver<anyhow::Error>,
) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the web server's runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let ctrl_c = async {
            let _ = tokio::signal::ctrl_c().await;
            eprintln!("stopped; run the same command again to resume");
        };
        let server = axum::serve(listener, router).with_graceful_shutdown(ctrl_c);
        let learner_failed = async {
            match learner_failure.await {
                Ok(err) => err,
                // The learner finished: keep serving the outcome.
                Err(_) => std::future::pending().await,
            }
        };
        tokio::select! {
            served = server => served.context("the web server failed"),
            err = learner_failed => Err(err.context("the learner stopped")),
        }
    })
}

fn check_annotator(name: &str) -> Result<()> {
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if name.is_empty()
        || name.len() > MAX_ANNOTATOR_LEN
        || name.starts_with('.')
        || !name.chars().all(allowed)
    {
        return Err(bad_input(format!(
            "--annotator {name:?}: use 1 to {MAX_ANNOTATOR_LEN} letters, digits, `-`, `_` or `.` \
             (it names the run directory), not starting with `.`"
        )));
    }
    Ok(())
}

/// A new session writes its configuration; a restarted one must have the same.
fn check_directory(dir: &Path, config_text: &str) -> Result<()> {
    let config_path = dir.join("config.toml");
    if !config_path.exists() {
        return write_atomic(&config_path, config_text.as_bytes());
    }
    if read_text(&config_path)? != config_text {
        return Err(bad_input(format!(
            "{} holds a session with another configuration (queries, steps or version): \
             resume it with the same options, or pick another --annotator or --runs-dir",
            dir.display()
        )));
    }
    Ok(())
}

/// The learner's side of a session, run on its own thread.
struct LearnerJob {
    shared: Arc<Shared>,
    scenario: Scenario,
    goal: Goal,
    demo: Demonstration,
    config: SessionConfig,
    method: MethodName,
    method_config: MethodConfig,
    runs_dir: PathBuf,
    dir: PathBuf,
    checkpoint: Option<String>,
    answers: Receiver<Answer>,
}

impl LearnerJob {
    fn run(self) -> Result<()> {
        let mut learner = self.learner()?;
        let mut curve = Curve::open(&self.dir.join("curve.jsonl"), learner.answered())?;
        self.replay(&mut learner, &mut curve)?;
        let budget = self.config.queries;
        while learner.answered() < budget {
            self.shared.session().think(format!(
                "computing query {} of {budget}",
                learner.answered() + 1
            ));
            let query = learner.prepare()?;
            // Checkpointed with the query pending, so that a restart asks this very query.
            self.checkpoint(&learner)?;
            self.shared.session().ask(query);
            let Ok(answer) = self.answers.recv() else {
                // The server is shutting down.
                return Ok(());
            };
            self.resolve(&mut learner, &mut curve, answer)?;
        }
        self.shared
            .session()
            .think("choosing the learned goal in the test layouts");
        let outcome = self.outcome(&learner, &curve)?;
        self.shared.session().finish(outcome);
        Ok(())
    }

    /// The learner restored from its checkpoint, or a new one after phase 1.
    fn learner(&self) -> Result<HumanLearner> {
        if let Some(text) = &self.checkpoint {
            self.shared.session().think("restoring the session");
            return HumanLearner::restore(&self.method_config, &self.scenario, text)
                .with_context(|| format!("{} is damaged", self.dir.join("state.json").display()));
        }
        if !self.shared.session().logged().is_empty() {
            bail!(
                "{} has answers but no state.json beside it: the run directory is incomplete",
                self.dir.display()
            );
        }
        let r0 = if self.method.uses_r0() {
            self.shared.session().think(
                "training the initial reward from the demonstration (once per task and seed)",
            );
            Some(phase1::reward(
                &self.runs_dir,
                &self.scenario,
                &self.demo,
                self.config.seed,
                &self.config.mairl,
                true,
            )?)
        } else {
            None
        };
        self.shared.session().think("starting the learner");
        HumanLearner::start(
            &self.method_config,
            &self.scenario,
            &self.demo,
            r0.as_ref(),
            self.config.seed,
        )
    }

    /// Applies the answers logged after the checkpoint: the server stopped between logging an
    /// answer and checkpointing its effect.
    fn replay(&self, learner: &mut HumanLearner, curve: &mut Curve) -> Result<()> {
        let logged: Vec<AnswerRecord> = self.shared.session().logged().to_vec();
        let done = learner.answered();
        if done > logged.len() {
            bail!(
                "{}: the learner has {done} answers, answers.jsonl only {}",
                self.dir.display(),
                logged.len()
            );
        }
        for record in &logged[done..] {
            self.shared
                .session()
                .think(format!("replaying answer {}", record.query_id + 1));
            let query = learner.prepare()?;
            if query.iteration != record.query_id
                || crate::commands::state_json(&query.state) != record.state
            {
                bail!(
                    "{}: answer {} is to another query than the learner's",
                    self.dir.join("answers.jsonl").display(),
                    record.query_id + 1
                );
            }
            self.resolve(learner, curve, record.answer)?;
        }
        Ok(())
    }

    /// Applies `answer`, scores the learned goal for the curve, and checkpoints — in this
    /// order, so that a checkpoint never holds an answer whose curve point is missing.
    fn resolve(&self, learner: &mut HumanLearner, curve: &mut Curve, answer: Answer) -> Result<()> {
        learner.resolve(answer)?;
        let evaluation = learner.evaluate(
            &self.scenario,
            &self.goal,
            &self.config.goal_search,
            self.config.seed,
        );
        curve.record(
            learner.answered(),
            answer,
            &evaluation,
            learner.inferred_graph(),
        )?;
        self.checkpoint(learner)
    }

    fn checkpoint(&self, learner: &HumanLearner) -> Result<()> {
        write_atomic(
            &self.dir.join("state.json"),
            learner.checkpoint()?.as_bytes(),
        )
    }

    /// The learned goal in every test layout and the inferred graph: pictures for the page and
    /// the run directory, and `summary.json` with the experimenter's scores and the curve.
    fn outcome(&self, learner: &HumanLearner, curve: &Curve) -> Result<Outcome> {
        let scenario = &self.scenario;
        let evaluation = learner.evaluate(
            scenario,
            &self.goal,
            &self.config.goal_search,
            self.config.seed,
        );
        let graph = learner.inferred_graph();
        let test_svgs = evaluation
            .trials
            .iter()
            .map(|trial| {
                pictures::goal_svg(
                    scenario,
                    &scenario.tests[trial.layout],
                    &trial.choice.state,
                    graph,
                    format!("test layout {}: learned goal", trial.layout),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let graph_svg = graph
            .map(|g| pictures::graph_svg(scenario, &self.demo, g))
            .transpose()?;
        for (i, picture) in test_svgs.iter().enumerate() {
            write_atomic(
                &self.dir.join(format!("pictures/test{i}_goal.svg")),
                picture.as_bytes(),
            )?;
        }
        if let Some(picture) = &graph_svg {
            write_atomic(&self.dir.join("pictures/graph.svg"), picture.as_bytes())?;
        }
        let logged = self.shared.session().logged().to_vec();
        let count = |answer: Answer| logged.iter().filter(|r| r.answer == answer).count();
        let summary = json!({
            "task": self.config.task,
            "method": self.config.method,
            "seed": self.config.seed,
            "annotator": self.config.annotator,
            "queries": logged.len(),
            "accepted": count(Answer::Accept),
            "rejected": count(Answer::Reject),
            "skipped": count(Answer::Skip),
            "graph": graph,
            "graph_text": graph.map(ToString::to_string),
            "r_eval": evaluation.r_eval,
            "success_rate": evaluation.success_rate,
            "lenient_success_rate": evaluation.lenient_success_rate,
            "displacement": evaluation.displacement,
            "goal_states": evaluation
                .trials
                .iter()
                .map(|t| crate::commands::state_json(&t.choice.state))
                .collect::<Vec<_>>(),
            "curve": curve.points(),
        });
        write_atomic(
            &self.dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        Ok(Outcome {
            graph: graph.map(ToString::to_string),
            graph_svg,
            test_svgs,
        })
    }
}
