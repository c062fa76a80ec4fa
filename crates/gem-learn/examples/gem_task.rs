//! Runs phase 1 (M-AIRL) and phase 2 (GEM with the simulated oracle) on a built-in task, and
//! prints after every query the answer, the accepted and test-time graphs, and the test score.
//!
//! ```text
//! cargo run --release -p gem-learn --example gem_task -- task1 [--queries N] [--seed S]
//!     [--method gem|gem-paper|gem-no-prev|gem-full-graph|gem-no-mappings|random-query]
//!     [--mairl-steps N] [--finetune-steps N] [--draws D] [--plain-argmax]
//! ```

use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Instant;

use gem_learn::evaluation::{
    evaluate, oracle_line, GoalSearchConfig, GraphReward, OracleLineConfig, GOAL_STREAM,
    ORACLE_LINE_STREAM,
};
use gem_learn::gem::{GemConfig, GemLoop, Method};
use gem_learn::mairl::{train, MairlConfig};
use gem_learn::oracle::SimulatedOracle;
use gem_learn::seed::Seeds;

struct Args {
    task: String,
    queries: Option<usize>,
    seed: u64,
    method: Method,
    mairl_steps: usize,
    finetune_steps: Option<usize>,
    draws: usize,
    plain_argmax: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut args = std::env::args().skip(1);
    let task = args
        .next()
        .ok_or("usage: gem_task TASK [--queries N] [--seed S] [--method M] …")?;
    let mut parsed = Args {
        task,
        queries: None,
        seed: 0,
        method: Method::Gem,
        mairl_steps: MairlConfig::default().generator_steps,
        finetune_steps: None,
        draws: 3,
        plain_argmax: false,
    };
    while let Some(flag) = args.next() {
        if flag == "--plain-argmax" {
            parsed.plain_argmax = true;
            continue;
        }
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--queries" => parsed.queries = Some(value.parse().map_err(|e| bad(&e))?),
            "--seed" => parsed.seed = value.parse().map_err(|e| bad(&e))?,
            "--method" => parsed.method = value.parse().map_err(|e: String| bad(&e))?,
            "--mairl-steps" => parsed.mairl_steps = value.parse().map_err(|e| bad(&e))?,
            "--finetune-steps" => parsed.finetune_steps = Some(value.parse().map_err(|e| bad(&e))?),
            "--draws" => parsed.draws = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    Ok(parsed)
}

fn run(args: &Args) -> Result<(), String> {
    let task = watchmove::task::builtin(&args.task).map_err(|e| e.to_string())?;
    let scenario = &task.scenario;
    let seeds = Seeds::new(args.seed);
    let demo = watchmove::planner::demonstration(scenario, args.seed)
        .map_err(|e| format!("planning the demonstration: {e}"))?;
    let queries = args.queries.or(scenario.budget).unwrap_or(25);
    println!(
        "{} ({} objects), method {}, seed {}, {queries} queries, demo of {} steps",
        scenario.name,
        scenario.objects.len(),
        args.method,
        args.seed,
        demo.len()
    );

    let started = Instant::now();
    let mairl = train(
        &scenario.objects,
        scenario.world,
        &demo,
        &MairlConfig::with_steps(args.mairl_steps),
        &seeds,
        &mut |_| ControlFlow::Continue(()),
    )
    .map_err(|e| format!("M-AIRL: {e}"))?;
    let r0 = mairl.rewards(&scenario.objects, &demo.states);
    println!(
        "M-AIRL: {} steps in {:.1} s; R0 initial {:.3} final {:.3}",
        mairl.steps,
        started.elapsed().as_secs_f64(),
        r0[0],
        r0[r0.len() - 1]
    );

    let mut config = GemConfig::for_method(args.method);
    if let Some(steps) = args.finetune_steps {
        config.finetune_steps = steps;
    }
    let search = if args.plain_argmax {
        GoalSearchConfig::paper()
    } else {
        GoalSearchConfig::default()
    };
    let goal = task.goal().clone();
    let feasibility = scenario.feasibility();
    for (k, layout) in scenario.tests.iter().enumerate() {
        let mut rng = seeds.substream(ORACLE_LINE_STREAM, k as u64);
        match oracle_line(
            &goal,
            &feasibility,
            layout,
            &OracleLineConfig::default(),
            &mut rng,
        ) {
            Some(line) => println!(
                "oracle line, test layout {k}: R_eval {:.3} (displacement {:.2})",
                line.r_eval, line.displacement
            ),
            None => println!("oracle line, test layout {k}: no goal state found"),
        }
    }

    let mut gem =
        GemLoop::new(scenario, &demo, &mairl.reward, config, seeds).map_err(|e| e.to_string())?;
    let mut oracle = SimulatedOracle::new(goal.clone());
    let report = |gem: &GemLoop, iteration: u64| {
        let (graph, net) = gem.test_reward();
        let mut rng = seeds.substream(GOAL_STREAM, iteration);
        evaluate(
            scenario,
            &goal,
            &GraphReward { net, graph },
            &search,
            args.draws,
            &mut rng,
        )
    };
    let initial = report(&gem, 0);
    println!(
        "query  0: R0 on the full graph: R_eval {:.3}, success {:.2}",
        initial.r_eval, initial.success_rate
    );
    let loop_started = Instant::now();
    let mut accepts = 0;
    let mut last = initial;
    for _ in 0..queries {
        let record = gem.step(&mut oracle).map_err(|e| e.to_string())?;
        accepts += usize::from(record.answer == gem_learn::oracle::Answer::Accept);
        let evaluated_at = Instant::now();
        last = report(&gem, record.iteration as u64 + 1);
        let choice = &record.test_choice;
        println!(
            "query {:2}: {:<22} {:<6} current {:<28} test #{} {}{} (viol {:.3}{})  \
             R_eval {:.3} success {:.2} lenient {:.2}  [ft {:.2}s q {:.3}s sel {:.2}s eval {:.2}s]",
            record.iteration + 1,
            record
                .proposal
                .map_or_else(|| "-".to_string(), |p| p.to_string()),
            record.answer.name(),
            record.accepted.to_string(),
            choice.hypothesis,
            choice.graph,
            if choice.refitted { " refit" } else { "" },
            choice.fit.violation_rate,
            if choice.consistent {
                ""
            } else {
                ", inconsistent"
            },
            last.r_eval,
            last.success_rate,
            last.lenient_success_rate,
            record.timings.finetune_s,
            record.timings.query_s,
            record.timings.selection_s,
            evaluated_at.elapsed().as_secs_f64(),
        );
    }
    let (graph, _) = gem.test_reward();
    println!(
        "final: test graph {graph}, R_eval {:.3}, success {:.2} (lenient {:.2}), displacement \
         {:.2}; {accepts}/{queries} accepts; true edges {:?}; loop wall time {:.1} s",
        last.r_eval,
        last.success_rate,
        last.lenient_success_rate,
        last.displacement,
        goal.edges(),
        loop_started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(args) => args,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
