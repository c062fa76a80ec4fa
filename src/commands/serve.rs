//! `gem serve`: the human-oracle web app (see `crate::serve` and docs/serve.md).

use super::options::{EvaluationOptions, ListenOptions, RunOptions, TuningOptions};
use crate::serve;
use crate::task_arg::TaskArg;
use anyhow::Result;
use gem_driver::resolve;

/// Be the oracle yourself: a local web page shows the demonstration, then each query state,
/// and takes your accept / reject / skip.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  gem serve task9 --annotator alice\n  \
                  gem serve task9 --method request --seed 1 --port 8081\n\n\
                  Stop with Ctrl-C; the same command resumes where the person left off.")]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    #[command(flatten)]
    run: RunOptions,
    #[command(flatten)]
    listen: ListenOptions,
    /// Who answers: recorded with every answer and part of the run directory's name.
    #[arg(long, default_value = "anonymous")]
    annotator: String,
    #[command(flatten)]
    tuning: TuningOptions,
    #[command(flatten)]
    evaluation: EvaluationOptions,
}

/// Runs `gem serve`.
pub fn run(args: Args) -> Result<()> {
    let spec = args.run.spec(
        args.task.task,
        args.task.task_file,
        args.tuning.tuning(),
        Default::default(),
        args.evaluation,
    )?;
    serve::run(serve::Options {
        run: resolve(&spec)?.for_annotator(&args.annotator)?,
        addr: args.listen.addr(),
        allowed_hosts: args.listen.allow_host,
        public_url: args.listen.public_url,
    })
}
