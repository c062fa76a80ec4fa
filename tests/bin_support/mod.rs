//! Running the `gem` binary from integration tests, shared by tests/cli.rs and
//! tests/experiment.rs.

use serde_json::Value;
use std::process::{Command, Output};

/// Runs `gem` with `args` and returns what it printed.
pub fn gem(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(args)
        .output()
        .expect("the gem binary runs")
}

/// The one JSON object a successful command printed on stdout.
pub fn json_of(output: &Output) -> Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is one JSON object")
}
