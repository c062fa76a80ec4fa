//! `gem study report`: the paper's human experiment from a study's database and its sessions'
//! run directories — R_eval against the number of answers per method (mean ± standard error
//! across participants, with the oracle line), a table per participant and session, and a CSV
//! of every answer.
//!
//! This is the experimenter's side: it reads the task's goal to say whether each answer agreed
//! with the exact goal, after the fact; the learners never saw it. R_eval after each answer is
//! the run driver's own evaluation, from each session's `queries.jsonl`.

use super::create::session_spec;
use super::db::{self, Db, StoredEntry};
use super::figure::{self, MethodCurve};
use super::tally::{answer_seconds, kept, Tally};
use crate::error::bad_input;
use crate::experiment::results::mean_se;
use crate::files::{read_text, write_atomic};
use crate::serve::answers::{AnswerRecord, Entry};
use crate::serve::session::state_from_value;
use anyhow::{Context, Result};
use gem_driver::{resolve, MethodName, RunDir};
use gem_learn::oracle::Answer;
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use watchmove::Goal;

/// One session in the report.
#[derive(Debug, Clone, Serialize)]
pub struct SessionRow {
    /// The participant's label.
    pub participant: String,
    /// The session's number in their order, from 1.
    pub number: usize,
    /// The method.
    pub method: String,
    /// The run seed.
    pub seed: u64,
    /// Whether it is over.
    pub finished: bool,
    /// Its log counted.
    pub tally: Tally,
    /// Queries shown (one asked again after an undo or a restart counts again).
    pub shown: usize,
    /// Answers in effect that were accept or reject.
    pub judged: usize,
    /// Of those, how many said what the exact goal says of the state.
    pub agreed: usize,
    /// R_eval after each answer (`curve[k]`: after k + 1 answers).
    pub curve: Vec<f64>,
    /// The oracle line of the session's test (once it is over).
    pub oracle_r_eval: Option<f64>,
}

/// What the report found.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Every session.
    pub sessions: Vec<SessionRow>,
    /// Per method, in the study's order.
    pub curves: Vec<MethodCurve>,
    /// Answers stored in the database (taken back ones included).
    pub answers_stored: usize,
    /// Answers in effect.
    pub answers: usize,
    /// Undos.
    pub undos: usize,
    /// Skips in effect.
    pub skips: usize,
    /// Sessions over.
    pub sessions_finished: usize,
    /// Participants.
    pub participants: usize,
}

/// Reads the study in `dir`.
pub fn read(dir: &Path) -> Result<(Report, Vec<CsvLine>)> {
    let db = Db::open_read_only(dir)?;
    let settings = db.settings()?;
    let sessions = db.sessions()?;
    let labels: BTreeMap<i64, String> = db
        .participants()?
        .into_iter()
        .map(|p| (p.id, p.label))
        .collect();
    let first = sessions.first().context("the study has no session")?;
    let method: MethodName = first.method.parse().map_err(bad_input)?;
    let goal = resolve(&session_spec(
        &settings.run,
        dir,
        method,
        first.seed,
        settings.queries,
    ))?
    .goal;
    let entries = db.all_entries(None)?;
    let shown: BTreeMap<i64, usize> = db.queries_shown()?.into_iter().collect();
    let mut rows = Vec::new();
    let mut csv = Vec::new();
    for session in &sessions {
        let own: Vec<&StoredEntry> = entries.iter().filter(|e| e.session == session.id).collect();
        let participant = labels
            .get(&session.participant)
            .cloned()
            .unwrap_or_default();
        let tally = Tally::of(own.iter().map(|e| &e.value));
        let (judged, agreed) = agreement(&own, &goal);
        let run_dir = RunDir::new(dir.join(&session.run_dir));
        let curve = curve_of(&run_dir)?;
        let oracle_r_eval = oracle_of(&run_dir)?;
        csv.extend(csv_lines(&participant, session, &own, &goal));
        rows.push(SessionRow {
            participant,
            number: session.position + 1,
            method: session.method.clone(),
            seed: session.seed,
            finished: session.finished_at.is_some(),
            tally,
            shown: shown.get(&session.id).copied().unwrap_or(0),
            judged,
            agreed,
            curve,
            oracle_r_eval,
        });
    }
    let curves = settings
        .methods
        .iter()
        .map(|m| method_curve(m, &rows))
        .collect();
    let report = Report {
        answers_stored: rows.iter().map(|r| r.tally.stored).sum(),
        answers: rows.iter().map(|r| r.tally.answers).sum(),
        undos: rows.iter().map(|r| r.tally.undos).sum(),
        skips: rows.iter().map(|r| r.tally.skips).sum(),
        sessions_finished: rows.iter().filter(|r| r.finished).count(),
        participants: labels.len(),
        sessions: rows,
        curves,
    };
    Ok((report, csv))
}

