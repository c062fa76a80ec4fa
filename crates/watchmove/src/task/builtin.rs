//! The nine built-in tasks of the paper, embedded in the binary from `tasks/taskN.toml`.

use super::definition::{DemoSource, Loaded, Task};
use super::error::TaskError;
use super::parse;
use crate::planner::DemoMove;

const NAMES: [&str; 9] = [
    "task1", "task2", "task3", "task4", "task5", "task6", "task7", "task8", "task9",
];

const SOURCES: [&str; 9] = [
    include_str!("../../tasks/task1.toml"),
    include_str!("../../tasks/task2.toml"),
    include_str!("../../tasks/task3.toml"),
    include_str!("../../tasks/task4.toml"),
    include_str!("../../tasks/task5.toml"),
    include_str!("../../tasks/task6.toml"),
    include_str!("../../tasks/task7.toml"),
    include_str!("../../tasks/task8.toml"),
    include_str!("../../tasks/task9.toml"),
];

/// The recorded demonstration shipped beside each built-in task (`tasks/taskN.demo.json`, the
/// task's moves planned with [`crate::planner::BUILTIN_DEMO_SEED`]), in task order. `builtin`
/// checks each against its task (goal included) and uses it instead of planning, so a run never
/// re-plans; `tests/demos_shipped.rs` re-plans them and compares.
const RECORDED_DEMOS: [Option<&str>; 9] = [
    Some(include_str!("../../tasks/task1.demo.json")),
    Some(include_str!("../../tasks/task2.demo.json")),
    Some(include_str!("../../tasks/task3.demo.json")),
    Some(include_str!("../../tasks/task4.demo.json")),
    Some(include_str!("../../tasks/task5.demo.json")),
    Some(include_str!("../../tasks/task6.demo.json")),
    Some(include_str!("../../tasks/task7.demo.json")),
    Some(include_str!("../../tasks/task8.demo.json")),
    Some(include_str!("../../tasks/task9.demo.json")),
];

/// The planner moves of a built-in task (`task5` or `5`) as its file gives them, also when a
/// recorded demonstration is shipped (the recording is these moves planned with
/// [`crate::planner::BUILTIN_DEMO_SEED`]).
pub fn builtin_moves(name: &str) -> Option<Vec<DemoMove>> {
    let i = position(name)?;
    let no_files = |file: &str| Err(format!("built-in tasks cannot refer to files (`{file}`)"));
    match parse::parse(SOURCES[i], NAMES[i], &no_files)
        .ok()?
        .task
        .scenario
        .demo
    {
        DemoSource::Moves(moves) => Some(moves),
        DemoSource::Recorded(_) | DemoSource::FromGoal(_) => None,
    }
}

/// Position of a built-in task given as `task5` or `5`.
fn position(name: &str) -> Option<usize> {
    NAMES
        .iter()
        .position(|&n| n == name || n.strip_prefix("task") == Some(name))
}

fn unknown(name: &str) -> TaskError {
    TaskError::UnknownTask {
        name: name.to_string(),
        expected: NAMES.join(", "),
        count: NAMES.len(),
    }
}

/// The names of the built-in tasks, in order (`task1` … `task9`).
pub fn builtin_names() -> &'static [&'static str] {
    &NAMES
}

/// The task file of a built-in task (`task5` or `5`), exactly as shipped; parsing it gives the
/// task with its planner moves even when a recorded demonstration is shipped too.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    position(name).map(|i| SOURCES[i])
}

/// The recorded demonstration (JSON) shipped with a built-in task, if there is one.
pub fn builtin_demo_json(name: &str) -> Option<&'static str> {
    position(name).and_then(|i| RECORDED_DEMOS[i])
}

/// A built-in task (`task5` or `5`) and its warnings. When a recorded demonstration is shipped
/// for it, the task's demonstration is that recording, checked like a `[demo] file`.
pub fn load_builtin(name: &str) -> Result<Loaded, TaskError> {
    let i = position(name).ok_or_else(|| unknown(name))?;
    let canonical = NAMES[i];
    let origin = format!("{canonical}.toml");
    // A built-in file names no demo file, so the reader is never called.
    let no_files = |file: &str| Err(format!("built-in tasks cannot refer to files (`{file}`)"));
    let mut loaded = parse::parse(SOURCES[i], &origin, &no_files)?;
    if let Some(json) = RECORDED_DEMOS[i] {
        let file = format!("{canonical}.demo.json");
        let (demo, warnings) = parse::check_embedded_demo(&loaded, json, &file, &origin)?;
        loaded.task.scenario.demo = DemoSource::Recorded(demo);
        loaded.warnings.extend(warnings);
    }
    Ok(loaded)
}

/// A built-in task by name (`task5` or `5`); an unknown name is an error listing the valid ones.
pub fn builtin(name: &str) -> Result<Task, TaskError> {
    load_builtin(name).map(|loaded| loaded.task)
}
