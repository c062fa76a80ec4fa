//! `gem study serve`: one server for the whole study. Every participant's link, `/p/<token>/`,
//! shows `gem serve`'s page — the intro and the consent form, then their sessions one after
//! the other with a page between them, then their completion code — with `gem serve`'s API
//! under the link. The join URL, `/join/<token>`, hands a free link to each new person a
//! recruiting platform sends (and the same link to a returning one). The admin page is
//! `/admin/<token>/`.
//!
//! What a participant's page is told is blind: neither the method nor the seed. Catch queries
//! ([`super::catch`]) stand among the learner's queries under the same kind of id (the place
//! among everything the session shows); their answers go to the database, never to the
//! learner.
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

use super::catch::{self, CatchItem, Schedule, Slot as Place};
use super::create::{completion_redirect, join_path, session_spec};
use super::db::{self, CatchAnswer, Consent, Db, EventKind, ExternalId, Joined, Protocol};
use super::pool::{self, Urgency};
use super::scorer::{self, Scorers};
use super::status;
use super::store::Location;
use crate::error::bad_input;
use crate::serve::answers::{AnswerLog, AnswerStore, Entry};
use crate::serve::api::{
    self, blocking, html, lock, with_type, AppError, Checked, CheckedBody, Page, PageOf, Pages,
};
use crate::serve::clock::{now_seconds, parse_rfc3339, rfc3339};
use crate::serve::hosts::{AllowedHost, Hosts, PublicUrl};
use crate::serve::learner::SessionLearner;
use crate::serve::pictures::{self, DemoPictures};
use crate::serve::session::{Message, Refusal, Session, ShownQuery};
use crate::serve::{print_where_to_open, serve_until_stopped};
use anyhow::{Context, Result};
use axum::extract::{Path as UrlPath, Query, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use gem_driver::{resolve, state_json, MethodName, RunDir, RunSpec, Scoring};
use gem_learn::oracle::Answer;
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, SystemTime};
use watchmove::{Goal, Scenario, Task};

/// Everything `gem study serve` was asked for.
pub struct Options {
    /// The study's directory.
    pub dir: PathBuf,
    /// The PostgreSQL database the study is kept in, if it is not `study.db` in `dir`.
    pub database: Option<String>,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Host names besides the loopback ones the pages may be reached under.
    pub allowed_hosts: Vec<AllowedHost>,
    /// The address people open, when a reverse proxy stands in front.
    pub public_url: Option<PublicUrl>,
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
    spec: RunSpec,
}

/// What every participant's page shares: the study's rules and texts, and the task.
struct Rules {
    protocol: Protocol,
    intro_html: String,
    consent_html: String,
    queries: usize,
    scenario: Scenario,
    /// The task's goal: the catch queries' judge (the experimenter's side; no learner sees it).
    goal: Goal,
    /// This server, as the study's events name it (`pid … port …`).
    server: String,
}

/// What a session shows besides its learner's queries, made before its learner is open
/// (the demonstration is shown from the first visit on): its demonstration's pictures, its
/// catch pool and where the catch queries stand.
struct Prepared {
    demo: Arc<DemoPictures>,
    pool: Vec<CatchItem>,
    schedule: Schedule,
}

/// How a participant's study ended, each with its completion code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ending {
    Completed,
    Declined,
    Failed,
    TimedOut,
}

impl Ending {
    /// The page's `status`.
    fn status(self) -> &'static str {
        match self {
            Ending::Completed => "finished",
            Ending::Declined => "declined",
            Ending::Failed => "failed",
            Ending::TimedOut => "timed_out",
        }
    }

    fn code(self, protocol: &Protocol) -> &str {
        let codes = &protocol.codes;
        match self {
            Ending::Completed => &codes.completed,
            Ending::Declined => &codes.declined,
            Ending::Failed => &codes.failed,
            Ending::TimedOut => &codes.timed_out,
        }
    }

    fn message(self) -> &'static str {
        match self {
            Ending::Completed => {
                "Every session is done and your answers are saved. Thank you for taking part."
            }
            Ending::Declined => {
                "You chose not to take part. Nothing of yours is recorded beyond that choice."
            }
            Ending::Failed => {
                "The study cannot go on for you because of a technical problem on our side. \
                 Your answers are saved; please give the researcher the code below."
            }
            Ending::TimedOut => {
                "The study's time limit has passed, so no more answers are taken. Your answers \
                 so far are saved."
            }
        }
    }
}

/// What the page shows of a participant beyond the session's own state.
struct View {
    /// Their current session, from 0 (the number of sessions once all are done).
    number: usize,
    /// Their answer to the consent form.
    consent: Option<Consent>,
    /// When they agreed, in seconds since 1970 (the time limit runs from then).
    consented_at: Option<f64>,
    finished: bool,
    /// The current session's learner is open.
    ready: bool,
    /// Their time-out is recorded as an event.
    timed_out_noted: bool,
    /// That they were shown the `failed` code is recorded as an event: their study ended there,
    /// and a restart does not reopen it.
    failed_noted: bool,
}

/// The learner side of a participant: the current session's learner (opened by the first job
/// that needs it) and the messages its page handed over.
struct Slot {
    learner: Option<SessionLearner>,
    inbox: Receiver<Message>,
}

/// A participant's catch answers in effect, per session and place, and what the page's last
/// moves were: a catch query is shown only after about as long as the learner takes for a
/// query, and can be taken back like the learner's, so that the page cannot tell them apart.
#[derive(Default)]
struct Catches {
    answered: HashMap<i64, BTreeMap<usize, CatchAnswer>>,
    /// The catch query on screen: its session and place, and since when.
    shown: Option<(i64, usize, SystemTime)>,
    /// When the last answer was taken.
    last_answer_at: Option<SystemTime>,
    /// The session whose last change was an undo: no second one before the next answer.
    undone_last: Option<i64>,
}

/// The last answer in effect of a session, in the learner's or the schedule's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LastAnswer {
    /// To the catch query at this place.
    Catch(usize),
    /// To the learner's query of this iteration.
    Query(usize),
}

/// How long a catch query waits, at the most, to look like the learner's next query.
const MAX_CATCH_DELAY_S: f64 = 5.0;

/// The wait before a catch query while the learner's pace is not known yet.
const FIRST_CATCH_DELAY_S: f64 = 0.3;

/// How the finisher's finishing of a session's run went: why it failed, if it did.
type Finished = Result<(), String>;

/// A participant: their link's page and their learner.
pub struct Participant {
    id: i64,
    label: String,
    index: usize,
    sessions: Vec<Planned>,
    rules: Arc<Rules>,
    db: SharedDb,
    session: Mutex<Session>,
    view: Mutex<View>,
    slot: Mutex<Slot>,
    /// A learner failed: this participant's jobs do nothing until the server restarts (or for
    /// good, once the page showed them the `failed` code).
    failed: AtomicBool,
    /// Their link was opened (and that is recorded).
    opened: AtomicBool,
    /// This server serves them: always on a study of its own; on a shared one, once it took
    /// them (their state then read afresh from the database), no other server holding them.
    claimed: Mutex<bool>,
    /// The current session's [`Prepared`], by its number.
    prepared: Mutex<Option<(usize, Arc<Prepared>)>>,
    /// Held while an answer or an undo is taken: the catch on screen cannot change under it.
    catches: Mutex<Catches>,
    jobs: pool::Queue,
    scorers: Arc<Scorers>,
    finisher: Arc<Scorers>,
    /// Sessions whose runs the finisher finishes, and how it went, by session id.
    finishing: Mutex<Vec<(i64, Receiver<Finished>)>>,
}

