//! The oracle GEM asks "is this state a goal?", and the simulated oracle built from a task's goal.
//!
//! The learner only ever holds a `&mut dyn Oracle`: the goal's relations stay on the
//! experimenter's side, inside [`SimulatedOracle`]. A human oracle (the web app) implements the
//! same trait; it may skip a query or fail (closed page, cancelled session), hence the `Result`.

use serde::{Deserialize, Serialize};
use std::fmt;
use watchmove::{Goal, State};

use crate::graph::Graph;

/// One question to the oracle, with enough context for a person to be shown it and for a log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Query {
    /// Index of the query in the run, from 0.
    pub iteration: usize,
    /// The state the oracle judges.
    pub state: State,
    /// The change the query tests, in words (`"remove 0-2"`), or `None` when the query does
    /// not test a hypothesis (random queries).
    pub proposal: Option<String>,
    /// The hypothesis the learner holds now.
    pub current: Graph,
    /// The hypothesis an accept would adopt.
    pub proposed: Graph,
}

/// The oracle's answer to one query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Answer {
    /// The state is a goal state.
    Accept,
    /// The state is not a goal state.
    Reject,
    /// No answer: the query counts against the budget but adds no label.
    Skip,
}

impl Answer {
    /// `"accept"`, `"reject"` or `"skip"`, as written in run logs.
    pub fn name(self) -> &'static str {
        match self {
            Answer::Accept => "accept",
            Answer::Reject => "reject",
            Answer::Skip => "skip",
        }
    }
}

impl fmt::Display for Answer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an oracle gave no answer at all (as opposed to [`Answer::Skip`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OracleError {
    /// The person or the program behind the oracle stopped the session.
    #[error("the oracle cancelled the session")]
    Cancelled,
    /// The oracle could not be reached or failed.
    #[error("the oracle failed: {0}")]
    Failed(String),
}

/// Something that judges query states.
pub trait Oracle {
    /// The verdict on `query.state`.
    fn answer(&mut self, query: &Query) -> Result<Answer, OracleError>;
}

/// Which form of the relations a [`SimulatedOracle`] checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Semantics {
    /// The paper's table (the default and the score's).
    #[default]
    Strict,
    /// The original evaluation code's wider directional relations.
    Lenient,
}

/// The simulated oracle: accepts exactly the states in which the task's goal holds.
#[derive(Debug, Clone)]
pub struct SimulatedOracle {
    goal: Goal,
    semantics: Semantics,
    asked: usize,
}

impl SimulatedOracle {
    /// An oracle for `goal` with the strict relations.
    pub fn new(goal: Goal) -> Self {
        Self::with_semantics(goal, Semantics::Strict)
    }

    /// An oracle for `goal` with the given relation semantics.
    pub fn with_semantics(goal: Goal, semantics: Semantics) -> Self {
        SimulatedOracle {
            goal,
            semantics,
            asked: 0,
        }
    }

    /// Number of queries answered so far.
    pub fn asked(&self) -> usize {
        self.asked
    }

    /// Whether `state` is a goal state under this oracle's semantics.
    pub fn judge(&self, state: &State) -> bool {
        match self.semantics {
            Semantics::Strict => self.goal.holds(state),
            Semantics::Lenient => self.goal.holds_lenient(state),
        }
    }
}

impl Oracle for SimulatedOracle {
    fn answer(&mut self, query: &Query) -> Result<Answer, OracleError> {
        self.asked += 1;
        Ok(if self.judge(&query.state) {
            Answer::Accept
        } else {
            Answer::Reject
        })
    }
}

/// Any `FnMut(&Query) -> Result<Answer, OracleError>` is an oracle (scripted answers in tests,
/// adapters in front of a person).
impl<F> Oracle for F
where
    F: FnMut(&Query) -> Result<Answer, OracleError>,
{
    fn answer(&mut self, query: &Query) -> Result<Answer, OracleError> {
        self(query)
    }
}
