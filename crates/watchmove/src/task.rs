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

mod builtin;
mod parse;
mod write;

pub use builtin::{
    builtin, builtin_demo_json, builtin_moves, builtin_names, builtin_source, load_builtin,
};

use crate::demo::Demonstration;
use crate::feasibility::Feasibility;
use crate::goal::Goal;
use crate::planner::{plan_demo, PlanError, PlannerConfig, DEFAULT_MAX_STEPS};
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;
use std::path::Path;

/// The planner's moves, which a task's `[demo]` lists; here too, since the task format
/// names them.
pub use crate::planner::{DemoMove, DEFAULT_MOVE_TOLERANCE};

/// The only task-file format this program reads and writes.
pub const FORMAT_VERSION: i64 = 1;
/// Largest accepted `within` of a demo move.
pub const MAX_MOVE_TOLERANCE: f64 = 2.0;
/// Largest accepted `demo.max_steps`.
pub const MAX_DEMO_STEPS: usize = 10_000;
/// Longest accepted task name.
pub const MAX_NAME_LEN: usize = 64;
/// Smallest accepted object size R (metres).
pub const MIN_OBJECT_SIZE: f64 = 0.1;
/// Largest accepted object size R (metres).
pub const MAX_OBJECT_SIZE: f64 = 4.0;
/// How far (metres, and radians for angles) a recorded demonstration's first state may be from
/// `train.init`: enough for coordinates rounded to a millimetre, far less than any real move.
pub const DEMO_START_TOLERANCE: f64 = 1e-3;

/// A task: the public scenario and the private goal.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// What a learner may see.
    pub scenario: Scenario,
    goal: Goal,
}

/// Everything about a task except its goal: what a learner may see.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The task's name (`[a-z0-9_-]+`).
    pub name: String,
    /// A one-line human description, if the file gives one.
    pub description: Option<String>,
    /// The objects, in index order.
    pub objects: Vec<ObjectSpec>,
    /// The room.
    pub world: WorldConfig,
    /// Where the demonstration starts.
    pub train: State,
    /// The test layouts (at least one).
    pub tests: Vec<State>,
    /// How the expert demonstration is obtained.
    pub demo: DemoSource,
    /// The planned demonstration's longest length (`demo.max_steps`); `None` for the
    /// planner's default, [`crate::planner::DEFAULT_MAX_STEPS`].
    pub demo_max_steps: Option<usize>,
    /// The task's default query budget, if it sets one.
    pub budget: Option<usize>,
}

/// Where a task's expert demonstration comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum DemoSource {
    /// Moves for the built-in planner, in order. The planned demonstration's goal check happens
    /// after planning: see [`Task::planned_demo_warning`].
    Moves(Vec<DemoMove>),
    /// A recorded trajectory, already checked against the task (including the goal).
    Recorded(Demonstration),
    /// Planned from the goal (a task file without `[demo]`, or `from = "goal"`): the loader
    /// found the least-displacement feasible state deep enough inside the goal
    /// ([`crate::reach::goal_state`] with margin [`GOAL_TARGET_MARGIN`]) and keeps only the
    /// expert's moves there, one per object that takes part in the goal, each to within
    /// [`GOAL_MOVE_TOLERANCE`] — no more than the demonstration itself shows. Any plan that
    /// carries them out ends in a state that satisfies the goal.
    FromGoal(Vec<DemoMove>),
}

/// How close the expert brings each object to its target in a demonstration planned from the
/// goal (m).
pub const GOAL_MOVE_TOLERANCE: f64 = 0.15;

/// How deep inside the goal (see [`Goal::margin`]) the target of a demonstration planned from
/// the goal lies: more than twice [`GOAL_MOVE_TOLERANCE`], so that objects anywhere within
/// their tolerance of the target still satisfy the goal.
pub const GOAL_TARGET_MARGIN: f64 = 2.0 * GOAL_MOVE_TOLERANCE + 0.02;

/// The seed of the loader's search for a goal-only task's target, so that loading is
/// deterministic.
pub const GOAL_TARGET_SEED: u64 = 0;

/// A successfully loaded task and the warnings about it (each names the file and the key).
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    /// The task.
    pub task: Task,
    /// Problems that do not prevent using the task, e.g. a test layout that already satisfies
    /// the goal.
    pub warnings: Vec<String>,
}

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

impl Task {
    /// A task from its parts, for code that builds tasks without a file. Unlike the loader it
    /// checks nothing.
    pub fn new(scenario: Scenario, goal: Goal) -> Self {
        Task { scenario, goal }
    }

    /// The task's name.
    pub fn name(&self) -> &str {
        &self.scenario.name
    }

    /// The true goal. Only the simulated oracle and the scorer may read it.
    pub fn goal(&self) -> &Goal {
        &self.goal
    }

    /// The scenario for the learner and the goal for the oracle, separated.
    pub fn into_parts(self) -> (Scenario, Goal) {
        (self.scenario, self.goal)
    }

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

    /// The warning to show when the planner's demonstration for this task ends in a state that
    /// does not satisfy the goal (so the user can fix the moves); `None` when it does.
    pub fn planned_demo_warning(&self, demo: &Demonstration) -> Option<String> {
        let last = demo.states.last()?;
        if last.len() != self.scenario.objects.len() {
            return Some(format!(
                "{}: the planned demonstration has {} objects, the task has {}",
                self.scenario.name,
                last.len(),
                self.scenario.objects.len()
            ));
        }
        let failing = failing_relations(&self.goal, last)?;
        let (key, advice) = match self.scenario.demo {
            DemoSource::FromGoal(_) => ("demo", "this is a bug in the goal-only expert"),
            _ => ("demo.moves", "adjust the moves"),
        };
        Some(format!(
            "{}: {key}: the planned demonstration does not reach the goal ({failing} fails \
             in its final state); {advice}",
            self.scenario.name
        ))
    }

    /// The task as a task file (format 1); for a task the loader accepted, it parses back to an
    /// equal task. A recorded
    /// demonstration is written as `file = "<name>.demo.json"`: save it there with
    /// [`Demonstration::to_json`].
    pub fn to_toml(&self) -> String {
        write::to_toml(self)
    }
}

impl Scenario {
    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// The feasibility checker for this scenario's objects and room.
    pub fn feasibility(&self) -> Feasibility {
        Feasibility::new(&self.objects, self.world)
    }

    /// The expert demonstration: the recorded one, or else planned from the moves (given, or
    /// derived from the goal by the loader) with `seed`, within the task's `demo.max_steps`.
    pub fn demonstration(&self, seed: u64) -> Result<Demonstration, PlanError> {
        let moves = match &self.demo {
            DemoSource::Recorded(demo) => return Ok(demo.clone()),
            DemoSource::Moves(moves) | DemoSource::FromGoal(moves) => moves,
        };
        let config = PlannerConfig {
            max_steps: self.demo_max_steps.unwrap_or(DEFAULT_MAX_STEPS),
            ..PlannerConfig::default()
        };
        plan_demo(&self.objects, self.world, &self.train, moves, seed, &config)
    }
}

/// The goal's relations that do not hold in `state` (under its best relabelling among
/// look-alikes), comma-separated; `None` when the goal holds.
fn failing_relations(goal: &Goal, state: &State) -> Option<String> {
    goal.failing(state)
}
