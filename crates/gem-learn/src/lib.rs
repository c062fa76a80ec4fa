//! Learning side of GEM: the graph reward network, graph hypotheses and their equivalence
//! mappings, M-AIRL and the GEM refinement loop.
//!
//! This crate knows nothing of files, the CLI or the web app; it works on `watchmove` types.
#![warn(missing_docs)]

pub mod evaluation;
pub mod gem;
pub mod graph;
pub mod mairl;
pub mod mappings;
pub mod nn;
pub mod oracle;
pub mod proposal;
pub mod request;
pub mod seed;
