//! What a task is: the public scenario and the private goal, where its demonstration comes
//! from, what loading returns, and the limits of the task format.

use crate::demo::Demonstration;
use crate::feasibility::Feasibility;
use crate::goal::Goal;
use crate::planner::{plan_demo, DemoMove, PlanError, PlannerConfig, DEFAULT_MAX_STEPS};
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;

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
pub(super) fn failing_relations(goal: &Goal, state: &State) -> Option<String> {
    goal.failing(state)
}
