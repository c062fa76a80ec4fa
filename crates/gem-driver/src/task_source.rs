//! Which task a run is of: a built-in task by name, or a task file.

use crate::error::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use watchmove::task::{self, Loaded, Task};

/// A built-in task (`task5` or `5`) or a task file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TaskSource {
    /// A built-in task by name.
    Builtin(String),
    /// A task file (TOML, docs/task-format.md).
    File(PathBuf),
}

impl TaskSource {
    /// The source named by a built-in task name or a file path (the file wins when both are
    /// given, as `--task-file` does on the command line).
    pub fn of(task: Option<&str>, task_file: Option<&PathBuf>) -> Result<Self> {
        match (task, task_file) {
            (_, Some(path)) => Ok(TaskSource::File(path.clone())),
            (Some(name), None) => Ok(TaskSource::Builtin(name.to_string())),
            (None, None) => Err(bad_input("name a task, or give a task file")),
        }
    }

    /// Loads the task, with the loader's warnings (a train layout that already satisfies
    /// the goal, …) for the front end to show.
    pub fn load(&self) -> Result<Loaded> {
        Ok(match self {
            TaskSource::File(path) => Task::load(path)?,
            TaskSource::Builtin(name) => task::load_builtin(name)?,
        })
    }
}
