//! `gem trace`: step the world with a list of actions and print every pose after every step.

use super::read_state;
use crate::error::bad_input;
use crate::files::print_json;
use crate::task_arg::TaskArg;
use anyhow::Result;
use serde_json::json;
use std::path::PathBuf;
use watchmove::physics::World;
use watchmove::state::state_json;
use watchmove::{Action, Move};

/// Step the world from the train layout (or a given state) and print every object's pose after
/// every step.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  gem trace task1 --object 0 --actions up,up,right,turnleft")]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// The acting object's index.
    #[arg(long)]
    object: usize,
    /// Comma-separated moves: up, down, left, right, upleft, upright, downleft, downright,
    /// turnleft, turnright, stop.
    #[arg(long, value_delimiter = ',', required = true)]
    actions: Vec<String>,
    /// Start from this state (JSON list of [x, y] or [x, y, angle]) instead of the train layout.
    #[arg(long, value_name = "STATE.json")]
    from: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `gem trace`.
pub fn run(args: Args) -> Result<()> {
    let task = args.task.load()?;
    let scenario = &task.scenario;
    if args.object >= scenario.objects.len() {
        return Err(bad_input(format!(
            "--object {} is out of range: task `{}` has objects 0 to {}",
            args.object,
            scenario.name,
            scenario.objects.len() - 1
        )));
    }
    let moves = args
        .actions
        .iter()
        .map(|name| {
            name.trim()
                .parse::<Move>()
                .map_err(|e| bad_input(e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let start = match &args.from {
        Some(path) => read_state(path, scenario)?,
        None => scenario.train.clone(),
    };
    let mut world = World::new(&scenario.objects, scenario.world);
    world.set_state(&start);
    let states: Vec<_> = moves
        .iter()
        .map(|&kind| world.step(Action::new(args.object, kind)))
        .collect();
    if args.json {
        let steps: Vec<_> = states.iter().map(state_json).collect();
        print_json(&json!({ "steps": steps }));
        return Ok(());
    }
    for (step, (kind, state)) in moves.iter().zip(&states).enumerate() {
        let poses: Vec<String> = state
            .poses
            .iter()
            .map(|p| format!("({:.4}, {:.4}, {:.4})", p.x, p.y, p.angle))
            .collect();
        println!("{:>3} {:<9} {}", step + 1, kind.name(), poses.join(" "));
    }
    Ok(())
}
