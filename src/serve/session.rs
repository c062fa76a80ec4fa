//! The state the web handlers and the learner thread share: what the page shows now, the
//! answers log, and the channel that hands an answer to the learner.
//!
//! Every transition happens under one mutex, so that two submissions of the same query (a double
//! click, two tabs) cannot both be taken: the first one logs the answer and moves the session to
//! "thinking", the second finds no query with its id waiting and is refused. The last answer can
//! be taken back until the next one is given: the undo is logged, the learner returns to its
//! state before that answer, and the same query is asked again.

use super::answers::{AnswerLog, AnswerRecord, UndoRecord};
use super::clock::rfc3339;
use anyhow::Result;
use gem_learn::oracle::{Answer, Query};
use serde_json::{json, Value};
use std::sync::mpsc::Sender;
use std::time::{Duration, SystemTime};
use watchmove::demo::pose_from_slice;
use watchmove::state::state_json;
use watchmove::State;

/// A query as the person sees it and as the answers log records it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShownQuery {
    /// Index of the query in the run, from 0 (also its id in the API).
    pub iteration: usize,
    /// The state the person judges.
    pub state: State,
    /// What the query tests, as JSON for the log: the change in words, the current and the
    /// proposed graph with their mappings. Never shown on the page, so as not to lead the person.
    pub proposal: Value,
}

impl ShownQuery {
    /// The learner's query as shown.
    pub fn of(query: &Query) -> Self {
        ShownQuery {
            iteration: query.iteration,
            state: query.state.clone(),
            proposal: json!({
                "change": query.proposal,
                "current": query.current,
                "proposed": query.proposed,
            }),
        }
    }
}

/// What the handlers hand to the learner thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// The person's answer to the waiting query.
    Answer(Answer),
    /// Take the last answer back.
    Undo,
}

/// The end of a session: what the learner concluded.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The inferred graph in words (`{0-1 rot}`), if the method has a graph.
    pub graph: Option<String>,
    /// The graph drawn on the demonstration's last state.
    pub graph_svg: Option<String>,
    /// The learned goal in each test layout.
    pub test_svgs: Vec<String>,
}

/// A query on screen, waiting for its answer.
struct Waiting {
    query: ShownQuery,
    /// When the query became available to the page (it appears in `GET /api/state`).
    ready_at: SystemTime,
}

enum Phase {
    Thinking { message: String },
    Waiting(Waiting),
    Done(Outcome),
}

/// Why a submitted answer was refused; nothing changed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// The query was answered before (a double click, a second tab, a replayed request).
    AlreadyAnswered(usize),
    /// The id is not the query waiting now (none is waiting, or it is not asked yet).
    Stale {
        /// The id submitted.
        submitted: usize,
        /// The query waiting, if any.
        waiting: Option<usize>,
    },
    /// The answer could not be written to the log.
    Storage(String),
    /// Nothing can be taken back: no answer yet, the one before was just taken back, the
    /// session is over, or the id is not the last answer's.
    NothingToUndo(usize),
    /// No answer is taken now at all: why (a study's participant before consenting, after
    /// the time limit, …).
    Closed(String),
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::AlreadyAnswered(id) => write!(f, "query {id} was already answered"),
            Refusal::Stale {
                submitted,
                waiting: Some(waiting),
            } => write!(
                f,
                "query {submitted} is not the one waiting for an answer (query {waiting} is)"
            ),
            Refusal::Stale {
                submitted,
                waiting: None,
            } => write!(
                f,
                "query {submitted} is not waiting for an answer (no query is waiting now)"
            ),
            Refusal::Storage(message) => write!(f, "the answer could not be saved: {message}"),
            Refusal::Closed(why) => write!(f, "no answer is taken now: {why}"),
            Refusal::NothingToUndo(query) => write!(
                f,
                "the answer to query {query} cannot be taken back (only the last answer, once, \
                 until the next one is given and before the session ends)"
            ),
        }
    }
}

/// The session of one person on one run.
pub struct Session {
    phase: Phase,
    log: AnswerLog,
    answers: Sender<Message>,
    annotator: String,
    queries_total: usize,
    /// The query being asked again after an undo: a query the learner computed before the
    /// undo reached it is not shown.
    asking_again: Option<usize>,
    /// Seconds the learner took for the latest queries (applying an answer and computing the
    /// next one), for the page's estimate.
    paces: Vec<f64>,
}

