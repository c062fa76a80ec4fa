//! Why no demonstration could be planned.

/// Why no demonstration could be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A move names an object that does not exist.
    #[error("demo move {index} names object {object}, the task has {objects}")]
    BadObject {
        /// Which move.
        index: usize,
        /// The object named.
        object: usize,
        /// Objects in the task.
        objects: usize,
    },
    /// The expert could not bring an object to its target.
    #[error(
        "could not move object {object} to ({:.2}, {:.2}): stuck at ({:.2}, {:.2}), {distance:.3} from the target{}",
        target[0],
        target[1],
        at[0],
        at[1],
        blocked_by.map(|o| format!(", against object {o}")).unwrap_or_default()
    )]
    Stuck {
        /// The object.
        object: usize,
        /// Its target.
        target: [f64; 2],
        /// Where its centre got stuck.
        at: [f64; 2],
        /// How far from the target that is.
        distance: f64,
        /// The object it was pressed against, if any.
        blocked_by: Option<usize>,
    },
    /// The demonstration would exceed `max_steps`.
    #[error("the demonstration exceeds {0} steps (a task may allow more with demo.max_steps)")]
    TooLong(usize),
    /// Two objects' targets overlap, so both cannot be there at once.
    #[error(
        "objects {a} and {b} cannot both reach their targets: ({:.2}, {:.2}) and ({:.2}, {:.2}) overlap",
        targets[0][0],
        targets[0][1],
        targets[1][0],
        targets[1][1]
    )]
    TargetsOverlap {
        /// One object.
        a: usize,
        /// The other.
        b: usize,
        /// Their targets.
        targets: [[f64; 2]; 2],
    },
    /// A state given to [`drive_to`](super::drive_to) has the wrong number of objects.
    #[error("the target state has {got} objects, the layout {expected}")]
    WrongCount {
        /// Objects in the layout.
        expected: usize,
        /// Poses in the target.
        got: usize,
    },
}
