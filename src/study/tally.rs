//! A session's answer log counted: what `gem study status`, the admin page and the report show
//! of it.

use crate::serve::answers::Entry;
use crate::serve::clock::parse_rfc3339;
use gem_learn::oracle::Answer;
use serde::Serialize;

/// One session's log, counted.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Tally {
    /// Answers stored (taken back ones included).
    pub stored: usize,
    /// Answers in effect (the learner's).
    pub answers: usize,
    /// Of those, skips.
    pub skips: usize,
    /// Of those, accepts.
    pub accepts: usize,
    /// Answers taken back.
    pub undos: usize,
    /// Median seconds from a query's showing to its answer, over the stored answers.
    pub median_answer_s: Option<f64>,
    /// When the last answer came (RFC 3339 UTC).
    pub last_answer_at: Option<String>,
}

impl Tally {
    /// Counts `entries`, a session's log in order.
    pub fn of<'a>(entries: impl IntoIterator<Item = &'a Entry>) -> Tally {
        let entries: Vec<&Entry> = entries.into_iter().collect();
        let mut tally = Tally::default();
        let mut seconds = Vec::new();
        for (entry, kept) in entries.iter().zip(kept(&entries)) {
            match entry {
                Entry::Answer(a) => {
                    tally.stored += 1;
                    if kept {
                        tally.answers += 1;
                        tally.skips += usize::from(a.answer == Answer::Skip);
                        tally.accepts += usize::from(a.answer == Answer::Accept);
                    }
                    if let Some(s) = answer_seconds(&a.shown_at, &a.answered_at) {
                        seconds.push(s);
                    }
                    tally.last_answer_at = Some(a.answered_at.clone());
                }
                Entry::Undo(_) => tally.undos += 1,
            }
        }
        tally.median_answer_s = median(&mut seconds);
        tally
    }
}

/// Per entry of a session's log, whether it is an answer still in effect: an undo takes back
/// the answer before it (undos themselves are `false`).
pub fn kept(entries: &[&Entry]) -> Vec<bool> {
    let mut kept = vec![false; entries.len()];
    let mut open: Vec<usize> = Vec::new();
    for (i, entry) in entries.iter().enumerate() {
        match entry {
            Entry::Answer(_) => {
                kept[i] = true;
                open.push(i);
            }
            Entry::Undo(_) => {
                if let Some(j) = open.pop() {
                    kept[j] = false;
                }
            }
        }
    }
    kept
}

/// Seconds between two of the log's timestamps.
pub fn answer_seconds(shown_at: &str, answered_at: &str) -> Option<f64> {
    Some(parse_rfc3339(answered_at)? - parse_rfc3339(shown_at)?)
}

/// A count and its noun, singular for one: `plural(1, "participant", "participants")` is
/// `1 participant`.
pub fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The median of `values` (sorted in place); `None` for none.
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::serve::answers::{AnswerRecord, UndoRecord};

    fn answer(query_id: usize, answer: Answer, shown: &str, at: &str) -> Entry {
        Entry::Answer(AnswerRecord {
            query_id,
            iteration: query_id,
            state: serde_json::json!([]),
            proposal: serde_json::json!({}),
            ready_at: None,
            shown_at: shown.into(),
            answered_at: at.into(),
            answer,
            annotator: "p1".into(),
        })
    }

    #[test]
    fn one_is_singular_and_every_other_count_plural() {
        assert_eq!(plural(1, "participant", "participants"), "1 participant");
        assert_eq!(plural(0, "participant", "participants"), "0 participants");
        assert_eq!(plural(2, "query", "queries"), "2 queries");
    }

    #[test]
    fn undone_answers_are_stored_but_not_in_effect() {
        let entries = [
            answer(
                0,
                Answer::Accept,
                "2026-01-01T00:00:00.000Z",
                "2026-01-01T00:00:02.000Z",
            ),
            answer(
                1,
                Answer::Skip,
                "2026-01-01T00:00:03.000Z",
                "2026-01-01T00:00:04.000Z",
            ),
            Entry::Undo(UndoRecord {
                undo: 1,
                undone_at: "2026-01-01T00:00:05.000Z".into(),
                annotator: "p1".into(),
            }),
            answer(
                1,
                Answer::Reject,
                "2026-01-01T00:00:06.000Z",
                "2026-01-01T00:00:12.000Z",
            ),
        ];
        let tally = Tally::of(&entries);
        assert_eq!(
            (
                tally.stored,
                tally.answers,
                tally.skips,
                tally.accepts,
                tally.undos
            ),
            (3, 2, 0, 1, 1)
        );
        assert_eq!(tally.median_answer_s, Some(2.0));
        assert_eq!(
            tally.last_answer_at.as_deref(),
            Some("2026-01-01T00:00:12.000Z")
        );
    }
}
