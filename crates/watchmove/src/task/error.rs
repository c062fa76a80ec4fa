//! Why a task could not be loaded.

/// Why a task could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// The text is not TOML.
    #[error("{origin}: line {line}, column {column}: invalid TOML: {message}")]
    Syntax {
        /// The file (or built-in) the text came from.
        origin: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column (in characters) of the error.
        column: usize,
        /// The TOML parser's explanation.
        message: String,
    },
    /// Valid TOML that breaks a rule of the task format.
    #[error("{origin}: {key}: {message}")]
    Invalid {
        /// The file (or built-in) the text came from.
        origin: String,
        /// The offending key as a path, e.g. `object[1].shape` or `test[0].init`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The task file could not be read.
    #[error("{origin}: cannot read the task file: {message}")]
    Io {
        /// The path given.
        origin: String,
        /// The operating system's explanation.
        message: String,
    },
    /// A built-in task name that does not exist.
    #[error("unknown task `{name}` (expected one of: {expected}, or a task number 1 to {count})")]
    UnknownTask {
        /// The name given.
        name: String,
        /// The valid names, comma-separated.
        expected: String,
        /// How many built-in tasks there are.
        count: usize,
    },
}

impl TaskError {
    /// The offending key of an [`TaskError::Invalid`] error.
    pub fn key(&self) -> Option<&str> {
        match self {
            TaskError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}