/// Computation times averaged for the page's estimate of the next query's.
const PACE_WINDOW: usize = 5;

impl Session {
    /// A session over `log` that hands answers to `answers`; it starts thinking.
    pub fn new(
        log: AnswerLog,
        answers: Sender<Message>,
        annotator: String,
        queries_total: usize,
    ) -> Self {
        Session {
            phase: Phase::Thinking {
                message: "starting".into(),
            },
            log,
            answers,
            annotator,
            queries_total,
            asking_again: None,
            paces: Vec::new(),
        }
    }

    /// The learner took `seconds` to apply an answer and compute the next query.
    pub fn record_pace(&mut self, seconds: f64) {
        self.paces.push(seconds);
        if self.paces.len() > PACE_WINDOW {
            self.paces.remove(0);
        }
    }

    /// The answers logged so far.
    pub fn logged(&self) -> &[AnswerRecord] {
        self.log.records()
    }

    /// The learner is computing; `message` says what, for the page.
    pub fn think(&mut self, message: impl Into<String>) {
        self.phase = Phase::Thinking {
            message: message.into(),
        };
    }

    /// `query` is ready and waits for the person (unless an undo is on its way to the
    /// learner and `query` is not the one it brings back).
    pub fn ask(&mut self, query: ShownQuery) {
        match self.asking_again {
            Some(again) if again != query.iteration => return,
            Some(_) => self.asking_again = None,
            None => {}
        }
        self.phase = Phase::Waiting(Waiting {
            query,
            ready_at: SystemTime::now(),
        });
    }

    /// The session is over.
    pub fn finish(&mut self, outcome: Outcome) {
        self.phase = Phase::Done(outcome);
    }

    /// The outcome, once the session is over.
    pub fn outcome(&self) -> Option<&Outcome> {
        match &self.phase {
            Phase::Done(outcome) => Some(outcome),
            _ => None,
        }
    }

    /// The state of query `query_id` and its answer, for an answered or the waiting query.
    pub fn query_state(&self, query_id: usize) -> Option<(State, Option<Answer>)> {
        if let Some(record) = self.log.records().get(query_id) {
            return state_from_value(&record.state).map(|s| (s, Some(record.answer)));
        }
        match &self.phase {
            Phase::Waiting(w) if w.query.iteration == query_id => {
                Some((w.query.state.clone(), None))
            }
            _ => None,
        }
    }

    /// Takes the person's `answer` to query `query_id`: logs it durably, hands it to the
    /// learner and starts thinking. Anything else than the waiting query is refused, with no
    /// change at all. `shown_for` is how long the page had shown the query (as the page
    /// measured it): the log's `shown_at` is that long before now, but never before the query
    /// was ready; without it (a script), `shown_at` is when the query was ready.
    pub fn submit(
        &mut self,
        query_id: usize,
        answer: Answer,
        shown_for: Option<Duration>,
    ) -> Result<(), Refusal> {
        let waiting = match &self.phase {
            Phase::Waiting(w) if w.query.iteration == query_id => w,
            Phase::Waiting(w) => {
                return Err(self.refusal(query_id, Some(w.query.iteration)));
            }
            _ => return Err(self.refusal(query_id, None)),
        };
        let answered_at = SystemTime::now();
        let shown_at = shown_for
            .and_then(|d| answered_at.checked_sub(d))
            .map_or(waiting.ready_at, |t| t.max(waiting.ready_at));
        let record = AnswerRecord {
            query_id,
            iteration: waiting.query.iteration,
            state: state_json(&waiting.query.state),
            proposal: waiting.query.proposal.clone(),
            ready_at: Some(rfc3339(waiting.ready_at)),
            shown_at: rfc3339(shown_at),
            answered_at: rfc3339(answered_at),
            answer,
            annotator: self.annotator.clone(),
        };
        self.log
            .append(record)
            .map_err(|e| Refusal::Storage(format!("{e:#}")))?;
        // The answer is on disk: if the learner is gone, a restart replays it from the log.
        let _ = self.answers.send(Message::Answer(answer));
        self.phase = Phase::Thinking {
            message: format!(
                "learning from answer {} and computing the next query",
                query_id + 1
            ),
        };
        Ok(())
    }