/// Whether each answer in effect said what the exact goal says: (accepts and rejects, agreed).
fn agreement(entries: &[&StoredEntry], goal: &Goal) -> (usize, usize) {
    let values: Vec<&Entry> = entries.iter().map(|e| &e.value).collect();
    let agrees: Vec<bool> = values
        .iter()
        .zip(kept(&values))
        .filter(|(_, kept)| *kept)
        .filter_map(|(entry, _)| match entry {
            Entry::Answer(a) => agrees(a, goal),
            Entry::Undo(_) => None,
        })
        .collect();
    (agrees.len(), agrees.iter().filter(|&&a| a).count())
}

/// Whether the exact goal holds in the state `answer` judged (`None` for a damaged state).
fn goal_holds(answer: &AnswerRecord, goal: &Goal) -> Option<bool> {
    state_from_value(&answer.state).map(|s| goal.holds(&s))
}

/// Whether `answer` said what the exact goal says of its state; `None` for a skip.
fn agrees(answer: &AnswerRecord, goal: &Goal) -> Option<bool> {
    let accepted = match answer.answer {
        Answer::Accept => true,
        Answer::Reject => false,
        Answer::Skip => return None,
    };
    goal_holds(answer, goal).map(|holds| holds == accepted)
}

/// R_eval after each answer of the session in `run_dir`, from its `queries.jsonl` (empty
/// before its first answer).
fn curve_of(run_dir: &RunDir) -> Result<Vec<f64>> {
    let path = run_dir.queries();
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_text(&path)?
        .lines()
        .map(|line| {
            let value: Value = serde_json::from_str(line)?;
            value["metrics"]["r_eval"]
                .as_f64()
                .context("a line without metrics.r_eval")
        })
        .collect::<Result<Vec<f64>>>()
        .with_context(|| format!("{} is damaged", path.display()))
}

/// The oracle line of a finished session, from its `summary.json`.
fn oracle_of(run_dir: &RunDir) -> Result<Option<f64>> {
    let path = run_dir.summary();
    if !path.exists() {
        return Ok(None);
    }
    let summary: Value = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{} is damaged", path.display()))?;
    Ok(summary["oracle_r_eval"].as_f64())
}

fn method_curve(method: &str, rows: &[SessionRow]) -> MethodCurve {
    let own: Vec<&SessionRow> = rows.iter().filter(|r| r.method == method).collect();
    let longest = own.iter().map(|r| r.curve.len()).max().unwrap_or(0);
    let points = (0..longest)
        .map(|k| {
            let values: Vec<f64> = own.iter().filter_map(|r| r.curve.get(k).copied()).collect();
            let (mean, se) = mean_se(&values);
            (k + 1, mean, se, values.len())
        })
        .collect();
    let oracles: Vec<f64> = own.iter().filter_map(|r| r.oracle_r_eval).collect();
    MethodCurve {
        method: method.to_string(),
        points,
        oracle: (!oracles.is_empty()).then(|| mean_se(&oracles).0),
    }
}

/// One line of `answers.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvLine {
    fields: Vec<String>,
}

/// The columns of `answers.csv`.
pub const CSV_HEADER: &str = "participant,session,method,seed,entry,kind,query_id,answer,\
in_effect,ready_at,shown_at,at,seconds,exact_goal_holds,agrees";

