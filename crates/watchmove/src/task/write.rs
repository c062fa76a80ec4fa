//! The task-file writer: the inverse of the loader, for `gem` commands that save a task.

use super::definition::{DemoSource, Task, FORMAT_VERSION};
use crate::planner::DEFAULT_MOVE_TOLERANCE;
use crate::shape::DEFAULT_SIZE;
use crate::state::{Pose, State};
use crate::world::{Rect, WorldConfig};
use std::fmt::Write;

/// A number as TOML: integral values without a fraction (as people write them), anything else
/// in Rust's shortest round-trip form, which TOML reads back to the same `f64`.
fn number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

fn string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn pose(p: &Pose) -> String {
    if p.angle == 0.0 {
        format!("[{}, {}]", number(p.x), number(p.y))
    } else {
        format!("[{}, {}, {}]", number(p.x), number(p.y), number(p.angle))
    }
}

fn layout(state: &State) -> String {
    let poses: Vec<String> = state.poses.iter().map(pose).collect();
    format!("init = [{}]\n", poses.join(", "))
}

fn rect(r: &Rect) -> String {
    let edges: Vec<String> = r.to_array().iter().map(|&v| number(v)).collect();
    format!("[{}]", edges.join(", "))
}

pub(super) fn to_toml(task: &Task) -> String {
    let s = &task.scenario;
    // Writing to a String cannot fail, so the `fmt::Result`s below are ignored.
    let mut out = String::new();
    let _ = writeln!(out, "format = {}", FORMAT_VERSION);
    let _ = writeln!(out, "name = {}", string(&s.name));
    if let Some(description) = &s.description {
        let _ = writeln!(out, "description = {}", string(description));
    }
    if s.world != WorldConfig::DEFAULT {
        let _ = writeln!(out, "\n[world]");
        let _ = writeln!(out, "walls = {}", rect(&s.world.walls));
        let _ = writeln!(out, "bounds = {}", rect(&s.world.bounds));
    }
    if let Some(queries) = s.budget {
        let _ = writeln!(out, "\n[budget]\nqueries = {queries}");
    }
    for object in &s.objects {
        let _ = writeln!(out, "\n[[object]]");
        let _ = writeln!(out, "shape = {}", string(object.shape.name()));
        let _ = writeln!(out, "color = {}", string(object.color.name()));
        if object.size != DEFAULT_SIZE {
            let _ = writeln!(out, "size = {}", number(object.size));
        }
    }
    let _ = write!(out, "\n[train]\n{}", layout(&s.train));
    for test in &s.tests {
        let _ = write!(out, "\n[[test]]\n{}", layout(test));
    }
    let _ = writeln!(out, "\n[demo]");
    if let Some(steps) = s.demo_max_steps {
        let _ = writeln!(out, "max_steps = {steps}");
    }
    match &s.demo {
        DemoSource::FromGoal(_) => {
            let _ = writeln!(out, "from = \"goal\"");
        }
        DemoSource::Moves(moves) => {
            let _ = writeln!(out, "moves = [");
            for m in moves {
                let within = if m.within == DEFAULT_MOVE_TOLERANCE {
                    String::new()
                } else {
                    format!(", within = {}", number(m.within))
                };
                let _ = writeln!(
                    out,
                    "  {{ object = {}, to = [{}, {}]{within} }},",
                    m.object,
                    number(m.to[0]),
                    number(m.to[1])
                );
            }
            let _ = writeln!(out, "]");
        }
        DemoSource::Recorded(_) => {
            let _ = writeln!(out, "file = {}", string(&format!("{}.demo.json", s.name)));
        }
    }
    for relation in task.goal().relations() {
        let _ = writeln!(out, "\n[[goal]]");
        let _ = writeln!(out, "relation = {}", string(relation.kind.name()));
        let _ = writeln!(out, "a = {}\nb = {}", relation.a, relation.b);
        if let Some(value) = relation.kind.value() {
            let _ = writeln!(out, "value = {}", number(value));
        }
    }
    out
}
