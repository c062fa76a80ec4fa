//! A study's progress, read from its database: `gem study status` prints it, the admin page
//! shows it. Answers per participant, time per answer, sessions done, and any learner failure.

use super::db::Db;
use super::tally::Tally;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The whole study's progress.
#[derive(Debug, Clone, Serialize)]
pub struct Status {
    /// The study's directory.
    pub study: PathBuf,
    /// The methods.
    pub methods: Vec<String>,
    /// Queries per session.
    pub queries: usize,
    /// Every participant's.
    pub participants: Vec<ParticipantStatus>,
    /// Participants who began.
    pub began: usize,
    /// Participants with every session done.
    pub finished: usize,
    /// Sessions done, of all.
    pub sessions_done: usize,
    /// All sessions.
    pub sessions: usize,
    /// Answers stored in the database (taken back ones included).
    pub answers_stored: usize,
    /// Answers in effect.
    pub answers: usize,
}

/// One participant's progress.
#[derive(Debug, Clone, Serialize)]
pub struct ParticipantStatus {
    /// Their label.
    pub label: String,
    /// Their link, `/p/<token>/`.
    pub link: String,
    /// When they began.
    pub began_at: Option<String>,
    /// Sessions done.
    pub sessions_done: usize,
    /// Their sessions.
    pub sessions: usize,
    /// The session under way: (its number from 1, method, answers in effect).
    pub current: Option<(usize, String, usize)>,
    /// Their logs counted together.
    pub tally: Tally,
    /// The last learner failure, if one stopped their learner.
    pub failure: Option<String>,
}

/// The progress of the study in `dir`.
pub fn of(dir: &Path, db: &Db) -> Result<Status> {
    let settings = db.settings()?;
    let sessions = db.sessions()?;
    let entries = db.all_entries(None)?;
    let mut participants = Vec::new();
    for p in db.participants()? {
        let own: Vec<_> = sessions.iter().filter(|s| s.participant == p.id).collect();
        let ids: Vec<i64> = own.iter().map(|s| s.id).collect();
        let mine = entries
            .iter()
            .filter(|e| ids.contains(&e.session))
            .map(|e| &e.value);
        let tally = Tally::of(mine);
        let done = own.iter().filter(|s| s.finished_at.is_some()).count();
        let current = own.iter().find(|s| s.finished_at.is_none()).map(|s| {
            let answers = Tally::of(
                entries
                    .iter()
                    .filter(|e| e.session == s.id)
                    .map(|e| &e.value),
            )
            .answers;
            (s.position + 1, s.method.clone(), answers)
        });
        let mut failure = None;
        if let Some(s) = own.iter().find(|s| s.finished_at.is_none()) {
            let failed = db.last_event(s.id, "failure")?;
            let opened = db.last_event(s.id, "session opened")?;
            // A failure counts until the session is opened again after it.
            if let Some((at, detail)) = failed {
                if opened.is_none_or(|(opened_at, _)| opened_at <= at) {
                    failure = Some(detail);
                }
            }
        }
        participants.push(ParticipantStatus {
            label: p.label,
            link: format!("/p/{}/", p.token),
            began_at: p.began_at,
            sessions_done: done,
            sessions: own.len(),
            current,
            tally,
            failure,
        });
    }
    Ok(Status {
        study: dir.to_path_buf(),
        methods: settings.methods,
        queries: settings.queries,
        began: participants.iter().filter(|p| p.began_at.is_some()).count(),
        finished: participants
            .iter()
            .filter(|p| p.sessions_done == p.sessions)
            .count(),
        sessions_done: participants.iter().map(|p| p.sessions_done).sum(),
        sessions: sessions.len(),
        answers_stored: participants.iter().map(|p| p.tally.stored).sum(),
        answers: participants.iter().map(|p| p.tally.answers).sum(),
        participants,
    })
}

/// What a participant is doing now, in words: `done`, the session under way and its answers,
/// or their learner's failure (as `failed` words it).
fn doing(p: &ParticipantStatus, queries: usize, failed: impl Fn(&str) -> String) -> String {
    match (&p.current, &p.failure) {
        (_, Some(failure)) => failed(failure),
        (Some((n, method, answers)), None) => format!("{n}: {method} {answers}/{queries}"),
        (None, None) => "done".to_string(),
    }
}

/// The study in a line: methods, budget, who began and finished, sessions and answers.
fn summary(status: &Status) -> String {
    format!(
        "{} × {} queries; {} of {} participants began, {} finished; sessions {}/{}; {} answers \
         stored",
        status.methods.join(", "),
        status.queries,
        status.began,
        status.participants.len(),
        status.finished,
        status.sessions_done,
        status.sessions,
        status.answers_stored,
    )
}

fn seconds(value: Option<f64>) -> String {
    value.map_or("–".into(), |s| format!("{s:.1}"))
}

/// The progress as a terminal table; with `links`, each participant's link too.
pub fn text(status: &Status, links: bool) -> String {
    let mut out = format!("study {}: {}\n", status.study.display(), summary(status));
    out.push_str("participant  began  sessions  now                answers  skips  undos  s/answer  last answer\n");
    for p in &status.participants {
        let now = doing(p, status.queries, |_| "FAILED".into());
        let _ = write!(
            out,
            "{:<12} {:<6} {:>3}/{:<4}  {:<18} {:>7}  {:>5}  {:>5}  {:>8}  {}",
            p.label,
            if p.began_at.is_some() { "yes" } else { "no" },
            p.sessions_done,
            p.sessions,
            now,
            p.tally.answers,
            p.tally.skips,
            p.tally.undos,
            seconds(p.tally.median_answer_s),
            p.tally.last_answer_at.as_deref().unwrap_or("–"),
        );
        if links {
            let _ = write!(out, "  {}", p.link);
        }
        out.push('\n');
        if let Some(failure) = &p.failure {
            let _ = writeln!(out, "  {}: the learner stopped: {failure}", p.label);
        }
    }
    out
}

/// Text safe inside HTML.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The admin page: the same table, refreshed every five seconds.
pub fn html(status: &Status) -> String {
    let mut rows = String::new();
    for p in &status.participants {
        let now = escape(&doing(p, status.queries, |f| format!("failed: {f}")));
        let _ = write!(
            rows,
            "<tr><td>{}</td><td>{}</td><td>{}/{}</td><td>{now}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td><a href=\"{}\">link</a></td></tr>",
            escape(&p.label),
            escape(p.began_at.as_deref().unwrap_or("–")),
            p.sessions_done,
            p.sessions,
            p.tally.answers,
            p.tally.skips,
            p.tally.undos,
            seconds(p.tally.median_answer_s),
            escape(p.tally.last_answer_at.as_deref().unwrap_or("–")),
            escape(&p.link),
        );
    }
    format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta http-equiv=\"refresh\" content=\"5\"><title>gem study: progress</title>\
         <style>body{{font:14px system-ui,sans-serif;margin:2em}}table{{border-collapse:collapse}}\
         td,th{{padding:4px 10px;border-bottom:1px solid #ddd;text-align:left}}</style></head>\
         <body><h1>Study progress</h1><p>{}</p><table><tr><th>participant</th>\
         <th>began</th><th>sessions</th><th>now</th><th>answers</th><th>skips</th>\
         <th>undos</th><th>median s/answer</th><th>last answer</th><th>their page</th></tr>{rows}\
         </table><p>JSON: <a href=\"api/status\">api/status</a> · refreshed every 5 s</p>\
         </body></html>",
        escape(&summary(status)),
    )
}
