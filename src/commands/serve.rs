//! `gem serve`: the human-oracle web app (see `crate::serve` and docs/serve.md).

use crate::driver::{resolve, RunSpec};
use crate::error::bad_input;
use crate::serve;
use crate::task_arg::TaskArg;
use anyhow::Result;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

/// Be the oracle yourself: a local web page shows the demonstration, then each query state,
/// and takes your accept / reject / skip.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  gem serve task9 --annotator alice\n  \
                  gem serve task9 --method request --seed 1 --port 8081\n\n\
                  Stop with Ctrl-C; the same command resumes where the person left off.")]
pub struct Args {
    #[command(flatten)]
    task: TaskArg,
    /// The method: gem, gem-paper, gem-no-prev, gem-full-graph, gem-no-mappings, random-query,
    /// request.
    #[arg(long, default_value = "gem")]
    method: String,
    /// The run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of queries (default: the task's budget).
    #[arg(long)]
    queries: Option<usize>,
    /// Port to listen on (0: any free port; the URL printed says which).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on. The default serves this machine only; another address lets
    /// anyone who reaches it answer.
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    bind: IpAddr,
    /// Root of the run directories.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Who answers: recorded with every answer and part of the run directory's name.
    #[arg(long, default_value = "anonymous")]
    annotator: String,
    /// Generator steps of phase 1 (default 500 000; smaller for quick looks).
    #[arg(long)]
    mairl_steps: Option<usize>,
    /// Adam updates per proposal fine-tune (default 1000, gem-paper 5000), or of ReQueST's
    /// pre-training (default 1000); smaller for quick looks.
    #[arg(long)]
    finetune_steps: Option<usize>,
}

/// Runs `gem serve`.
pub fn run(args: Args) -> Result<()> {
    let spec = RunSpec {
        task: args.task.task,
        task_file: args.task.task_file,
        method: args.method.parse().map_err(bad_input)?,
        seed: args.seed,
        queries: args.queries,
        runs_dir: args.runs_dir,
        mairl_steps: args.mairl_steps,
        finetune_steps: args.finetune_steps,
        edge_input: None,
    };
    serve::run(serve::Options {
        run: resolve(&spec)?.for_annotator(&args.annotator)?,
        addr: SocketAddr::new(args.bind, args.port),
    })
}
