//! `gem show`: pictures of a task's train and test layouts.

use crate::files::{print_json, write_atomic};
use crate::task_arg::TaskArg;
use anyhow::Result;
use std::path::PathBuf;
use watchmove::render::{render_png, render_svg, EdgeMark, Scene};

/// Width of the pictures, in pixels.
const PICTURE_PX: u32 = 640;

/// Render the train and test layouts of a task to PNG and SVG.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  gem show task5 --goal --out pictures/")]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// Also draw the true goal's edges (reads the goal: for people, not learners).
    #[arg(long)]
    goal: bool,
    /// Directory for the pictures (made if missing; by default a folder of its own under the
    /// git-ignored `runs/`, so a run from a checkout never writes into the tree).
    #[arg(long, default_value = "runs/pictures")]
    out: PathBuf,
    /// Print one JSON object on stdout (the files written) instead of their paths.
    #[arg(long)]
    json: bool,
}

/// Runs `gem show`.
pub fn run(args: Args) -> Result<()> {
    let task = args.task.load()?;
    let s = &task.scenario;
    let edges: Vec<EdgeMark> = if args.goal {
        task.goal()
            .edges()
            .into_iter()
            .map(|(a, b)| EdgeMark::new(a, b, false, false))
            .collect()
    } else {
        Vec::new()
    };
    let layouts = std::iter::once(("train".to_string(), &s.train)).chain(
        s.tests
            .iter()
            .enumerate()
            .map(|(i, t)| (format!("test{i}"), t)),
    );
    let mut written = Vec::new();
    for (label, state) in layouts {
        let scene = Scene::new(&s.objects, &s.world, state)
            .with_edges(edges.clone())
            .with_caption(format!("{} {label}", s.name));
        for (ext, bytes) in [
            ("png", render_png(&scene, PICTURE_PX)?),
            ("svg", render_svg(&scene, PICTURE_PX)?.into_bytes()),
        ] {
            let path = args.out.join(format!("{}_{label}.{ext}", s.name));
            write_atomic(&path, &bytes)?;
            written.push(path.display().to_string());
        }
    }
    if args.json {
        print_json(&serde_json::json!({ "task": s.name, "files": written }));
    } else {
        for path in written {
            println!("{path}");
        }
    }
    Ok(())
}
