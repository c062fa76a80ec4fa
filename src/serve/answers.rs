//! `answers.jsonl`: every answer the person gave, one JSON object a line, in order — and every
//! answer they took back, as a line `{"undo": <query id>, "undone_at": …, "annotator": …}`
//! after it. The answers in effect are the answers with the undone ones removed.
//!
//! An answer is on disk before the server says it was taken: each append rewrites the whole file
//! to a temporary sibling, syncs it, renames it over the old one and syncs the directory. A
//! crash at any moment leaves either the old file or the new one, never a torn last line to
//! repair. A session has at most a few hundred answers, so rewriting the file costs nothing
//! a person could notice.
//!
//! The same entries can be kept elsewhere ([`AnswerStore`]): a study keeps every session's in
//! its database. The rules of the log (answers in order, one undo of the last answer) are
//! [`AnswerLog`]'s, whatever keeps it.

use crate::files::{read_text, write_atomic};
use anyhow::{bail, Context, Result};
use gem_learn::oracle::Answer;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One line of `answers.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnswerRecord {
    /// The query's id in the API (its index in the run, from 0).
    pub query_id: usize,
    /// Index of the query in the run, from 0.
    pub iteration: usize,
    /// The query state, `[[x, y, angle], ...]`.
    pub state: serde_json::Value,
    /// What the query tested: the change, the current and the proposed graph with mappings.
    pub proposal: serde_json::Value,
    /// When the server made the query available to the page (RFC 3339 UTC; after a restart,
    /// when the restarted server asked it). Absent in logs written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ready_at: Option<String>,
    /// When the page showed the query (RFC 3339 UTC): `answered_at` less the time the page
    /// reports having shown it (`shown_for_ms`), never before `ready_at`; `ready_at` itself for
    /// an answer that reports none (a script). Older logs: when its picture was first served.
    pub shown_at: String,
    /// When the answer arrived (RFC 3339 UTC).
    pub answered_at: String,
    /// The answer.
    pub answer: Answer,
    /// Who answered.
    pub annotator: String,
}

/// A line of `answers.jsonl` taking back the answer to query `undo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UndoRecord {
    /// The query whose answer is taken back (the last one in effect).
    pub undo: usize,
    /// When (RFC 3339 UTC).
    pub undone_at: String,
    /// Who took it back.
    pub annotator: String,
}

/// One line of `answers.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Entry {
    /// An answer taken back.
    Undo(UndoRecord),
    /// An answer.
    Answer(AnswerRecord),
}

/// Where a session's entries are kept durably.
pub trait AnswerStore: Send {
    /// Appends `entry`: it is durable when this returns, and nothing is kept when it fails.
    fn append(&mut self, entry: &Entry) -> Result<()>;
}

/// `answers.jsonl`, rewritten whole and atomically at every append.
struct JsonlFile {
    path: PathBuf,
    text: String,
}

impl AnswerStore for JsonlFile {
    fn append(&mut self, entry: &Entry) -> Result<()> {
        let mut text = self.text.clone();
        text.push_str(&serde_json::to_string(entry)?);
        text.push('\n');
        write_atomic(&self.path, text.as_bytes())?;
        sync_parent_directory(&self.path)?;
        self.text = text;
        Ok(())
    }
}

/// The answers of one session, in memory and in their store.
pub struct AnswerLog {
    store: Box<dyn AnswerStore>,
    /// The answers in effect, in order.
    records: Vec<AnswerRecord>,
    /// Whether the last entry is an undo (one answer may be taken back, not two in a row).
    undone_last: bool,
}

impl AnswerLog {
    /// The log at `path`: its answers if the file exists, else empty. A line that does not
    /// parse, or answers out of order, is an error: the file was edited by hand or damaged.
    pub fn open(path: &Path) -> Result<Self> {
        let text = if path.exists() {
            read_text(path)?
        } else {
            String::new()
        };
        let entries = text
            .lines()
            .enumerate()
            .map(|(number, line)| {
                serde_json::from_str(line).with_context(|| {
                    format!(
                        "{} line {}: not an answer record",
                        path.display(),
                        number + 1
                    )
                })
            })
            .collect::<Result<Vec<Entry>>>()?;
        let store = JsonlFile {
            path: path.to_path_buf(),
            text,
        };
        let place = |number: usize| format!("{} line {number}", path.display());
        AnswerLog::of_entries(entries, Box::new(store), place)
    }

    /// The log of `entries`, read from `store`, which keeps the ones appended from now on.
    /// Answers out of order, or an undo of anything but the last answer in effect, are an
    /// error naming the entry by `place(its number from 1)`.
    pub fn of_entries(
        entries: Vec<Entry>,
        store: Box<dyn AnswerStore>,
        place: impl Fn(usize) -> String,
    ) -> Result<Self> {
        let mut log = AnswerLog {
            store,
            records: Vec::new(),
            undone_last: false,
        };
        for (number, entry) in entries.into_iter().enumerate() {
            match entry {
                Entry::Answer(record) => {
                    let expected = log.records.len();
                    if record.query_id != expected {
                        bail!(
                            "{}: answer to query {} where query {expected} was expected",
                            place(number + 1),
                            record.query_id
                        );
                    }
                    log.records.push(record);
                    log.undone_last = false;
                }
                Entry::Undo(undo) => {
                    let last = log.records.last().map(|r| r.query_id);
                    if log.undone_last || last != Some(undo.undo) {
                        bail!(
                            "{}: takes back the answer to query {}, which is not the last \
                             answer in effect",
                            place(number + 1),
                            undo.undo
                        );
                    }
                    log.records.pop();
                    log.undone_last = true;
                }
            }
        }
        Ok(log)
    }

