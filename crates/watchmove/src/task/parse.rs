//! The validating reader of task files. It walks the parsed TOML table by hand rather than
//! through serde derives so that every message can name the exact key path (`object[1].shape`,
//! `demo.moves[0].to`) and say what was expected there.

use super::definition::{
    failing_relations, DemoSource, Loaded, Scenario, Task, DEMO_START_TOLERANCE, FORMAT_VERSION,
    GOAL_MOVE_TOLERANCE, GOAL_TARGET_MARGIN, GOAL_TARGET_SEED, MAX_DEMO_STEPS, MAX_MOVE_TOLERANCE,
    MAX_NAME_LEN, MAX_OBJECT_SIZE, MIN_OBJECT_SIZE,
};
use super::error::TaskError;
use crate::demo::{pose_from_slice, Demonstration};
use crate::feasibility::{Feasibility, Infeasible};
use crate::goal::Goal;
use crate::planner::{moves_to, DemoMove, DEFAULT_MOVE_TOLERANCE};
use crate::reach::{goal_state, SearchConfig};
use crate::relation::{Relation, RelationKind};
use crate::shape::{Color, ObjectSpec, Shape, DEFAULT_SIZE};
use crate::state::{Pose, State};
use crate::world::{Rect, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use toml::{Table, Value};

type Result<T> = std::result::Result<T, TaskError>;

/// Reads a recorded demonstration's text given the `file` value; the error is a human message.
pub(super) type DemoReader<'a> = dyn Fn(&str) -> std::result::Result<String, String> + 'a;

const TOP_KEYS: &[&str] = &[
    "format",
    "name",
    "description",
    "world",
    "budget",
    "object",
    "train",
    "test",
    "demo",
    "goal",
];
const WORLD_KEYS: &[&str] = &["walls", "bounds"];
const BUDGET_KEYS: &[&str] = &["queries"];
const OBJECT_KEYS: &[&str] = &["shape", "color", "size"];
const LAYOUT_KEYS: &[&str] = &["init"];
const DEMO_KEYS: &[&str] = &["moves", "file", "from", "max_steps"];
const MOVE_KEYS: &[&str] = &["object", "to", "within"];
const GOAL_KEYS: &[&str] = &["relation", "a", "b", "value"];

/// Spellings people are likely to use for a key of a different name.
const KEY_ALIASES: &[(&str, &str)] = &[
    ("colour", "color"),
    ("objects", "object"),
    ("tests", "test"),
    ("goals", "goal"),
    ("relations", "goal"),
    ("demonstration", "demo"),
    ("move", "moves"),
    ("init_state", "init"),
    ("target", "to"),
];

/// Parses and validates a task file's text.
pub(super) fn parse(text: &str, origin: &str, read_demo: &DemoReader<'_>) -> Result<Loaded> {
    let doc: Table = text.parse().map_err(|e| syntax_error(origin, text, &e))?;
    let mut checker = Checker {
        origin,
        warnings: Vec::new(),
    };
    let task = checker.task(&doc, read_demo)?;
    Ok(Loaded {
        task,
        warnings: checker.warnings,
    })
}

fn syntax_error(origin: &str, text: &str, error: &toml::de::Error) -> TaskError {
    let (line, column) = match error.span() {
        Some(span) => line_and_column(text, span.start),
        None => (1, 1),
    };
    // The parser's message may span several lines; one line reads better after the prefix.
    let message = error
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    TaskError::Syntax {
        origin: origin.to_string(),
        line,
        column,
        message,
    }
}

/// 1-based line and character column of a byte offset.
fn line_and_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// `parent.key`, or `key` at the top level.
fn join(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

fn describe(value: &Value) -> String {
    match value {
        Value::String(s) => format!("the string \"{}\"", s.escape_debug()),
        Value::Integer(i) => format!("the integer {i}"),
        Value::Float(f) => format!("the float {f}"),
        Value::Boolean(b) => format!("the boolean {b}"),
        Value::Datetime(_) => "a date-time".to_string(),
        Value::Array(_) => "an array".to_string(),
        Value::Table(_) => "a table".to_string(),
    }
}

fn fmt_rect(r: &Rect) -> String {
    format!("[{}, {}, {}, {}]", r.x_min, r.y_min, r.x_max, r.y_max)
}

/// Levenshtein distance, for "did you mean" hints on short key names.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// The allowed key a misspelt `key` most likely meant: a known alias, or a near spelling.
fn suggestion<'k>(key: &str, allowed: &[&'k str]) -> Option<&'k str> {
    let alias = KEY_ALIASES
        .iter()
        .find(|(alias, _)| *alias == key)
        .map(|(_, target)| *target);
    allowed
        .iter()
        .copied()
        .find(|k| Some(*k) == alias)
        .or_else(|| {
            allowed
                .iter()
                .copied()
                .find(|k| k.len() > 2 && edit_distance(key, k) <= 2)
        })
}

