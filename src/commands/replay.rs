//! `gem replay`: a recorded run re-run offline from its directory alone — a person's session
//! (its `answers.jsonl`) or a simulated run (its `queries.jsonl`) — checking that every query
//! and the final goal come out as recorded, bit for bit; `--then SPEC` continues past the last
//! recorded answer with a simulated oracle.

use crate::error::bad_input;
use crate::files::{print_json, read_text};
use crate::serve::answers::AnswerLog;
use anyhow::{bail, Context, Result};
use gem_driver::{state_json, Driver, ResolvedRun, RunDir, Start};
use gem_learn::oracle::{Answer, OracleSpec, SimulatedOracle};
use gem_learn::seed::Seeds;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Re-run a recorded run (a `gem serve` session or a `gem run`) from its directory and check
/// that it reproduces every query and the final goal.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    gem replay runs/task9/gem/human-alice/seed0\n  \
    gem replay runs/task9/gem/human-alice/seed0 --then exact --queries 60   # 30 more answers\n\n\
    A replay that diverges from the recording (another binary, an edited log) stops at the first\n\
    answer that differs, says which, and exits with 1.")]
pub struct Args {
    /// The recorded run's directory (it holds config.toml, task.toml and answers.jsonl or
    /// queries.jsonl).
    dir: PathBuf,
    /// Where the replay's run directory goes (default: DIR/replay; it must not hold a run).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// After the recorded answers, continue with this simulated oracle (the forms of
    /// `gem run --oracle`) up to the budget.
    #[arg(long, value_name = "SPEC", value_parser = super::options::parse_oracle)]
    then: Option<OracleSpec>,
    /// The replay's budget of queries (default: the recording's); more than the recorded
    /// answers needs `--then`.
    #[arg(long)]
    queries: Option<usize>,
    /// Print one JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// One recorded answer and the query it answered.
struct Recorded {
    /// The query's state as the log holds it (`[[x, y, angle], …]`).
    state: Value,
    answer: Answer,
}

/// Runs `gem replay`.
pub fn run(args: Args) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.dir.join("replay"));
    let recorded = recorded_answers(&args.dir)?;
    let mut run = ResolvedRun::recorded(&args.dir, &out)?;
    if let Some(queries) = args.queries {
        if queries < recorded.len() {
            return Err(bad_input(format!(
                "--queries {queries}: the recording holds {} answers",
                recorded.len()
            )));
        }
        run = run.with_budget(queries)?;
    }
    if run.config.queries > recorded.len() && args.then.is_none() {
        return Err(bad_input(format!(
            "the recording holds {} answers of a budget of {}: pass --then SPEC to continue \
             with a simulated oracle, or --queries {}",
            recorded.len(),
            run.config.queries,
            recorded.len()
        )));
    }
    let continues = args.then.is_some() && run.config.queries > recorded.len();
    let mut driver = Driver::open(run, Start::Fresh, args.json)?;
    for (k, answer) in recorded.iter().enumerate() {
        let Some(query) = driver.prepare()? else {
            bail!("this method asks no query, but the recording answers some");
        };
        let state = state_json(&query.state);
        if query.iteration != k || !same_state(&state, &answer.state) {
            bail!(
                "the replay diverges at answer {}: the learner asks {state} where the \
                 recording answered {} (another binary, or an edited log)",
                k + 1,
                answer.state
            );
        }
        driver.resolve(answer.answer)?;
    }
    if let Some(spec) = args.then {
        let seeds = Seeds::new(driver.run.config.seed);
        let mut oracle = SimulatedOracle::with_spec(driver.run.goal.clone(), spec, seeds);
        while !driver.done() {
            driver.step(&mut oracle)?;
        }
    }
    let finished = driver.finish()?;
    let summary = &finished.summary;
    let final_goal = if continues {
        FinalGoal::Continued
    } else {
        check_final_goal(&args.dir, &summary.goal_states)?
    };
    if args.json {
        let mut value = serde_json::to_value(summary)?;
        value["replay"] = json!({
            "answers": recorded.len(),
            "queries_checked": true,
            "final_goal_checked": final_goal == FinalGoal::Checked,
        });
        print_json(&value);
        return Ok(());
    }
    println!(
        "replayed {} recorded answers of {}{}: every query as recorded{}",
        recorded.len(),
        args.dir.display(),
        if continues {
            format!(
                ", then {} more with the oracle {}",
                summary.queries - recorded.len(),
                args.then.unwrap_or_default()
            )
        } else {
            String::new()
        },
        match final_goal {
            FinalGoal::Checked => ", and the final goal",
            FinalGoal::NoSummary => {
                "; the final goal is not checked: the recording has no summary.json (it did \
                 not finish)"
            }
            FinalGoal::Continued => "",
        }
    );
    println!(
        "graph {}, R_eval {:+.3} (oracle {:+.3}), success {}",
        summary.graph_text.as_deref().unwrap_or("none"),
        summary.r_eval,
        summary.oracle_r_eval,
        summary.success
    );
    println!("run directory: {}", driver.run.dir.display());
    Ok(())
}