/// What the page waits for now, in the places the page knows.
enum Waiting {
    /// A catch query: its place and pool item.
    Catch(usize, usize),
    /// The learner's query at this place, or the learner thinking (`None`).
    Learner(Option<usize>),
}

impl Participant {
    /// The session on screen, by its number (the last one once all are done).
    fn current(&self) -> usize {
        lock(&self.view).number.min(self.sessions.len() - 1)
    }

    /// What an answer or an undo works on: the [`Prepared`] of the session on screen and its
    /// row id; refused while no answer is taken.
    fn open_for_change(&self) -> Result<(Arc<Prepared>, i64), Refusal> {
        if let Some(why) = self.closed() {
            return Err(Refusal::Closed(why));
        }
        let number = self.current();
        let prepared = self
            .prepared(number)
            .map_err(|e| Refusal::Storage(format!("{e:#}")))?;
        Ok((prepared, self.sessions[number].id))
    }

    /// Whether they began and are not done: their learner has work.
    fn in_progress(&self) -> bool {
        let view = lock(&self.view);
        view.consent == Some(Consent::Agree) && !view.finished && !view.failed_noted
    }

    /// Takes them for this server if no other server has them (a shared study): their state
    /// is read afresh from the database, and their learner restored from their answers.
    /// Whether this server serves them now.
    fn claim(&self) -> Result<bool> {
        let mut claimed = lock(&self.claimed);
        if *claimed {
            return Ok(true);
        }
        if !lock(&self.db).claim(self.id)? {
            return Ok(false);
        }
        self.reload()?;
        lock(&self.db).event(
            &now(),
            Some(self.id),
            None,
            EventKind::Claimed,
            &self.rules.server,
        )?;
        *claimed = true;
        drop(claimed);
        if self.in_progress() {
            self.wake();
        }
        Ok(true)
    }

    /// Replaces what this server knew of them by what the database has (another server may
    /// have served them since this one started).
    fn reload(&self) -> Result<()> {
        let (row, own, catches) = {
            let db = lock(&self.db);
            let own = db.sessions_of(self.id)?;
            let mut catches = Vec::new();
            for session in &own {
                catches.extend(db.catches(Some(session.id))?);
            }
            (db.participant(self.id)?, own, catches)
        };
        let loaded = Loaded::read(
            &self.db,
            &row,
            &own,
            by_session(catches),
            &self.sessions,
            self.rules.queries,
        )?;
        // The locks in the order the worker takes them: slot, catches, session, view.
        let mut slot = lock(&self.slot);
        let mut catches = lock(&self.catches);
        *self.session() = loaded.session;
        let failed_noted = loaded.view.failed_noted;
        *lock(&self.view) = loaded.view;
        slot.learner = None;
        slot.inbox = loaded.inbox;
        *catches = Catches {
            answered: loaded.catches,
            ..Catches::default()
        };
        self.failed.store(failed_noted, Ordering::SeqCst);
        self.opened.store(loaded.opened, Ordering::SeqCst);
        *lock(&self.prepared) = None;
        Ok(())
    }

    /// The page's session for planned session `number`: its log from the database.
    fn session_of(&self, number: usize) -> Result<(Session, Receiver<Message>)> {
        session_of(
            &self.db,
            &self.sessions[number],
            &self.label,
            self.rules.queries,
        )
    }

    fn session_json(&self, number: usize) -> Value {
        let shown = number.min(self.sessions.len() - 1);
        json!({ "number": shown + 1, "of": self.sessions.len() })
    }

    /// Session `number`'s demonstration, catch pool and schedule, made the first time they are
    /// needed (the page's first visit, or the learner opening).
    fn prepared(&self, number: usize) -> Result<Arc<Prepared>> {
        let number = number.min(self.sessions.len() - 1);
        let mut cached = lock(&self.prepared);
        if let Some((n, prepared)) = &*cached {
            if *n == number {
                return Ok(Arc::clone(prepared));
            }
        }
        let rules = &self.rules;
        let seed = self.sessions[number].spec.seed;
        let demo = rules.scenario.demonstration(seed).with_context(|| {
            format!("cannot plan the demonstration of `{}`", rules.scenario.name)
        })?;
        let pool = catch::pool(&rules.scenario, &rules.goal, &demo);
        let schedule = Schedule::new(seed, rules.queries, rules.protocol.catch_rate, pool.len());
        let prepared = Arc::new(Prepared {
            demo: Arc::new(DemoPictures::new(&rules.scenario, &demo)?),
            pool,
            schedule,
        });
        *cached = Some((number, Arc::clone(&prepared)));
        Ok(prepared)
    }

    /// How their study ended, if it did.
    fn ending(&self, view: &View) -> Option<Ending> {
        if view.consent == Some(Consent::Decline) {
            Some(Ending::Declined)
        } else if view.finished {
            Some(Ending::Completed)
        } else if self.failed.load(Ordering::SeqCst) {
            Some(Ending::Failed)
        } else if self.time_left(view).is_some_and(|left| left <= 0.0) && !self.all_answered(view) {
            Some(Ending::TimedOut)
        } else {
            None
        }
    }

    /// Whether the last session's last answer is in (the learner may still be saving it): the
    /// time limit is about answers, not about the server's pace.
    fn all_answered(&self, view: &View) -> bool {
        view.number + 1 >= self.sessions.len()
            && self.session().logged().len() >= self.rules.queries
    }

    /// Seconds left before the time limit, if the study has one and they agreed.
    fn time_left(&self, view: &View) -> Option<f64> {
        let limit = self.rules.protocol.time_limit_min?;
        let since = view.consented_at?;
        Some(since + limit * 60.0 - now_seconds())
    }

    /// Why no answer is taken now, if none is.
    fn closed(&self) -> Option<String> {
        let view = lock(&self.view);
        if view.consent != Some(Consent::Agree) {
            if let Some(ending) = self.ending(&view) {
                return Some(ending.message().into());
            }
            return Some("the consent form is not agreed to yet".into());
        }
        self.ending(&view).map(|e| e.message().into())
    }

    /// What the page waits for in the current session: a catch query comes first when one
    /// stands before the learner's next query and is not answered yet.
    fn waiting(&self, prepared: &Prepared, session_id: i64, catches: &Catches) -> Waiting {
        let session = self.session();
        let answered = session.logged().len();
        let done = catches.answered.get(&session_id);
        let catch = prepared
            .schedule
            .catches_before(answered)
            .find(|(place, _)| done.is_none_or(|d| !d.contains_key(place)));
        if let Some((place, item)) = catch {
            if answered < self.rules.queries {
                return Waiting::Catch(place, item);
            }
        }
        let status = session.status();
        Waiting::Learner(
            status["query_id"]
                .as_u64()
                .map(|i| prepared.schedule.place_of_query(i as usize)),
        )
    }