fn csv_lines(
    participant: &str,
    session: &db::Session,
    entries: &[&StoredEntry],
    goal: &Goal,
) -> Vec<CsvLine> {
    let values: Vec<&Entry> = entries.iter().map(|e| &e.value).collect();
    let kept = kept(&values);
    entries
        .iter()
        .zip(kept)
        .map(|(e, kept)| {
            let base = [
                participant.to_string(),
                (session.position + 1).to_string(),
                session.method.clone(),
                session.seed.to_string(),
                e.entry.to_string(),
            ];
            let rest = match &e.value {
                Entry::Answer(a) => {
                    let holds = goal_holds(a, goal);
                    let agrees = agrees(a, goal).map_or(String::new(), |a| a.to_string());
                    vec![
                        "answer".into(),
                        a.query_id.to_string(),
                        a.answer.name().to_string(),
                        kept.to_string(),
                        a.ready_at.clone().unwrap_or_default(),
                        a.shown_at.clone(),
                        a.answered_at.clone(),
                        answer_seconds(&a.shown_at, &a.answered_at)
                            .map_or(String::new(), |s| format!("{s:.3}")),
                        holds.map_or(String::new(), |h| h.to_string()),
                        agrees,
                    ]
                }
                Entry::Undo(u) => vec![
                    "undo".into(),
                    u.undo.to_string(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    u.undone_at.clone(),
                    String::new(),
                    String::new(),
                    String::new(),
                ],
            };
            CsvLine {
                fields: base.into_iter().chain(rest).collect(),
            }
        })
        .collect()
}

/// `answers.csv`: every answer and undo of the study.
pub fn to_csv(lines: &[CsvLine]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for line in lines {
        out.push_str(&line.fields.join(","));
        out.push('\n');
    }
    out
}

/// `report.md`: the curves at a few answer counts, and the table per participant and session.
pub fn markdown(report: &Report) -> String {
    let mut out = String::from("# Study report\n\n");
    let _ = writeln!(
        out,
        "{} participants, {} of {} sessions over; {} answers in effect ({} skips), {} undos, \
         {} answers stored.\n",
        report.participants,
        report.sessions_finished,
        report.sessions.len(),
        report.answers,
        report.skips,
        report.undos,
        report.answers_stored
    );
    out.push_str("## R_eval against the number of answers (mean ± s.e. across participants)\n\n");
    out.push_str("| method | oracle line |");
    let marks = curve_marks(report);
    for k in &marks {
        let _ = write!(out, " {k} |");
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(marks.len()));
    out.push('\n');
    for curve in &report.curves {
        let oracle = curve.oracle.map_or("–".into(), |o| format!("{o:+.3}"));
        let _ = write!(out, "| {} | {oracle} |", curve.method);
        for k in &marks {
            let cell = curve
                .points
                .iter()
                .find(|p| p.0 == *k)
                .map_or("–".into(), |p| {
                    format!("{:+.3} ± {:.3} (n={})", p.1, p.2, p.3)
                });
            let _ = write!(out, " {cell} |");
        }
        out.push('\n');
    }
    out.push_str(
        "\n## Per participant and session\n\n| participant | session | method | seed | over | \
         answers | skips | undos | median s/answer | agreed with the exact goal | R_eval at the end | oracle |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &report.sessions {
        let agreed = if r.judged > 0 {
            format!(
                "{}/{} ({:.0} %)",
                r.agreed,
                r.judged,
                100.0 * r.agreed as f64 / r.judged as f64
            )
        } else {
            "–".into()
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {agreed} | {} | {} |",
            r.participant,
            r.number,
            r.method,
            r.seed,
            if r.finished { "yes" } else { "no" },
            r.tally.answers,
            r.tally.skips,
            r.tally.undos,
            r.tally
                .median_answer_s
                .map_or("–".into(), |s| format!("{s:.1}")),
            r.curve.last().map_or("–".into(), |v| format!("{v:+.3}")),
            r.oracle_r_eval.map_or("–".into(), |v| format!("{v:+.3}")),
        );
    }
    out
}

/// The answer counts the table shows: 1, 5, 10, 20, 30, … up to the longest curve, and its end.
fn curve_marks(report: &Report) -> Vec<usize> {
    let longest = report
        .curves
        .iter()
        .filter_map(|c| c.points.last().map(|p| p.0))
        .max()
        .unwrap_or(0);
    let mut marks: Vec<usize> = [1, 5, 10, 20, 30, 50, 100, 200, 300]
        .into_iter()
        .filter(|&k| k <= longest)
        .collect();
    if longest > 0 && marks.last() != Some(&longest) {
        marks.push(longest);
    }
    marks
}

/// Writes `report.md`, `answers.csv`, `report.json` and the figure (`r_eval.svg`, `.png`) into
/// `out`; returns the report's counts as `--json` prints them.
pub fn write(dir: &Path, out: &Path) -> Result<Value> {
    let (report, csv) = read(dir)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let files: Vec<PathBuf> = {
        let md = out.join("report.md");
        write_atomic(&md, markdown(&report).as_bytes())?;
        let csv_path = out.join("answers.csv");
        write_atomic(&csv_path, to_csv(&csv).as_bytes())?;
        let json_path = out.join("report.json");
        write_atomic(
            &json_path,
            serde_json::to_string_pretty(&report)?.as_bytes(),
        )?;
        let (svg, png) = figure::write(out, &report.curves)?;
        vec![md, csv_path, json_path, svg, png]
    };
    Ok(json!({
        "participants": report.participants,
        "sessions": report.sessions.len(),
        "sessions_finished": report.sessions_finished,
        "answers_stored": report.answers_stored,
        "answers": report.answers,
        "skips": report.skips,
        "undos": report.undos,
        "csv_lines": csv.len(),
        "agreed": report.sessions.iter().map(|r| r.agreed).sum::<usize>(),
        "judged": report.sessions.iter().map(|r| r.judged).sum::<usize>(),
        "curves": report.curves,
        "files": files,
    }))
}
