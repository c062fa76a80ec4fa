//! `gem judge`: the simulated oracle's verdict on a state, relation by relation.

use super::read_state;
use crate::error::bad_input;
use crate::files::print_json;
use crate::task_arg::TaskArg;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Judge a state with the task's true goal (the simulated oracle), relation by relation.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  echo '[[9,16],[8,4],[9.6,4]]' > s.json && gem judge task5 s.json"
)]
pub struct Args {
    /// The task (`task1` … `task9` or `1` … `9`; omitted with --task-file), then the state: a
    /// JSON file with a list of per-object [x, y] or [x, y, angle].
    #[arg(value_name = "TASK STATE.json", required = true, num_args = 1..=2)]
    positional: Vec<String>,
    /// A task file (TOML) instead of a built-in task.
    #[arg(long, value_name = "PATH")]
    task_file: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `gem judge`.
pub fn run(args: Args) -> Result<()> {
    let (task_arg, state_path) = match (args.positional.as_slice(), args.task_file) {
        ([state], Some(file)) => (TaskArg::file(file), state),
        ([task, state], None) => (TaskArg::named(task), state),
        (_, Some(_)) => return Err(bad_input("with --task-file, give only STATE.json")),
        (_, None) => return Err(bad_input("give TASK and STATE.json")),
    };
    let task = task_arg.load()?;
    let state = read_state(Path::new(state_path), &task.scenario)?;
    let verdict = task.goal().verdict(&state);
    if args.json {
        print_json(&serde_json::to_value(&verdict)?);
        return Ok(());
    }
    for r in &verdict.relations {
        let value = r.value.map_or(String::new(), |v| format!(", {v}"));
        let mark = if r.holds { "holds" } else { "fails" };
        println!("{}({}, {}{}): {}", r.relation, r.a, r.b, value, mark);
    }
    println!(
        "goal: {} (lenient: {})",
        if verdict.satisfied {
            "satisfied"
        } else {
            "not satisfied"
        },
        if verdict.lenient_satisfied {
            "satisfied"
        } else {
            "not satisfied"
        }
    );
    Ok(())
}
