//! The nine built-in tasks, checked against the original benchmark's task table, written out here
//! independently of the shipped TOML files.

use std::path::Path;
use watchmove::task::{
    builtin, builtin_demo_json, builtin_moves, builtin_names, builtin_source, load_builtin,
    DemoMove, DemoSource, Task, TaskError, DEFAULT_MOVE_TOLERANCE,
};
use watchmove::{Color, ObjectSpec, Shape, State, WorldConfig};

struct Expected {
    objects: &'static [(Shape, Color)],
    train: &'static [(f64, f64)],
    tests: &'static [&'static [(f64, f64)]],
    goal: &'static [&'static str],
    edges: &'static [(usize, usize)],
    moves: &'static [(usize, [f64; 2], f64)],
    budget: usize,
    /// Goal relations that hold on their own in the train layout and in each test layout.
    single_relations_train: &'static [&'static str],
    single_relations_tests: &'static [&'static [&'static str]],
}

use Color::*;
use Shape::*;

const EXPECTED: [Expected; 9] = [
    Expected {
        objects: &[(Circle, Orange), (Circle, Green), (Trapezoid, Red)],
        train: &[(18.0, 20.0), (16.0, 12.0), (18.0, 8.0)],
        tests: &[&[(8.0, 10.0), (14.0, 16.0), (8.0, 4.0)]],
        goal: &["right_of(0, 1)"],
        edges: &[(0, 1)],
        moves: &[(0, [18.0, 12.0], DEFAULT_MOVE_TOLERANCE)],
        budget: 25,
        single_relations_train: &[],
        single_relations_tests: &[&[]],
    },
    Expected {
        objects: &[(Circle, Purple), (Trapezoid, Blue), (Square, Orange)],
        train: &[(14.0, 16.0), (24.0, 14.0), (18.0, 8.0)],
        tests: &[&[(24.0, 14.0), (16.0, 16.0), (8.0, 14.0)]],
        goal: &["above(1, 2)"],
        edges: &[(1, 2)],
        moves: &[(1, [18.0, 14.0], DEFAULT_MOVE_TOLERANCE)],
        budget: 50,
        single_relations_train: &[],
        single_relations_tests: &[&[]],
    },
    Expected {
        objects: &[(Rectangle, Blue), (Trapezoid, Blue), (Triangle, Green)],
        train: &[(24.0, 4.0), (18.0, 4.0), (24.0, 10.0)],
        tests: &[&[(18.0, 8.0), (24.0, 10.0), (18.0, 4.0)]],
        goal: &["right_of(0, 1)", "close(0, 2)"],
        edges: &[(0, 1), (0, 2)],
        moves: &[(2, [24.0, 5.0], DEFAULT_MOVE_TOLERANCE)],
        budget: 300,
        single_relations_train: &["right_of(0, 1)"],
        single_relations_tests: &[&[]],
    },
    Expected {
        objects: &[(Square, Green), (Triangle, Red), (Triangle, Orange)],
        train: &[(14.0, 8.0), (18.0, 16.0), (8.0, 10.0)],
        tests: &[&[(8.0, 14.0), (14.0, 8.0), (18.0, 20.0)]],
        goal: &["above(1, 0)", "distance(1, 2, 4.5)"],
        edges: &[(0, 1), (1, 2)],
        moves: &[
            (1, [14.0, 16.0], DEFAULT_MOVE_TOLERANCE),
            (2, [12.0, 12.0], DEFAULT_MOVE_TOLERANCE),
        ],
        budget: 300,
        single_relations_train: &[],
        single_relations_tests: &[&[]],
    },
    Expected {
        objects: &[(Square, Purple), (Circle, Orange), (Rectangle, Red)],
        train: &[(14.0, 16.0), (8.0, 4.0), (18.0, 8.0)],
        tests: &[
            &[(14.0, 16.0), (18.0, 16.0), (18.0, 8.0)],
            &[(24.0, 20.0), (8.0, 4.0), (8.0, 10.0)],
        ],
        goal: &["right_of(2, 1)", "above(0, 2)", "close(1, 2)"],
        edges: &[(0, 2), (1, 2)],
        moves: &[
            (2, [9.0, 4.0], DEFAULT_MOVE_TOLERANCE),
            (0, [9.0, 16.0], DEFAULT_MOVE_TOLERANCE),
        ],
        budget: 300,
        single_relations_train: &[],
        single_relations_tests: &[&[], &[]],
    },
    Expected {
        objects: &[
            (Square, Red),
            (Triangle, Green),
            (Square, Orange),
            (Circle, Purple),
        ],
        train: &[(8.0, 20.0), (14.0, 16.0), (18.0, 4.0), (18.0, 8.0)],
        tests: &[&[(8.0, 10.0), (14.0, 16.0), (18.0, 4.0), (24.0, 10.0)]],
        goal: &["distance(0, 1, 5.5)", "right_of(3, 2)"],
        edges: &[(0, 1), (2, 3)],
        moves: &[
            (1, [12.0, 16.0], 0.3),
            (3, [20.0, 4.0], DEFAULT_MOVE_TOLERANCE),
        ],
        budget: 300,
        // The original table says train 6 satisfies distance(0, 1, 5.5), but with the table's own
        // positions the centres are √52 ≈ 7.21 apart, outside 5.5 ± 0.5.
        single_relations_train: &[],
        single_relations_tests: &[&[]],
    },
    Expected {
        objects: &[
            (Triangle, Blue),
            (Square, Orange),
            (Rectangle, Green),
            (Trapezoid, Blue),
        ],
        train: &[(14.0, 4.0), (14.0, 8.0), (16.0, 8.0), (14.0, 16.0)],
        tests: &[&[(14.0, 16.0), (16.0, 12.0), (18.0, 20.0), (18.0, 8.0)]],
        goal: &["diagonal(0, 1)", "farther_than(2, 0, 5)"],
        edges: &[(0, 1), (0, 2)],
        moves: &[
            (2, [18.0, 15.0], DEFAULT_MOVE_TOLERANCE),
            (0, [16.0, 9.0], DEFAULT_MOVE_TOLERANCE),
        ],
        budget: 200,
        single_relations_train: &[],
        single_relations_tests: &[&["farther_than(2, 0, 5)"]],
    },
    Expected {
        objects: &[
            (Trapezoid, Purple),
            (Circle, Red),
            (Circle, Blue),
            (Circle, Orange),
        ],
        train: &[(18.0, 20.0), (24.0, 20.0), (16.0, 16.0), (18.0, 16.0)],
        tests: &[&[(8.0, 4.0), (18.0, 4.0), (16.0, 16.0), (18.0, 16.0)]],
        goal: &["above(2, 3)", "close(2, 3)"],
        edges: &[(2, 3)],
        moves: &[(2, [18.0, 18.0], 0.3)],
        budget: 300,
        single_relations_train: &["close(2, 3)"],
        single_relations_tests: &[&["close(2, 3)"]],
    },
    Expected {
        objects: &[(Circle, Orange), (Circle, Green), (Trapezoid, Red)],
        train: &[(16.0, 12.0), (14.0, 8.0), (16.0, 8.0)],
        tests: &[&[(8.0, 10.0), (14.0, 16.0), (8.0, 4.0)]],
        goal: &["close(0, 1)"],
        edges: &[(0, 1)],
        moves: &[(0, [15.0, 9.0], DEFAULT_MOVE_TOLERANCE)],
        budget: 30,
        single_relations_train: &[],
        single_relations_tests: &[&[]],
    },
];