    /// Takes back the answer to `query_id`, the last one given: logs the undo durably, tells
    /// the learner, and thinks until it asks that query again. Refused (with no change) unless
    /// it is the last answer in effect, not already taken back, the session is not over and the
    /// budget is not used up.
    pub fn undo(&mut self, query_id: usize) -> Result<(), Refusal> {
        let last = self.log.records().last().map(|r| r.query_id);
        let open =
            !matches!(self.phase, Phase::Done(_)) && self.log.records().len() < self.queries_total;
        if !(open && self.log.can_undo() && last == Some(query_id)) {
            return Err(Refusal::NothingToUndo(query_id));
        }
        self.log
            .append_undo(UndoRecord {
                undo: query_id,
                undone_at: rfc3339(SystemTime::now()),
                annotator: self.annotator.clone(),
            })
            .map_err(|e| Refusal::Storage(format!("{e:#}")))?;
        let _ = self.answers.send(Message::Undo);
        self.asking_again = Some(query_id);
        self.phase = Phase::Thinking {
            message: format!("taking back answer {}", query_id + 1),
        };
        Ok(())
    }

    fn refusal(&self, submitted: usize, waiting: Option<usize>) -> Refusal {
        if submitted < self.log.records().len() {
            Refusal::AlreadyAnswered(submitted)
        } else {
            Refusal::Stale { submitted, waiting }
        }
    }

    /// `GET /api/state`: the fields the issue names, plus a message and the outcome.
    pub fn status(&self) -> Value {
        let accepted = self
            .log
            .records()
            .iter()
            .filter(|r| r.answer == Answer::Accept)
            .count();
        let (status, query_id, state, message) = match &self.phase {
            Phase::Thinking { message } => ("thinking", None, Value::Null, message.clone()),
            Phase::Waiting(w) => (
                "waiting",
                Some(w.query.iteration),
                state_json(&w.query.state),
                format!(
                    "query {} of {}: is this a goal state?",
                    w.query.iteration + 1,
                    self.queries_total
                ),
            ),
            Phase::Done(_) => ("done", None, Value::Null, "all queries answered".into()),
        };
        let answered = self.log.records().len();
        let open = !matches!(self.phase, Phase::Done(_)) && answered < self.queries_total;
        let next_query_s = (!self.paces.is_empty())
            .then(|| self.paces.iter().sum::<f64>() / self.paces.len() as f64);
        let mut value = json!({
            "status": status,
            "query_id": query_id,
            "iteration": answered,
            "queries_total": self.queries_total,
            "answers_left": self.queries_total.saturating_sub(answered),
            "accepted": accepted,
            "state": state,
            "message": message,
            "annotator": self.annotator,
            "can_undo": open && self.log.can_undo() && self.asking_again.is_none(),
            "last_answered": self.log.records().last().map(|r| r.query_id),
            "next_query_s": next_query_s,
        });
        if let Phase::Done(outcome) = &self.phase {
            value["result"] = json!({
                "graph": outcome.graph,
                "tests": outcome.test_svgs.len(),
            });
        }
        value
    }
}

