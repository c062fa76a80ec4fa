//! Parity of the physics with the original PyBox2D environment, on the traces it recorded
//! (`tests/data/`, copied from the shared reference folder):
//!
//! - `action_probe.json`: one step from rest for every shape × action × start angle 0 and π/2.
//!   Displacement and rotation must be within 1 % (floor 1e-3 for values that are about 0).
//! - `task_1.json` … `task_5.json`, key `dynamics`: four action sequences of one object from each
//!   task's train state, with every object's pose after every step and sub-step. Each step is
//!   replayed from the recorded pose before it and classified (see [`StepKind`]):
//!   free steps must match within 1 % (every sub-step too), wall contacts within 0.02 m, and over
//!   a sequence with pushes each object's total displacement must be within 15 %.
//!
//! Run with `--nocapture` to see the table of worst errors per sequence kind.

use parry2d::math::{Pose as Iso, Vector};
use parry2d::query::distance;
use parry2d::shape::SharedShape;
use serde_json::Value;
use watchmove::feasibility::collision_shape;
use watchmove::physics::{Dynamics, SUBSTEPS};
use watchmove::shape::DENSITY;
use watchmove::{Action, Color, Move, ObjectSpec, Pose, Shape, State, WorldConfig};

const PROBE: &str = include_str!("data/action_probe.json");
const TASKS: [&str; 5] = [
    include_str!("data/task_1.json"),
    include_str!("data/task_2.json"),
    include_str!("data/task_3.json"),
    include_str!("data/task_4.json"),
    include_str!("data/task_5.json"),
];

/// Relative tolerance of free motion.
const FREE_TOLERANCE: f64 = 0.01;
/// Below this magnitude (m or rad) a free-motion component is compared to this instead.
const FREE_FLOOR: f64 = 1e-3;
/// Position tolerance (m) of a step that touches a wall.
const WALL_TOLERANCE: f64 = 0.02;
/// Rotation tolerance (rad) of a step that touches a wall (Box2D's and rapier's contact
/// solvers differ most when a turning corner strikes a wall).
const WALL_ANGLE_TOLERANCE: f64 = 0.05;
/// Relative tolerance of each object's total displacement over a sequence with pushes.
const PUSH_TOLERANCE: f64 = 0.15;
/// Whole-sequence drift (m) allowed from the recorded start, a guard against regressions.
const DRIFT_TOLERANCE: f64 = 0.1;
/// Gap (m) beyond an object's reach under which a step counts as possibly touching. Twice the
/// largest contact skin plus margin.
const CONTACT_MARGIN: f64 = 0.05;

