//! Exit codes: 2 for bad input (a malformed file, an unknown name, an infeasible state, a goal
//! no state satisfies, a demonstration the expert cannot plan), 1 for everything else that
//! fails.

pub use gem_driver::bad_input;

/// The process exit code for an error.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if gem_driver::error::is_bad_input(err) {
        2
    } else {
        1
    }
}
