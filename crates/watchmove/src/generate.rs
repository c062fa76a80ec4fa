//! Random tasks in the public task format, for measuring generalisation beyond the nine paper
//! tasks: random objects (look-alikes allowed), random feasible layouts, a random goal made by
//! construction, and a demonstration planned from the goal.
//!
//! Task `index` of seed `seed` is drawn from its own ChaCha8 stream (stream `index` of the key
//! of `seed`), so it is the same whatever the number of tasks asked for, and the same seed
//! always gives the same bytes ([`Task::to_toml`]). A draw is kept only when it passes every
//! check the task must meet, else the next draw of the same stream is tried:
//! - the goal: 1–3 relations, each of a kind drawn from all eight with a random pair of
//!   objects and, for `distance` and `farther_than`, a random value; no two with the same
//!   meaning and no sound contradiction ([`crate::reach::contradiction`]); a feasible state
//!   deep inside it is built relation by relation ([`crate::reach::construct`]), which proves it
//!   satisfiable;
//! - the layouts: the train layout and [`GeneratorConfig::tests`] test layouts, uniform and
//!   feasible, centres rounded to the centimetre, none of which satisfies the goal, and the
//!   train layout at least [`MIN_DEMO_DISPLACEMENT`] from its demonstration's target;
//! - reachable: the demonstration the loader will plan from the goal (the same search and seed)
//!   carries out and ends in a goal state, and from every test layout the oracle line's search
//!   finds a goal state and the expert drives the objects there.

use crate::feasibility::Feasibility;
use crate::goal::Goal;
use crate::planner::{self, drive_to, PlannerConfig, BUILTIN_DEMO_SEED};
use crate::reach::{construct, contradiction, goal_state, nearest_goal_state, SearchConfig};
use crate::relation::{Relation, RelationKind};
use crate::sampler;
use crate::shape::{Color, ObjectSpec, Shape};
use crate::state::{Pose, State};
use crate::task::{
    DemoSource, Scenario, Task, GOAL_MOVE_TOLERANCE, GOAL_TARGET_MARGIN, GOAL_TARGET_SEED,
};
use crate::world::WorldConfig;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Fewest objects a generated task may have.
pub const MIN_OBJECTS: usize = 2;
/// Most objects a generated task may have.
pub const MAX_OBJECTS: usize = 8;
/// The least total distance the demonstration must move the objects (m).
pub const MIN_DEMO_DISPLACEMENT: f64 = 3.0;
/// Draws per task before giving up.
pub const ATTEMPTS: usize = 200;

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeneratorConfig {
    /// Fewest and most objects per task (inclusive).
    pub objects: (usize, usize),
    /// Fewest and most goal relations per task (inclusive).
    pub relations: (usize, usize),
    /// Test layouts per task.
    pub tests: usize,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            objects: (3, 5),
            relations: (1, 3),
            tests: 3,
        }
    }
}

/// Why no task was generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GenerateError {
    /// The configuration asks for something impossible.
    #[error("{0}")]
    BadConfig(String),
    /// Every draw failed a check.
    #[error("task {index} of seed {seed}: no draw passed every check after {ATTEMPTS} attempts")]
    Exhausted {
        /// The seed.
        seed: u64,
        /// The task's index.
        index: usize,
    },
}

impl GeneratorConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), GenerateError> {
        let (lo, hi) = self.objects;
        if !(MIN_OBJECTS <= lo && lo <= hi && hi <= MAX_OBJECTS) {
            return Err(GenerateError::BadConfig(format!(
                "objects {lo}-{hi}: need {MIN_OBJECTS} <= min <= max <= {MAX_OBJECTS}"
            )));
        }
        let (lo, hi) = self.relations;
        if !(1 <= lo && lo <= hi && hi <= 3) {
            return Err(GenerateError::BadConfig(format!(
                "relations {lo}-{hi}: need 1 <= min <= max <= 3"
            )));
        }
        if self.tests == 0 {
            return Err(GenerateError::BadConfig(
                "a task needs at least one test layout".to_string(),
            ));
        }
        Ok(())
    }
}

/// The name of task `index` of seed `seed`.
pub fn task_name(seed: u64, index: usize) -> String {
    format!("gen-{seed}-{index:03}")
}

/// Task `index` of seed `seed` (see the module documentation). Its demonstration source is
/// [`DemoSource::FromGoal`] with the moves the loader derives from its file.
pub fn generate(seed: u64, index: usize, config: &GeneratorConfig) -> Result<Task, GenerateError> {
    config.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    for _ in 0..ATTEMPTS {
        if let Some(task) = draw(seed, index, config, &mut rng) {
            return Ok(task);
        }
    }
    Err(GenerateError::Exhausted { seed, index })
}

