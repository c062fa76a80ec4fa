//! The shipped demonstrations of the nine built-in tasks: they are what the planner produces
//! from the tasks' moves, they reach the goal, and their lengths are in the paper's 8–35 range.

use watchmove::planner::{plan_demo, PlannerConfig, BUILTIN_DEMO_SEED};
use watchmove::task::{builtin, builtin_demo_json, builtin_moves, builtin_names};
use watchmove::DemoSource;

#[test]
fn shipped_demos_are_the_planners_and_reach_the_goal() {
    for &name in builtin_names() {
        let task = builtin(name).expect("built-in task loads");
        let s = &task.scenario;
        let moves = builtin_moves(name).expect("built-in tasks have moves");
        let planned = plan_demo(
            &s.objects,
            s.world,
            &s.train,
            &moves,
            BUILTIN_DEMO_SEED,
            &PlannerConfig::default(),
        )
        .expect("the planner carries out the moves");
        let shipped = builtin_demo_json(name).expect("a demo is shipped");
        assert_eq!(
            planned.to_json(name),
            shipped,
            "{name}: re-planning changed the demo; regenerate with \
             `gem demo {name} --replan --out crates/watchmove/tasks`"
        );
        let DemoSource::Recorded(loaded) = &s.demo else {
            panic!("{name}: the built-in task should use its shipped recording");
        };
        assert_eq!(loaded, &planned, "{name}");
        assert!(task.goal().holds(planned.last()), "{name}: misses the goal");
        assert!(
            (8..=35).contains(&planned.len()),
            "{name}: {} steps",
            planned.len()
        );
        // Only the objects the moves name are driven.
        let actions = planned
            .actions
            .as_ref()
            .expect("planned demos have actions");
        assert!(actions
            .iter()
            .all(|a| moves.iter().any(|m| m.object == a.object)));
    }
}

#[test]
fn same_seed_same_demo() {
    let task = builtin("task7").expect("task7");
    let s = &task.scenario;
    let moves = builtin_moves("task7").expect("moves");
    let plan = |seed| {
        plan_demo(
            &s.objects,
            s.world,
            &s.train,
            &moves,
            seed,
            &PlannerConfig::default(),
        )
        .expect("plans")
    };
    assert_eq!(plan(3), plan(3));
    assert_eq!(plan(0), plan(0));
}
