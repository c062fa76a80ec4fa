//! `gem serve`: a person is the oracle. A local web server shows the demonstration, then each
//! query the learner computes, and takes the person's accept / reject / skip.
//!
//! Two threads of control share one [`Session`]: the learner runs on a plain thread (its steps
//! take seconds of CPU), the axum handlers on a small tokio runtime. The page polls
//! `GET /api/state`, shows the picture and posts the answer; the handler writes the answer to
//! `answers.jsonl` and only then hands it to the learner, which applies it, computes and
//! publishes the next query, and then scores the answer, writes the run's logs and checkpoints
//! itself with the next query pending (the first query is checkpointed before it is shown).
//!
//! So on disk an answer always exists before its effect: a restarted server restores the
//! checkpoint, replays the answers logged after it (recomputing, bit for bit, any query shown
//! but not yet checkpointed), and shows the pending query again — no answer lost, none asked
//! for twice.

pub mod answers;
pub mod api;
pub mod app_error;
pub mod clock;
pub mod hosts;
pub mod learner;
pub mod pictures;
pub mod session;

use crate::error::bad_input;
use answers::AnswerLog;
use anyhow::{anyhow, Context, Result};
use api::{Page, Shared};
use gem_driver::{Driver, ResolvedRun};
use hosts::{AllowedHost, Hosts, PublicUrl};
use learner::SessionLearner;
use serde_json::json;
use session::{Message, Session};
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
    /// The address people open, when a reverse proxy stands in front.
    pub public_url: Option<PublicUrl>,
}

/// Runs the server until Ctrl-C (or until the learner fails).
pub fn run(options: Options) -> Result<()> {
    let Options {
        run,
        addr,
        allowed_hosts,
        public_url,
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
    // Opening the run plans the demonstration and trains R0 when it is not cached yet, before
    // the page is served.
    let learner = SessionLearner::open(run)?;
    let driver = &learner.driver;

    let (answers_tx, answers_rx) = mpsc::channel();
    let scenario = driver.run.scenario.clone();
    let config = &driver.run.config;
    let shared = Arc::new(Shared {
        session: Mutex::new(Session::new(log, answers_tx, annotator.clone(), budget)),
        demo: Arc::new(pictures::DemoPictures::new(&scenario, &driver.demo)?),
        info: session_info(driver, &annotator),
        scenario,
    });
    let hosts = Hosts::new(local.port(), allowed_hosts).behind(public_url);
    println!(
        "gem serve: {} with {}, {budget} queries, annotator {annotator}",
        config.task, config.method
    );
    println!("run directory: {}", driver.run.dir.display());
    if resumed_answers > 0 {
        println!("resuming after {resumed_answers} answers");
    }
    print_where_to_open(local, &hosts, "");

    let (failure_tx, failure_rx) = tokio::sync::oneshot::channel::<anyhow::Error>();
    let job = LearnerJob {
        shared: Arc::clone(&shared),
        learner,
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

    serve_until_stopped(listener, api::router(shared, hosts), failure_rx)
}

/// `GET api/info` of a session: what the page shows of it.
pub fn session_info(driver: &Driver, annotator: &str) -> serde_json::Value {
    let (scenario, config) = (&driver.run.scenario, &driver.run.config);
    json!({
        "task": scenario.name,
        "description": scenario.description,
        "method": config.method,
        "seed": config.seed,
        "annotator": annotator,
        "queries_total": config.queries,
        "demo_length": driver.demo.len(),
        "objects": scenario.objects.len(),
        "tests": scenario.tests.len(),
        "legend": pictures::legend(),
    })
}

/// Says where the page is: which hosts it answers to when it listens beyond this machine, and
/// last, on a line of its own (scripts and tests wait for it), a URL to open here.
/// `path` is where the page is under the server's root (empty for `gem serve`'s `/`).
pub fn print_where_to_open(local: SocketAddr, hosts: &Hosts, path: &str) {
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
    if let Some(public) = hosts.public() {
        println!(
            "people open {}/{path} (through the reverse proxy)",
            public.base()
        );
    }
    println!("open http://{here}/{path}");
}

/// Serves `router` on `listener` until Ctrl-C (a clean stop) or until the learner reports a
/// failure (returned as the error).
pub fn serve_until_stopped(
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
    learner: SessionLearner,
    answers: Receiver<Message>,
}

impl LearnerJob {
    fn run(mut self) -> Result<()> {
        let page = &*self.shared;
        self.learner.catch_up(page)?;
        while !self.learner.done() {
            self.learner.ask_next(page)?;
            // The query is on screen: the last answer's scoring while the person looks at it.
            self.learner.driver.record_answer()?;
            let Ok(message) = self.answers.recv() else {
                // The server is shutting down.
                return Ok(());
            };
            self.learner.apply(message)?;
        }
        page.session()
            .think("choosing the learned goal in the test layouts");
        let outcome = self.learner.finish()?;
        page.session().finish(outcome);
        Ok(())
    }
}