    /// The session's last answer in effect, if any.
    fn last_answer(
        &self,
        prepared: &Prepared,
        session_id: i64,
        catches: &Catches,
    ) -> Option<LastAnswer> {
        let answered = self.session().logged().len();
        let done = catches.answered.get(&session_id);
        prepared
            .schedule
            .catches_before(answered)
            .filter(|(place, _)| done.is_some_and(|d| d.contains_key(place)))
            .map(|(place, _)| LastAnswer::Catch(place))
            .last()
            .or_else(|| answered.checked_sub(1).map(LastAnswer::Query))
    }

    /// A refusal of the session's, in the page's ids.
    fn renumber(&self, refusal: Refusal, id: usize, waiting: &Waiting) -> Refusal {
        match refusal {
            Refusal::AlreadyAnswered(_) => Refusal::AlreadyAnswered(id),
            Refusal::Stale { .. } => Refusal::Stale {
                submitted: id,
                waiting: waiting.place(),
            },
            Refusal::NothingToUndo(_) => Refusal::NothingToUndo(id),
            other => other,
        }
    }

    /// The job: brings the learner up to date with the page and shows the next query, moving
    /// on to the next session when one is over. A failure stops this participant's learner
    /// (the others go on) and is recorded; a restart of the server retries. An urgent job
    /// that finds the learner to be opened leaves it to an opening job.
    fn advance(&self, urgency: Urgency) {
        if !*lock(&self.claimed) {
            // Another server's (a shared study): this one keeps its hands off.
            return;
        }
        let mut slot = lock(&self.slot);
        if self.failed.load(Ordering::SeqCst) {
            return;
        }
        if let Err(err) = self.step(&mut slot, urgency) {
            drop(slot);
            self.fail(&err);
        }
    }

    /// The background job, once a scorer did a job: the logs (and, once no answer is left
    /// unscored, the checkpoint) of the answers scored so far, and the sessions whose runs
    /// it finished marked so.
    fn log_scored_answers(&self) {
        if !*lock(&self.claimed) {
            return;
        }
        if let Err(err) = self.mark_finished_runs() {
            self.fail(&err);
            return;
        }
        let mut slot = lock(&self.slot);
        if self.failed.load(Ordering::SeqCst) {
            return;
        }
        let Some(learner) = slot.learner.as_mut() else {
            return;
        };
        if let Err(err) = learner.driver.record_scored() {
            drop(slot);
            self.fail(&err);
        }
    }

    /// Stops this participant's learner after `err` (the others go on), and records it.
    fn fail(&self, err: &anyhow::Error) {
        self.failed.store(true, Ordering::SeqCst);
        let message = format!("{err:#}");
        eprintln!("participant {}: the learner stopped: {message}", self.label);
        let number = self.current();
        let session = self.sessions[number].id;
        let _ = lock(&self.db).event(
            &now(),
            Some(self.id),
            Some(session),
            EventKind::Failure,
            &message,
        );
    }

    fn step(&self, slot: &mut Slot, urgency: Urgency) -> Result<()> {
        loop {
            let (number, began) = {
                let view = lock(&self.view);
                (view.number, view.consent == Some(Consent::Agree))
            };
            if !began || number >= self.sessions.len() {
                return Ok(());
            }
            let planned = &self.sessions[number];
            let mut moved = false;
            if slot.learner.is_none() {
                if urgency == Urgency::Now {
                    self.jobs.send(self.index, Urgency::Opening);
                    return Ok(());
                }
                slot.learner = Some(self.open(number)?);
                moved = true;
            }
            let Slot { learner, inbox } = slot;
            let learner = learner.as_mut().context("the learner is open")?;
            while let Ok(message) = inbox.try_recv() {
                if let Some(scoring) = learner.apply(message)? {
                    self.score_later(scoring);
                }
                moved = true;
            }
            if !learner.done() {
                if moved {
                    learner.ask_next(self)?;
                    self.record_query(planned.id, learner)?;
                }
                return Ok(());
            }
            // The run's own end (summary, pictures); the page shows no outcome in a study.
            let learner = slot.learner.take().context("the learner is open")?;
            let next = number + 1;
            // Finished by the finisher, and marked finished once it is (a restart before that
            // finishes it again): the next session's first query comes first.
            self.finish_later(planned.id, learner);
            if next < self.sessions.len() {
                let (session, inbox) = self.session_of(next)?;
                slot.inbox = inbox;
                {
                    let mut view = lock(&self.view);
                    view.number = next;
                    view.ready = false;
                }
                *self.session() = session;
            } else {
                // Their study ends (the completion code) once every session is marked finished.
                self.session().think("saving your answers");
                lock(&self.view).number = next;
                return Ok(());
            }
        }
    }

    /// Has a scorer run `scoring`, and the pool log it.
    fn score_later(&self, scoring: Arc<Scoring>) {
        let (jobs, index) = (self.jobs.clone(), self.index);
        self.scorers.run(move || {
            scoring.run();
            jobs.send(index, Urgency::Background);
        });
    }

    /// Has the finisher finish session `id`'s run (its answers' scoring, its summary and
    /// pictures), and the pool mark it finished ([`Participant::mark_finished_runs`]).
    fn finish_later(&self, id: i64, mut learner: SessionLearner) {
        let (done, finished) = mpsc::channel();
        lock(&self.finishing).push((id, finished));
        let (jobs, index) = (self.jobs.clone(), self.index);
        self.finisher.run(move || {
            let result = learner
                .driver
                .finish()
                .map(|_| ())
                .map_err(|e| format!("{e:#}"));
            // Dropping the learner lets go of its run directory.
            drop(learner);
            let _ = done.send(result);
            jobs.send(index, Urgency::Background);
        });
    }

    /// Records that session `id`'s run finished, or why it did not (it is finished again
    /// after a restart, its answers all stored).
    fn mark_finished(&self, id: i64, result: Result<(), String>) -> Result<()> {
        let db = lock(&self.db);
        match result {
            Ok(()) => {
                db.finish_session(id, &now())?;
                db.event(
                    &now(),
                    Some(self.id),
                    Some(id),
                    EventKind::SessionFinished,
                    "",
                )
            }
            Err(why) => {
                eprintln!(
                    "participant {}: a session's run did not finish: {why}",
                    self.label
                );
                db.event(&now(), Some(self.id), Some(id), EventKind::Failure, &why)
            }
        }
    }

    /// Marks the runs the finisher finished; once the last session's is, their study ends.
    fn mark_finished_runs(&self) -> Result<()> {
        let mut ready = Vec::new();
        lock(&self.finishing).retain(|(id, finished)| match finished.try_recv() {
            Ok(result) => {
                ready.push((*id, result));
                false
            }
            Err(mpsc::TryRecvError::Empty) => true,
            Err(mpsc::TryRecvError::Disconnected) => {
                ready.push((*id, Err("the finisher stopped".to_string())));
                false
            }
        });
        for (id, result) in ready {
            self.mark_finished(id, result)?;
        }
        if lock(&self.finishing).is_empty() {
            let mut view = lock(&self.view);
            if view.number >= self.sessions.len() {
                view.finished = true;
            }
        }
        Ok(())
    }

