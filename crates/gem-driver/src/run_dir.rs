//! The run directory: the one type that names a run's files, so that the driver, the front
//! ends and the Python package agree on them, and the lock that keeps a second process out.

use crate::error::bad_input;
use anyhow::{anyhow, Context, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::ops::Deref;
use std::path::{Path, PathBuf};

/// A run directory, `RUNS/<task>/<method>/[oracle-<spec>/ or human-<name>/]seed<S>/`, and the
/// files a run keeps in it. It reads as the path it is ([`Deref`] to [`Path`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir(PathBuf);

impl RunDir {
    /// The resolved configuration (`config.toml`): a run resumes only with the same.
    pub const CONFIG: &'static str = "config.toml";
    /// The run's own copy of its task (`task.toml`, a recorded demonstration beside it as
    /// `<task>.demo.json`): the run can be re-run from its directory alone, and resumed only
    /// on the same task.
    pub const TASK: &'static str = "task.toml";
    /// The learner's checkpoint, with the waiting query if any.
    pub const STATE: &'static str = "state.json";
    /// The learner's state before the last answer, while it may be taken back (`gem serve`).
    pub const UNDO_POINT: &'static str = "state.before.json";
    /// The answers the learner took (in `state.json`) whose log lines wait for their scoring,
    /// one JSON line each with what that scoring needs (`gem serve`, `gem study`).
    pub const UNRECORDED: &'static str = "unrecorded.jsonl";
    /// One line per answered query: the method's record and the evaluation after it.
    pub const QUERIES: &'static str = "queries.jsonl";
    /// The evaluation after every query, as a table.
    pub const METRICS: &'static str = "metrics.csv";
    /// The run's result, written when it ends.
    pub const SUMMARY: &'static str = "summary.json";
    /// The best achievable R_eval per test layout, computed once.
    pub const ORACLE_LINE: &'static str = "oracle.json";
    /// A person's answers (`gem serve`), in the order given.
    pub const ANSWERS: &'static str = "answers.jsonl";
    /// The test-time reward network of a method with one graph.
    pub const ACCEPTED: &'static str = "accepted.safetensors";
    /// The stderr of a run the experiment started.
    pub const LOG: &'static str = "run.log";
    /// The file the process working on the run locks ([`RunDir::lock`]).
    pub const LOCK: &'static str = "run.lock";
    /// The run's pictures.
    pub const PICTURES: &'static str = "pictures";

    /// The run directory at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RunDir(path.into())
    }

    /// The directory of a run under `runs_dir`: `<task>/<method>/[<who>/]seed<seed>`, where
    /// `who` sets a run answered by another than the exact oracle apart.
    pub fn of(runs_dir: &Path, task: &str, method: &str, who: Option<&str>, seed: u64) -> Self {
        let mut dir = runs_dir.join(task).join(method);
        if let Some(who) = who {
            dir.push(who);
        }
        dir.push(format!("seed{seed}"));
        RunDir(dir)
    }

    /// The directory's path.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// [`RunDir::CONFIG`].
    pub fn config(&self) -> PathBuf {
        self.0.join(Self::CONFIG)
    }

    /// [`RunDir::TASK`].
    pub fn task(&self) -> PathBuf {
        self.0.join(Self::TASK)
    }

    /// The copy of a recorded demonstration beside [`RunDir::TASK`], which names it.
    pub fn demo_copy(&self, task: &str) -> PathBuf {
        self.0.join(format!("{task}.demo.json"))
    }

    /// [`RunDir::STATE`].
    pub fn state(&self) -> PathBuf {
        self.0.join(Self::STATE)
    }

    /// [`RunDir::UNDO_POINT`].
    pub fn undo_point(&self) -> PathBuf {
        self.0.join(Self::UNDO_POINT)
    }

    /// [`RunDir::UNRECORDED`].
    pub fn unrecorded(&self) -> PathBuf {
        self.0.join(Self::UNRECORDED)
    }

    /// [`RunDir::QUERIES`].
    pub fn queries(&self) -> PathBuf {
        self.0.join(Self::QUERIES)
    }

    /// [`RunDir::METRICS`].
    pub fn metrics(&self) -> PathBuf {
        self.0.join(Self::METRICS)
    }

    /// [`RunDir::SUMMARY`].
    pub fn summary(&self) -> PathBuf {
        self.0.join(Self::SUMMARY)
    }

    /// [`RunDir::ORACLE_LINE`].
    pub fn oracle_line(&self) -> PathBuf {
        self.0.join(Self::ORACLE_LINE)
    }

    /// [`RunDir::ANSWERS`].
    pub fn answers(&self) -> PathBuf {
        self.0.join(Self::ANSWERS)
    }

    /// [`RunDir::LOG`].
    pub fn log(&self) -> PathBuf {
        self.0.join(Self::LOG)
    }

    /// The file name of ReQueST's test-time ensemble member `k`.
    pub fn request_member(k: usize) -> String {
        format!("request_member{k}.safetensors")
    }

    /// A test-time network, by the name [`crate::Learner::checkpoints`] gives it.
    pub fn network(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// The picture of query `number` (from 1) with its answer.
    pub fn query_picture(&self, number: usize) -> PathBuf {
        self.0
            .join(Self::PICTURES)
            .join(format!("query_{number:03}.png"))
    }

    /// The picture of the inferred graph.
    pub fn graph_picture(&self) -> PathBuf {
        self.0.join(Self::PICTURES).join("graph.png")
    }

    /// The picture of the final goal chosen in test layout `layout`.
    pub fn test_goal_picture(&self, layout: usize) -> PathBuf {
        self.0
            .join(Self::PICTURES)
            .join(format!("test{layout}_goal.png"))
    }

    /// The animation of that goal carried out by the expert.
    pub fn test_executed_picture(&self, layout: usize) -> PathBuf {
        self.0
            .join(Self::PICTURES)
            .join(format!("test{layout}_executed.gif"))
    }

    /// Takes the directory for this process (creating it): refused, as bad input, while
    /// another process — or another [`crate::Driver`] in this one — holds it. The operating
    /// system releases the lock when the returned guard is dropped or the process ends,
    /// however it ends, so a killed run leaves no stale lock. On a file system that cannot
    /// lock, a warning says so and the run goes on unguarded.
    pub fn lock(&self) -> Result<RunLock> {
        std::fs::create_dir_all(&self.0)
            .with_context(|| format!("cannot create directory {}", self.0.display()))?;
        let path = self.0.join(Self::LOCK);
        match FileLock::try_take(&path)? {
            Taken::Held(file) => Ok(RunLock { _file: Some(file) }),
            Taken::Unsupported(e) => {
                eprintln!(
                    "warning: cannot lock {} ({e}): a second process on this run directory \
                     would not be noticed",
                    path.display()
                );
                Ok(RunLock { _file: None })
            }
            Taken::Busy(holder) => Err(bad_input(format!(
                "{} is in use by another run{holder} (a `gem run`, `gem serve` or Python \
                 learner on it has not ended): wait for it to end, or use another run directory",
                self.0.display()
            ))),
        }
    }
}

impl Deref for RunDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for RunDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

/// A run directory taken by this process ([`RunDir::lock`]); dropping it lets another in.
#[derive(Debug)]
pub struct RunLock {
    _file: Option<File>,
}

/// What trying a lock file gave.
pub(crate) enum Taken {
    /// The lock, held while the file is open.
    Held(File),
    /// Another holds it: `" (process <pid>)"` when it wrote its process id, else empty.
    Busy(String),
    /// The file system cannot lock.
    Unsupported(std::io::Error),
}

/// An exclusive lock on a file, which holds the process id of its holder.
pub(crate) struct FileLock;

impl FileLock {
    /// Tries to take the lock of `path` (creating the file) without waiting.
    pub(crate) fn try_take(path: &Path) -> Result<Taken> {
        let mut file = open_lock_file(path)?;
        match file.try_lock() {
            Ok(()) => {
                write_holder(&mut file, path)?;
                Ok(Taken::Held(file))
            }
            Err(TryLockError::WouldBlock) => {
                let mut pid = String::new();
                let _ = file.read_to_string(&mut pid);
                let pid = pid.trim();
                Ok(Taken::Busy(if pid.is_empty() {
                    String::new()
                } else {
                    format!(" (process {pid})")
                }))
            }
            Err(TryLockError::Error(e)) => Ok(Taken::Unsupported(e)),
        }
    }

    /// Takes the lock of `path` (creating the file), waiting for its holder to let go.
    pub(crate) fn take(path: &Path) -> Result<Taken> {
        let mut file = open_lock_file(path)?;
        match file.lock() {
            Ok(()) => {
                write_holder(&mut file, path)?;
                Ok(Taken::Held(file))
            }
            Err(e) => Ok(Taken::Unsupported(e)),
        }
    }
}

fn open_lock_file(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))
}

/// Writes this process's id into the lock file it holds, for the message of the next one.
fn write_holder(file: &mut File, path: &Path) -> Result<()> {
    let mut write = || -> std::io::Result<()> {
        file.set_len(0)?;
        file.rewind()?;
        write!(file, "{}", std::process::id())
    };
    write().map_err(|e| anyhow!(e).context(format!("cannot write {}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_locked_directory_is_refused_until_its_lock_is_dropped() {
        let root = tempfile::tempdir().expect("temp dir");
        let dir = RunDir::of(root.path(), "task9", "gem", None, 0);
        assert!(dir.ends_with("task9/gem/seed0"));
        let held = dir.lock().expect("the first lock");
        let err = dir.lock().expect_err("the second is refused");
        let message = format!("{err:#}");
        assert!(crate::error::is_bad_input(&err), "{message}");
        assert!(message.contains("is in use by another run"), "{message}");
        assert!(
            message.contains(&format!("process {}", std::process::id())),
            "{message}"
        );
        drop(held);
        dir.lock().expect("free again");
    }
}
