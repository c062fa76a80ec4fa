//! `gem bench`: the performance suite, measured on this machine and printed as a table or as
//! one JSON object. Each part is a module: the environment, the learner's inner loops (the
//! library's own fine-tune and scoring), M-AIRL, whole `gem run`s of this very binary, the
//! PyTorch comparison, and (only when asked for) a study's server under scripted participants.
//!
//! Every in-process figure is the median of several repetitions in the thread's CPU time (wall
//! time for the parallel one), because the machines this runs on are often shared: CPU time
//! counts only this work, and a median shrugs off the odd disturbed repetition. Whole runs are
//! wall time.

mod environment;
mod http;
mod learning;
mod mairl;
mod options;
mod report;
mod runs;
mod study;
mod timing;
mod torch;
mod workload;

use crate::files::print_json;
use anyhow::Result;
use serde_json::{json, Map, Value};
use std::time::Instant;

pub use options::Args;
use options::{Part, Repetitions};
use report::{print_table, progress, Report};

/// Runs `gem bench`.
pub fn run(args: Args) -> Result<()> {
    // Before any pool exists: rayon's global pool reads this when it is first used, and the
    // `gem run` subprocesses inherit it.
    std::env::set_var("RAYON_NUM_THREADS", args.threads.to_string());
    let started = Instant::now();
    let load_before = load_average();
    let reps = Repetitions::new(args.quick);
    let mut report = Report::default();

    let wanted = |part: Part| args.only.is_empty() || args.only.contains(&part);
    if wanted(Part::Environment) {
        progress("environment");
        environment::bench(&reps, &mut report)?;
    }
    if wanted(Part::Finetune) {
        progress("fine-tune (5000 updates each)");
        learning::bench_finetune(&reps, &mut report)?;
    }
    if wanted(Part::Scoring) {
        progress("scoring");
        learning::bench_scoring(&reps, args.threads, &mut report)?;
    }
    if wanted(Part::Mairl) {
        progress("M-AIRL");
        mairl::bench(&reps, args.quick, &mut report)?;
    }
    if wanted(Part::Runs) {
        progress("GEM runs (this binary as a subprocess)");
        runs::bench(args.quick, &mut report)?;
    }
    if wanted(Part::Scaling) {
        progress("scaling: generated tasks of 3 to 8 objects");
        runs::bench_scaling(args.quick, &mut report)?;
    }
    if wanted(Part::Torch) {
        progress("PyTorch comparison");
        torch::bench(&args, &mut report);
    }
    // Minutes of scripted think time with the machine's cores shared by a server: not part of
    // the default suite.
    if args.only.contains(&Part::Study) {
        progress("a study's server under load (scripted participants over HTTP)");
        study::bench(args.quick, &mut report)?;
    }

    let machine = json!({
        "cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "cpu": cpu_model(),
        "load_average_before": load_before,
        "load_average_after": load_average(),
    });
    if args.json {
        let mut object = Map::new();
        for figure in &report.figures {
            object.insert(figure.key.to_string(), json!(figure.value));
        }
        let targets: Map<String, Value> = report
            .figures
            .iter()
            .filter_map(|f| f.target.map(|t| (f.key.to_string(), json!(t))))
            .collect();
        let skipped: Map<String, Value> = report
            .skipped
            .iter()
            .map(|(key, why)| (key.to_string(), json!(why)))
            .collect();
        object.insert("targets".into(), Value::Object(targets));
        object.insert("skipped".into(), Value::Object(skipped));
        object.insert("threads".into(), json!(args.threads));
        object.insert("quick".into(), json!(args.quick));
        object.insert("machine".into(), machine);
        object.insert(
            "bench_wall_s".into(),
            json!(started.elapsed().as_secs_f64()),
        );
        print_json(&Value::Object(object));
    } else {
        print_table(&report);
        println!(
            "\n{} thread(s), {} core(s), load average {} before, {} after; {:.0} s in all",
            args.threads,
            machine["cores"],
            machine["load_average_before"],
            machine["load_average_after"],
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The 1-, 5- and 15-minute load averages (Linux), to record how busy the machine was.
fn load_average() -> Value {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|text| {
            let loads: Vec<f64> = text
                .split_whitespace()
                .take(3)
                .filter_map(|v| v.parse().ok())
                .collect();
            json!(loads)
        })
        .unwrap_or(Value::Null)
}

fn cpu_model() -> Value {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| json!(m.trim()))
        })
        .unwrap_or(Value::Null)
}
