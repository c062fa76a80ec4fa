//! A study's progress, read from its database: `gem study status` prints it, the admin page
//! shows it (and `api/status` as JSON). Per participant: who the recruiting platform says they
//! are, their consent, where their study stands, answers and time per answer, sessions done,
//! catch queries answered and failed, answers given too fast, and any learner failure.
//!
//! Where a participant's study stands ([`Standing`]), in this order: `declined` (they declined
//! the consent form), `completed` (every session done), `failed` (their learner stopped and
//! the server has not opened the session again since, or for good once the page showed them the
//! `failed` code), `timed_out` (the server told them the time limit had passed, or it has
//! passed now without every answer in), `in_progress` (they joined through the join URL or agreed), else
//! `not_started`.

use super::db::{CompletionCodes, Consent, Db, EventKind, Participant};
use super::quality::{catch_agreement, is_fast, Agreement, CatchScore};
use super::tally::{plural, Tally};
use crate::serve::answers::Entry;
use crate::serve::clock::{now_seconds, parse_rfc3339};
use anyhow::Result;
use serde::Serialize;
use std::collections::BTreeMap;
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
    /// Participants who joined through the join URL.
    pub joined: usize,
    /// Participants who began (agreed to the consent form).
    pub began: usize,
    /// Participants who declined the consent form.
    pub declined: usize,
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
    /// Catch answers stored (skips included).
    pub catch_answers: usize,
    /// Catch answers the task's goal contradicts.
    pub catch_wrong: usize,
    /// Answers (stored ones, taken back included, and catch answers) given sooner than
    /// `min_answer_s` after their query was shown.
    pub flagged_answers: usize,
    /// The study's threshold for a fast answer, seconds (0: none).
    pub min_answer_s: f64,
    /// Agreement across participants on the catch states several of them judged.
    pub agreement: Agreement,
}

/// Where a participant's study stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Standing {
    /// Every session done.
    Completed,
    /// They declined the consent form.
    Declined,
    /// The time limit passed before their last answer.
    TimedOut,
    /// Their learner stopped (until the server opens the session again).
    Failed,
    /// They joined or began, and are not done.
    InProgress,
    /// Nobody holds their link yet, or its holder has not agreed.
    NotStarted,
}

impl Standing {
    /// `completed`, `declined`, `timed_out`, `failed`, `in_progress`, `not_started`.
    pub fn name(self) -> &'static str {
        match self {
            Standing::Completed => "completed",
            Standing::Declined => "declined",
            Standing::TimedOut => "timed_out",
            Standing::Failed => "failed",
            Standing::InProgress => "in_progress",
            Standing::NotStarted => "not_started",
        }
    }

    /// The completion code a participant standing here was given (empty: none).
    pub fn code(self, codes: &CompletionCodes) -> &str {
        match self {
            Standing::Completed => &codes.completed,
            Standing::Declined => &codes.declined,
            Standing::TimedOut => &codes.timed_out,
            Standing::Failed => &codes.failed,
            Standing::InProgress | Standing::NotStarted => "",
        }
    }

    /// Where a participant stands: see the module's doc.
    fn of(p: &Participant, done: usize, sessions: usize, failed: bool, timed_out: bool) -> Self {
        let consent = p.consent.as_ref().map(|c| c.0);
        if consent == Some(Consent::Decline) {
            Standing::Declined
        } else if sessions > 0 && done == sessions {
            Standing::Completed
        } else if failed {
            Standing::Failed
        } else if timed_out {
            Standing::TimedOut
        } else if p.began_at.is_some() || consent.is_some() || p.joined_at.is_some() {
            Standing::InProgress
        } else {
            Standing::NotStarted
        }
    }
}

