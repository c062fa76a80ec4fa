//! Exit codes: 2 for bad input (a malformed file, an unknown name, an infeasible state, a goal
//! no state satisfies, a demonstration the expert cannot plan), 1 for everything else that
//! fails.

use std::fmt;

/// Marks an error as the user's input being wrong (exit code 2).
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// A bad-input error with this message.
pub fn bad_input(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(message.into()))
}

/// The process exit code for an error.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    let is_bad_input = err.chain().any(|cause| {
        cause.is::<BadInput>()
            || cause.is::<watchmove::task::TaskError>()
            || cause.is::<watchmove::demo::DemoError>()
            || cause.is::<watchmove::Infeasible>()
            || cause.is::<watchmove::planner::PlanError>()
            || cause.is::<watchmove::reach::ReachError>()
    });
    if is_bad_input {
        2
    } else {
        1
    }
}
