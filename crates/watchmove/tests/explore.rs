use serde_json::Value;
use watchmove::physics::{Dynamics, World};
use watchmove::{Action, Color, Move, ObjectSpec, Pose, Shape, State, WorldConfig};

fn load(name: &str) -> Value {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn shape_of(name: &str) -> Shape {
    match name {
        "circle" => Shape::Circle,
        "trapezoid" => Shape::Trapezoid,
        "square" => Shape::Square,
        "triangle" => Shape::Triangle,
        _ => Shape::Rectangle,
    }
}

#[test]
fn explore_probe() {
    let probe = load("action_probe.json");
    for r in probe["results"].as_array().unwrap() {
        let shape = shape_of(r["shape"].as_str().unwrap());
        let a0 = r["angle0"].as_f64().unwrap();
        let kind: Move = r["action"].as_str().unwrap().parse().unwrap();
        let mut w = World::new(&[ObjectSpec::new(shape, Color::Blue)], WorldConfig::DEFAULT);
        w.set_state(&State::new(vec![Pose::new(16.0, 12.0, a0)]));
        let s = w.step(Action::new(0, kind));
        let p = s.poses[0];
        let (dx, dy, da) = (p.x - 16.0, p.y - 12.0, p.angle - a0);
        let (rx, ry, ra) = (
            r["dx"].as_f64().unwrap(),
            r["dy"].as_f64().unwrap(),
            r["dtheta"].as_f64().unwrap(),
        );
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-3);
        println!(
            "{:10} {:.3} {:9} {:+.6} {:+.6} {:+.6}  ref {:+.6} {:+.6} {:+.6}  rel {:.5} {:.5} {:.5}",
            shape.name(),
            a0,
            kind.name(),
            dx,
            dy,
            da,
            rx,
            ry,
            ra,
            rel(dx, rx),
            rel(dy, ry),
            rel(da, ra)
        );
    }
}

fn objects_of(task: &Value) -> (Vec<ObjectSpec>, State) {
    let objs = task["train_init"]["objects"].as_array().unwrap();
    let specs = objs
        .iter()
        .map(|o| {
            ObjectSpec::new(
                Shape::ALL[o["shape_idx"].as_u64().unwrap() as usize],
                Color::ALL[o["color_idx"].as_u64().unwrap() as usize],
            )
        })
        .collect();
    let state = State::new(
        objs.iter()
            .map(|o| {
                Pose::new(
                    o["x"].as_f64().unwrap(),
                    o["y"].as_f64().unwrap(),
                    o["angle_rad"].as_f64().unwrap(),
                )
            })
            .collect(),
    );
    (specs, state)
}

fn pose_list(v: &Value) -> State {
    State::new(
        v.as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let p = p.as_array().unwrap();
                Pose::new(
                    p[0].as_f64().unwrap(),
                    p[1].as_f64().unwrap(),
                    p[2].as_f64().unwrap(),
                )
            })
            .collect(),
    )
}

#[test]
fn explore_tasks() {
    let only = std::env::var("SEQ").unwrap_or_default();
    for t in 1..=5 {
        let task = load(&format!("task_{t}.json"));
        let (specs, init) = objects_of(&task);
        let mut dynamics = Dynamics::new(&specs, WorldConfig::DEFAULT);
        for (name, seq) in task["dynamics"].as_object().unwrap() {
            if !only.is_empty() && !name.contains(&only) {
                continue;
            }
            let agent = seq["agent"].as_u64().unwrap() as usize;
            println!("task {t} {name} agent {agent} {:?} solves so far {}", specs.iter().map(|s| s.shape.name()).collect::<Vec<_>>(), watchmove::physics::SOLVES.load(std::sync::atomic::Ordering::Relaxed));
            let mut prev = init.clone();
            let mut whole = init.clone();
            for (k, st) in seq["steps"].as_array().unwrap().iter().enumerate() {
                let kind: Move = st["action"].as_str().unwrap().parse().unwrap();
                let rec = pose_list(&st["pos_angle_after"]);
                let a = Action::new(agent, kind);
                let sim = dynamics.next_state(&prev, a);
                whole = dynamics.next_state(&whole, a);
                let mut line = format!("{k:2} {:9}", kind.name());
                for i in 0..specs.len() {
                    let (r, s, p, w) = (rec.poses[i], sim.poses[i], prev.poses[i], whole.poses[i]);
                    if (r.x - p.x).abs() + (r.y - p.y).abs() + (r.angle - p.angle).abs() > 0.0
                        || (s.x - p.x).abs() + (s.y - p.y).abs() + (s.angle - p.angle).abs() > 0.0
                    {
                        line += &format!(
                            " | o{i} rec d({:+.5},{:+.5},{:+.5}) sim d({:+.5},{:+.5},{:+.5}) err ({:+.5},{:+.5},{:+.5}) whole ({:+.4},{:+.4},{:+.4})",
                            r.x - p.x, r.y - p.y, r.angle - p.angle,
                            s.x - p.x, s.y - p.y, s.angle - p.angle,
                            s.x - r.x, s.y - r.y, s.angle - r.angle,
                            w.x - r.x, w.y - r.y, w.angle - r.angle,
                        );
                    }
                }
                println!("{line}");
                prev = rec;
            }
        }
    }
}

