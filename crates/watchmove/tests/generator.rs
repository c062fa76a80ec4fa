//! Generated tasks: every file loads without a warning, parses back to the same task,
//! validates and demonstrates; the same seed gives the same bytes.
//!
//! The fast test covers a few dozen seeds; the long one, a hundred tasks of the default size:
//!
//! ```text
//! cargo test --release -p watchmove --test generator -- --ignored
//! ```

use std::collections::BTreeSet;
use std::path::Path;
use watchmove::generate::{generate, GeneratorConfig};
use watchmove::task::{DemoSource, Task};

/// Checks one generated task end to end and returns its relations' kinds.
fn check(seed: u64, index: usize, config: &GeneratorConfig) -> Vec<&'static str> {
    let task = generate(seed, index, config).unwrap_or_else(|e| panic!("{e}"));
    let text = task.to_toml();
    let loaded = Task::parse_str(&text, "generated.toml", Path::new("."))
        .unwrap_or_else(|e| panic!("seed {seed} task {index}: {e}\n{text}"));
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    assert_eq!(
        loaded.task, task,
        "seed {seed} task {index} parses back to itself"
    );
    assert!(text.contains("from = \"goal\""));
    let s = &task.scenario;
    let (lo, hi) = config.objects;
    assert!((lo..=hi).contains(&s.objects.len()));
    assert_eq!(s.tests.len(), config.tests);
    assert!(matches!(s.demo, DemoSource::FromGoal(_)));
    let goal = task.goal();
    assert!((1..=3).contains(&goal.relations().len()));
    assert!(!goal.holds(&s.train));
    assert!(s.tests.iter().all(|t| !goal.holds(t)));
    let demo = s
        .demonstration(0)
        .unwrap_or_else(|e| panic!("seed {seed} task {index}: {e}"));
    assert!(goal.holds(demo.last()), "seed {seed} task {index}");
    // The verdict agrees (it is given under the relabelling that satisfies the goal).
    assert!(goal.verdict(demo.last()).satisfied);
    assert_eq!(task.planned_demo_warning(&demo), None);
    goal.relations().iter().map(|r| r.kind.name()).collect()
}

#[test]
fn generated_files_are_valid_for_many_seeds() {
    let small = GeneratorConfig {
        objects: (2, 3),
        tests: 2,
        ..GeneratorConfig::default()
    };
    let mut kinds = BTreeSet::new();
    for seed in 0..24 {
        kinds.extend(check(seed, 0, &small));
    }
    // Every kind of relation turns up.
    assert_eq!(kinds.len(), 8, "{kinds:?}");
    // The default size, for a few.
    for index in 0..2 {
        check(7, index, &GeneratorConfig::default());
    }
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let config = GeneratorConfig {
        objects: (3, 3),
        ..GeneratorConfig::default()
    };
    let a = generate(11, 2, &config).expect("generates").to_toml();
    let b = generate(11, 2, &config).expect("generates").to_toml();
    assert_eq!(a, b);
    assert_ne!(a, generate(11, 1, &config).expect("generates").to_toml());
    assert_ne!(a, generate(12, 2, &config).expect("generates").to_toml());
}

#[test]
#[ignore = "a hundred default tasks, run on demand with --release --ignored"]
fn a_hundred_default_tasks() {
    let config = GeneratorConfig::default();
    for seed in 0..100 {
        check(seed, 0, &config);
    }
}
