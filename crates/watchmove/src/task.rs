//! Tasks: the TOML task file of `task-format.md`, its validating loader, a writer, and the nine
//! built-in tasks of the paper.
//!
//! A [`Task`] splits into a public [`Scenario`] — everything a learner may see — and the private
//! [`Goal`], which only the simulated oracle and the scorer read. Nothing reachable from a
//! `Scenario` exposes the goal, so handing a learner `task.scenario` (or the first half of
//! [`Task::into_parts`]) keeps the information boundary.
//!
//! Loading never panics: every problem in a file becomes a [`TaskError`] whose message names the
//! file, the key and what is wrong, e.g.
//! `task5.toml: object[1].shape: unknown shape `hexagon` (expected one of: circle, …)`.
//! Problems that do not make the task unusable are returned as warnings beside it ([`Loaded`]).
//!
//! Rules beyond the letter of `task-format.md`, decided here:
//! - `name` is at most [`MAX_NAME_LEN`] characters (it names run directories);
//! - an object `size` lies between [`MIN_OBJECT_SIZE`] and [`MAX_OBJECT_SIZE`] (tiny shapes
//!   would be degenerate for collision checks, huge ones cannot fit in the room);
//! - a task has at least two objects and at least one goal relation; two goal relations that say
//!   the same thing (also `left_of(1, 0)` after `right_of(0, 1)`, or `close(1, 0)` after
//!   `close(0, 1)`) are an error;
//! - a recorded demonstration (`[demo] file`) is a valid trajectory when it has at least one
//!   step, every state has one finite pose per object (checked by
//!   [`Demonstration::from_json`]), its first state equals `train.init` within
//!   [`DEMO_START_TOLERANCE`] (position and angle), and every centre of every state stays inside
//!   the walls. Intermediate states are *not* required to be feasible: while one object pushes
//!   another the physics solver lets shapes touch and interpenetrate by a few millimetres, and a
//!   pushed object may leave the sampling bounds near a wall. Its final state must satisfy the
//!   goal (an error otherwise); a `task` name in the file that differs from the task's is a
//!   warning;
//! - the train layout satisfying the goal is a warning, like a test layout that does — except
//!   in a goal-only task (no `[demo]`, or `[demo] from = "goal"`), where it is an error, since
//!   there would be nothing to demonstrate;
//! - a goal-only task's goal must be reachable from `train.init`: a goal that no feasible state
//!   satisfies (contradictory relations on a pair, a distance the room cannot hold) is an error
//!   naming the relations, and so is one the search finds no state for
//!   ([`crate::reach::goal_state`]);
//! - `demo.max_steps` (the planned demonstration's longest length) is at least 1 and at most
//!   [`MAX_DEMO_STEPS`], and only goes with planned demonstrations;
//! - goals read look-alike objects (equal shape, colour and size) as interchangeable
//!   ([`Goal::with_look_alikes`]).
//!
//! [`Goal`]: crate::Goal
//! [`Goal::with_look_alikes`]: crate::Goal::with_look_alikes
//! [`Demonstration::from_json`]: crate::Demonstration::from_json

mod builtin;
mod definition;
mod error;
mod parse;
mod write;

pub use builtin::{
    builtin, builtin_demo_json, builtin_moves, builtin_names, builtin_source, load_builtin,
};

pub use definition::{
    DemoSource, Loaded, Scenario, Task, DEMO_START_TOLERANCE, FORMAT_VERSION, GOAL_MOVE_TOLERANCE,
    GOAL_TARGET_MARGIN, GOAL_TARGET_SEED, MAX_DEMO_STEPS, MAX_MOVE_TOLERANCE, MAX_NAME_LEN,
    MAX_OBJECT_SIZE, MIN_OBJECT_SIZE,
};
pub use error::TaskError;

use std::path::Path;

/// The planner's moves, which a task's `[demo]` lists; here too, since the task format
/// names them.
pub use crate::planner::{DemoMove, DEFAULT_MOVE_TOLERANCE};

impl Task {
    /// Parses a task file's text. `origin` names the text in messages (usually the file name);
    /// a recorded demonstration `file = "..."` is resolved against `base_dir`.
    pub fn parse_str(text: &str, origin: &str, base_dir: &Path) -> Result<Loaded, TaskError> {
        let read_demo =
            |file: &str| std::fs::read_to_string(base_dir.join(file)).map_err(|e| e.to_string());
        parse::parse(text, origin, &read_demo)
    }

    /// Reads and parses a task file; a recorded demonstration is resolved against the file's
    /// directory, and messages name the path as given.
    pub fn load(path: &Path) -> Result<Loaded, TaskError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TaskError::Io {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        let base_dir = path.parent().unwrap_or(Path::new("."));
        Task::parse_str(&text, &origin, base_dir)
    }

    /// The task as a task file (format 1); for a task the loader accepted, it parses back to an
    /// equal task. A recorded
    /// demonstration is written as `file = "<name>.demo.json"`: save it there with
    /// [`Demonstration::to_json`](crate::Demonstration::to_json).
    pub fn to_toml(&self) -> String {
        write::to_toml(self)
    }
}
