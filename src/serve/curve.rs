//! `curve.jsonl`: the experimenter's score of the learned goal after every answer, one JSON
//! object a line — the human run's learning curve, comparable point by point with `gem run`'s
//! `metrics.csv` (same evaluation, same random streams).
//!
//! The page never shows it: the person must not be steered by the true goal's verdict.

use crate::files::{read_text, write_atomic};
use anyhow::{Context, Result};
use gem_learn::evaluation::Evaluation;
use gem_learn::graph::Graph;
use gem_learn::oracle::Answer;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The curve of one session.
pub struct Curve {
    path: PathBuf,
    points: Vec<Value>,
}

impl Curve {
    /// The curve at `path`, cut to its first `answered` points: later ones belong to answers
    /// whose effect the learner's checkpoint does not hold yet, and their replay recomputes
    /// them.
    pub fn open(path: &Path, answered: usize) -> Result<Self> {
        let mut points = Vec::new();
        if path.exists() {
            for (number, line) in read_text(path)?.lines().take(answered).enumerate() {
                let point = serde_json::from_str(line).with_context(|| {
                    format!("{} line {}: not a curve point", path.display(), number + 1)
                })?;
                points.push(point);
            }
        }
        Ok(Curve {
            path: path.to_path_buf(),
            points,
        })
    }

    /// The points so far.
    pub fn points(&self) -> &[Value] {
        &self.points
    }

    /// Adds the point after the `queries`-th answer and rewrites the file atomically.
    pub fn record(
        &mut self,
        queries: usize,
        answer: Answer,
        evaluation: &Evaluation,
        test_graph: Option<&Graph>,
    ) -> Result<()> {
        self.points.truncate(queries.saturating_sub(1));
        self.points.push(json!({
            "queries": queries,
            "answer": answer,
            "r_eval": evaluation.r_eval,
            "success": evaluation.success_rate == 1.0,
            "lenient_success": evaluation.lenient_success_rate == 1.0,
            "displacement": evaluation.displacement,
            "test_graph": test_graph.map(ToString::to_string),
        }));
        let mut text = String::new();
        for point in &self.points {
            text.push_str(&point.to_string());
            text.push('\n');
        }
        write_atomic(&self.path, text.as_bytes())
    }
}
