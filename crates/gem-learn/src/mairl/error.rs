//! Why M-AIRL could not run or finish: the error shared by the training loop and its parts.

use crate::nn::NnError;

/// Why M-AIRL could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum MairlError {
    /// A setting is out of range.
    #[error("invalid M-AIRL configuration: {0}")]
    InvalidConfig(String),
    /// The demonstration cannot be learned from (no step, no moving object, wrong object count,
    /// non-finite poses).
    #[error("unusable demonstration: {0}")]
    Demonstration(String),
    /// A network could not be built, or an optimiser refused a non-finite gradient.
    #[error(transparent)]
    Network(#[from] NnError),
    /// Training produced non-finite values.
    #[error("M-AIRL diverged: {0}")]
    Diverged(String),
}
