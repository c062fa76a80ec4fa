//! One module per `gem` subcommand.

pub mod bench;
pub mod demo;
pub mod experiment;
pub mod judge;
pub mod options;
pub mod plot;
pub mod replay;
pub mod run;
pub mod serve;
pub mod show;
pub mod study;
pub mod tasks;
pub mod trace;

use crate::error::bad_input;
use crate::files::read_text;
use anyhow::{Context, Result};
use std::path::Path;
use watchmove::demo::pose_from_slice;
use watchmove::task::Scenario;
use watchmove::State;

/// Reads a state file: a JSON list of per-object `[x, y]` or `[x, y, angle]`, checked against
/// the scenario's objects and for feasibility.
pub fn read_state(path: &Path, scenario: &Scenario) -> Result<State> {
    let text = read_text(path)?;
    let raw: Vec<Vec<f64>> = serde_json::from_str(&text).map_err(|e| {
        bad_input(format!(
            "{}: not a state (a JSON list of [x, y] or [x, y, angle] per object): {e}",
            path.display()
        ))
    })?;
    if raw.len() != scenario.objects.len() {
        return Err(bad_input(format!(
            "{}: {} poses given, task `{}` has {} objects",
            path.display(),
            raw.len(),
            scenario.name,
            scenario.objects.len()
        )));
    }
    let poses = raw
        .iter()
        .enumerate()
        .map(|(i, v)| {
            pose_from_slice(v).ok_or_else(|| {
                bad_input(format!(
                    "{}: object {i}: expected [x, y] or [x, y, angle] of finite numbers",
                    path.display()
                ))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let state = State::new(poses);
    watchmove::Feasibility::new(&scenario.objects, scenario.world)
        .check(&state)
        .with_context(|| format!("{}: infeasible state", path.display()))?;
    Ok(state)
}
