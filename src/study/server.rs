//! `gem study serve`: one server for the whole study. Every participant's link, `/p/<token>/`,
//! shows `gem serve`'s page — the intro, then their sessions one after the other, then a
//! thank-you — with `gem serve`'s API under the link. The admin page is `/admin/<token>/`.
//!
//! The learners of all sessions share a bounded pool of worker threads (one per core by
//! default): an answer or an undo wakes its participant's job, a worker takes it up, applies
//! what the page handed over and computes the next query. A participant's messages are applied
//! in order, by one worker at a time (the job holds the participant's learner); more people
//! than workers wait in the queue, their page saying "thinking…".
//!
//! Nothing is lost: an answer is committed to the database before the API answers 200 (the
//! session's log is the database's `answers` table), a query is checkpointed in its run
//! directory before it is shown, and a restart opens every unfinished session's learner as
//! `gem serve` does — the checkpoint, then the answers logged after it.

use super::create::session_spec;
use super::db::{self, Db};
use super::pool;
use super::status;
use crate::error::bad_input;
use crate::serve::answers::{AnswerLog, AnswerStore, Entry};
use crate::serve::api::{self, error, foreign, html, lock, with_type, Page};
use crate::serve::clock::rfc3339;
use crate::serve::hosts::{AllowedHost, Hosts};
use crate::serve::learner::SessionLearner;
use crate::serve::pictures::{self, DemoPictures};
use crate::serve::session::{Message, Session, ShownQuery};
use crate::serve::{print_where_to_open, serve_until_stopped, session_info};
use anyhow::{Context, Result};
use axum::extract::{Path as UrlPath, Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use gem_driver::{resolve, state_json, MethodName, RunDir, RunSpec};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::SystemTime;
use watchmove::{Scenario, Task};

/// Everything `gem study serve` was asked for.
pub struct Options {
    /// The study's directory.
    pub dir: PathBuf,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Host names besides the loopback ones the pages may be reached under.
    pub allowed_hosts: Vec<AllowedHost>,
    /// Worker threads for the learners (default: one per core).
    pub workers: Option<usize>,
}

/// The database, shared by the handlers and the workers.
type SharedDb = Arc<Mutex<Db>>;

/// Now, as the database records times.
fn now() -> String {
    rfc3339(SystemTime::now())
}

/// A session's answer log in the database.
struct DbAnswers {
    db: SharedDb,
    session: i64,
    next: usize,
}

impl AnswerStore for DbAnswers {
    fn append(&mut self, entry: &Entry) -> Result<()> {
        lock(&self.db).append_entry(self.session, self.next, entry)?;
        self.next += 1;
        Ok(())
    }
}

/// One of a participant's sessions, as planned.
struct Planned {
    id: i64,
    method: String,
    spec: RunSpec,
}

/// What the page shows of a participant beyond the session's own state.
struct View {
    /// Their current session, from 0 (the number of sessions once all are done).
    number: usize,
    began: bool,
    finished: bool,
    /// The current session's demonstration and `api/info`, once its learner is open.
    shown: Option<(Arc<DemoPictures>, Value)>,
}

/// The learner side of a participant: the current session's learner (opened by the first job
/// that needs it) and the messages its page handed over.
struct Slot {
    learner: Option<SessionLearner>,
    inbox: Receiver<Message>,
    /// A learner failed: this participant's jobs do nothing until the server restarts.
    failed: bool,
}

/// A participant: their link's page and their learner.
pub struct Participant {
    id: i64,
    label: String,
    index: usize,
    sessions: Vec<Planned>,
    queries: usize,
    scenario: Scenario,
    intro_html: String,
    db: SharedDb,
    session: Mutex<Session>,
    view: Mutex<View>,
    slot: Mutex<Slot>,
    jobs: Sender<usize>,
}

impl Participant {
    /// The page's session for planned session `number`: its log from the database.
    fn session_of(&self, number: usize) -> Result<(Session, Receiver<Message>)> {
        session_of(&self.db, &self.sessions[number], &self.label, self.queries)
    }

    fn session_json(&self, number: usize) -> Value {
        let shown = number.min(self.sessions.len() - 1);
        json!({
            "number": shown + 1,
            "of": self.sessions.len(),
            "method": self.sessions[shown].method,
        })
    }

    /// The job: brings the learner up to date with the page and shows the next query, moving
    /// on to the next session when one is over. A failure stops this participant's learner
    /// (the others go on) and is recorded; a restart of the server retries.
    fn advance(&self) {
        let mut slot = lock(&self.slot);
        if slot.failed {
            return;
        }
        if let Err(err) = self.step(&mut slot) {
            slot.failed = true;
            let message = format!("{err:#}");
            eprintln!("participant {}: the learner stopped: {message}", self.label);
            let number = lock(&self.view).number.min(self.sessions.len() - 1);
            let session = self.sessions[number].id;
            let _ = lock(&self.db).event(&now(), Some(self.id), Some(session), "failure", &message);
            self.session().think(
                "the learner stopped with an error: please tell the study's organiser \
                 (your answers are saved)",
            );
        }
    }

    fn step(&self, slot: &mut Slot) -> Result<()> {
        loop {
            let (number, began) = {
                let view = lock(&self.view);
                (view.number, view.began)
            };
            if !began || number >= self.sessions.len() {
                return Ok(());
            }
            let planned = &self.sessions[number];
            let mut moved = false;
            if slot.learner.is_none() {
                slot.learner = Some(self.open(number)?);
                moved = true;
            }
            let Slot { learner, inbox, .. } = slot;
            let learner = learner.as_mut().context("the learner is open")?;
            while let Ok(message) = inbox.try_recv() {
                learner.apply(message)?;
                moved = true;
            }
            if !learner.done() {
                if moved {
                    learner.ask_next(self)?;
                    self.record_query(planned.id, learner)?;
                }
                return Ok(());
            }
            self.session().think("saving this session");
            // The run's own end (summary, pictures); the page shows no outcome in a study.
            learner.driver.finish()?;
            {
                let db = lock(&self.db);
                db.finish_session(planned.id, &now())?;
                db.event(
                    &now(),
                    Some(self.id),
                    Some(planned.id),
                    "session finished",
                    "",
                )?;
            }
            // Dropping the learner lets go of its run directory.
            slot.learner = None;
            let next = number + 1;
            if next < self.sessions.len() {
                let (session, inbox) = self.session_of(next)?;
                slot.inbox = inbox;
                {
                    let mut view = lock(&self.view);
                    view.number = next;
                    view.shown = None;
                }
                *self.session() = session;
            } else {
                let mut view = lock(&self.view);
                view.number = next;
                view.finished = true;
                return Ok(());
            }
        }
    }

    /// Opens session `number`'s learner (restoring it after a restart) and what the page shows
    /// of it.
    fn open(&self, number: usize) -> Result<SessionLearner> {
        let planned = &self.sessions[number];
        self.session().think("preparing the session");
        let run = resolve(&planned.spec)?.for_annotator(&self.label)?;
        let mut learner = SessionLearner::open(run)?;
        learner.catch_up(self)?;
        let demo = Arc::new(DemoPictures::new(&self.scenario, &learner.driver.demo)?);
        let mut info = session_info(&learner.driver, &self.label);
        info["session"] = self.session_json(number);
        info["intro_html"] = json!(self.intro_html);
        info["ready"] = json!(true);
        lock(&self.view).shown = Some((demo, info));
        let db = lock(&self.db);
        let resumed = learner.driver.answered();
        db.start_session(planned.id, &now())?;
        let what = if resumed > 0 {
            format!("resumed after {resumed} answers")
        } else {
            String::new()
        };
        db.event(
            &now(),
            Some(self.id),
            Some(planned.id),
            "session opened",
            &what,
        )?;
        Ok(learner)
    }

    fn record_query(&self, session: i64, learner: &mut SessionLearner) -> Result<()> {
        let query = learner
            .driver
            .prepare()?
            .context("this method asks no query")?;
        let shown = ShownQuery::of(query);
        lock(&self.db).record_query(
            session,
            shown.iteration,
            &state_json(&shown.state),
            &shown.proposal,
            &now(),
        )
    }

    /// `POST api/begin`: the participant read the intro and agreed.
    fn begin(&self) -> Result<()> {
        let first = lock(&self.db).begin(self.id, &now())?;
        if first {
            lock(&self.db).event(&now(), Some(self.id), None, "began", "")?;
        }
        lock(&self.view).began = true;
        self.wake();
        Ok(())
    }
}

impl Page for Participant {
    fn session(&self) -> MutexGuard<'_, Session> {
        lock(&self.session)
    }

    fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    fn demo(&self) -> Option<Arc<DemoPictures>> {
        lock(&self.view)
            .shown
            .as_ref()
            .map(|(demo, _)| Arc::clone(demo))
    }

    fn info(&self) -> Value {
        let view = lock(&self.view);
        match &view.shown {
            Some((_, info)) => info.clone(),
            None => json!({
                "session": self.session_json(view.number),
                "intro_html": self.intro_html,
                "legend": pictures::legend(),
                "ready": false,
            }),
        }
    }

    fn state(&self) -> Value {
        let (number, began, finished, ready) = {
            let view = lock(&self.view);
            (view.number, view.began, view.finished, view.shown.is_some())
        };
        let mut state = self.session().status();
        state["session"] = self.session_json(number);
        state["sessions_done"] = json!(number.min(self.sessions.len()));
        state["ready"] = json!(ready);
        if !began {
            state["status"] = json!("intro");
            state["message"] = json!("read the introduction, then begin");
        } else if finished {
            state["status"] = json!("finished");
            state["message"] = json!("every session is done: thank you");
        }
        state
    }

    fn wake(&self) {
        // The workers outlive the handlers: a failed send means the server is stopping.
        let _ = self.jobs.send(self.index);
    }
}

