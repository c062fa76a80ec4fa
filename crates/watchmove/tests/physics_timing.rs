//! Rough timings of the physics, printed, never asserted (they depend on the machine):
//!
//! ```text
//! cargo test --release -p watchmove --test physics_timing -- --ignored --nocapture
//! ```

use std::hint::black_box;
use std::time::Instant;
use watchmove::physics::{Dynamics, World};
use watchmove::{Action, Color, Move, ObjectSpec, Pose, Shape, State, WorldConfig};

fn time_per_call(calls: usize, mut f: impl FnMut(usize)) -> f64 {
    // One untimed round warms caches and allocations.
    f(0);
    let start = Instant::now();
    for i in 0..calls {
        f(i);
    }
    start.elapsed().as_secs_f64() * 1e6 / calls as f64
}

#[test]
#[ignore = "timing, run on demand with --release --ignored --nocapture"]
fn physics_timing() {
    // Task 7's objects and layouts: a crowded train state and an open one.
    let objects: Vec<ObjectSpec> = [
        (Shape::Triangle, Color::Blue),
        (Shape::Square, Color::Orange),
        (Shape::Rectangle, Color::Green),
        (Shape::Trapezoid, Color::Blue),
    ]
    .iter()
    .map(|&(shape, color)| ObjectSpec::new(shape, color))
    .collect();
    let crowded = State::new(vec![
        Pose::new(14.0, 4.0, 0.0),
        Pose::new(14.0, 8.0, 0.0),
        Pose::new(16.0, 8.0, 0.0),
        Pose::new(14.0, 16.0, 0.0),
    ]);
    let open = State::new(vec![
        Pose::new(10.0, 16.0, 0.0),
        Pose::new(16.0, 12.0, 0.5),
        Pose::new(18.0, 20.0, 0.0),
        Pose::new(20.0, 8.0, 0.0),
    ]);
    let actions: Vec<Action> = (0..44)
        .map(|k| Action::new(k / 11, Move::ALL[k % 11]))
        .collect();

    let mut world = World::new(&objects, WorldConfig::DEFAULT);
    let free_step = time_per_call(20_000, |i| {
        world.set_state(&open);
        black_box(world.step(actions[i % 44]));
    });
    // The rectangle pushes the square beside it.
    let push = Action::new(2, Move::Left);
    let contact_step = time_per_call(2_000, |_| {
        world.set_state(&crowded);
        black_box(world.step(push));
    });

    let mut dynamics = Dynamics::new(&objects, WorldConfig::DEFAULT);
    let next_free = time_per_call(20_000, |i| {
        black_box(dynamics.next_state(&open, actions[i % 44]));
    });
    let next_contact = time_per_call(2_000, |_| {
        black_box(dynamics.next_state(&crowded, push));
    });
    let all = [0, 1, 2, 3];
    let successors_open = time_per_call(500, |_| {
        black_box(dynamics.successors(&open, &all));
    });
    let successors_crowded = time_per_call(200, |_| {
        black_box(dynamics.successors(&crowded, &all));
    });

    println!("World::step, no contact:           {free_step:8.2} µs");
    println!("World::step, rectangle pushes:     {contact_step:8.2} µs");
    println!("Dynamics::next_state, no contact:  {next_free:8.2} µs");
    println!("Dynamics::next_state, pushing:     {next_contact:8.2} µs");
    println!("44 successors, open layout:        {successors_open:8.2} µs");
    println!("44 successors, task 7 train state: {successors_crowded:8.2} µs");
}