/// One draw; `None` when it fails a check.
fn draw(seed: u64, index: usize, config: &GeneratorConfig, rng: &mut ChaCha8Rng) -> Option<Task> {
    let world = WorldConfig::DEFAULT;
    let n = rng.gen_range(config.objects.0..=config.objects.1);
    let objects: Vec<ObjectSpec> = (0..n)
        .map(|_| {
            ObjectSpec::new(
                Shape::ALL[rng.gen_range(0..Shape::ALL.len())],
                Color::ALL[rng.gen_range(0..Color::ALL.len())],
            )
        })
        .collect();
    let feasibility = Feasibility::new(&objects, world);
    let goal = draw_goal(&objects, &feasibility, config, rng)?;
    let template = State::new(vec![Pose::default(); n]);
    let mut layouts = Vec::with_capacity(1 + config.tests);
    for _ in 0..=config.tests {
        layouts.push(draw_layout(&feasibility, &template, &goal, rng)?);
    }
    let train = layouts.remove(0);
    // The demonstration exactly as the loader will plan it.
    let mut search_rng = ChaCha8Rng::seed_from_u64(GOAL_TARGET_SEED);
    let target = goal_state(
        &goal,
        &feasibility,
        &train,
        GOAL_TARGET_MARGIN,
        &SearchConfig::default(),
        &mut search_rng,
    )
    .ok()?;
    // A demonstration of a step or two shows the learner next to nothing.
    if target.displacement < MIN_DEMO_DISPLACEMENT {
        return None;
    }
    let moves = planner::moves_to(
        &train,
        &target.state,
        &goal.involved_objects(),
        GOAL_MOVE_TOLERANCE,
    );
    let scenario = Scenario {
        name: task_name(seed, index),
        description: Some(format!("Generated task {index} of seed {seed}")),
        objects,
        world,
        train,
        tests: layouts,
        demo: DemoSource::FromGoal(moves),
        demo_max_steps: None,
        budget: None,
    };
    let demo = scenario.demonstration(BUILTIN_DEMO_SEED).ok()?;
    if !goal.holds(demo.last()) {
        return None;
    }
    for test in &scenario.tests {
        let reached = nearest_goal_state(&goal, &feasibility, test, &SearchConfig::default(), rng)?;
        // Driven to within the tolerance of a state on the goal's edge, the objects may end
        // just outside it; what counts is that the expert gets them there.
        drive_to(
            &scenario.objects,
            world,
            test,
            &reached.state,
            GOAL_MOVE_TOLERANCE,
            BUILTIN_DEMO_SEED,
            &PlannerConfig::default(),
        )
        .ok()?;
    }
    Some(Task::new(scenario, goal))
}

/// A goal of random relations that a feasible state satisfies deeply; `None` when the draw
/// repeats itself, contradicts itself or cannot be built.
fn draw_goal(
    objects: &[ObjectSpec],
    feasibility: &Feasibility,
    config: &GeneratorConfig,
    rng: &mut ChaCha8Rng,
) -> Option<Goal> {
    let n = objects.len();
    let k = rng.gen_range(config.relations.0..=config.relations.1);
    let mut relations: Vec<Relation> = Vec::with_capacity(k);
    for _ in 0..k {
        let kind = match rng.gen_range(0..8) {
            0 => RelationKind::RightOf,
            1 => RelationKind::LeftOf,
            2 => RelationKind::Above,
            3 => RelationKind::Below,
            4 => RelationKind::Close,
            // Half-metre steps, as a person would write them.
            5 => RelationKind::Distance(f64::from(rng.gen_range(4..=16u8)) / 2.0),
            6 => RelationKind::FartherThan(f64::from(rng.gen_range(5..=16u8)) / 2.0),
            _ => RelationKind::Diagonal,
        };
        let a = rng.gen_range(0..n);
        let b = (a + rng.gen_range(1..n)) % n;
        let relation = Relation::new(kind, a, b);
        if relations.iter().any(|r| r.same_meaning(&relation)) {
            return None;
        }
        relations.push(relation);
    }
    let goal = Goal::new(relations).with_look_alikes(objects);
    if contradiction(&goal, feasibility).is_some() {
        return None;
    }
    let template = State::new(vec![Pose::default(); n]);
    let start = sampler::uniform(feasibility, &template, rng)?;
    construct(&goal, feasibility, &start, GOAL_TARGET_MARGIN, false, rng)?;
    Some(goal)
}

/// A uniform feasible layout, centres rounded to the centimetre, that does not satisfy the
/// goal.
fn draw_layout(
    feasibility: &Feasibility,
    template: &State,
    goal: &Goal,
    rng: &mut ChaCha8Rng,
) -> Option<State> {
    (0..50).find_map(|_| {
        let mut layout = sampler::uniform(feasibility, template, rng)?;
        for p in &mut layout.poses {
            p.x = (p.x * 100.0).round() / 100.0;
            p.y = (p.y * 100.0).round() / 100.0;
        }
        (feasibility.is_feasible(&layout) && !goal.holds(&layout)).then_some(layout)
    })
}