/// The page's session of `planned`, with its log read from the database.
fn session_of(
    db: &SharedDb,
    planned: &Planned,
    label: &str,
    queries: usize,
) -> Result<(Session, Receiver<Message>)> {
    let entries = lock(db).entries(planned.id)?;
    let store = DbAnswers {
        db: Arc::clone(db),
        session: planned.id,
        next: entries.len(),
    };
    let id = planned.id;
    let log = AnswerLog::of_entries(entries, Box::new(store), |n| {
        format!("{}: session {id}, answer entry {n}", db::FILE)
    })?;
    let (tx, rx) = mpsc::channel();
    Ok((Session::new(log, tx, label.to_string(), queries), rx))
}

/// The whole study as the handlers see it.
struct Study {
    by_token: HashMap<String, Arc<Participant>>,
    admin_token: String,
    dir: PathBuf,
    db: SharedDb,
}

/// Runs the server until Ctrl-C.
pub fn run(options: Options) -> Result<()> {
    let Options {
        dir,
        addr,
        allowed_hosts,
        workers,
    } = options;
    let db = Db::open(&dir)?;
    // One server per study: a second one is refused (exit 2) while this one runs.
    let _lock = RunDir::new(&dir).lock()?;
    let settings = db.settings()?;
    let workers = workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .max(1);
    let listener = std::net::TcpListener::bind(addr)
        .map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e} (try another --port)"))?;
    listener.set_nonblocking(true)?;
    let local = listener.local_addr()?;

    let rows = db.participants()?;
    let sessions = db.sessions()?;
    let method_of = |name: &str| -> Result<MethodName> { name.parse().map_err(bad_input) };
    let first = sessions.first().context("the study has no session")?;
    let first_run = resolve(&session_spec(
        &settings.run,
        &dir,
        method_of(&first.method)?,
        first.seed,
        settings.queries,
    ))?;
    let task = Task::new(first_run.scenario.clone(), first_run.goal.clone()).to_toml();
    if task != settings.task_toml {
        return Err(bad_input(format!(
            "the study's task changed since the study was created (its file, or this gem's \
             built-in task): restore it, or create a new study ({})",
            dir.display()
        )));
    }
    let scenario = first_run.scenario;
    let intro_html = markdown_to_html(&settings.intro);
    let db: SharedDb = Arc::new(Mutex::new(db));
    lock(&db).event(
        &now(),
        None,
        None,
        "server started",
        &format!("{workers} workers"),
    )?;

    // The workers find a participant by index; the list exists only once they all do.
    let all: Arc<OnceLock<Arc<[Arc<Participant>]>>> = Arc::new(OnceLock::new());
    let jobs_tx = {
        let all = Arc::clone(&all);
        pool::start(workers, move |index| {
            if let Some(p) = all.get().and_then(|all| all.get(index)) {
                p.advance();
            }
        })?
    };
    let mut participants = Vec::with_capacity(rows.len());
    for (index, row) in rows.iter().enumerate() {
        let planned = sessions
            .iter()
            .filter(|s| s.participant == row.id)
            .map(|s| {
                Ok(Planned {
                    id: s.id,
                    method: s.method.clone(),
                    spec: session_spec(
                        &settings.run,
                        &dir,
                        method_of(&s.method)?,
                        s.seed,
                        settings.queries,
                    ),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let number = sessions
            .iter()
            .filter(|s| s.participant == row.id)
            .take_while(|s| s.finished_at.is_some())
            .count();
        let shown_number = number.min(planned.len() - 1);
        let (session, inbox) =
            session_of(&db, &planned[shown_number], &row.label, settings.queries)?;
        participants.push(Arc::new(Participant {
            id: row.id,
            label: row.label.clone(),
            index,
            queries: settings.queries,
            scenario: scenario.clone(),
            intro_html: intro_html.clone(),
            db: Arc::clone(&db),
            session: Mutex::new(session),
            view: Mutex::new(View {
                number,
                began: row.began_at.is_some(),
                finished: number >= planned.len(),
                shown: None,
            }),
            slot: Mutex::new(Slot {
                learner: None,
                inbox,
                failed: false,
            }),
            sessions: planned,
            jobs: jobs_tx.clone(),
        }));
    }
    let participants: Arc<[Arc<Participant>]> = participants.into();
    let _ = all.set(Arc::clone(&participants));
    // Everyone who began and is not done continues: their learners are restored now, not when
    // they come back, so that the page is ready for them.
    let mut resuming = 0;
    for p in participants.iter() {
        let view = lock(&p.view);
        if view.began && !view.finished {
            resuming += 1;
            drop(view);
            p.wake();
        }
    }

    let hosts = Hosts::new(local.port(), allowed_hosts);
    let study = Arc::new(Study {
        // The participants were built from `rows`, in order.
        by_token: rows
            .iter()
            .zip(participants.iter())
            .map(|(row, p)| (row.token.clone(), Arc::clone(p)))
            .collect(),
        admin_token: settings.admin_token.clone(),
        dir: dir.clone(),
        db: Arc::clone(&db),
    });
    println!(
        "gem study serve: {} participants × {} ({} queries each), {workers} learner workers",
        participants.len(),
        settings.methods.join(", "),
        settings.queries
    );
    println!("study directory: {}", dir.display());
    if resuming > 0 {
        println!("resuming {resuming} participants");
    }
    println!(
        "participants' links: `gem study status {} --links`",
        dir.display()
    );
    let (_keep_open, never) = tokio::sync::oneshot::channel();
    print_where_to_open(local, &hosts, &format!("admin/{}/", settings.admin_token));
    serve_until_stopped(listener, router(study, hosts), never)
}

/// The intro's Markdown as HTML (the study's own text: its HTML is passed through).
pub fn markdown_to_html(markdown: &str) -> String {
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, pulldown_cmark::Parser::new(markdown));
    out
}

fn router(study: Arc<Study>, hosts: Hosts) -> Router {
    let links = api::page_routes::<Participant>("/p/{token}")
        .route("/p/{token}/api/begin", post(begin))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&study),
            participant_of_link,
        ));
    let admin = Router::new()
        .route("/admin/{token}/", get(admin_page))
        .route("/admin/{token}/api/status", get(admin_status))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&study),
            admin_only,
        ))
        .with_state(Arc::clone(&study));
    let router = Router::new()
        .merge(links)
        .merge(admin)
        .route(
            "/p/{token}",
            get(|UrlPath(token): UrlPath<String>| async move {
                Redirect::permanent(&format!("/p/{token}/"))
            }),
        )
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such page".into()) });
    api::guarded(router, hosts)
}