struct Checker<'a> {
    origin: &'a str,
    warnings: Vec<String>,
}

impl Checker<'_> {
    fn invalid(&self, key: &str, message: impl Into<String>) -> TaskError {
        TaskError::Invalid {
            origin: self.origin.to_string(),
            key: key.to_string(),
            message: message.into(),
        }
    }

    fn warn(&mut self, key: &str, message: impl std::fmt::Display) {
        self.warnings
            .push(format!("{}: {key}: {message}", self.origin));
    }

    // ----- generic typed access -----

    fn reject_unknown_keys(&self, table: &Table, path: &str, allowed: &[&str]) -> Result<()> {
        match table.keys().find(|k| !allowed.contains(&k.as_str())) {
            None => Ok(()),
            Some(key) => {
                let hint = suggestion(key, allowed)
                    .map(|s| format!("; did you mean `{s}`?"))
                    .unwrap_or_default();
                Err(self.invalid(
                    &join(path, key),
                    format!(
                        "unknown key (expected one of: {}){hint}",
                        allowed.join(", ")
                    ),
                ))
            }
        }
    }

    fn required<'t>(&self, table: &'t Table, path: &str, key: &str) -> Result<&'t Value> {
        table
            .get(key)
            .ok_or_else(|| self.invalid(&join(path, key), "missing required key"))
    }

    fn table<'t>(&self, value: &'t Value, key: &str, header: &str) -> Result<&'t Table> {
        value.as_table().ok_or_else(|| {
            self.invalid(
                key,
                format!("expected a table ({header}), got {}", describe(value)),
            )
        })
    }

    /// An array of tables (`[[key]]` sections or an inline array of `{...}`), each with only
    /// `allowed` keys, with at least `min` entries.
    fn table_array<'t>(
        &self,
        value: &'t Value,
        key: &str,
        allowed: &[&str],
        min: usize,
    ) -> Result<Vec<&'t Table>> {
        let items = value.as_array().ok_or_else(|| {
            self.invalid(
                key,
                format!(
                    "expected an array of tables ([[{key}]] sections), got {}",
                    describe(value)
                ),
            )
        })?;
        if items.len() < min {
            return Err(self.invalid(
                key,
                format!(
                    "needs at least {min} {}, got {}",
                    if min == 1 { "entry" } else { "entries" },
                    items.len()
                ),
            ));
        }
        items
            .iter()
            .enumerate()
            .map(|(i, item)| {
                let path = format!("{key}[{i}]");
                let table = item.as_table().ok_or_else(|| {
                    self.invalid(&path, format!("expected a table, got {}", describe(item)))
                })?;
                self.reject_unknown_keys(table, &path, allowed)?;
                Ok(table)
            })
            .collect()
    }

    fn string<'t>(&self, value: &'t Value, key: &str) -> Result<&'t str> {
        value
            .as_str()
            .ok_or_else(|| self.invalid(key, format!("expected a string, got {}", describe(value))))
    }

    fn integer(&self, value: &Value, key: &str) -> Result<i64> {
        value.as_integer().ok_or_else(|| {
            self.invalid(key, format!("expected an integer, got {}", describe(value)))
        })
    }

    fn number(&self, value: &Value, key: &str) -> Result<f64> {
        let number = match value {
            Value::Integer(i) => *i as f64,
            Value::Float(f) => *f,
            other => {
                return Err(self.invalid(key, format!("expected a number, got {}", describe(other))))
            }
        };
        if number.is_finite() {
            Ok(number)
        } else {
            Err(self.invalid(key, format!("expected a finite number, got {number}")))
        }
    }

    /// The numbers of an array, or `None` when it is not an array of finite numbers.
    fn finite_numbers(value: &Value) -> Option<Vec<f64>> {
        value
            .as_array()?
            .iter()
            .map(|v| match v {
                Value::Integer(i) => Some(*i as f64),
                Value::Float(f) if f.is_finite() => Some(*f),
                _ => None,
            })
            .collect()
    }

    fn object_index(&self, value: &Value, key: &str, num_objects: usize) -> Result<usize> {
        let index = value.as_integer().ok_or_else(|| {
            self.invalid(
                key,
                format!(
                    "expected an object index (an integer), got {}",
                    describe(value)
                ),
            )
        })?;
        usize::try_from(index)
            .ok()
            .filter(|&i| i < num_objects)
            .ok_or_else(|| {
                self.invalid(
                    key,
                    format!(
                        "object {index} does not exist (the task has {num_objects} objects, \
                         numbered 0 to {})",
                        num_objects.saturating_sub(1)
                    ),
                )
            })
    }

    // ----- the sections -----

    fn task(&mut self, doc: &Table, read_demo: &DemoReader<'_>) -> Result<Task> {
        // The version comes first: a file from a newer format should be reported as such, not
        // as a list of unknown keys.
        let format = self.integer(self.required(doc, "", "format")?, "format")?;
        if format != FORMAT_VERSION {
            return Err(self.invalid(
                "format",
                format!("unsupported format {format} (this program reads format {FORMAT_VERSION})"),
            ));
        }
        self.reject_unknown_keys(doc, "", TOP_KEYS)?;
        let name = self.name(doc)?;
        let description = match doc.get("description") {
            None => None,
            Some(v) => Some(self.string(v, "description")?.to_string()),
        };
        let world = self.world(doc)?;
        let budget = self.budget(doc)?;
        let objects = self.objects(doc)?;
        let feasibility = Feasibility::new(&objects, world);

        let train_table = self.table(self.required(doc, "", "train")?, "train", "[train]")?;
        self.reject_unknown_keys(train_table, "train", LAYOUT_KEYS)?;
        let train = self.layout(train_table, "train", objects.len(), &feasibility, &world)?;

        let test_tables =
            self.table_array(self.required(doc, "", "test")?, "test", LAYOUT_KEYS, 1)?;
        let tests = test_tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                self.layout(
                    t,
                    &format!("test[{i}]"),
                    objects.len(),
                    &feasibility,
                    &world,
                )
            })
            .collect::<Result<Vec<_>>>()?;

        let goal = self.goal(doc, &objects)?;
        if let Some(c) = crate::reach::contradiction(&goal, &feasibility) {
            return Err(self.invalid("goal", format!("no state can satisfy the goal: {c}")));
        }
        let planned_from_goal = self.plans_from_goal(doc)?;
        if goal.holds(&train) {
            if planned_from_goal {
                return Err(self.invalid(
                    "goal",
                    format!(
                        "already holds in train.init ({} {} there), so a demonstration \
                         planned from the goal would show nothing; move an object of the \
                         train layout",
                        goal.relations()
                            .iter()
                            .map(|r| r.to_string())
                            .collect::<Vec<_>>()
                            .join(", "),
                        if goal.relations().len() == 1 {
                            "holds"
                        } else {
                            "all hold"
                        }
                    ),
                ));
            }
            self.warn(
                "train.init",
                "already satisfies the goal, so the demonstration shows nothing",
            );
        }
        for (i, test) in tests.iter().enumerate() {
            if goal.holds(test) {
                self.warn(
                    &format!("test[{i}].init"),
                    "already satisfies the goal, so this test is trivial",
                );
            }
        }

        let (demo, demo_max_steps) =
            self.demo(doc, &name, &world, &train, &goal, &feasibility, read_demo)?;
        let scenario = Scenario {
            name,
            description,
            objects,
            world,
            train,
            tests,
            demo,
            demo_max_steps,
            budget,
        };
        Ok(Task::new(scenario, goal))
    }

    fn name(&self, doc: &Table) -> Result<String> {
        let name = self.string(self.required(doc, "", "name")?, "name")?;
        let valid_chars = name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
        if name.is_empty() || !valid_chars {
            return Err(self.invalid(
                "name",
                format!(
                    "`{}` is not a valid task name (use only a-z, 0-9, `_` and `-`)",
                    name.escape_debug()
                ),
            ));
        }
        if name.len() > MAX_NAME_LEN {
            return Err(self.invalid(
                "name",
                format!(
                    "is {} characters long, the limit is {MAX_NAME_LEN}",
                    name.len()
                ),
            ));
        }
        Ok(name.to_string())
    }

    fn world(&self, doc: &Table) -> Result<WorldConfig> {
        let Some(value) = doc.get("world") else {
            return Ok(WorldConfig::DEFAULT);
        };
        let table = self.table(value, "world", "[world]")?;
        self.reject_unknown_keys(table, "world", WORLD_KEYS)?;
        let walls = match table.get("walls") {
            None => WorldConfig::DEFAULT.walls,
            Some(v) => self.rect(v, "world.walls")?,
        };
        let bounds = match table.get("bounds") {
            None => WorldConfig::DEFAULT.bounds,
            Some(v) => self.rect(v, "world.bounds")?,
        };
        let inside = walls.contains(bounds.x_min, bounds.y_min)
            && walls.contains(bounds.x_max, bounds.y_max);
        if !inside {
            return Err(self.invalid(
                "world.bounds",
                format!(
                    "{} is not inside the walls {}",
                    fmt_rect(&bounds),
                    fmt_rect(&walls)
                ),
            ));
        }
        Ok(WorldConfig { walls, bounds })
    }

    fn rect(&self, value: &Value, key: &str) -> Result<Rect> {
        let numbers = Self::finite_numbers(value).filter(|n| n.len() == 4);
        let Some([x_min, y_min, x_max, y_max]) = numbers.map(|n| [n[0], n[1], n[2], n[3]]) else {
            return Err(self.invalid(
                key,
                "expected [x_min, y_min, x_max, y_max] of finite numbers",
            ));
        };
        let rect = Rect::new(x_min, y_min, x_max, y_max);
        if !rect.is_valid() {
            return Err(self.invalid(
                key,
                format!(
                    "{} is empty (needs x_min < x_max and y_min < y_max)",
                    fmt_rect(&rect)
                ),
            ));
        }
        Ok(rect)
    }

    fn budget(&self, doc: &Table) -> Result<Option<usize>> {
        let Some(value) = doc.get("budget") else {
            return Ok(None);
        };
        let table = self.table(value, "budget", "[budget]")?;
        self.reject_unknown_keys(table, "budget", BUDGET_KEYS)?;
        let key = "budget.queries";
        let queries = self.integer(self.required(table, "budget", "queries")?, key)?;
        match usize::try_from(queries) {
            Ok(n) if n >= 1 => Ok(Some(n)),
            _ => Err(self.invalid(key, format!("must be at least 1, got {queries}"))),
        }
    }

    fn objects(&self, doc: &Table) -> Result<Vec<ObjectSpec>> {
        let tables =
            self.table_array(self.required(doc, "", "object")?, "object", OBJECT_KEYS, 2)?;
        tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let path = format!("object[{i}]");
                let shape_key = join(&path, "shape");
                let shape: Shape = self
                    .string(self.required(t, &path, "shape")?, &shape_key)?
                    .parse()
                    .map_err(|e: crate::shape::UnknownName| {
                        self.invalid(&shape_key, e.to_string())
                    })?;
                let color_key = join(&path, "color");
                let color: Color = self
                    .string(self.required(t, &path, "color")?, &color_key)?
                    .parse()
                    .map_err(|e: crate::shape::UnknownName| {
                        self.invalid(&color_key, e.to_string())
                    })?;
                let size = match t.get("size") {
                    None => DEFAULT_SIZE,
                    Some(v) => {
                        let size_key = join(&path, "size");
                        let size = self.number(v, &size_key)?;
                        if !(MIN_OBJECT_SIZE..=MAX_OBJECT_SIZE).contains(&size) {
                            return Err(self.invalid(
                                &size_key,
                                format!(
                                    "{size} is out of range (an object's size R must be between \
                                     {MIN_OBJECT_SIZE} and {MAX_OBJECT_SIZE} metres)"
                                ),
                            ));
                        }
                        size
                    }
                };
                Ok(ObjectSpec { shape, color, size })
            })
            .collect()
    }

    /// The `init` of a `[train]` or `[[test]]` table: one pose per object, inside the bounds,
    /// and a feasible state.
    fn layout(
        &self,
        table: &Table,
        path: &str,
        expected: usize,
        feasibility: &Feasibility,
        world: &WorldConfig,
    ) -> Result<State> {
        let key = join(path, "init");
        let value = self.required(table, path, "init")?;
        let poses = value.as_array().ok_or_else(|| {
            self.invalid(
                &key,
                format!("expected an array of poses, got {}", describe(value)),
            )
        })?;
        if poses.len() != expected {
            return Err(self.invalid(
                &key,
                format!("has {} poses, the task has {expected} objects", poses.len()),
            ));
        }
        let mut state = State::new(Vec::with_capacity(poses.len()));
        for (i, raw) in poses.iter().enumerate() {
            let pose_key = format!("{key}[{i}]");
            let pose = Self::finite_numbers(raw)
                .and_then(|n| pose_from_slice(&n))
                .ok_or_else(|| {
                    self.invalid(
                        &pose_key,
                        "a pose must be [x, y] or [x, y, angle] of finite numbers",
                    )
                })?;
            if !world.bounds.contains(pose.x, pose.y) {
                return Err(self.invalid(
                    &pose_key,
                    format!(
                        "centre ({}, {}) is outside the bounds {}",
                        pose.x,
                        pose.y,
                        fmt_rect(&world.bounds)
                    ),
                ));
            }
            state.poses.push(pose);
        }
        feasibility
            .check(&state)
            .map_err(|why: Infeasible| self.invalid(&key, why.to_string()))?;
        Ok(state)
    }

    fn goal(&self, doc: &Table, objects: &[ObjectSpec]) -> Result<Goal> {
        let num_objects = objects.len();
        let tables = self.table_array(self.required(doc, "", "goal")?, "goal", GOAL_KEYS, 1)?;
        let mut relations: Vec<Relation> = Vec::with_capacity(tables.len());
        for (i, t) in tables.iter().enumerate() {
            let path = format!("goal[{i}]");
            let relation_key = join(&path, "relation");
            let name = self.string(self.required(t, &path, "relation")?, &relation_key)?;
            if !RelationKind::NAMES.contains(&name) {
                return Err(self.invalid(
                    &relation_key,
                    format!(
                        "unknown relation `{}` (expected one of: {})",
                        name.escape_debug(),
                        RelationKind::NAMES.join(", ")
                    ),
                ));
            }
            let a = self.object_index(
                self.required(t, &path, "a")?,
                &join(&path, "a"),
                num_objects,
            )?;
            let b = self.object_index(
                self.required(t, &path, "b")?,
                &join(&path, "b"),
                num_objects,
            )?;
            if a == b {
                return Err(self.invalid(
                    &path,
                    format!("relates object {a} to itself (`a` and `b` must differ)"),
                ));
            }
            let value_key = join(&path, "value");
            let value = t
                .get("value")
                .map(|v| self.number(v, &value_key))
                .transpose()?;
            let kind = RelationKind::from_parts(name, value)
                .map_err(|message| self.invalid(&value_key, message))?;
            let relation = Relation::new(kind, a, b);
            if let Some(j) = relations.iter().position(|r| r.same_meaning(&relation)) {
                return Err(self.invalid(
                    &path,
                    format!("`{relation}` repeats goal[{j}] `{}`", relations[j]),
                ));
            }
            relations.push(relation);
        }
        Ok(Goal::new(relations).with_look_alikes(objects))
    }

    /// Whether the demonstration is to be planned from the goal: no `[demo]`, or one with
    /// neither `moves` nor `file` (`from = "goal"` says so explicitly).
    fn plans_from_goal(&self, doc: &Table) -> Result<bool> {
        let Some(value) = doc.get("demo") else {
            return Ok(true);
        };
        let table = self.table(value, "demo", "[demo]")?;
        Ok(!table.contains_key("moves") && !table.contains_key("file"))
    }

    /// The planner moves of a demonstration planned from the goal (see
    /// [`DemoSource::FromGoal`]).
    fn goal_moves(
        &self,
        goal: &Goal,
        feasibility: &Feasibility,
        train: &State,
    ) -> Result<Vec<DemoMove>> {
        let mut rng = ChaCha8Rng::seed_from_u64(GOAL_TARGET_SEED);
        let target = goal_state(
            goal,
            feasibility,
            train,
            GOAL_TARGET_MARGIN,
            &SearchConfig::default(),
            &mut rng,
        )
        .map_err(|e| self.invalid("goal", e.to_string()))?;
        Ok(moves_to(
            train,
            &target.state,
            &goal.involved_objects(),
            GOAL_MOVE_TOLERANCE,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn demo(
        &mut self,
        doc: &Table,
        name: &str,
        world: &WorldConfig,
        train: &State,
        goal: &Goal,
        feasibility: &Feasibility,
        read_demo: &DemoReader<'_>,
    ) -> Result<(DemoSource, Option<usize>)> {
        let empty = Table::new();
        let table = match doc.get("demo") {
            None => &empty,
            Some(value) => self.table(value, "demo", "[demo]")?,
        };
        self.reject_unknown_keys(table, "demo", DEMO_KEYS)?;
        let max_steps = self.max_steps(table)?;
        if let Some(from) = table.get("from") {
            let from = self.string(from, "demo.from")?;
            if from != "goal" {
                return Err(self.invalid(
                    "demo.from",
                    format!(
                        "unknown source `{}` (the only one is \"goal\"; for moves or a \
                         recorded file give `moves` or `file` instead)",
                        from.escape_debug()
                    ),
                ));
            }
            if table.contains_key("moves") || table.contains_key("file") {
                return Err(self.invalid(
                    "demo",
                    "has `from = \"goal\"` and `moves` or `file`; give exactly one way",
                ));
            }
        }
        match (table.get("moves"), table.get("file")) {
            (Some(_), Some(_)) => {
                Err(self.invalid("demo", "has both `moves` and `file`; give exactly one"))
            }
            (None, None) => {
                let moves = self.goal_moves(goal, feasibility, train)?;
                Ok((DemoSource::FromGoal(moves), max_steps))
            }
            (Some(moves), None) => {
                let moves = self.moves(moves, world, train.len())?;
                Ok((DemoSource::Moves(moves), max_steps))
            }
            (None, Some(file)) => {
                if max_steps.is_some() {
                    return Err(self.invalid(
                        "demo.max_steps",
                        "applies to planned demonstrations only, not to a recorded `file`",
                    ));
                }
                let file = self.string(file, "demo.file")?;
                if file.trim().is_empty() {
                    return Err(self.invalid("demo.file", "is empty"));
                }
                let text = read_demo(file).map_err(|why| {
                    self.invalid("demo.file", format!("cannot read `{file}`: {why}"))
                })?;
                let demo = self.recorded_demo(&text, file, name, world, train, goal)?;
                Ok((DemoSource::Recorded(demo), None))
            }
        }
    }

    fn max_steps(&self, table: &Table) -> Result<Option<usize>> {
        let Some(value) = table.get("max_steps") else {
            return Ok(None);
        };
        let key = "demo.max_steps";
        let steps = self.integer(value, key)?;
        match usize::try_from(steps) {
            Ok(n) if (1..=MAX_DEMO_STEPS).contains(&n) => Ok(Some(n)),
            _ => Err(self.invalid(
                key,
                format!("must lie between 1 and {MAX_DEMO_STEPS}, got {steps}"),
            )),
        }
    }

    fn moves(
        &self,
        value: &Value,
        world: &WorldConfig,
        num_objects: usize,
    ) -> Result<Vec<DemoMove>> {
        let tables = self.table_array(value, "demo.moves", MOVE_KEYS, 1)?;
        tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let path = format!("demo.moves[{i}]");
                let object = self.object_index(
                    self.required(t, &path, "object")?,
                    &join(&path, "object"),
                    num_objects,
                )?;
                let to_key = join(&path, "to");
                let to = Self::finite_numbers(self.required(t, &path, "to")?)
                    .filter(|n| n.len() == 2)
                    .map(|n| [n[0], n[1]])
                    .ok_or_else(|| self.invalid(&to_key, "expected [x, y] of finite numbers"))?;
                if !world.bounds.contains(to[0], to[1]) {
                    return Err(self.invalid(
                        &to_key,
                        format!(
                            "target ({}, {}) is outside the bounds {}",
                            to[0],
                            to[1],
                            fmt_rect(&world.bounds)
                        ),
                    ));
                }
                let within = match t.get("within") {
                    None => DEFAULT_MOVE_TOLERANCE,
                    Some(v) => {
                        let key = join(&path, "within");
                        let within = self.number(v, &key)?;
                        if !(within > 0.0 && within <= MAX_MOVE_TOLERANCE) {
                            return Err(self.invalid(
                                &key,
                                format!("must lie in (0, {MAX_MOVE_TOLERANCE}], got {within}"),
                            ));
                        }
                        within
                    }
                };
                Ok(DemoMove { object, to, within })
            })
            .collect()
    }

    /// Checks a recorded demonstration against the task (see the module documentation for what
    /// makes a valid trajectory). Errors are reported on `demo.file`.
    pub(super) fn recorded_demo(
        &mut self,
        text: &str,
        file: &str,
        name: &str,
        world: &WorldConfig,
        train: &State,
        goal: &Goal,
    ) -> Result<Demonstration> {
        let key = "demo.file";
        let fail = |message: String| self.invalid(key, format!("`{file}`: {message}"));
        let demo = Demonstration::from_json(text, train.len()).map_err(|e| fail(e.to_string()))?;
        if demo.states.len() < 2 {
            return Err(fail(
                "the demonstration has no step (only one state)".to_string(),
            ));
        }
        for (object, (got, want)) in demo.states[0].poses.iter().zip(&train.poses).enumerate() {
            if !poses_match(got, want) {
                return Err(fail(format!(
                    "the first state does not start at train.init: object {object} is at \
                     ({}, {}, {}), train.init has ({}, {}, {})",
                    got.x, got.y, got.angle, want.x, want.y, want.angle
                )));
            }
        }
        for (index, state) in demo.states.iter().enumerate() {
            if let Some(object) = state
                .poses
                .iter()
                .position(|p| !strictly_inside(&world.walls, p))
            {
                return Err(fail(format!(
                    "`states[{index}][{object}]` is not inside the walls {}",
                    fmt_rect(&world.walls)
                )));
            }
        }
        if let Some(failing) = failing_relations(goal, demo.last()) {
            return Err(fail(format!(
                "the demonstration's final state does not satisfy the goal ({failing} fails)"
            )));
        }
        let recorded_name = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.get("task").and_then(|t| t.as_str()).map(str::to_string));
        if let Some(recorded) = recorded_name.filter(|r| r != name) {
            self.warn(
                key,
                format!("`{file}` was recorded for task `{recorded}`, this task is `{name}`"),
            );
        }
        Ok(demo)
    }
}

fn poses_match(a: &Pose, b: &Pose) -> bool {
    (a.x - b.x).abs() <= DEMO_START_TOLERANCE
        && (a.y - b.y).abs() <= DEMO_START_TOLERANCE
        && (a.angle - b.angle).abs() <= DEMO_START_TOLERANCE
}

fn strictly_inside(r: &Rect, p: &Pose) -> bool {
    r.x_min < p.x && p.x < r.x_max && r.y_min < p.y && p.y < r.y_max
}

/// Entry point for the registry: checks an embedded recorded demonstration against an
/// already-loaded task, reporting problems as if it were the task's `demo.file`.
pub(super) fn check_embedded_demo(
    loaded: &Loaded,
    text: &str,
    file: &str,
    origin: &str,
) -> Result<(Demonstration, Vec<String>)> {
    let mut checker = Checker {
        origin,
        warnings: Vec::new(),
    };
    let scenario = &loaded.task.scenario;
    let demo = checker.recorded_demo(
        text,
        file,
        &scenario.name,
        &scenario.world,
        &scenario.train,
        loaded.task.goal(),
    )?;
    Ok((demo, checker.warnings))
}
