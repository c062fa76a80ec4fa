//! `gem judge`: the simulated oracle's verdict on a state, relation by relation.

use super::read_state;
use crate::files::print_json;
use crate::task_arg::TaskArg;
use anyhow::Result;
use std::path::PathBuf;

/// Judge a state with the task's true goal (the simulated oracle), relation by relation.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  echo '[[9,16],[8,4],[9.6,4]]' > s.json && gem judge task5 s.json")]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// The state: a JSON list of per-object [x, y] or [x, y, angle].
    #[arg(value_name = "STATE.json")]
    state: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `gem judge`.
pub fn run(args: Args) -> Result<()> {
    let task = args.task.load()?;
    let state = read_state(&args.state, &task.scenario)?;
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
        if verdict.satisfied { "satisfied" } else { "not satisfied" },
        if verdict.lenient_satisfied { "satisfied" } else { "not satisfied" }
    );
    Ok(())
}
