//! `answers.jsonl`: every answer the person gave, one JSON object a line, in order.
//!
//! An answer is on disk before the server says it was taken: each append rewrites the whole file
//! to a temporary sibling, syncs it, renames it over the old one and syncs the directory. A
//! crash at any moment leaves either the old file or the new one, never a torn last line to
//! repair. A session has at most a few hundred answers, so rewriting the file costs nothing
//! a person could notice.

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
    /// When the query's picture was first served (RFC 3339 UTC); when the query was ready, if
    /// it was answered without being looked at.
    pub shown_at: String,
    /// When the answer arrived (RFC 3339 UTC).
    pub answered_at: String,
    /// The answer.
    pub answer: Answer,
    /// Who answered.
    pub annotator: String,
}

/// The answers of one session, in memory and on disk.
pub struct AnswerLog {
    path: PathBuf,
    records: Vec<AnswerRecord>,
    text: String,
}

impl AnswerLog {
    /// The log at `path`: its answers if the file exists, else empty. A line that does not
    /// parse, or answers out of order, is an error: the file was edited by hand or damaged.
    pub fn open(path: &Path) -> Result<Self> {
        let mut log = AnswerLog {
            path: path.to_path_buf(),
            records: Vec::new(),
            text: String::new(),
        };
        if !path.exists() {
            return Ok(log);
        }
        let text = read_text(path)?;
        for (number, line) in text.lines().enumerate() {
            let record: AnswerRecord = serde_json::from_str(line).with_context(|| {
                format!(
                    "{} line {}: not an answer record",
                    path.display(),
                    number + 1
                )
            })?;
            if record.query_id != number {
                bail!(
                    "{} line {}: answer to query {} where query {number} was expected",
                    path.display(),
                    number + 1,
                    record.query_id
                );
            }
            log.records.push(record);
        }
        log.text = text;
        Ok(log)
    }

    /// The answers so far.
    pub fn records(&self) -> &[AnswerRecord] {
        &self.records
    }

    /// Appends `record` durably; on failure the log (memory and disk) is unchanged.
    pub fn append(&mut self, record: AnswerRecord) -> Result<()> {
        let mut text = self.text.clone();
        text.push_str(&serde_json::to_string(&record)?);
        text.push('\n');
        write_atomic(&self.path, text.as_bytes())?;
        sync_parent_directory(&self.path)?;
        self.text = text;
        self.records.push(record);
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
}