/// One participant's progress.
#[derive(Debug, Clone, Serialize)]
pub struct ParticipantStatus {
    /// Their label.
    pub label: String,
    /// Their link, `/p/<token>/`.
    pub link: String,
    /// Their ID on the recruiting platform they joined from.
    pub external_id: Option<String>,
    /// That platform (`prolific`, `mturk`, `url`).
    pub platform: Option<String>,
    /// Their answer to the consent form: `agreed`, `declined` or `none`.
    pub consent: &'static str,
    /// Where their study stands.
    pub status: Standing,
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
    /// Catch queries answered accept or reject.
    pub catch_answered: usize,
    /// Catch queries skipped.
    pub catch_skipped: usize,
    /// Catch queries answered against the task's goal.
    pub catch_wrong: usize,
    /// Their answers (taken back ones included) and catch answers given too fast.
    pub fast_answers: usize,
}

impl ParticipantStatus {
    /// Their catch answers, counted.
    pub fn catch_score(&self) -> CatchScore {
        CatchScore {
            answered: self.catch_answered,
            skipped: self.catch_skipped,
            wrong: self.catch_wrong,
        }
    }
}

/// When `p` agreed to the consent form, in seconds since 1970.
fn consented_at(p: &Participant) -> Option<f64> {
    match &p.consent {
        Some((Consent::Agree, _, at)) => parse_rfc3339(at),
        _ => None,
    }
}

/// The progress of the study in `dir`.
pub fn of(dir: &Path, db: &Db) -> Result<Status> {
    let settings = db.settings()?;
    let min_s = settings.protocol.min_answer_s;
    let sessions = db.sessions()?;
    let mut entries: BTreeMap<i64, Vec<Entry>> = BTreeMap::new();
    for e in db.all_entries(None)? {
        entries.entry(e.session).or_default().push(e.value);
    }
    let mut catches: BTreeMap<i64, Vec<_>> = BTreeMap::new();
    for c in db.catches(None)? {
        catches.entry(c.session).or_default().push(c);
    }
    let mut participants = Vec::new();
    for p in db.participants()? {
        let own: Vec<_> = sessions.iter().filter(|s| s.participant == p.id).collect();
        let log = |session: i64| entries.get(&session).into_iter().flatten();
        let tally = Tally::of(own.iter().flat_map(|s| log(s.id)));
        let done = own.iter().filter(|s| s.finished_at.is_some()).count();
        let under_way = own.iter().find(|s| s.finished_at.is_none());
        let current = under_way.map(|s| {
            let answers = Tally::of(log(s.id)).answers;
            (s.position + 1, s.method.clone(), answers)
        });
        let mut failure = None;
        if let Some(s) = under_way {
            let failed = db.last_event(s.id, EventKind::Failure)?;
            let opened = db.last_event(s.id, EventKind::SessionOpened)?;
            // A failure counts until the session is opened again after it.
            if let Some((at, detail)) = failed {
                if opened.is_none_or(|(opened_at, _)| opened_at <= at) {
                    failure = Some(detail);
                }
            }
        }
        let own_catches: Vec<_> = own
            .iter()
            .flat_map(|s| catches.get(&s.id).into_iter().flatten())
            .collect();
        let score = CatchScore::of(own_catches.iter().copied());
        let fast_answers = own
            .iter()
            .flat_map(|s| log(s.id))
            .filter(|e| match e {
                Entry::Answer(a) => is_fast(&a.shown_at, &a.answered_at, min_s),
                Entry::Undo(_) => false,
            })
            .count()
            + own_catches
                .iter()
                .filter(|c| is_fast(&c.shown_at, &c.answered_at, min_s))
                .count();
        // Told so by the server, or past the limit now without every answer in.
        let all_in = done + 1 >= own.len()
            && under_way.is_some_and(|s| Tally::of(log(s.id)).answers >= settings.queries);
        let past_limit = match (settings.protocol.time_limit_min, consented_at(&p)) {
            (Some(limit), Some(at)) => at + limit * 60.0 < now_seconds(),
            _ => false,
        };
        let timed_out = db
            .last_participant_event(p.id, EventKind::TimedOut)?
            .is_some()
            || (past_limit && !all_in);
        // Shown the `failed` code, their study ended there.
        let failed_for_good = db
            .last_participant_event(p.id, EventKind::FailedShown)?
            .is_some();
        let status = Standing::of(
            &p,
            done,
            own.len(),
            failure.is_some() || failed_for_good,
            timed_out,
        );
        participants.push(ParticipantStatus {
            label: p.label,
            link: format!("/p/{}/", p.token),
            external_id: p.external_id,
            platform: p.platform,
            consent: match p.consent.as_ref().map(|c| c.0) {
                Some(Consent::Agree) => "agreed",
                Some(Consent::Decline) => "declined",
                None => "none",
            },
            status,
            began_at: p.began_at,
            sessions_done: done,
            sessions: own.len(),
            current,
            tally,
            failure,
            catch_answered: score.answered,
            catch_skipped: score.skipped,
            catch_wrong: score.wrong,
            fast_answers,
        });
    }
    let rater: BTreeMap<i64, i64> = sessions.iter().map(|s| (s.id, s.participant)).collect();
    let agreement = catch_agreement(catches.iter().flat_map(|(session, answers)| {
        let who = rater.get(session).copied();
        answers.iter().filter_map(move |c| who.map(|p| (p, c)))
    }));
    Ok(Status {
        agreement,
        study: dir.to_path_buf(),
        methods: settings.methods,
        queries: settings.queries,
        joined: participants
            .iter()
            .filter(|p| p.external_id.is_some())
            .count(),
        began: participants.iter().filter(|p| p.began_at.is_some()).count(),
        declined: participants
            .iter()
            .filter(|p| p.status == Standing::Declined)
            .count(),
        finished: participants
            .iter()
            .filter(|p| p.sessions_done == p.sessions)
            .count(),
        sessions_done: participants.iter().map(|p| p.sessions_done).sum(),
        sessions: sessions.len(),
        answers_stored: participants.iter().map(|p| p.tally.stored).sum(),
        answers: participants.iter().map(|p| p.tally.answers).sum(),
        catch_answers: participants
            .iter()
            .map(|p| p.catch_answered + p.catch_skipped)
            .sum(),
        catch_wrong: participants.iter().map(|p| p.catch_wrong).sum(),
        flagged_answers: participants.iter().map(|p| p.fast_answers).sum(),
        min_answer_s: min_s,
        participants,
    })
}