    /// Opens session `number`'s learner (restoring it after a restart).
    fn open(&self, number: usize) -> Result<SessionLearner> {
        let planned = &self.sessions[number];
        self.session().think("preparing the session");
        self.prepared(number)?;
        let run = resolve(&planned.spec)?.for_annotator(&self.label)?;
        let mut learner = SessionLearner::open(run)?;
        learner.catch_up(self)?;
        for scoring in learner.driver.unscored() {
            self.score_later(scoring);
        }
        lock(&self.view).ready = true;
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
            EventKind::SessionOpened,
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

    /// `POST api/consent`: the participant's answer to the consent form, once; the same
    /// answer again changes nothing, another is refused (the inner error).
    fn consent(&self, choice: Consent) -> Result<Result<(), String>> {
        let mut view = lock(&self.view);
        match view.consent {
            Some(given) if given == choice => return Ok(Ok(())),
            Some(Consent::Agree) => {
                return Ok(Err(
                    "you agreed to take part already: to stop, close the page".into(),
                ))
            }
            Some(Consent::Decline) => {
                return Ok(Err("you declined to take part: this link is closed".into()))
            }
            None => {}
        }
        let at = now();
        {
            let db = lock(&self.db);
            db.consent(self.id, choice, &self.rules.protocol.consent_version, &at)?;
            let kind = match choice {
                Consent::Agree => EventKind::Consented,
                Consent::Decline => EventKind::Declined,
            };
            db.event(
                &at,
                Some(self.id),
                None,
                kind,
                &self.rules.protocol.consent_version,
            )?;
        }
        view.consent = Some(choice);
        view.consented_at = parse_rfc3339(&at);
        drop(view);
        if choice == Consent::Agree {
            self.wake();
        }
        Ok(Ok(()))
    }

    /// The end's fields of `api/state`: the code, and where to go with it.
    fn ending_json(&self, ending: Ending, state: &mut Value) {
        let protocol = &self.rules.protocol;
        let code = ending.code(protocol);
        state["status"] = json!(ending.status());
        state["message"] = json!(ending.message());
        state["completion_code"] = json!(code);
        if let Some(url) = &protocol.completion_url {
            state["redirect"] = json!(completion_redirect(url, code));
        }
    }

    /// The session's state in the page's ids (places among everything it shows), and with
    /// `on_screen`, the catch query on screen if one is.
    fn session_state(&self, number: usize, state: &mut Value, on_screen: bool) -> Result<()> {
        let prepared = self.prepared(number)?;
        let session_id = self.sessions[number].id;
        let mut catches = lock(&self.catches);
        let schedule = &prepared.schedule;
        let real_answered = state["iteration"].as_u64().unwrap_or(0) as usize;
        let answered_catches = catches.answered.get(&session_id);
        let catch_answers = answered_catches.map_or(0, BTreeMap::len);
        let catch_accepts = answered_catches.map_or(0, |d| {
            d.values().filter(|c| c.answer == Answer::Accept).count()
        });
        let answered = real_answered + catch_answers;
        let total = schedule.total();
        state["queries_total"] = json!(total);
        state["iteration"] = json!(answered);
        state["answers_left"] = json!(total.saturating_sub(answered));
        state["accepted"] = json!(state["accepted"].as_u64().unwrap_or(0) as usize + catch_accepts);
        let last = self.last_answer(&prepared, session_id, &catches);
        let can_undo = on_screen
            && catches.undone_last != Some(session_id)
            && match last {
                Some(LastAnswer::Catch(_)) => true,
                Some(LastAnswer::Query(_)) => state["can_undo"] == true,
                None => false,
            };
        state["can_undo"] = json!(can_undo);
        state["last_answered"] = json!(last.map(|l| match l {
            LastAnswer::Catch(place) => place,
            LastAnswer::Query(iteration) => schedule.place_of_query(iteration),
        }));
        if !on_screen {
            state["query_id"] = Value::Null;
            state["state"] = Value::Null;
            return Ok(());
        }
        match self.waiting(&prepared, session_id, &catches) {
            Waiting::Catch(place, item) => {
                let now = SystemTime::now();
                let shown = match catches.shown {
                    Some((s, p, since)) if s == session_id && p == place => Some(since),
                    _ => None,
                };
                // As long after the last answer as the learner takes for a query.
                let pace = state["next_query_s"]
                    .as_f64()
                    .unwrap_or(FIRST_CATCH_DELAY_S)
                    .clamp(0.0, MAX_CATCH_DELAY_S);
                let due = catches
                    .last_answer_at
                    .map_or(now, |at| at + Duration::from_secs_f64(pace));
                if shown.is_none() && now < due {
                    state["status"] = json!("thinking");
                    state["query_id"] = Value::Null;
                    state["state"] = Value::Null;
                    state["message"] = json!("computing the next query");
                    return Ok(());
                }
                catches.shown = Some((session_id, place, shown.unwrap_or(now)));
                state["status"] = json!("waiting");
                state["query_id"] = json!(place);
                state["state"] = state_json(&prepared.pool[item].state);
                state["message"] = json!(format!(
                    "query {} of {total}: is this a goal state?",
                    place + 1
                ));
            }
            Waiting::Learner(Some(place)) => {
                state["query_id"] = json!(place);
                state["message"] = json!(format!(
                    "query {} of {total}: is this a goal state?",
                    place + 1
                ));
            }
            Waiting::Learner(None) => {
                if state["status"] == "thinking" {
                    state["message"] = json!("computing the next query");
                }
            }
        }
        Ok(())
    }
}

impl Waiting {
    fn place(&self) -> Option<usize> {
        match *self {
            Waiting::Catch(place, _) => Some(place),
            Waiting::Learner(place) => place,
        }
    }
}

impl Page for Participant {
    fn session(&self) -> MutexGuard<'_, Session> {
        lock(&self.session)
    }

    fn scenario(&self) -> &Scenario {
        &self.rules.scenario
    }

    fn demo(&self) -> Option<Arc<DemoPictures>> {
        let number = lock(&self.view).number;
        match self.prepared(number) {
            Ok(prepared) => Some(Arc::clone(&prepared.demo)),
            Err(err) => {
                eprintln!("participant {}: {err:#}", self.label);
                None
            }
        }
    }

    fn info(&self) -> Value {
        let (number, ready) = {
            let view = lock(&self.view);
            (view.number, view.ready)
        };
        let rules = &self.rules;
        let protocol = &rules.protocol;
        let total = self
            .prepared(number)
            .map_or(rules.queries, |p| p.schedule.total());
        json!({
            "study": true,
            "description": rules.scenario.description,
            "objects": rules.scenario.objects.len(),
            "queries_total": total,
            "session": self.session_json(number),
            "intro_html": rules.intro_html,
            "consent_html": rules.consent_html,
            "consent_version": protocol.consent_version,
            "duration_min": protocol.duration_min,
            "time_limit_min": protocol.time_limit_min,
            "legend": pictures::legend(),
            "ready": ready,
        })
    }

