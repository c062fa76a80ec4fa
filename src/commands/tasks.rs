//! `gem tasks`: the built-in tasks.

use crate::files::print_json;
use anyhow::Result;
use serde_json::json;
use watchmove::task;

/// List the built-in tasks: name, objects, goal size and query budget.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  gem tasks\n  gem tasks --json")]
pub struct Args {
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `gem tasks`.
pub fn run(args: Args) -> Result<()> {
    let mut rows = Vec::new();
    for name in task::builtin_names() {
        let task = task::builtin(name)?;
        let s = &task.scenario;
        let objects: Vec<String> = s
            .objects
            .iter()
            .map(|o| format!("{}/{}", o.shape, o.color))
            .collect();
        rows.push((
            name.to_string(),
            objects,
            task.goal().relations().len(),
            s.budget,
            s.description.clone().unwrap_or_default(),
        ));
    }
    if args.json {
        let tasks: Vec<_> = rows
            .iter()
            .map(|(name, objects, goal, budget, description)| {
                json!({"name": name, "objects": objects, "goal_relations": goal,
                       "budget": budget, "description": description})
            })
            .collect();
        print_json(&json!({ "tasks": tasks }));
        return Ok(());
    }
    println!(
        "{:<7} {:<62} {:>4} {:>6}  description",
        "task", "objects", "goal", "budget"
    );
    for (name, objects, goal, budget, description) in rows {
        let budget = budget.map_or("-".to_string(), |b| b.to_string());
        println!(
            "{:<7} {:<62} {:>4} {:>6}  {}",
            name,
            objects.join(" "),
            goal,
            budget,
            description
        );
    }
    Ok(())
}