fn parse(text: &str) -> Value {
    serde_json::from_str(text).expect("reference data is valid JSON")
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

fn shape_named(name: &str) -> Shape {
    // The original spells the rectangle "rectangular".
    match name {
        "rectangular" => Shape::Rectangle,
        other => other.parse().expect("a known shape"),
    }
}

fn pose_of(v: &Value) -> Pose {
    let p = v.as_array().expect("[x, y, angle]");
    Pose::new(num(&p[0]), num(&p[1]), num(&p[2]))
}

fn state_of(v: &Value) -> State {
    State::new(v.as_array().expect("poses").iter().map(pose_of).collect())
}

fn iso(pose: &Pose) -> Iso {
    Iso::new(Vector::new(pose.x as f32, pose.y as f32), pose.angle as f32)
}

fn relative_error(sim: f64, recorded: f64) -> f64 {
    (sim - recorded).abs() / recorded.abs().max(FREE_FLOOR)
}

/// Worst relative error of a free motion (Δx, Δy, Δθ) against the recorded one.
fn motion_error(sim: (Pose, Pose), recorded: (Pose, Pose)) -> f64 {
    let d = |(a, b): (Pose, Pose)| [b.x - a.x, b.y - a.y, b.angle - a.angle];
    d(sim)
        .iter()
        .zip(d(recorded))
        .map(|(s, r)| relative_error(*s, r))
        .fold(0.0, f64::max)
}

#[test]
fn one_step_from_rest_matches_the_probe() {
    let probe = parse(PROBE);
    let mut worst = (0.0, String::new());
    for record in probe["results"].as_array().expect("results") {
        let shape = shape_named(record["shape"].as_str().expect("shape"));
        let object = ObjectSpec::new(shape, Color::Blue);
        let kind: Move = record["action"].as_str().expect("action").parse().unwrap();
        let angle = num(&record["angle0"]);

        // The same body as the original's.
        let mass = collision_shape(&object).mass_properties(DENSITY as f32);
        let com = mass.local_com;
        let about_origin = 1.0 / mass.inv_principal_inertia + mass.mass() * com.length_squared();
        assert!((f64::from(mass.mass()) / num(&record["mass"]) - 1.0).abs() < 1e-5);
        let recorded_inertia = num(&record["inertia_about_origin"]);
        assert!((f64::from(about_origin) / recorded_inertia - 1.0).abs() < 1e-5);
        assert!((f64::from(com.y) - num(&record["local_com"][1])).abs() < 1e-6);

        let start = Pose::new(16.0, 12.0, angle);
        let mut dynamics = Dynamics::new(&[object], WorldConfig::DEFAULT);
        let end = dynamics
            .next_state(&State::new(vec![start]), Action::new(0, kind))
            .poses[0];
        let recorded = Pose::new(
            16.0 + num(&record["dx"]),
            12.0 + num(&record["dy"]),
            angle + num(&record["dtheta"]),
        );
        let error = motion_error((start, end), (start, recorded));
        if error > worst.0 {
            worst = (error, format!("{shape} {kind} from {angle:.3}"));
        }
        assert!(
            error <= FREE_TOLERANCE,
            "{shape} {kind} from angle {angle}: {end:?}, recorded {recorded:?}"
        );
    }
    println!(
        "action probe: worst relative error {:.2e} ({})",
        worst.0, worst.1
    );
}

/// What may have happened during a recorded step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StepKind {
    /// No contact possible: nothing else moved, and the acting object's reach (the farther of
    /// its recorded motion and its motion in open space, counting rotation as the arc its
    /// farthest point sweeps) stays [`CONTACT_MARGIN`] clear of every wall and object.
    Free,
    /// Only walls are within reach, and nothing else moved.
    Wall,
    /// Another object is within reach, or moved.
    Push,
}

struct Scenario {
    objects: Vec<ObjectSpec>,
    shapes: Vec<SharedShape>,
    start: State,
}

fn scenario_of(task: &Value) -> Scenario {
    let records = task["train_init"]["objects"].as_array().expect("objects");
    let objects: Vec<ObjectSpec> = records
        .iter()
        .map(|o| {
            assert_eq!(num(&o["size_R"]), 0.8, "only the default size is recorded");
            ObjectSpec::new(
                Shape::ALL[o["shape_idx"].as_u64().expect("shape id") as usize],
                Color::ALL[o["color_idx"].as_u64().expect("colour id") as usize],
            )
        })
        .collect();
    let start = State::new(
        records
            .iter()
            .map(|o| Pose::new(num(&o["x"]), num(&o["y"]), num(&o["angle_rad"])))
            .collect(),
    );
    Scenario {
        shapes: objects.iter().map(collision_shape).collect(),
        objects,
        start,
    }
}

impl Scenario {
    /// How far any point of `object` may travel in a step of `kind` from `from` to `to`.
    fn reach(&self, object: usize, kind: Move, from: &Pose, to: &Pose) -> f64 {
        let spec = self.objects[object];
        let radius = spec.shape.bounding_radius(spec.size);
        let sweep = |a: &Pose, b: &Pose| a.distance(b) + radius * (b.angle - a.angle).abs();
        let mut alone = Dynamics::new(&[spec], WorldConfig::DEFAULT);
        let centre = Pose::new(16.0, 12.0, from.angle);
        let open = alone
            .next_state(&State::new(vec![centre]), Action::new(0, kind))
            .poses[0];
        sweep(from, to).max(sweep(&centre, &open))
    }

