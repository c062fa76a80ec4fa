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

pub mod answers;
mod api;
mod clock;
pub mod hosts;
mod pictures;
mod session;

use crate::error::bad_input;
use answers::{AnswerLog, AnswerRecord};
use anyhow::{anyhow, bail, Context, Result};
use api::Shared;
use gem_driver::{Driver, ResolvedRun, Start};
use hosts::{AllowedHost, Hosts};
use serde_json::json;
use session::{Message, Outcome, Session, ShownQuery};
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};

/// Everything `gem serve` was asked for.
pub struct Options {
    /// The run, resolved for the annotator ([`ResolvedRun::for_annotator`]): its task, method,
    /// settings and directory. Its goal only scores the learned goal for the experimenter (the
    /// learner and the page never see it).
    pub run: ResolvedRun,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Names (or addresses) besides the loopback ones and the address a request comes in on
    /// under which the page may be reached (`--allow-host`).
    pub allowed_hosts: Vec<AllowedHost>,
}

/// Runs the server until Ctrl-C (or until the learner fails).
pub fn run(options: Options) -> Result<()> {
    let Options {
        run,
        addr,
        allowed_hosts,
    } = options;
    if !run.method.asks_queries() {
        return Err(bad_input(format!(
            "method `{}` asks no query: serve a method that learns from answers",
            run.method
        )));
    }
    if run.config.queries == 0 {
        return Err(bad_input("--queries must be at least 1"));
    }
    let annotator = run
        .config
        .annotator
        .clone()
        .context("a served run names its annotator")?;
    let listener = std::net::TcpListener::bind(addr)
        .map_err(|e| anyhow!("cannot listen on {addr}: {e} (try another --port)"))?;
    listener.set_nonblocking(true)?;
    let local = listener.local_addr()?;

    let log = AnswerLog::open(&run.dir.answers())?;
    let resumed_answers = log.records().len();
    let budget = run.config.queries;
    // Opening the run plans the demonstration and trains R0 when it is not cached yet (about
    // ten seconds, once per task and seed), before the page is served.
    let mut driver = Driver::open(run, Start::Resume, true)?;
    driver.keep_undo_points()?;

    let (answers_tx, answers_rx) = mpsc::channel();
    let scenario = driver.run.scenario.clone();
    let config = &driver.run.config;
    let shared = Arc::new(Shared {
        session: Mutex::new(Session::new(log, answers_tx, annotator.clone(), budget)),
        demo: pictures::DemoPictures::new(&scenario, &driver.demo)?,
        info: json!({
            "task": scenario.name,
            "description": scenario.description,
            "method": config.method,
            "seed": config.seed,
            "annotator": annotator,
            "queries_total": budget,
            "demo_length": driver.demo.len(),
            "objects": scenario.objects.len(),
            "tests": scenario.tests.len(),
            "legend": pictures::legend(),
        }),
        scenario,
        hosts: Hosts::new(local.port(), allowed_hosts),
    });
    println!(
        "gem serve: {} with {}, {budget} queries, annotator {annotator}",
        config.task, config.method
    );
    println!("run directory: {}", driver.run.dir.display());
    if resumed_answers > 0 {
        println!("resuming after {resumed_answers} answers");
    }
    print_where_to_open(local, &shared.hosts);

    let (failure_tx, failure_rx) = tokio::sync::oneshot::channel::<anyhow::Error>();
    let job = LearnerJob {
        shared: Arc::clone(&shared),
        driver,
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

/// Says where the page is: which hosts it answers to when it listens beyond this machine, and
/// last, on a line of its own (scripts and tests wait for it), a URL to open here.
fn print_where_to_open(local: SocketAddr, hosts: &Hosts) {
    let port = local.port();
    let names: Vec<String> = hosts
        .extra()
        .iter()
        .map(|h| format!("http://{h}:{port}/"))
        .collect();
    if !local.ip().is_loopback() {
        println!("listening on {local}: anyone who reaches it can answer (docs/serve.md)");
        let by_address = if local.ip().is_unspecified() {
            format!("http://ADDRESS:{port}/ with an IP address of this machine")
        } else {
            format!("http://{local}/")
        };
        if names.is_empty() {
            println!(
                "from another machine open {by_address}; a host name is refused (421) unless \
                 given with --allow-host NAME"
            );
        } else {
            println!(
                "from another machine open {by_address}, or {}",
                names.join(", ")
            );
        }
    } else if !names.is_empty() {
        println!("also served as {}", names.join(", "));
    }
    // Under the address it is bound to, or under loopback when bound to all of them (a browser
    // may not open `0.0.0.0`, and this server does not answer to it).
    let here = match local.ip() {
        IpAddr::V4(ip) if ip.is_unspecified() => SocketAddr::new(Ipv4Addr::LOCALHOST.into(), port),
        IpAddr::V6(ip) if ip.is_unspecified() => SocketAddr::new(Ipv6Addr::LOCALHOST.into(), port),
        _ => local,
    };
    println!("open http://{here}/");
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
        // Each request learns the address its connection came in on, for the Host check.
        let service = router.into_make_service_with_connect_info::<api::Connection>();
        let server = axum::serve(listener, service).with_graceful_shutdown(ctrl_c);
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

/// The learner's side of a session, run on its own thread.
struct LearnerJob {
    shared: Arc<Shared>,
    driver: Driver,
    answers: Receiver<Message>,
}

impl LearnerJob {
    fn run(mut self) -> Result<()> {
        self.replay()?;
        let budget = self.driver.budget();
        let mut started = std::time::Instant::now();
        while !self.driver.done() {
            self.shared.session().think(format!(
                "computing query {} of {budget}",
                self.driver.answered() + 1
            ));
            let query = self.prepare()?;
            // Checkpointed with the query pending, so that a restart asks this very query.
            self.driver.checkpoint()?;
            let mut session = self.shared.session();
            session.record_pace(started.elapsed().as_secs_f64());
            session.ask(query);
            drop(session);
            let Ok(message) = self.answers.recv() else {
                // The server is shutting down.
                return Ok(());
            };
            started = std::time::Instant::now();
            match message {
                Message::Answer(answer) => {
                    self.driver.resolve(answer)?;
                }
                Message::Undo => self.driver.undo()?,
            }
        }
        self.shared
            .session()
            .think("choosing the learned goal in the test layouts");
        let outcome = self.outcome()?;
        self.shared.session().finish(outcome);
        Ok(())
    }

    fn prepare(&mut self) -> Result<ShownQuery> {
        let query = self
            .driver
            .prepare()?
            .context("this method asks no query")?;
        Ok(ShownQuery::of(query))
    }

    /// Applies the answers logged after the checkpoint: the server stopped between logging an
    /// answer and checkpointing its effect (or between logging an undo and taking it back).
    fn replay(&mut self) -> Result<()> {
        let logged: Vec<AnswerRecord> = self.shared.session().logged().to_vec();
        let log_path = self.driver.run.dir.answers();
        if self.driver.answered() == logged.len() + 1 && self.driver.can_undo() {
            self.driver.undo()?;
        }
        let done = self.driver.answered();
        if done > logged.len() {
            bail!(
                "{}: the learner has {done} answers, the log only {}",
                log_path.display(),
                logged.len()
            );
        }
        for record in &logged[done..] {
            self.shared
                .session()
                .think(format!("replaying answer {}", record.query_id + 1));
            let query = self.prepare()?;
            if query.iteration != record.query_id
                || gem_driver::state_json(&query.state) != record.state
            {
                bail!(
                    "{}: answer {} is to another query than the learner's",
                    log_path.display(),
                    record.query_id + 1
                );
            }
            self.driver.resolve(record.answer)?;
        }
        Ok(())
    }

    /// The learned goal in every test layout and the inferred graph as pictures for the page
    /// (the run directory gets the driver's PNGs and `summary.json`).
    fn outcome(&self) -> Result<Outcome> {
        let finished = self.driver.finish()?;
        let scenario = &self.driver.run.scenario;
        let graph = self.driver.learner().inferred_graph();
        let test_svgs = finished
            .evaluation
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
            .map(|g| pictures::graph_svg(scenario, &self.driver.demo, g))
            .transpose()?;
        Ok(Outcome {
            graph: finished.summary.graph_text,
            graph_svg,
            test_svgs,
        })
    }
}
