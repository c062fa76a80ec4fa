//! Watch&Move: a top-down 2D physics world in which a few rigid objects are pushed into spatial
//! arrangements, and the nine tasks of the GEM paper.
//!
//! This crate knows nothing of learning. A learner receives a [`Scenario`] (objects, layouts,
//! demonstration) and never a [`Goal`]; only the simulated oracle and the scorer hold one.
#![warn(missing_docs)]

pub mod action;
pub mod demo;
pub mod env;
pub mod feasibility;
pub mod generate;
pub mod goal;
pub mod physics;
pub mod planner;
pub mod reach;
pub mod relation;
pub mod render;
pub mod sampler;
pub mod shape;
pub mod state;
pub mod task;
pub mod vector;
pub mod world;

pub use action::{Action, Move, ACTIONS_PER_OBJECT};
pub use demo::Demonstration;
pub use feasibility::{Feasibility, Infeasible};
pub use goal::{Goal, Verdict};
pub use physics::{Dynamics, World};
pub use relation::{Relation, RelationKind};
pub use shape::{Color, ObjectSpec, Shape};
pub use state::{Pose, State, OBS_PER_OBJECT};
pub use task::{DemoMove, DemoSource, Loaded, Scenario, Task, TaskError};
pub use world::{Rect, WorldConfig};
