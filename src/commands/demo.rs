//! `gem demo`: plan (or load) the expert demonstration, report it, and write its GIF and JSON.

use crate::error::bad_input;
use crate::files::{print_json, write_atomic};
use crate::task_arg::TaskArg;
use anyhow::{Context, Result};
use serde_json::json;
use std::path::PathBuf;
use watchmove::render::{render_gif, Animation};
use watchmove::state::state_json;
use watchmove::{task, DemoSource};

/// Width of the animation, in pixels.
const ANIMATION_PX: u32 = 480;

/// Plan or load a task's demonstration; print its length and whether its final state satisfies
/// the goal; write `<task>.demo.json` and `<task>.demo.gif`. A goal-only task's demonstration
/// is planned from its goal; one the expert cannot plan is an error naming the object, its
/// target and where it got stuck (exit 2).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  gem demo task5 --out demos/\n  gem demo 4 --json\n  gem demo --task-file mytask.toml --out demos/"
)]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// The planner's seed (it only breaks ties between equally good moves).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Plan from the moves even when a recorded demonstration exists (for a built-in task,
    /// the moves of its shipped task file).
    #[arg(long)]
    replan: bool,
    /// Directory for the demo's JSON and GIF (made if missing; by default a folder of its own
    /// under the git-ignored `runs/`, so a run from a checkout never writes into the tree).
    #[arg(long, default_value = "runs/demos")]
    out: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `gem demo`.
pub fn run(args: Args) -> Result<()> {
    let task = args.task.load()?;
    let s = &task.scenario;
    let mut scenario = s.clone();
    if args.replan && matches!(scenario.demo, DemoSource::Recorded(_)) {
        let builtin_moves = args
            .task
            .task_file
            .is_none()
            .then(|| task::builtin_moves(&s.name))
            .flatten();
        let moves = builtin_moves.ok_or_else(|| {
            bad_input(format!(
                "--replan: task `{}` has a recorded demonstration and no moves to plan from",
                s.name
            ))
        })?;
        scenario.demo = DemoSource::Moves(moves);
    }
    let demo = scenario
        .demonstration(args.seed)
        .with_context(|| format!("cannot plan the demonstration of `{}`", s.name))?;
    let satisfied = task.goal().holds(demo.last());
    if let Some(warning) = task.planned_demo_warning(&demo) {
        eprintln!("warning: {warning}");
    }
    let json_path = args.out.join(format!("{}.demo.json", s.name));
    write_atomic(&json_path, demo.to_json(&s.name).as_bytes())?;
    let mut animation = Animation::new(&s.objects, &s.world, &demo.states);
    animation.caption = Some(format!("{} demo", s.name));
    let gif_path = args.out.join(format!("{}.demo.gif", s.name));
    write_atomic(&gif_path, &render_gif(&animation, ANIMATION_PX)?)?;
    if args.json {
        print_json(&json!({
            "task": s.name,
            "length": demo.len(),
            "satisfied": satisfied,
            "final_state": state_json(demo.last()),
        }));
    } else {
        println!(
            "{}: {} steps, final state {} the goal",
            s.name,
            demo.len(),
            if satisfied {
                "satisfies"
            } else {
                "does not satisfy"
            }
        );
        println!("{}\n{}", json_path.display(), gif_path.display());
    }
    Ok(())
}
