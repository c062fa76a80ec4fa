//! `watchmove::reach::nearest_goal_state` is the oracle line's search (`gem_learn::evaluation::
//! oracle_line`), draw for draw: for the same settings and random stream it finds the same
//! state, so recorded oracle lines reproduce bit for bit once the experimenter uses it.

use gem_learn::evaluation::{oracle_line, OracleLineConfig};
use gem_learn::seed::Seeds;
use watchmove::generate::{generate, GeneratorConfig};
use watchmove::reach::{nearest_goal_state, SearchConfig};
use watchmove::task::{builtin, builtin_names, Task};

fn same_search(task: &Task) {
    let oracle = OracleLineConfig::default();
    let search = SearchConfig::default();
    let scenario = &task.scenario;
    let feasibility = scenario.feasibility();
    for (i, layout) in scenario.tests.iter().enumerate() {
        // The run directory's streams, as `gem run` draws them.
        let mut a = Seeds::new(3).substream("oracle-line", i as u64);
        let mut b = Seeds::new(3).substream("oracle-line", i as u64);
        let line = oracle_line(task.goal(), &feasibility, layout, &oracle, &mut a);
        let reached = nearest_goal_state(task.goal(), &feasibility, layout, &search, &mut b);
        match (line, reached) {
            (None, None) => {}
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
fn the_settings_are_the_oracle_lines() {
    let oracle = OracleLineConfig::default();
    let search = SearchConfig::default();
    assert_eq!(oracle.candidates, search.candidates);
    assert_eq!(oracle.radii, search.radii);
    assert_eq!(oracle.refine_rounds, search.refine_rounds);
    assert_eq!(oracle.refine_candidates, search.refine_candidates);
    assert_eq!(oracle.shrink, search.shrink);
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
        // gem-learn's copy moves only the objects the relations name; with look-alikes the
        // goal may be met by another object, which only reach's search moves.
        if task.goal().look_alikes().is_empty() {
            same_search(&task);
            checked += 1;
        }
    }
    assert!(checked >= 2, "{checked}");
}
