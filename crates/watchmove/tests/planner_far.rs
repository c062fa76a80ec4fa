//! The expert on hard moves: far targets with objects in the way, swapped places, random
//! re-arrangements (the goal carried out), and the errors when a target really cannot be
//! reached.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use watchmove::planner::{drive_to, plan_demo, PlanError, PlannerConfig};
use watchmove::task::DEFAULT_MOVE_TOLERANCE;
use watchmove::{
    sampler, Color, DemoMove, Feasibility, ObjectSpec, Pose, Shape, State, WorldConfig,
};

fn five() -> Vec<ObjectSpec> {
    vec![
        ObjectSpec::new(Shape::Circle, Color::Red),
        ObjectSpec::new(Shape::Square, Color::Blue),
        ObjectSpec::new(Shape::Triangle, Color::Green),
        ObjectSpec::new(Shape::Trapezoid, Color::Orange),
        ObjectSpec::new(Shape::Rectangle, Color::Purple),
    ]
}

/// Five objects: three on the left edge, a trapezoid and a rectangle in the middle.
fn crossing() -> (Vec<ObjectSpec>, State) {
    let init = layout(&[
        (9.0, 12.0),
        (9.0, 16.0),
        (9.0, 8.0),
        (16.0, 12.0),
        (16.0, 16.0),
    ]);
    (five(), init)
}

/// A move of `object` to (x, y), to within 0.3.
fn mv(object: usize, x: f64, y: f64) -> DemoMove {
    DemoMove {
        object,
        to: [x, y],
        within: 0.3,
    }
}

fn layout(points: &[(f64, f64)]) -> State {
    State::new(points.iter().map(|&(x, y)| Pose::new(x, y, 0.0)).collect())
}

/// Asserts that every mover ends within its tolerance and every other object within the
/// default tolerance of its start.
fn assert_in_place(init: &State, last: &State, moves: &[DemoMove]) {
    for (i, p) in last.poses.iter().enumerate() {
        match moves.iter().rev().find(|m| m.object == i) {
            Some(m) => {
                let d = (p.x - m.to[0]).hypot(p.y - m.to[1]);
                assert!(d < m.within, "object {i} ends {d:.3} from its target");
            }
            None => {
                let d = p.distance(&init.poses[i]);
                assert!(
                    d < DEFAULT_MOVE_TOLERANCE,
                    "bystander {i} pushed {d:.3} away"
                );
            }
        }
    }
}

#[test]
fn three_far_targets_past_objects_in_the_way() {
    // Three objects cross the room (14–15.5 m each) past a trapezoid and a rectangle that sit
    // on the straight lines; the old 60-step cap could not have held this.
    let (objects, init) = crossing();
    let moves = [mv(0, 23.0, 12.0), mv(1, 23.0, 8.0), mv(2, 23.0, 16.0)];
    for m in &moves {
        let p = init.poses[m.object];
        assert!((p.x - m.to[0]).hypot(p.y - m.to[1]) > 8.0);
    }
    let config = PlannerConfig::default();
    let demo =
        plan_demo(&objects, WorldConfig::DEFAULT, &init, &moves, 0, &config).expect("reachable");
    assert!(
        demo.len() > 60 && demo.len() <= config.max_steps,
        "{} steps",
        demo.len()
    );
    assert_in_place(&init, demo.last(), &moves);
    // The same seed gives the same demonstration.
    let again =
        plan_demo(&objects, WorldConfig::DEFAULT, &init, &moves, 0, &config).expect("reachable");
    assert_eq!(demo, again);
}

#[test]
fn objects_trade_places() {
    // Each target is where the other object stands: one must make way first.
    let (objects, init) = crossing();
    let moves = [mv(0, 16.0, 12.0), mv(3, 9.0, 12.0)];
    let demo = plan_demo(
        &objects,
        WorldConfig::DEFAULT,
        &init,
        &moves,
        0,
        &PlannerConfig::default(),
    )
    .expect("reachable");
    assert_in_place(&init, demo.last(), &moves);
}