/// What a participant is doing now, in words: `done`, the session under way and its answers,
/// how their study ended otherwise, or their learner's failure (as `failed` words it).
fn doing(p: &ParticipantStatus, queries: usize, failed: impl Fn(&str) -> String) -> String {
    if let Some(failure) = &p.failure {
        return failed(failure);
    }
    match (p.status, &p.current) {
        (Standing::Declined, _) => "declined".into(),
        (Standing::TimedOut, _) => "timed out".into(),
        (Standing::NotStarted, _) => "not started".into(),
        (_, Some((n, method, answers))) => format!("{n}: {method} {answers}/{queries}"),
        (_, None) => "done".into(),
    }
}

/// The study in a line: methods, budget, who joined, began, declined and finished, sessions,
/// answers, catch answers and fast ones.
fn summary(status: &Status) -> String {
    let mut line = format!(
        "{} × {}; {} of {} began, {} finished",
        status.methods.join(", "),
        plural(status.queries, "query", "queries"),
        status.began,
        plural(status.participants.len(), "participant", "participants"),
        status.finished,
    );
    if status.joined > 0 {
        let _ = write!(line, ", {} joined", status.joined);
    }
    if status.declined > 0 {
        let _ = write!(line, ", {} declined", status.declined);
    }
    let _ = write!(
        line,
        "; sessions {}/{}; {} stored",
        status.sessions_done,
        status.sessions,
        plural(status.answers_stored, "answer", "answers"),
    );
    if status.catch_answers > 0 {
        let _ = write!(
            line,
            "; {} ({} wrong)",
            plural(status.catch_answers, "catch answer", "catch answers"),
            status.catch_wrong
        );
    }
    if status.min_answer_s > 0.0 {
        let _ = write!(
            line,
            "; {} under {} s",
            plural(status.flagged_answers, "answer", "answers"),
            status.min_answer_s
        );
    }
    let a = &status.agreement;
    if a.units > 0 {
        let number = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
        let _ = write!(
            line,
            "; agreement on {} judged by {}: AC1 {}, α {}",
            plural(a.units, "catch state", "catch states"),
            plural(a.raters, "participant", "participants"),
            number(a.ac1),
            number(a.alpha)
        );
    }
    line
}