    fn state(&self) -> Value {
        let mut view = lock(&self.view);
        let (number, consent, ready) = (view.number, view.consent, view.ready);
        let ending = self.ending(&view);
        let time_left = self.time_left(&view);
        let note_time_out = ending == Some(Ending::TimedOut) && !view.timed_out_noted;
        view.timed_out_noted |= note_time_out;
        let note_failed = ending == Some(Ending::Failed) && !view.failed_noted;
        view.failed_noted |= note_failed;
        drop(view);
        for (noted, kind) in [
            (note_time_out, EventKind::TimedOut),
            (note_failed, EventKind::FailedShown),
        ] {
            if noted {
                let _ = lock(&self.db).event(&now(), Some(self.id), None, kind, "");
            }
        }
        let mut state = self.session().status();
        state.as_object_mut().map(|o| o.remove("annotator"));
        state["session"] = self.session_json(number);
        state["sessions_done"] = json!(number.min(self.sessions.len()));
        state["ready"] = json!(ready);
        state["time_left_s"] = json!(time_left.map(|t| t.max(0.0).round()));
        let on_screen = ending.is_none() && consent.is_some();
        if let Err(err) =
            self.session_state(number.min(self.sessions.len() - 1), &mut state, on_screen)
        {
            eprintln!("participant {}: {err:#}", self.label);
            state["status"] = json!("thinking");
            state["message"] = json!("preparing the session");
        }
        if let Some(ending) = ending {
            self.ending_json(ending, &mut state);
            state["time_left_s"] = Value::Null;
        } else if consent.is_none() {
            state["status"] = json!("consent");
            state["message"] = json!("read the introduction and the consent form");
        }
        state
    }

    fn query_state(&self, id: usize) -> Option<(watchmove::State, Option<Answer>)> {
        let number = self.current();
        let prepared = self.prepared(number).ok()?;
        let session_id = self.sessions[number].id;
        let catches = lock(&self.catches);
        match prepared.schedule.at(id)? {
            Place::Query(iteration) => {
                // Only what the page was shown: the learner's next query stays hidden behind a
                // catch query on screen.
                let answered = iteration < self.session().logged().len();
                let on_screen = matches!(
                    self.waiting(&prepared, session_id, &catches),
                    Waiting::Learner(Some(place)) if place == id
                );
                if answered || on_screen {
                    self.session().query_state(iteration)
                } else {
                    None
                }
            }
            Place::Catch { item, .. } => {
                let answer = catches
                    .answered
                    .get(&session_id)
                    .and_then(|d| d.get(&id))
                    .map(|c| c.answer);
                let on_screen = matches!(catches.shown, Some((s, p, _)) if s == session_id && p == id)
                    && matches!(
                        self.waiting(&prepared, session_id, &catches),
                        Waiting::Catch(place, _) if place == id
                    );
                (answer.is_some() || on_screen).then(|| (prepared.pool[item].state.clone(), answer))
            }
        }
    }

    fn submit(
        &self,
        id: usize,
        answer: Answer,
        shown_for: Option<Duration>,
    ) -> Result<bool, Refusal> {
        let (prepared, session_id) = self.open_for_change()?;
        let mut catches = lock(&self.catches);
        let waiting = self.waiting(&prepared, session_id, &catches);
        match (prepared.schedule.at(id), &waiting) {
            (Some(Place::Catch { item, .. }), Waiting::Catch(place, _))
                if *place == id
                    && matches!(catches.shown, Some((s, p, _)) if s == session_id && p == id) =>
            {
                let answered_at = SystemTime::now();
                let since = match catches.shown {
                    Some((_, _, since)) => since,
                    None => answered_at,
                };
                let shown_at = shown_for
                    .and_then(|d| answered_at.checked_sub(d))
                    .map_or(since, |t| t.max(since));
                let pool_item = &prepared.pool[item];
                let record = CatchAnswer {
                    session: session_id,
                    slot: id,
                    item: pool_item.name.clone(),
                    state: state_json(&pool_item.state),
                    expected: pool_item.expected,
                    answer,
                    shown_at: rfc3339(shown_at),
                    answered_at: rfc3339(answered_at),
                };
                lock(&self.db)
                    .store_catch(&record)
                    .map_err(|e| Refusal::Storage(format!("{e:#}")))?;
                catches
                    .answered
                    .entry(session_id)
                    .or_default()
                    .insert(id, record);
                catches.shown = None;
                catches.last_answer_at = Some(answered_at);
                catches.undone_last = None;
                Ok(false)
            }
            (Some(Place::Catch { .. }), _) => {
                let done = catches
                    .answered
                    .get(&session_id)
                    .is_some_and(|d| d.contains_key(&id));
                Err(if done {
                    Refusal::AlreadyAnswered(id)
                } else {
                    Refusal::Stale {
                        submitted: id,
                        waiting: waiting.place(),
                    }
                })
            }
            (Some(Place::Query(iteration)), Waiting::Learner(_)) => {
                self.session()
                    .submit(iteration, answer, shown_for)
                    .map_err(|r| self.renumber(r, id, &waiting))?;
                catches.last_answer_at = Some(SystemTime::now());
                catches.undone_last = None;
                Ok(true)
            }
            (Some(Place::Query(iteration)), Waiting::Catch(..)) => {
                let answered = self.session().logged().len();
                Err(if iteration < answered {
                    Refusal::AlreadyAnswered(id)
                } else {
                    Refusal::Stale {
                        submitted: id,
                        waiting: waiting.place(),
                    }
                })
            }
            (None, _) => Err(Refusal::Stale {
                submitted: id,
                waiting: waiting.place(),
            }),
        }
    }

    fn undo(&self, id: usize) -> Result<(), Refusal> {
        let (prepared, session_id) = self.open_for_change()?;
        let mut catches = lock(&self.catches);
        if catches.undone_last == Some(session_id) {
            return Err(Refusal::NothingToUndo(id));
        }
        match self.last_answer(&prepared, session_id, &catches) {
            Some(LastAnswer::Catch(place)) if place == id => {
                let at = SystemTime::now();
                lock(&self.db)
                    .undo_catch(session_id, place, &rfc3339(at))
                    .map_err(|e| Refusal::Storage(format!("{e:#}")))?;
                if let Some(done) = catches.answered.get_mut(&session_id) {
                    done.remove(&place);
                }
                // The same catch query comes back at once, as the learner's would.
                catches.shown = Some((session_id, place, at));
                catches.undone_last = Some(session_id);
                Ok(())
            }
            Some(LastAnswer::Query(iteration))
                if prepared.schedule.place_of_query(iteration) == id =>
            {
                let waiting = self.waiting(&prepared, session_id, &catches);
                self.session()
                    .undo(iteration)
                    .map_err(|r| self.renumber(r, id, &waiting))?;
                catches.undone_last = Some(session_id);
                Ok(())
            }
            _ => Err(Refusal::NothingToUndo(id)),
        }
    }