/// A state from its JSON form `[[x, y, angle], ...]`.
pub fn state_from_value(value: &Value) -> Option<State> {
    let poses = value
        .as_array()?
        .iter()
        .map(|pose| {
            let numbers: Option<Vec<f64>> = pose.as_array()?.iter().map(Value::as_f64).collect();
            pose_from_slice(&numbers?)
        })
        .collect::<Option<Vec<_>>>()?;
    Some(State::new(poses))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;
    use watchmove::Pose;

    fn query(iteration: usize) -> ShownQuery {
        ShownQuery {
            iteration,
            state: State::new(vec![Pose::new(1.0, 2.0, 0.5), Pose::new(3.0, 4.0, 0.0)]),
            proposal: json!({"change": "remove 0-1"}),
        }
    }

    #[test]
    fn only_the_waiting_query_is_answered_once() {
        let dir = tempfile::tempdir().expect("temp dir");
        let log = AnswerLog::open(&dir.path().join("answers.jsonl")).expect("log");
        let (tx, rx) = mpsc::channel();
        let mut session = Session::new(log, tx, "ann".into(), 3);
        assert_eq!(
            session.submit(0, Answer::Accept, None),
            Err(Refusal::Stale {
                submitted: 0,
                waiting: None
            })
        );
        session.ask(query(0));
        assert_eq!(session.status()["status"], "waiting");
        assert_eq!(session.status()["query_id"], 0);
        assert_eq!(
            session.submit(1, Answer::Accept, None),
            Err(Refusal::Stale {
                submitted: 1,
                waiting: Some(0)
            })
        );
        assert_eq!(session.submit(0, Answer::Accept, None), Ok(()));
        assert_eq!(rx.try_recv(), Ok(Message::Answer(Answer::Accept)));
        assert_eq!(
            session.submit(0, Answer::Reject, None),
            Err(Refusal::AlreadyAnswered(0))
        );
        assert!(rx.try_recv().is_err(), "a refused answer reaches no one");
        let status = session.status();
        assert_eq!(status["status"], "thinking");
        assert_eq!(status["iteration"], 1);
        assert_eq!(status["accepted"], 1);
        let (state, answer) = session.query_state(0).expect("answered query");
        assert_eq!(state, query(0).state);
        assert_eq!(answer, Some(Answer::Accept));
        assert_eq!(session.logged()[0].annotator, "ann");
    }

    #[test]
    fn the_last_answer_is_taken_back_once_and_its_query_asked_again() {
        let dir = tempfile::tempdir().expect("temp dir");
        let log = AnswerLog::open(&dir.path().join("answers.jsonl")).expect("log");
        let (tx, rx) = mpsc::channel();
        let mut session = Session::new(log, tx, "ann".into(), 3);
        assert_eq!(session.undo(0), Err(Refusal::NothingToUndo(0)));
        session.ask(query(0));
        assert_eq!(session.submit(0, Answer::Reject, None), Ok(()));
        assert_eq!(session.status()["can_undo"], true);
        assert_eq!(
            session.undo(1),
            Err(Refusal::NothingToUndo(1)),
            "not answered"
        );
        assert_eq!(session.undo(0), Ok(()));
        assert_eq!(rx.try_iter().last(), Some(Message::Undo));
        assert_eq!(session.status()["can_undo"], false);
        assert_eq!(session.logged().len(), 0);
        // The learner's next query, computed before the undo reached it, is not shown; the
        // query it asks again is.
        session.ask(query(1));
        assert_eq!(session.status()["status"], "thinking");
        session.ask(query(0));
        assert_eq!(session.status()["query_id"], 0);
        assert_eq!(session.submit(0, Answer::Accept, None), Ok(()));
        assert_eq!(session.logged()[0].answer, Answer::Accept);
        assert_eq!(session.status()["answers_left"], 2);
    }

    #[test]
    fn shown_at_is_the_pages_report_never_before_the_query_was_ready() {
        let dir = tempfile::tempdir().expect("temp dir");
        let log = AnswerLog::open(&dir.path().join("answers.jsonl")).expect("log");
        let (tx, _rx) = mpsc::channel();
        let mut session = Session::new(log, tx, "ann".into(), 5);
        let pause = Duration::from_millis(40);
        for (query_id, shown_for) in [
            (0, Some(Duration::from_millis(10))),
            (1, None),
            (2, Some(Duration::from_secs(3600))),
        ] {
            session.ask(query(query_id));
            std::thread::sleep(pause);
            assert_eq!(session.submit(query_id, Answer::Skip, shown_for), Ok(()));
        }
        let records = session.logged();
        let times = |r: &AnswerRecord| {
            (
                r.ready_at.clone().expect("ready_at"),
                r.shown_at.clone(),
                r.answered_at.clone(),
            )
        };
        let (ready, shown, answered) = times(&records[0]);
        assert!(
            ready < shown && shown < answered,
            "{ready} {shown} {answered}"
        );
        let (ready, shown, answered) = times(&records[1]);
        assert!(ready == shown && shown < answered, "a script's: when ready");
        let (ready, shown, _) = times(&records[2]);
        assert_eq!(ready, shown, "clamped to when the query was ready");
    }
}