fn seconds(value: Option<f64>) -> String {
    value.map_or("–".into(), |s| format!("{s:.1}"))
}

/// The progress as a terminal table; with `links`, each participant's link too.
pub fn text(status: &Status, links: bool) -> String {
    let mut out = format!("study {}: {}\n", status.study.display(), summary(status));
    out.push_str(
        "participant  began  consent   sessions  now                answers  skips  undos  \
         s/answer  catch  wrong  fast  last answer               external ID\n",
    );
    for p in &status.participants {
        let now = doing(p, status.queries, |_| "FAILED".into());
        let _ = write!(
            out,
            "{:<12} {:<6} {:<9} {:>3}/{:<4}  {:<18} {:>7}  {:>5}  {:>5}  {:>8}  {:>5}  {:>5}  \
             {:>4}  {:<24}  {}",
            p.label,
            if p.began_at.is_some() { "yes" } else { "no" },
            p.consent,
            p.sessions_done,
            p.sessions,
            now,
            p.tally.answers,
            p.tally.skips,
            p.tally.undos,
            seconds(p.tally.median_answer_s),
            p.catch_answered,
            p.catch_wrong,
            p.fast_answers,
            p.tally.last_answer_at.as_deref().unwrap_or("–"),
            p.external_id.as_deref().unwrap_or("–"),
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
        let external = match (&p.external_id, &p.platform) {
            (Some(id), Some(platform)) => format!("{} ({})", escape(id), escape(platform)),
            (Some(id), None) => escape(id),
            (None, _) => "–".into(),
        };
        let _ = write!(
            rows,
            "<tr><td>{}</td><td>{external}</td><td>{}</td><td>{}</td><td>{}</td><td>{}/{}</td>\
             <td>{now}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td><a href=\"{}\">link</a></td></tr>",
            escape(&p.label),
            p.consent,
            p.status.name(),
            escape(p.began_at.as_deref().unwrap_or("–")),
            p.sessions_done,
            p.sessions,
            p.tally.answers,
            p.tally.skips,
            p.tally.undos,
            seconds(p.tally.median_answer_s),
            p.catch_answered,
            p.catch_wrong,
            p.fast_answers,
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
         <th>external ID</th><th>consent</th><th>status</th><th>began</th><th>sessions</th>\
         <th>now</th><th>answers</th><th>skips</th><th>undos</th><th>median s/answer</th>\
         <th>catch answered</th><th>catch wrong</th><th>fast answers</th><th>last answer</th>\
         <th>their page</th></tr>{rows}</table><p>JSON: <a href=\"api/status\">api/status</a> · \
         refreshed every 5 s</p></body></html>",
        escape(&summary(status)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn participant() -> Participant {
        Participant {
            id: 1,
            label: "p01".into(),
            token: "t".into(),
            began_at: None,
            external_id: None,
            platform: None,
            platform_study: None,
            platform_session: None,
            joined_at: None,
            opened_at: None,
            consent: None,
        }
    }

    #[test]
    fn standing_follows_the_servers_order_of_endings() {
        let fresh = participant();
        assert_eq!(
            Standing::of(&fresh, 0, 2, false, false),
            Standing::NotStarted
        );
        let joined = Participant {
            joined_at: Some("2026-01-01T00:00:00.000Z".into()),
            ..participant()
        };
        assert_eq!(
            Standing::of(&joined, 0, 2, false, false),
            Standing::InProgress
        );
        let agreed = Participant {
            began_at: Some("2026-01-01T00:00:00.000Z".into()),
            consent: Some((
                Consent::Agree,
                "1".into(),
                "2026-01-01T00:00:00.000Z".into(),
            )),
            ..participant()
        };
        assert_eq!(
            Standing::of(&agreed, 1, 2, false, false),
            Standing::InProgress
        );
        assert_eq!(Standing::of(&agreed, 1, 2, false, true), Standing::TimedOut);
        assert_eq!(Standing::of(&agreed, 1, 2, true, true), Standing::Failed);
        assert_eq!(Standing::of(&agreed, 2, 2, true, true), Standing::Completed);
        let declined = Participant {
            consent: Some((
                Consent::Decline,
                "1".into(),
                "2026-01-01T00:00:00.000Z".into(),
            )),
            ..participant()
        };
        assert_eq!(
            Standing::of(&declined, 0, 2, false, false),
            Standing::Declined
        );
        let codes = CompletionCodes {
            completed: "C1".into(),
            declined: "D1".into(),
            failed: "F1".into(),
            timed_out: "T1".into(),
        };
        let named: Vec<(&str, &str)> = [
            Standing::Completed,
            Standing::Declined,
            Standing::TimedOut,
            Standing::Failed,
            Standing::InProgress,
            Standing::NotStarted,
        ]
        .into_iter()
        .map(|s| (s.name(), s.code(&codes)))
        .collect();
        assert_eq!(
            named,
            [
                ("completed", "C1"),
                ("declined", "D1"),
                ("timed_out", "T1"),
                ("failed", "F1"),
                ("in_progress", ""),
                ("not_started", "")
            ]
        );
        assert_eq!(
            serde_json::to_value(Standing::TimedOut).expect("JSON"),
            "timed_out"
        );
    }

    fn status(participants: Vec<ParticipantStatus>) -> Status {
        Status {
            study: PathBuf::from("studies/desk"),
            methods: vec!["gem".into()],
            queries: 1,
            joined: 1,
            began: 1,
            declined: 0,
            finished: 0,
            sessions_done: 0,
            sessions: 1,
            answers_stored: 1,
            answers: 1,
            catch_answers: 3,
            catch_wrong: 1,
            flagged_answers: 2,
            min_answer_s: 1.0,
            agreement: Agreement::default(),
            participants,
        }
    }

    #[test]
    fn the_table_and_the_page_show_the_new_columns_in_the_singular_where_one() {
        let p = ParticipantStatus {
            label: "p01".into(),
            link: "/p/t/".into(),
            external_id: Some("5f1a<b>".into()),
            platform: Some("prolific".into()),
            consent: "agreed",
            status: Standing::InProgress,
            began_at: Some("2026-01-01T00:00:00.000Z".into()),
            sessions_done: 0,
            sessions: 1,
            current: Some((1, "gem".into(), 1)),
            tally: Tally::default(),
            failure: None,
            catch_answered: 3,
            catch_skipped: 0,
            catch_wrong: 1,
            fast_answers: 2,
        };
        let status = status(vec![p]);
        let text = text(&status, false);
        assert!(
            text.contains("gem × 1 query; 1 of 1 participant began, 0 finished, 1 joined"),
            "{text}"
        );
        assert!(text.contains("sessions 0/1; 1 answer stored;"), "{text}");
        assert!(text.contains("3 catch answers (1 wrong)"), "{text}");
        assert!(text.contains("agreed"), "{text}");
        assert!(text.trim_end().ends_with("5f1a<b>"), "{text}");
        let html = html(&status);
        assert!(html.contains("<td>5f1a&lt;b&gt; (prolific)</td>"), "{html}");
        assert!(
            html.contains("<td>agreed</td><td>in_progress</td>"),
            "{html}"
        );
        assert!(!html.contains("<b>"), "escaped: {html}");
        let json = serde_json::to_value(&status).expect("JSON");
        for field in ["joined", "declined", "catch_answers", "flagged_answers"] {
            assert!(json[field].is_u64(), "{field}: {json}");
        }
        let row = &json["participants"][0];
        assert_eq!(row["external_id"], "5f1a<b>");
        assert_eq!(row["consent"], "agreed");
        assert_eq!(row["status"], "in_progress");
        assert_eq!(row["catch_wrong"], 1);
        assert_eq!(row["fast_answers"], 2);
    }
}
