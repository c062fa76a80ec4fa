//! `gem plot`: the table and the figure again from an experiment's `results.csv`.

use crate::error::bad_input;
use crate::experiment::{results, write_summaries};
use crate::files::{print_json, read_text};
use anyhow::Result;
use serde_json::json;
use std::path::PathBuf;

/// Redraw the figure and the table of an experiment from its results.csv.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example:\n  gem plot runs   # reads runs/results.csv, writes runs/results.md, \
                        runs/figure.png and runs/figure.svg"
)]
pub struct Args {
    /// The directory holding `results.csv` (an experiment's runs directory).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Print one JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `gem plot`.
pub fn run(args: Args) -> Result<()> {
    let path = args.dir.join("results.csv");
    if !path.exists() {
        return Err(bad_input(format!(
            "{} not found: run `gem experiment` (or `gem experiment --collect {}`) first",
            path.display(),
            args.dir.display()
        )));
    }
    let rows = results::from_csv(&read_text(&path)?, &path.display().to_string())?;
    let (table, png, svg) = write_summaries(&args.dir, &rows)?;
    if args.json {
        print_json(&json!({ "rows": rows.len(), "table": table, "figure": [png, svg] }));
    } else {
        println!("{}", results::markdown_table(&rows));
        println!(
            "wrote {}, {} and {}",
            table.display(),
            png.display(),
            svg.display()
        );
    }
    Ok(())
}
