//! Bad input as an error value: a malformed file, an unknown name, an infeasible state. Front
//! ends map it to their own form (the CLI's exit code 2, a Python `ValueError`).

use std::fmt;

/// Marks an error as the user's input being wrong.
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

/// Whether `err` is, anywhere in its chain, the user's input being wrong: a [`BadInput`], a
/// task file or demonstration that does not load, an infeasible state, a goal no state
/// satisfies, a demonstration the expert cannot plan.
pub fn is_bad_input(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause.is::<BadInput>()
            || cause.is::<watchmove::task::TaskError>()
            || cause.is::<watchmove::demo::DemoError>()
            || cause.is::<watchmove::Infeasible>()
            || cause.is::<watchmove::planner::PlanError>()
            || cause.is::<watchmove::reach::ReachError>()
    })
}
