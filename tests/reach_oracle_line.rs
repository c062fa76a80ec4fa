//! The oracle line (`gem_learn::scoring::oracle_line`) is `watchmove::reach`'s search: where
//! the sampling search (`nearest_goal_state`, the oracle line's search before the two were
//! one, draw for draw) finds a state, the oracle line is that state, bit for bit, so recorded
//! oracle lines reproduce; where it finds none, the relation-by-relation construction may.

use gem_learn::scoring::{oracle_line, OracleLineConfig};
use gem_learn::seed::Seeds;
use watchmove::generate::{generate, GeneratorConfig};
use watchmove::reach::{nearest_goal_state, SearchConfig};
use watchmove::task::{builtin, builtin_names, Task};

fn same_search(task: &Task) {
    let oracle = OracleLineConfig::default();
    let search = oracle.search;
    let scenario = &task.scenario;
    let feasibility = scenario.feasibility();
    for (i, layout) in scenario.tests.iter().enumerate() {
        // The run directory's streams, as `gem run` draws them.
        let mut a = Seeds::new(3).substream("oracle-line", i as u64);
        let mut b = Seeds::new(3).substream("oracle-line", i as u64);
        let line = oracle_line(task.goal(), &feasibility, layout, &oracle, &mut a);
        let reached = nearest_goal_state(task.goal(), &feasibility, layout, &search, &mut b);
        match (line, reached) {
            (_, None) => {}
            (Some(line), Some(reached)) => {
                assert_eq!(line.state, reached.state, "{} test {i}", task.name());
                assert_eq!(line.displacement.to_bits(), reached.displacement.to_bits());
                let r_eval = 1.0 - oracle.displacement_weight * reached.displacement;
                assert_eq!(line.r_eval.to_bits(), r_eval.to_bits());
            }
            (line, reached) => panic!("{} test {i}: {line:?} vs {reached:?}", task.name()),
        }
    }
}

#[test]
fn the_settings_are_the_searchs_defaults() {
    assert_eq!(OracleLineConfig::default().search, SearchConfig::default());
}

#[test]
fn the_built_in_tasks_oracle_lines_are_reproduced() {
    for name in builtin_names() {
        same_search(&builtin(name).expect("built-in task"));
    }
}

#[test]
fn generated_tasks_without_look_alikes_agree_too() {
    let config = GeneratorConfig {
        objects: (3, 3),
        ..GeneratorConfig::default()
    };
    let mut checked = 0;
    for seed in 0..4 {
        let task = generate(seed, 0, &config).expect("generates");
        // With look-alikes the goal may be met by another object, which the search moves too.
        if task.goal().look_alikes().is_empty() {
            same_search(&task);
            checked += 1;
        }
    }
    assert!(checked >= 2, "{checked}");
}
