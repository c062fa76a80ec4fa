//! `gem serve`: the human-oracle web app (see `crate::serve` and docs/serve.md).

use super::options::{EvaluationOptions, RunOptions, TuningOptions};
use crate::serve;
use crate::serve::hosts::AllowedHost;
use crate::task_arg::TaskArg;
use anyhow::Result;
use gem_driver::resolve;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};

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
    /// Port to listen on (0: any free port; the URL printed says which).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on. The default serves this machine only; another address (or
    /// 0.0.0.0, all of them) lets anyone who reaches it answer, by IP address.
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    bind: IpAddr,
    /// Another host name (or address) the page may be opened under, without the port; repeat
    /// for more. Requests naming any other host than localhost, a loopback address, the
    /// address they reached or these are refused (421).
    #[arg(long = "allow-host", value_name = "NAME", value_parser = AllowedHost::parse)]
    allow_host: Vec<AllowedHost>,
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
        addr: SocketAddr::new(args.bind, args.port),
        allowed_hosts: args.allow_host,
    })
}