    fn wake(&self) {
        // The workers outlive the handlers: a failed send means the server is stopping.
        self.jobs.send(self.index, Urgency::Now);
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

/// A participant's state as the database has it.
struct Loaded {
    session: Session,
    inbox: Receiver<Message>,
    view: View,
    catches: HashMap<i64, BTreeMap<usize, CatchAnswer>>,
    opened: bool,
}

/// Catch answers by session and place.
fn by_session(answers: Vec<CatchAnswer>) -> HashMap<i64, BTreeMap<usize, CatchAnswer>> {
    let mut out: HashMap<i64, BTreeMap<usize, CatchAnswer>> = HashMap::new();
    for answer in answers {
        out.entry(answer.session)
            .or_default()
            .insert(answer.slot, answer);
    }
    out
}

impl Loaded {
    /// Participant `row`'s state, with `planned` their sessions, `own` their sessions' rows
    /// and `catches` their catch answers in effect, as the caller read them.
    fn read(
        db: &SharedDb,
        row: &db::Participant,
        own: &[db::Session],
        catches: HashMap<i64, BTreeMap<usize, CatchAnswer>>,
        planned: &[Planned],
        queries: usize,
    ) -> Result<Loaded> {
        // Shown the `failed` code once, their study ended there: it is not reopened.
        let failed_noted = lock(db)
            .last_participant_event(row.id, EventKind::FailedShown)?
            .is_some();
        let number = own.iter().take_while(|s| s.finished_at.is_some()).count();
        let shown = planned
            .get(number.min(planned.len().saturating_sub(1)))
            .with_context(|| format!("participant {} has no session", row.label))?;
        let (session, inbox) = session_of(db, shown, &row.label, queries)?;
        // A study of the first layout recorded no consent: beginning was agreeing.
        let (consent, consented_at) = match &row.consent {
            Some((choice, _, at)) => (Some(*choice), parse_rfc3339(at)),
            None => (
                row.began_at.as_ref().map(|_| Consent::Agree),
                row.began_at.as_deref().and_then(parse_rfc3339),
            ),
        };
        Ok(Loaded {
            session,
            inbox,
            view: View {
                number,
                consent,
                consented_at,
                finished: number >= planned.len(),
                ready: false,
                timed_out_noted: false,
                failed_noted,
            },
            catches,
            opened: row.opened_at.is_some() || row.external_id.is_some(),
        })
    }
}

/// The whole study as the handlers see it.
struct Study {
    by_token: HashMap<String, Arc<Participant>>,
    admin_token: String,
    join_token: String,
    dir: PathBuf,
    db: SharedDb,
}

/// Runs the server until Ctrl-C.
pub fn run(options: Options) -> Result<()> {
    let Options {
        dir,
        database,
        addr,
        allowed_hosts,
        public_url,
        workers,
    } = options;
    let location = db::location(&dir, database.as_deref())?;
    if let Location::Sqlite(path) = &location {
        if !path.is_file() {
            // What `Db::open` says, before a lock file is made in a directory that is no study.
            Db::open(&location)?;
        }
    }
    // On SQLite, one server per study: a second one is refused (exit 2) while this one runs;
    // it is taken before the database is opened, which may update its layout. On PostgreSQL
    // any number of servers share the study, each participant served by one at a time.
    let _lock = match &location {
        Location::Sqlite(_) => Some(RunDir::new(&dir).lock()?),
        Location::Postgres { .. } => {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            None
        }
    };
    let db = Db::open(&location)?;
    let shared = db.is_shared();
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
    let server = format!("pid {} port {}", std::process::id(), local.port());
    let rules = Arc::new(Rules {
        intro_html: markdown_to_html(&settings.intro),
        consent_html: markdown_to_html(&settings.protocol.consent),
        protocol: settings.protocol.clone(),
        queries: settings.queries,
        scenario: first_run.scenario,
        goal: first_run.goal,
        server: server.clone(),
    });
    let mut catches = by_session(db.catches(None)?);
    let db: SharedDb = Arc::new(Mutex::new(db));
    lock(&db).event(
        &now(),
        None,
        None,
        EventKind::ServerStarted,
        &format!("{server}, {workers} workers"),
    )?;

    // The workers find a participant by index; the list exists only once they all do.
    let all: Arc<OnceLock<Arc<[Arc<Participant>]>>> = Arc::new(OnceLock::new());
    let jobs_tx = {
        let all = Arc::clone(&all);
        pool::start(workers, move |index, urgency| {
            if let Some(p) = all.get().and_then(|all| all.get(index)) {
                match urgency {
                    Urgency::Now | Urgency::Opening => p.advance(urgency),
                    Urgency::Background => p.log_scored_answers(),
                }
            }
        })?
    };
    let scorers = Arc::new(scorer::start(workers, "scorer", true)?);
    let finisher = Arc::new(scorer::start(1, "finisher", false)?);
    let mut participants = Vec::with_capacity(rows.len());
    for (index, row) in rows.iter().enumerate() {
        let planned = sessions
            .iter()
            .filter(|s| s.participant == row.id)
            .map(|s| {
                Ok(Planned {
                    id: s.id,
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
        let own: Vec<db::Session> = sessions
            .iter()
            .filter(|s| s.participant == row.id)
            .cloned()
            .collect();
        let mine = own
            .iter()
            .filter_map(|s| catches.remove_entry(&s.id))
            .collect();
        let loaded = Loaded::read(&db, row, &own, mine, &planned, settings.queries)?;
        let failed_noted = loaded.view.failed_noted;
        participants.push(Arc::new(Participant {
            id: row.id,
            label: row.label.clone(),
            index,
            rules: Arc::clone(&rules),
            db: Arc::clone(&db),
            session: Mutex::new(loaded.session),
            view: Mutex::new(loaded.view),
            slot: Mutex::new(Slot {
                learner: None,
                inbox: loaded.inbox,
            }),
            failed: AtomicBool::new(failed_noted),
            opened: AtomicBool::new(loaded.opened),
            // A study of its own is this server's alone; a shared one's participants are
            // taken one by one as they come.
            claimed: Mutex::new(!shared),
            prepared: Mutex::new(None),
            catches: Mutex::new(Catches {
                answered: loaded.catches,
                ..Catches::default()
            }),
            sessions: planned,
            jobs: jobs_tx.clone(),
            scorers: Arc::clone(&scorers),
            finisher: Arc::clone(&finisher),
            finishing: Mutex::new(Vec::new()),
        }));
    }
    let participants: Arc<[Arc<Participant>]> = participants.into();
    let _ = all.set(Arc::clone(&participants));
    // Everyone who began and is not done continues: their learners are restored now, not when
    // they come back, so that the page is ready for them (on a shared study, once this server
    // takes them).
    let mut resuming = 0;
    for p in participants.iter() {
        if !shared && p.in_progress() {
            resuming += 1;
            p.wake();
        }
    }

    let hosts = Hosts::new(local.port(), allowed_hosts).behind(public_url);
    let study = Arc::new(Study {
        // The participants were built from `rows`, in order.
        by_token: rows
            .iter()
            .zip(participants.iter())
            .map(|(row, p)| (row.token.clone(), Arc::clone(p)))
            .collect(),
        admin_token: settings.admin_token.clone(),
        join_token: settings.protocol.join_token.clone(),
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
    if let Some(join) = join_path(&settings) {
        let base = hosts.public().map(|p| p.base()).unwrap_or_default();
        println!(
            "join URL: {base}{join}?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}}&STUDY_ID={{{{%STUDY_ID%}}}}\
             &SESSION_ID={{{{%SESSION_ID%}}}} (or ?participant=ID)"
        );
    }
    let (_keep_open, never) = tokio::sync::oneshot::channel();
    print_where_to_open(local, &hosts, &format!("admin/{}/", settings.admin_token));
    serve_until_stopped(listener, router(study, hosts), never)
}

/// The study's Markdown as HTML (the study's own text: its HTML is passed through): tables,
/// strikethrough, task lists and footnotes rendered, links to other sites opened in a new tab.
pub fn markdown_to_html(markdown: &str) -> String {
    use pulldown_cmark::{CowStr, Event, Options as Extensions, Parser, Tag, TagEnd};
    let extensions = Extensions::ENABLE_TABLES
        | Extensions::ENABLE_STRIKETHROUGH
        | Extensions::ENABLE_TASKLISTS
        | Extensions::ENABLE_FOOTNOTES;
    let mut in_external = false;
    let events = Parser::new_ext(markdown, extensions).map(|event| match event {
        Event::Start(Tag::Link {
            dest_url, title, ..
        }) if dest_url.starts_with("http://") || dest_url.starts_with("https://") => {
            in_external = true;
            let title = if title.is_empty() {
                String::new()
            } else {
                format!(" title=\"{}\"", escape_attribute(&title))
            };
            Event::Html(CowStr::from(format!(
                "<a href=\"{}\"{title} target=\"_blank\" rel=\"noopener noreferrer\">",
                escape_attribute(&dest_url)
            )))
        }
        Event::End(TagEnd::Link) if in_external => {
            in_external = false;
            Event::Html(CowStr::from("</a>"))
        }
        other => other,
    });
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, events);
    out
}

/// `text` inside a double-quoted HTML attribute.
fn escape_attribute(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A page for a person, with `status`: a title and a few sentences (plain text).
fn message_page(status: StatusCode, title: &str, sentences: &[&str]) -> Response {
    let paragraphs: String = sentences
        .iter()
        .map(|s| format!("<p>{}</p>\n", escape_attribute(s)))
        .collect();
    let body = format!(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{title}</title>\n<style>body {{ font-family: system-ui, sans-serif; \
         max-width: 40rem; margin: 3rem auto; padding: 0 1rem; color: #1f2328; \
         line-height: 1.5 }} h1 {{ font-size: 1.4rem }}</style>\n</head>\n<body>\n\
         <h1>{title}</h1>\n{paragraphs}</body>\n</html>\n",
        title = escape_attribute(title)
    );
    (status, html(body)).into_response()
}

impl Pages for Arc<Study> {
    type Page = Participant;

    /// The participant of the link `/p/<token>/…` (checked, and taken by this server, by
    /// [`participant_of_link`] before any handler runs).
    fn page(&self, path: &str) -> Result<Arc<Participant>, AppError> {
        path.strip_prefix("/p/")
            .and_then(|rest| rest.split('/').next())
            .and_then(|token| self.by_token.get(token))
            .cloned()
            .ok_or_else(|| AppError::not_found("no such link"))
    }
}

fn router(study: Arc<Study>, hosts: Hosts) -> Router {
    let links = api::page_routes::<Arc<Study>>("/p/{token}")
        .route("/p/{token}/api/consent", post(consent))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&study),
            participant_of_link,
        ))
        .with_state(Arc::clone(&study));
    let admin = Router::new()
        .route("/admin/{token}/", get(admin_page))
        .route("/admin/{token}/api/status", get(admin_status))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&study),
            admin_only,
        ))
        .with_state(Arc::clone(&study));
    let join = Router::new()
        .route("/join/{token}", get(join))
        .with_state(Arc::clone(&study));
    let router = Router::new()
        .merge(links)
        .merge(admin)
        .merge(join)
        .route(
            "/p/{token}",
            get(|UrlPath(token): UrlPath<String>| async move {
                Redirect::permanent(&format!("/p/{token}/"))
            }),
        )
        .fallback(|| async {
            message_page(
                StatusCode::NOT_FOUND,
                "No such page",
                &["This address is not a page of this study. Check the link you were given."],
            )
        });
    api::guarded(router, hosts)
}

/// Finds the participant of the link's token (a made-up one gets 404, with nothing said of
/// which tokens exist), takes them for this server (503 while another server has them), and
/// records the link opened, before the page's handlers run.
async fn participant_of_link(
    State(study): State<Arc<Study>>,
    UrlPath(params): UrlPath<HashMap<String, String>>,
    request: Request,
    next: Next,
) -> Response {
    let found = params.get("token").and_then(|t| study.by_token.get(t));
    let Some(participant) = found else {
        if request.uri().path().contains("/api/") {
            return AppError::not_found("no such link").into_response();
        }
        return message_page(
            StatusCode::NOT_FOUND,
            "This link is not valid",
            &[
                "The address does not lead to a place in this study: it may be mistyped or \
                 cut short.",
                "If you came from a recruiting platform, open the study again from there; \
                 otherwise ask the researcher for your link.",
            ],
        );
    };
    let p = Arc::clone(participant);
    match blocking(move || p.claim()).await {
        Ok(Ok(true)) => {}
        Ok(Ok(false)) => {
            let busy = "another server of this study serves this link now";
            if request.uri().path().contains("/api/") {
                return AppError::unavailable(busy).into_response();
            }
            return message_page(
                StatusCode::SERVICE_UNAVAILABLE,
                "Please reload in a moment",
                &[
                    "Another server of this study serves your link now. Reload the page in a \
                   moment; your answers so far are saved.",
                ],
            );
        }
        Ok(Err(e)) => {
            eprintln!(
                "participant {}: cannot take them over: {e:#}",
                participant.label
            );
            return AppError::internal("the server cannot serve this link now").into_response();
        }
        Err(e) => return e.into_response(),
    }
    if !participant.opened.swap(true, Ordering::SeqCst) {
        // From now on the join URL never hands this link to anyone.
        let (db, id) = (Arc::clone(&participant.db), participant.id);
        let recorded = blocking(move || lock(&db).open_link(id, &now())).await;
        if !matches!(recorded, Ok(Ok(()))) {
            participant.opened.store(false, Ordering::SeqCst);
        }
    }
    next.run(request).await
}

async fn admin_only(
    State(study): State<Arc<Study>>,
    UrlPath(params): UrlPath<HashMap<String, String>>,
    request: Request,
    next: Next,
) -> Response {
    if params.get("token") != Some(&study.admin_token) {
        return AppError::not_found("no such page").into_response();
    }
    next.run(request).await
}

/// The longest participant ID a join URL may carry (Prolific's are 24 characters).
const MAX_EXTERNAL_ID: usize = 128;

/// MTurk's `assignmentId` while a worker only previews the HIT.
const MTURK_PREVIEW: &str = "ASSIGNMENT_ID_NOT_AVAILABLE";

/// Who the join URL's parameters say the person is: `Ok(None)` for an MTurk preview, an
/// error (for the person) when no ID is given or it is not one.
fn external_id(query: &HashMap<String, String>) -> Result<Option<ExternalId>, String> {
    let get = |name: &str| query.get(name).map(|v| v.trim().to_string());
    let (id, platform, study, session) = if let Some(id) = get("PROLIFIC_PID") {
        (id, "prolific", get("STUDY_ID"), get("SESSION_ID"))
    } else if get("assignmentId").as_deref() == Some(MTURK_PREVIEW) {
        return Ok(None);
    } else if let Some(id) = get("workerId") {
        (id, "mturk", get("hitId"), get("assignmentId"))
    } else if let Some(id) = get("participant") {
        (id, "url", None, None)
    } else {
        return Err(
            "The address has no participant ID. Open the study from your recruiting \
                    platform's page, which adds your ID to the address."
                .into(),
        );
    };
    let fits = |v: &str| {
        !v.is_empty()
            && v.len() <= MAX_EXTERNAL_ID
            && v.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.@+:".contains(c))
    };
    if !fits(&id) {
        return Err(format!(
            "The participant ID in the address is not one this study takes (1 to \
             {MAX_EXTERNAL_ID} letters, digits or -_.@+:). If it reads like {{{{%PROLIFIC_PID%}}}}, \
             the platform did not fill it in: open the study from the platform's page."
        ));
    }
    let clean = |v: Option<String>| v.filter(|v| fits(v));
    Ok(Some(ExternalId {
        id,
        platform,
        study: clean(study),
        session: clean(session),
    }))
}

/// `GET /join/<token>?PROLIFIC_PID=…`: the person's own link (303), a free one for a new ID.
async fn join(
    State(study): State<Arc<Study>>,
    UrlPath(token): UrlPath<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    if study.join_token.is_empty() || token != study.join_token {
        return message_page(
            StatusCode::NOT_FOUND,
            "This link is not valid",
            &["The address does not lead to a study. Check the link you were given."],
        );
    }
    let person = match external_id(&query) {
        Ok(Some(person)) => person,
        Ok(None) => {
            return message_page(
                StatusCode::OK,
                "Preview",
                &[
                    "This study shows you a short demonstration in a 2D world, then asks you \
                     to judge pictures with yes or no.",
                    "Accept the HIT to begin.",
                ],
            )
        }
        Err(why) => {
            return message_page(
                StatusCode::BAD_REQUEST,
                "A participant ID is needed",
                &[&why],
            )
        }
    };
    let db = Arc::clone(&study.db);
    let joined = blocking(move || lock(&db).join(&person, &now()))
        .await
        .and_then(|joined| Ok(joined?));
    match joined {
        Ok(Joined::New(token) | Joined::Returning(token)) => {
            Redirect::to(&format!("/p/{token}/")).into_response()
        }
        Ok(Joined::Full) => message_page(
            StatusCode::CONFLICT,
            "This study is full",
            &[
                "Thank you for your interest: every place in this study is taken.",
                "Please return the study on your recruiting platform; nothing was recorded \
                 about you.",
            ],
        ),
        Err(e) => message_page(
            StatusCode::INTERNAL_SERVER_ERROR,
            "Something went wrong",
            &[&format!(
                "The study could not give you a place ({}). Please try again in a minute.",
                e.message
            )],
        ),
    }
}

/// A checked `POST api/consent`: `{"agree": true | false}`.
struct ConsentRequest(Consent);

impl CheckedBody for ConsentRequest {
    fn check(body: &[u8]) -> Result<Self, String> {
        let value: Value =
            serde_json::from_slice(body).map_err(|e| format!("the body is not JSON: {e}"))?;
        match value.get("agree").and_then(Value::as_bool) {
            Some(true) => Ok(ConsentRequest(Consent::Agree)),
            Some(false) => Ok(ConsentRequest(Consent::Decline)),
            None => Err("`agree` must be true or false".into()),
        }
    }
}

/// `POST api/consent`'s response.
#[derive(Serialize)]
struct Consented {
    ok: bool,
    agree: bool,
}

async fn consent(
    PageOf(participant): PageOf<Participant>,
    Checked(ConsentRequest(choice)): Checked<ConsentRequest>,
) -> Result<Response, AppError> {
    blocking(move || participant.consent(choice))
        .await??
        .map_err(AppError::conflict)?;
    Ok(with_type(
        "application/json",
        Json(Consented {
            ok: true,
            agree: choice == Consent::Agree,
        }),
    ))
}

/// The study's progress, read from the database.
fn progress(study: &Study) -> Result<status::Status> {
    status::of(&study.dir, &lock(&study.db))
}

async fn admin_status(State(study): State<Arc<Study>>) -> Result<Response, AppError> {
    let status = blocking(move || progress(&study)).await??;
    Ok(with_type("application/json", Json(status)))
}

async fn admin_page(State(study): State<Arc<Study>>) -> Result<Response, AppError> {
    let status = blocking(move || progress(&study)).await??;
    let mut response = html(status::html(&status));
    // Only this page's own requests: it is never framed or cached.
    response
        .headers_mut()
        .insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    Ok(response)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_renders_tables_and_opens_other_sites_in_a_new_tab() {
        let html = markdown_to_html(
            "| a | b |\n|---|---|\n| 1 | 2 |\n\n[site](https://example.org/\"x) and [here](#top)",
        );
        assert!(
            html.contains("<table>") && html.contains("<td>1</td>"),
            "{html}"
        );
        assert!(
            html.contains(
                "<a href=\"https://example.org/&quot;x\" target=\"_blank\" rel=\"noopener noreferrer\">site</a>"
            ),
            "{html}"
        );
        assert!(html.contains("<a href=\"#top\">here</a>"), "{html}");
    }

    #[test]
    fn join_parameters_name_the_person_and_their_platform() {
        let query = |pairs: &[(&str, &str)]| -> HashMap<String, String> {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let prolific = external_id(&query(&[
            ("PROLIFIC_PID", "5f1a2b3c4d5e6f7a8b9c0d1e"),
            ("STUDY_ID", "s1"),
            ("SESSION_ID", "x y"),
        ]))
        .expect("an ID")
        .expect("not a preview");
        assert_eq!(prolific.platform, "prolific");
        assert_eq!(prolific.study.as_deref(), Some("s1"));
        assert_eq!(prolific.session, None, "not an ID: dropped");
        let worker = external_id(&query(&[("workerId", "A1"), ("assignmentId", "B2")]))
            .expect("an ID")
            .expect("not a preview");
        assert_eq!(
            (worker.platform, worker.session.as_deref()),
            ("mturk", Some("B2"))
        );
        assert_eq!(
            external_id(&query(&[("assignmentId", MTURK_PREVIEW)])),
            Ok(None)
        );
        assert!(external_id(&query(&[])).is_err());
        assert!(external_id(&query(&[("PROLIFIC_PID", "{{%PROLIFIC_PID%}}")])).is_err());
        assert!(external_id(&query(&[("participant", &"a".repeat(129))])).is_err());
    }
}
