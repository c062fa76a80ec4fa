//! `gem`: learn what a person wants from one demonstration and a few yes/no answers.
//!
//! A thin binary: it parses the command line and dispatches to a command; the commands wire
//! the environment (`watchmove`), the learning code (`gem-learn`) and the run driver
//! (`gem-driver`, shared with the Python package) to the terminal and the web app.

mod commands;
mod error;
mod experiment;
mod files;
mod serve;
mod study;
mod task_arg;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// GEM and the Watch&Move benchmark.
#[derive(Parser)]
#[command(name = "gem", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Tasks(commands::tasks::Args),
    Show(commands::show::Args),
    Demo(commands::demo::Args),
    Judge(commands::judge::Args),
    Run(commands::run::Args),
    Experiment(commands::experiment::Args),
    Plot(commands::plot::Args),
    Trace(commands::trace::Args),
    Bench(commands::bench::Args),
    Serve(commands::serve::Args),
    Replay(commands::replay::Args),
    #[command(subcommand)]
    Study(commands::study::Command),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Tasks(args) => commands::tasks::run(args),
        Command::Show(args) => commands::show::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Judge(args) => commands::judge::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Experiment(args) => commands::experiment::run(args),
        Command::Plot(args) => commands::plot::run(args),
        Command::Trace(args) => commands::trace::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Serve(args) => commands::serve::run(args),
        Command::Replay(args) => commands::replay::run(args),
        Command::Study(command) => commands::study::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(error::exit_code(&err))
        }
    }
}
