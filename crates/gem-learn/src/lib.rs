//! Learning side of GEM: the graph reward network, graph hypotheses and their equivalence
//! mappings, M-AIRL, the GEM refinement loop, and the experimenter's scoring.
//!
//! This crate knows nothing of files, the CLI or the web app; it works on `watchmove` types.
//! The learner's modules never read a task's [`watchmove::Goal`]: only [`oracle`]'s simulated
//! oracle and [`scoring`] (the experimenter's side) do.
#![warn(missing_docs)]

pub mod gem;
pub mod goal_search;
pub mod graph;
pub mod inquiry;
pub mod mairl;
pub mod mappings;
pub mod nn;
pub mod oracle;
pub mod proposal;
pub mod request;
pub mod reward;
pub mod scoring;
pub mod seed;