    fn wall_gap(&self, object: usize, pose: &Pose) -> f64 {
        let walls = WorldConfig::DEFAULT.walls;
        let aabb = self.shapes[object].compute_aabb(&iso(pose));
        (f64::from(aabb.mins.x) - walls.x_min)
            .min(walls.x_max - f64::from(aabb.maxs.x))
            .min(f64::from(aabb.mins.y) - walls.y_min)
            .min(walls.y_max - f64::from(aabb.maxs.y))
    }

    fn gap(&self, state: &State, i: usize, j: usize) -> f64 {
        let d = distance(
            &iso(&state.poses[i]),
            &*self.shapes[i],
            &iso(&state.poses[j]),
            &*self.shapes[j],
        )
        .expect("convex shapes");
        f64::from(d.distance)
    }

    fn classify(&self, agent: usize, kind: Move, before: &State, after: &State) -> StepKind {
        let reach = self.reach(agent, kind, &before.poses[agent], &after.poses[agent]);
        let others_moved = (0..before.len())
            .filter(|&i| i != agent)
            .any(|i| before.poses[i] != after.poses[i]);
        let object_near = (0..before.len())
            .filter(|&i| i != agent)
            .any(|i| self.gap(before, agent, i) <= reach + CONTACT_MARGIN);
        if others_moved || object_near {
            StepKind::Push
        } else if self.wall_gap(agent, &before.poses[agent]) <= reach + CONTACT_MARGIN {
            StepKind::Wall
        } else {
            StepKind::Free
        }
    }
}

/// The worst errors of one kind of sequence over the five tasks.
#[derive(Default)]
struct Tally {
    free_steps: usize,
    free_error: f64,
    /// Where the worst free error is.
    free_worst: String,
    wall_steps: usize,
    wall_position: f64,
    wall_angle: f64,
    push_steps: usize,
    push_position: f64,
    push_displacement: f64,
    drift_position: f64,
    drift_angle: f64,
}

fn position_error(a: &Pose, b: &Pose) -> f64 {
    a.distance(b)
}