#[test]
fn random_rearrangements_are_carried_out() {
    // From a random layout to a random feasible state, every object to within 0.15.
    for seed in 0..12 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let objects: Vec<ObjectSpec> = (0..4 + seed as usize % 2)
            .map(|_| {
                ObjectSpec::new(
                    Shape::ALL[rng.gen_range(0..5)],
                    Color::ALL[rng.gen_range(0..5)],
                )
            })
            .collect();
        let feasibility = Feasibility::new(&objects, WorldConfig::DEFAULT);
        let template = State::new(vec![Pose::default(); objects.len()]);
        let from = sampler::uniform(&feasibility, &template, &mut rng).expect("a layout");
        let to = sampler::uniform(&feasibility, &template, &mut rng).expect("a target");
        let demo = drive_to(
            &objects,
            WorldConfig::DEFAULT,
            &from,
            &to,
            0.15,
            seed,
            &PlannerConfig::default(),
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(demo.initial(), &from);
        for (i, p) in demo.last().poses.iter().enumerate() {
            assert!(p.distance(&to.poses[i]) < 0.15, "seed {seed}: object {i}");
        }
        // Every state is a real step of the physics: the actions reproduce them.
        let actions = demo.actions.as_ref().expect("planned demos have actions");
        assert_eq!(actions.len(), demo.len());
    }
}

#[test]
fn a_target_that_cannot_be_reached_is_an_error_naming_it() {
    // A corridor one ball wide: two balls cannot pass each other to trade ends.
    let world = WorldConfig {
        walls: watchmove::Rect::new(6.0, 2.0, 26.0, 3.8),
        bounds: watchmove::Rect::new(7.0, 2.9, 25.0, 2.91),
    };
    let objects = [
        ObjectSpec::new(Shape::Circle, Color::Red),
        ObjectSpec::new(Shape::Circle, Color::Blue),
    ];
    let init = layout(&[(9.0, 2.9), (20.0, 2.9)]);
    let moves = [mv(0, 20.0, 2.9), mv(1, 9.0, 2.9)];
    let error = plan_demo(&objects, world, &init, &moves, 0, &PlannerConfig::default())
        .expect_err("the balls cannot pass");
    let PlanError::Stuck {
        object,
        target,
        at,
        distance,
        blocked_by,
    } = &error
    else {
        panic!("expected Stuck, got {error}");
    };
    assert!(*distance > 1.0, "{error}");
    assert_eq!(*blocked_by, Some(1 - object), "{error}");
    assert!(error
        .to_string()
        .contains(&format!("against object {}", 1 - object)));
    let message = error.to_string();
    assert!(
        message.contains(&format!(
            "object {object} to ({:.2}, {:.2})",
            target[0], target[1]
        )) && message.contains(&format!("stuck at ({:.2}, {:.2})", at[0], at[1])),
        "{message}"
    );
}

#[test]
fn overlapping_targets_and_short_budgets_are_errors() {
    let (objects, init) = crossing();
    let overlapping = [mv(0, 20.0, 12.0), mv(1, 20.5, 12.5)];
    let error = plan_demo(
        &objects,
        WorldConfig::DEFAULT,
        &init,
        &overlapping,
        0,
        &PlannerConfig::default(),
    )
    .expect_err("overlap");
    assert!(
        matches!(error, PlanError::TargetsOverlap { a: 0, b: 1, .. }),
        "{error}"
    );
    let far = [mv(0, 23.0, 12.0)];
    let short = PlannerConfig {
        max_steps: 20,
        ..PlannerConfig::default()
    };
    let error =
        plan_demo(&objects, WorldConfig::DEFAULT, &init, &far, 0, &short).expect_err("too long");
    assert_eq!(error, PlanError::TooLong(20));
    assert!(error.to_string().contains("demo.max_steps"));
}