    /// The answers in effect so far.
    pub fn records(&self) -> &[AnswerRecord] {
        &self.records
    }

    /// Whether the last answer in effect may be taken back: there is one, and the entry before
    /// is not already an undo.
    pub fn can_undo(&self) -> bool {
        !self.records.is_empty() && !self.undone_last
    }

    /// Appends `record` durably; on failure the log (memory and store) is unchanged.
    pub fn append(&mut self, record: AnswerRecord) -> Result<()> {
        self.store.append(&Entry::Answer(record.clone()))?;
        self.records.push(record);
        self.undone_last = false;
        Ok(())
    }

    /// Appends `undo`, which takes back the last answer in effect, durably; on failure the
    /// log is unchanged.
    pub fn append_undo(&mut self, undo: UndoRecord) -> Result<()> {
        if !self.can_undo() || self.records.last().map(|r| r.query_id) != Some(undo.undo) {
            bail!("query {} is not the last answer in effect", undo.undo);
        }
        self.store.append(&Entry::Undo(undo))?;
        self.records.pop();
        self.undone_last = true;
        Ok(())
    }
}

/// Makes a rename in `path`'s directory survive a power cut, not only a killed process.
fn sync_parent_directory(path: &Path) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("cannot sync directory {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn record(query_id: usize, answer: Answer) -> AnswerRecord {
        AnswerRecord {
            query_id,
            iteration: query_id,
            state: json!([[1.0, 2.0, 0.0]]),
            proposal: json!({"change": "remove 0-1"}),
            ready_at: Some("2026-01-01T00:00:00.000Z".into()),
            shown_at: "2026-01-01T00:00:00.000Z".into(),
            answered_at: "2026-01-01T00:00:01.000Z".into(),
            answer,
            annotator: "ann".into(),
        }
    }

    #[test]
    fn appends_survive_reopening() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("answers.jsonl");
        let mut log = AnswerLog::open(&path).expect("open empty");
        log.append(record(0, Answer::Accept)).expect("append");
        log.append(record(1, Answer::Skip)).expect("append");
        let reopened = AnswerLog::open(&path).expect("reopen");
        assert_eq!(reopened.records(), log.records());
        assert_eq!(reopened.records()[1].answer, Answer::Skip);
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text.lines().count(), 2);
        assert!(text.contains("\"answer\":\"accept\""), "{text}");
    }

    #[test]
    fn an_undo_takes_the_last_answer_back_once() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("answers.jsonl");
        let mut log = AnswerLog::open(&path).expect("open empty");
        assert!(!log.can_undo());
        log.append(record(0, Answer::Accept)).expect("append");
        log.append(record(1, Answer::Reject)).expect("append");
        let undo = |query| UndoRecord {
            undo: query,
            undone_at: "2026-01-01T00:00:02.000Z".into(),
            annotator: "ann".into(),
        };
        assert!(log.append_undo(undo(0)).is_err(), "only the last answer");
        log.append_undo(undo(1)).expect("undo");
        assert_eq!(log.records().len(), 1);
        assert!(
            !log.can_undo() && log.append_undo(undo(0)).is_err(),
            "not twice in a row"
        );
        // The same query answered again.
        log.append(record(1, Answer::Accept)).expect("append");
        let reopened = AnswerLog::open(&path).expect("reopen");
        assert_eq!(reopened.records(), log.records());
        assert_eq!(reopened.records()[1].answer, Answer::Accept);
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text.lines().count(), 4, "the undo is recorded");
        assert!(
            text.lines()
                .nth(2)
                .is_some_and(|l| l.contains("\"undo\":1")),
            "{text}"
        );
        // A hand-made undo of an answer not in effect is refused on opening.
        std::fs::write(
            &path,
            format!(
                "{}\n{}\n",
                serde_json::to_string(&Entry::Answer(record(0, Answer::Skip))).expect("json"),
                serde_json::to_string(&Entry::Undo(undo(3))).expect("json")
            ),
        )
        .expect("write");
        assert!(AnswerLog::open(&path).is_err());
    }

    #[test]
    fn out_of_order_or_damaged_logs_are_refused() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("answers.jsonl");
        let line = serde_json::to_string(&record(1, Answer::Reject)).expect("json");
        std::fs::write(&path, format!("{line}\n")).expect("write");
        let err = AnswerLog::open(&path).err().expect("refused");
        assert!(
            format!("{err:#}").contains("query 0 was expected"),
            "{err:#}"
        );
        std::fs::write(&path, "{\"query_id\": 0\n").expect("write");
        assert!(AnswerLog::open(&path).is_err());
    }

    #[test]
    fn logs_from_before_ready_at_was_recorded_still_open() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("answers.jsonl");
        let mut old = serde_json::to_value(record(0, Answer::Reject)).expect("json");
        old.as_object_mut().expect("an object").remove("ready_at");
        let new = serde_json::to_string(&record(1, Answer::Accept)).expect("json");
        assert!(new.contains("\"ready_at\":"), "{new}");
        std::fs::write(&path, format!("{old}\n{new}\n")).expect("write");
        let log = AnswerLog::open(&path).expect("both forms open");
        assert_eq!(log.records()[0].ready_at, None);
        assert_eq!(log.records()[1], record(1, Answer::Accept));
    }
}