/// Finds the participant of the link's token (a made-up one gets 404, with nothing said of
/// which tokens exist) and hands them to the page's handlers.
async fn participant_of_link(
    State(study): State<Arc<Study>>,
    UrlPath(params): UrlPath<HashMap<String, String>>,
    mut request: Request,
    next: Next,
) -> Response {
    let found = params.get("token").and_then(|t| study.by_token.get(t));
    let Some(participant) = found else {
        return error(StatusCode::NOT_FOUND, "no such link".into());
    };
    request.extensions_mut().insert(Arc::clone(participant));
    next.run(request).await
}

async fn admin_only(
    State(study): State<Arc<Study>>,
    UrlPath(params): UrlPath<HashMap<String, String>>,
    request: Request,
    next: Next,
) -> Response {
    if params.get("token") != Some(&study.admin_token) {
        return error(StatusCode::NOT_FOUND, "no such page".into());
    }
    next.run(request).await
}

async fn begin(
    Extension(participant): Extension<Arc<Participant>>,
    headers: HeaderMap,
) -> Response {
    if let Some(refusal) = foreign(&headers) {
        return refusal;
    }
    let begun = tokio::task::spawn_blocking(move || participant.begin()).await;
    match begun {
        Ok(Ok(())) => with_type("application/json", Json(json!({ "ok": true }))),
        Ok(Err(e)) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

/// The study's progress, read from the database.
fn progress(study: &Study) -> Result<status::Status> {
    status::of(&study.dir, &lock(&study.db))
}

async fn admin_status(State(study): State<Arc<Study>>) -> Response {
    let read = tokio::task::spawn_blocking(move || progress(&study)).await;
    match read {
        Ok(Ok(status)) => with_type("application/json", Json(json!(status))),
        Ok(Err(e)) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

async fn admin_page(State(study): State<Arc<Study>>) -> Response {
    let read = tokio::task::spawn_blocking(move || progress(&study)).await;
    match read {
        Ok(Ok(status)) => {
            let mut response = html(status::html(&status));
            // Only this page's own requests: it is never framed or cached.
            response.headers_mut().insert(
                header::X_FRAME_OPTIONS,
                "DENY".parse().expect("a header value"),
            );
            response.into_response()
        }
        Ok(Err(e)) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}
