//! Why the GEM loop could not go on: the error shared by the loop and its parts.

use crate::nn::NnError;
use crate::oracle::OracleError;

/// Why the loop could not go on.
#[derive(Debug, thiserror::Error)]
pub enum GemError {
    /// A setting is out of range.
    #[error("invalid GEM configuration: {0}")]
    InvalidConfig(String),
    /// The inputs do not fit together (object counts, an empty demonstration, …).
    #[error("GEM inputs do not fit: {0}")]
    Mismatch(String),
    /// Training diverged.
    #[error("fine-tune failed: {0}")]
    Nn(#[from] NnError),
    /// The oracle gave no answer.
    #[error(transparent)]
    Oracle(#[from] OracleError),
    /// [`GemLoop::resolve`](super::GemLoop::resolve) without a prepared query.
    #[error("no query is waiting for an answer")]
    NoPendingQuery,
}