fn layout(points: &[(f64, f64)]) -> State {
    State::new(
        points
            .iter()
            .map(|&(x, y)| watchmove::Pose::new(x, y, 0.0))
            .collect(),
    )
}

fn holding(task: &Task, state: &State) -> Vec<String> {
    task.goal()
        .relations()
        .iter()
        .filter(|r| r.holds(state))
        .map(|r| r.to_string())
        .collect()
}

#[test]
fn names_are_task1_to_task9() {
    let expected: Vec<String> = (1..=9).map(|i| format!("task{i}")).collect();
    assert_eq!(builtin_names(), expected.as_slice());
}

#[test]
fn every_builtin_matches_the_table() {
    for (i, want) in EXPECTED.iter().enumerate() {
        let name = format!("task{}", i + 1);
        let loaded = load_builtin(&name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(loaded.warnings.is_empty(), "{name}: {:?}", loaded.warnings);
        let task = loaded.task;
        let s = &task.scenario;
        assert_eq!(s.name, name);
        assert!(s.description.as_deref().is_some_and(|d| !d.is_empty()));
        let objects: Vec<ObjectSpec> = want
            .objects
            .iter()
            .map(|&(shape, color)| ObjectSpec::new(shape, color))
            .collect();
        assert_eq!(s.objects, objects, "{name}");
        assert_eq!(s.world, WorldConfig::DEFAULT, "{name}");
        assert_eq!(s.train, layout(want.train), "{name}");
        let tests: Vec<State> = want.tests.iter().map(|t| layout(t)).collect();
        assert_eq!(s.tests, tests, "{name}");
        assert_eq!(s.budget, Some(want.budget), "{name}");
        let moves: Vec<DemoMove> = want
            .moves
            .iter()
            .map(|&(object, to, within)| DemoMove { object, to, within })
            .collect();
        assert_eq!(builtin_moves(&name), Some(moves), "{name}");
        assert!(
            matches!(s.demo, DemoSource::Recorded(_)),
            "{name}: built-ins use their shipped recording"
        );
        let goal: Vec<String> = task
            .goal()
            .relations()
            .iter()
            .map(|r| r.to_string())
            .collect();
        assert_eq!(goal, want.goal, "{name}");
        assert_eq!(task.goal().edges(), want.edges, "{name}");
    }
}

#[test]
fn no_initial_layout_satisfies_its_goal() {
    for (i, want) in EXPECTED.iter().enumerate() {
        let task = builtin(&format!("{}", i + 1)).expect("built-in loads");
        let s = &task.scenario;
        assert!(!task.goal().holds(&s.train), "{}: train", s.name);
        assert_eq!(
            holding(&task, &s.train),
            want.single_relations_train,
            "{}",
            s.name
        );
        for (t, test) in s.tests.iter().enumerate() {
            assert!(!task.goal().holds(test), "{}: test {t}", s.name);
            assert_eq!(
                holding(&task, test),
                want.single_relations_tests[t],
                "{}: test {t}",
                s.name
            );
        }
    }
}

#[test]
fn three_objects_for_tasks_1_to_5_and_9_four_for_6_to_8() {
    for (i, name) in builtin_names().iter().enumerate() {
        let n = builtin(name)
            .expect("built-in loads")
            .scenario
            .num_objects();
        assert_eq!(n, if (5..8).contains(&i) { 4 } else { 3 }, "{name}");
    }
}

#[test]
fn names_and_numbers_are_both_accepted() {
    assert_eq!(builtin("5"), builtin("task5"));
    assert_eq!(builtin_source("7"), builtin_source("task7"));
    for bad in ["task10", "0", "10", "", "Task5", "task 5", "task"] {
        match builtin(bad) {
            Err(e @ TaskError::UnknownTask { .. }) => {
                let message = e.to_string();
                assert!(message.contains(&format!("`{bad}`")), "{message}");
                assert!(message.contains("task1, task2"), "{message}");
                assert!(message.contains("task9"), "{message}");
            }
            other => panic!("{bad:?}: {other:?}"),
        }
    }
}

#[test]
fn no_recorded_demo_is_shipped_yet_and_sources_are_the_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks");
    for name in builtin_names() {
        let path = dir.join(format!("{name}.toml"));
        let on_disk = std::fs::read_to_string(&path).expect("task file is shipped");
        assert_eq!(builtin_source(name), Some(on_disk.as_str()));
        // Loading the file from disk gives the embedded task (with the path as origin).
        let from_file = Task::load(&path).expect("shipped file loads").task;
        if builtin_demo_json(name).is_none() {
            assert_eq!(from_file, builtin(name).expect("built-in loads"));
        }
    }
}

#[test]
fn builtins_round_trip_through_the_writer() {
    for name in builtin_names() {
        // The file form with its planner moves (the shipped recording is a separate file).
        let source = builtin_source(name).expect("built-in source");
        let task = Task::parse_str(source, "source.toml", Path::new("."))
            .expect("built-in source parses")
            .task;
        let text = task.to_toml();
        let again = Task::parse_str(&text, "written.toml", Path::new("."))
            .unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert!(again.warnings.is_empty());
        assert_eq!(again.task, task, "{name}");
    }
}

#[test]
fn the_scenario_and_goal_separate() {
    let task = builtin("task5").expect("built-in loads");
    let relations = task.goal().relations().len();
    let (scenario, goal) = task.into_parts();
    assert_eq!(scenario.name, "task5");
    assert_eq!(goal.relations().len(), relations);
    // The scenario's own feasibility checker accepts its layouts.
    let feasibility = scenario.feasibility();
    assert!(feasibility.is_feasible(&scenario.train));
    assert!(scenario.tests.iter().all(|t| feasibility.is_feasible(t)));
}