/// The answers in effect of the recording: a person's `answers.jsonl` (undone answers left
/// out), else a simulated run's `queries.jsonl`.
fn recorded_answers(dir: &Path) -> Result<Vec<Recorded>> {
    let dir = RunDir::new(dir);
    let answers = dir.answers();
    if answers.exists() {
        let log = AnswerLog::open(&answers)?;
        return Ok(log
            .records()
            .iter()
            .map(|r| Recorded {
                state: r.state.clone(),
                answer: r.answer,
            })
            .collect());
    }
    let queries = dir.queries();
    let text = read_text(&queries)?;
    text.lines()
        .enumerate()
        .map(|(k, line)| {
            let value: Value = serde_json::from_str(line)
                .with_context(|| format!("{} line {}", queries.display(), k + 1))?;
            let answer: Option<Answer> = serde_json::from_value(value["metrics"]["answer"].clone())
                .with_context(|| format!("{} line {}: no answer", queries.display(), k + 1))?;
            let poses: Vec<watchmove::Pose> =
                serde_json::from_value(value["record"]["query"].clone()).with_context(|| {
                    format!("{} line {}: no query state", queries.display(), k + 1)
                })?;
            Ok(Recorded {
                state: state_json(&watchmove::State::new(poses)),
                answer: answer.with_context(|| {
                    format!(
                        "{} line {}: a query without an answer",
                        queries.display(),
                        k + 1
                    )
                })?,
            })
        })
        .collect()
}

/// Whether two states in their JSON form are the same numbers, bit for bit.
fn same_state(a: &Value, b: &Value) -> bool {
    let numbers = |v: &Value| -> Option<Vec<u64>> {
        v.as_array()?
            .iter()
            .flat_map(|pose| pose.as_array().into_iter().flatten())
            .map(|x| x.as_f64().map(f64::to_bits))
            .collect()
    };
    numbers(a).is_some() && numbers(a) == numbers(b)
}

/// What the replay could say of the final goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FinalGoal {
    /// The recording's `summary.json` holds the same goal states, bit for bit.
    Checked,
    /// The recording has no `summary.json` (it did not finish): nothing to check against.
    NoSummary,
    /// The replay went on past the recording (`--then`), so its final goal is its own.
    Continued,
}

/// Checks the replay's final goal states against the recording's `summary.json`, when the
/// recording finished; a different goal is an error.
fn check_final_goal(dir: &Path, replayed: &[Value]) -> Result<FinalGoal> {
    let path = RunDir::new(dir).summary();
    if !path.exists() {
        return Ok(FinalGoal::NoSummary);
    }
    let summary: Value = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{} is damaged", path.display()))?;
    let recorded = summary["goal_states"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let same = recorded.len() == replayed.len()
        && recorded.iter().zip(replayed).all(|(a, b)| same_state(a, b));
    if !same {
        bail!(
            "the replay reproduces every query but not the final goal of {}: {} where the \
             recording chose {}",
            path.display(),
            Value::from(replayed.to_vec()),
            summary["goal_states"]
        );
    }
    Ok(FinalGoal::Checked)
}