#[test]
fn explore_one() {
    let t: usize = std::env::var("T").unwrap_or("2".into()).parse().unwrap();
    let seqname = std::env::var("SEQ").unwrap_or("wall_25".into());
    let k: usize = std::env::var("K").unwrap_or("10".into()).parse().unwrap();
    let task = load(&format!("task_{t}.json"));
    let (specs, init) = objects_of(&task);
    let seq = &task["dynamics"][&seqname];
    let agent = seq["agent"].as_u64().unwrap() as usize;
    let steps = seq["steps"].as_array().unwrap();
    let prev = if k == 0 { init } else { pose_list(&steps[k - 1]["pos_angle_after"]) };
    let st = &steps[k];
    let kind: Move = st["action"].as_str().unwrap().parse().unwrap();
    let mut d = Dynamics::new(&specs, WorldConfig::DEFAULT);
    let mut subs = Vec::new();
    d.next_state_with_substeps(&prev, Action::new(agent, kind), &mut subs);
    println!("start {:?}", prev.poses);
    let rec = st["substeps_xy_angle_per_object"].as_array().unwrap();
    for j in 0..5 {
        for i in 0..specs.len() {
            let r = &rec[i][j];
            let s = subs[j].poses[i];
            println!(
                "sub {j} o{i} rec ({:.5},{:.5},{:.5}) sim ({:.5},{:.5},{:.5})",
                r[0].as_f64().unwrap(), r[1].as_f64().unwrap(), r[2].as_f64().unwrap(), s.x, s.y, s.angle
            );
        }
    }
}

#[test]
fn explore_circle_push() {
    let specs = [ObjectSpec::new(Shape::Circle, Color::Blue), ObjectSpec::new(Shape::Circle, Color::Red)];
    let mut w = World::new(&specs, WorldConfig::DEFAULT);
    w.set_state(&State::new(vec![Pose::new(12.0, 12.0, 0.0), Pose::new(13.7, 12.0, 0.0)]));
    for k in 0..5 {
        let s = w.step(Action::new(0, Move::Right));
        println!("step {k}: {:.5} {:.5}  gap {:.5}", s.poses[0].x - 12.0, s.poses[1].x - 13.7, s.poses[1].x - s.poses[0].x);
    }
}

#[test]
fn explore_timing() {
    let specs: Vec<ObjectSpec> = [Shape::Circle, Shape::Trapezoid, Shape::Square, Shape::Rectangle]
        .iter().map(|&s| ObjectSpec::new(s, Color::Blue)).collect();
    let state = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(14.0, 10.0, 0.3), Pose::new(18.0, 14.0, 0.0), Pose::new(12.0, 16.0, 1.0)]);
    let mut d = Dynamics::new(&specs, WorldConfig::DEFAULT);
    let n = 2000;
    let t = std::time::Instant::now();
    for i in 0..n {
        std::hint::black_box(d.next_state(&state, Action::new(i % 4, Move::ALL[i % 11])));
    }
    println!("free next_state: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
    let contact = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(11.7, 10.0, 0.0), Pose::new(18.0, 14.0, 0.0), Pose::new(23.0, 16.0, 0.0)]);
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(d.next_state(&contact, Action::new(0, Move::Right)));
    }
    println!("push next_state: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
    let t = std::time::Instant::now();
    for _ in 0..200 {
        std::hint::black_box(d.successors(&state, &[0, 1, 2, 3]));
    }
    println!("44 successors: {:.1} us", t.elapsed().as_secs_f64() * 1e6 / 200.0);
}

#[test]
fn explore_timing_push() {
    let specs: Vec<ObjectSpec> = [Shape::Circle, Shape::Trapezoid, Shape::Square, Shape::Rectangle]
        .iter().map(|&s| ObjectSpec::new(s, Color::Blue)).collect();
    let mut d = Dynamics::new(&specs, WorldConfig::DEFAULT);
    let n = 3000;
    let contact = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(11.7, 10.0, 0.0), Pose::new(18.0, 14.0, 0.0), Pose::new(23.0, 16.0, 0.0)]);
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(d.next_state(&contact, Action::new(0, Move::Right)));
    }
    println!("push next_state: {:.2} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
}
