//! The TASK argument shared by every command: a built-in name (`task5` or `5`) or
//! `--task-file PATH`.

use anyhow::Result;
use gem_driver::TaskSource;
use std::path::PathBuf;
use watchmove::task::{Loaded, Task};

/// Which task a command works on.
#[derive(clap::Args, Debug, Clone)]
pub struct TaskArg {
    /// A built-in task: `task1` … `task9`, or `1` … `9`.
    #[arg(value_name = "TASK", required_unless_present = "task_file")]
    pub task: Option<String>,
    /// A task file (TOML, see docs/task-format.md) instead of a built-in task.
    #[arg(long, value_name = "PATH", conflicts_with = "task")]
    pub task_file: Option<PathBuf>,
}

impl TaskArg {
    /// A built-in task by name.
    pub fn named(name: &str) -> Self {
        TaskArg {
            task: Some(name.to_string()),
            task_file: None,
        }
    }

    /// A task file.
    pub fn file(path: PathBuf) -> Self {
        TaskArg {
            task: None,
            task_file: Some(path),
        }
    }

    /// The task this argument names.
    pub fn source(&self) -> Result<TaskSource> {
        TaskSource::of(self.task.as_deref(), self.task_file.as_ref())
    }

    /// Loads the task, printing its warnings on stderr.
    pub fn load(&self) -> Result<Task> {
        let Loaded { task, warnings } = self.source()?.load()?;
        for warning in warnings {
            eprintln!("warning: {warning}");
        }
        Ok(task)
    }
}
