//! What the planner is asked to do (the demo moves, their default tolerance) and how it plans
//! (its settings, the default longest demonstration).

/// A demonstration's default longest length (steps): generous for moves across the room round
/// other objects (a step moves an object 0.29–0.57 m).
pub const DEFAULT_MAX_STEPS: usize = 300;

/// The planner's default tolerance for a demo move: the original expert's 0.566.
pub const DEFAULT_MOVE_TOLERANCE: f64 = 0.566;

/// One expert move for the planner: bring `object`'s centre within `within` of `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoMove {
    /// The object to move.
    pub object: usize,
    /// Target centre (x, y), inside the sampling bounds.
    pub to: [f64; 2],
    /// The move is done once the centre is closer than this to `to` (task-file key `within`,
    /// default [`DEFAULT_MOVE_TOLERANCE`]).
    pub within: f64,
}

/// How the expert plans.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// A step must bring the object at least this much closer to count as progress.
    pub min_progress: f64,
    /// Upper bound on the demonstration's length (a task's `demo.max_steps`).
    pub max_steps: usize,
    /// How many times the greedy expert may revisit the whole move list to put pushed objects
    /// back.
    pub max_rounds: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            min_progress: 1e-3,
            max_steps: DEFAULT_MAX_STEPS,
            max_rounds: 3,
        }
    }
}