#[test]
fn recorded_sequences_are_reproduced() {
    let kinds = ["mixed_20", "wall_25", "push_20", "rotate_then_up_20"];
    let mut tallies: Vec<Tally> = kinds.iter().map(|_| Tally::default()).collect();
    let mut failures = Vec::new();

    for (t, text) in TASKS.iter().enumerate() {
        let task = parse(text);
        let scenario = scenario_of(&task);
        let mut dynamics = Dynamics::new(&scenario.objects, WorldConfig::DEFAULT);
        for (kind_index, name) in kinds.iter().enumerate() {
            let sequence = &task["dynamics"][name];
            let tally = &mut tallies[kind_index];
            let agent = sequence["agent"].as_u64().expect("agent") as usize;
            let label = format!("task {} {name}", t + 1);
            let mut before = scenario.start.clone();
            let mut whole = scenario.start.clone();
            let mut any_push = false;
            for (k, step) in sequence["steps"]
                .as_array()
                .expect("steps")
                .iter()
                .enumerate()
            {
                let kind: Move = step["action"].as_str().expect("action").parse().unwrap();
                let action = Action::new(agent, kind);
                let after = state_of(&step["pos_angle_after"]);
                let recorded_substeps: Vec<Vec<Pose>> = step["substeps_xy_angle_per_object"]
                    .as_array()
                    .expect("sub-steps")
                    .iter()
                    .map(|object| {
                        object
                            .as_array()
                            .expect("poses")
                            .iter()
                            .map(pose_of)
                            .collect()
                    })
                    .collect();

                let mut substeps = Vec::new();
                let sim = dynamics.next_state_with_substeps(&before, action, &mut substeps);
                assert_eq!(substeps.len(), SUBSTEPS);
                let (s, r) = (&sim.poses[agent], &after.poses[agent]);
                match scenario.classify(agent, kind, &before, &after) {
                    StepKind::Free => {
                        tally.free_steps += 1;
                        let b = before.poses[agent];
                        let mut error = motion_error((b, *s), (b, *r));
                        for (j, sub) in substeps.iter().enumerate() {
                            let recorded = recorded_substeps[agent][j];
                            error = error.max(motion_error((b, sub.poses[agent]), (b, recorded)));
                        }
                        if error > tally.free_error {
                            tally.free_error = error;
                            tally.free_worst = format!("{label} step {k} ({kind})");
                        }
                        if error > FREE_TOLERANCE {
                            failures.push(format!("{label} step {k} (free): {s:?} vs {r:?}"));
                        }
                        for i in (0..sim.len()).filter(|&i| i != agent) {
                            if sim.poses[i] != before.poses[i] {
                                failures.push(format!("{label} step {k}: object {i} moved"));
                            }
                        }
                    }
                    StepKind::Wall => {
                        tally.wall_steps += 1;
                        let position = position_error(s, r);
                        let angle = (s.angle - r.angle).abs();
                        tally.wall_position = tally.wall_position.max(position);
                        tally.wall_angle = tally.wall_angle.max(angle);
                        if position > WALL_TOLERANCE || angle > WALL_ANGLE_TOLERANCE {
                            failures.push(format!("{label} step {k} (wall): {s:?} vs {r:?}"));
                        }
                    }
                    StepKind::Push => {
                        any_push = true;
                        tally.push_steps += 1;
                        for (s, r) in sim.poses.iter().zip(&after.poses) {
                            tally.push_position = tally.push_position.max(position_error(s, r));
                        }
                    }
                }

                whole = dynamics.next_state(&whole, action);
                for (s, r) in whole.poses.iter().zip(&after.poses) {
                    tally.drift_position = tally.drift_position.max(position_error(s, r));
                    tally.drift_angle = tally.drift_angle.max((s.angle - r.angle).abs());
                }
                before = after;
            }

            if tally.drift_position > DRIFT_TOLERANCE {
                failures.push(format!("{label}: drift {:.4} m", tally.drift_position));
            }
            if any_push {
                // Each object's total displacement over the whole sequence, replayed from the
                // recorded start.
                for (i, (s, r)) in whole.poses.iter().zip(&before.poses).enumerate() {
                    let start = &scenario.start.poses[i];
                    let (moved_sim, moved_rec) = (start.distance(s), start.distance(r));
                    if moved_rec < 0.05 {
                        continue;
                    }
                    let error = (moved_sim / moved_rec - 1.0).abs();
                    tally.push_displacement = tally.push_displacement.max(error);
                    if error > PUSH_TOLERANCE {
                        failures.push(format!(
                            "{label}: object {i} moved {moved_sim:.4}, recorded {moved_rec:.4}"
                        ));
                    }
                }
            }
        }
    }

    println!(
        "{:<18} {:>5} {:>9} | {:>5} {:>8} {:>8} | {:>5} {:>8} {:>9} | {:>8} {:>8}",
        "sequence",
        "free",
        "rel err",
        "wall",
        "pos m",
        "rad",
        "push",
        "pos m",
        "total rel",
        "drift m",
        "rad"
    );
    for (name, t) in kinds.iter().zip(&tallies) {
        println!(
            "{:<18} {:>5} {:>9.2e} | {:>5} {:>8.4} {:>8.4} | {:>5} {:>8.4} {:>9.4} | {:>8.4} {:>8.4}",
            name,
            t.free_steps,
            t.free_error,
            t.wall_steps,
            t.wall_position,
            t.wall_angle,
            t.push_steps,
            t.push_position,
            t.push_displacement,
            t.drift_position,
            t.drift_angle
        );
    }
    for (name, t) in kinds.iter().zip(&tallies) {
        println!("worst free step of {name}: {}", t.free_worst);
    }
    let total = |f: fn(&Tally) -> usize| tallies.iter().map(f).sum::<usize>();
    // The traces must exercise each kind of step, or the comparison says little.
    assert!(total(|t| t.free_steps) > 250, "too few free steps");
    assert!(total(|t| t.wall_steps) > 50, "too few wall steps");
    assert!(total(|t| t.push_steps) > 5, "too few push steps");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
