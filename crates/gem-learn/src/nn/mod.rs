//! The graph reward network of GEM: an edge MLP scored over the ordered pairs of a graph's
//! edges, `R(s | G) = mean over pairs (i, j) of MLP([x_i ‖ x_j])`, with a hand-written
//! forward and backward pass, Adam with gradient clipping, the fine-tune losses and
//! safetensors checkpoints.
//!
//! A fine-tune step:
//!
//! ```
//! use gem_learn::nn::{
//!     clip_grad_norm, ranking_loss, regression_loss, Adam, AdamConfig, EdgeBatch, EdgeMlp,
//!     EdgeMlpConfig, Gradients, Workspace,
//! };
//! use rand::SeedableRng;
//!
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let mut net = EdgeMlp::<f32>::new(EdgeMlpConfig::default(), &mut rng).unwrap();
//! let mut adam = Adam::new(AdamConfig::with_lr(3e-4), &net);
//! let mut grads = Gradients::zeros_like(&net);
//! let mut ws = Workspace::new();
//!
//! // Two states of two objects on the graph {0-1}: regression target 1 for the first, and
//! // the ranking "first above second".
//! let objects = [0.0f32, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
//!                3.0, 1.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
//! let mut other = objects;
//! other[13] = 9.0;
//! let states = [objects, other].concat();
//! let batch = EdgeBatch::from_states(&states, 2, &[(0, 1), (1, 0)]);
//!
//! let mut rewards = [0.0; 2];
//! let mut d_rewards = [0.0; 2];
//! net.forward(&batch, &mut ws, &mut rewards);
//! let (first, second) = d_rewards.split_at_mut(1);
//! let loss = regression_loss(&rewards[..1], &[1.0], first)
//!     + ranking_loss(&rewards[1..], &rewards[..1], 0.0, second, first);
//! grads.zero();
//! net.backward(&batch, &mut ws, &d_rewards, &mut grads);
//! clip_grad_norm(&mut grads, 1.0);
//! adam.step(&mut net, &grads).unwrap();
//! assert!(loss.is_finite());
//! ```

mod adam;
mod checkpoint;
mod edges;
mod error;
mod finetune;
mod float;
mod kernels;
mod loss;
mod mlp;

pub use adam::{clip_grad_norm, Adam, AdamConfig};
pub use checkpoint::{bias_name, weight_name};
pub use edges::{EdgeBatch, EdgeInput, EDGE_FEATURES, OFFSET_BOUND};
pub use error::NnError;
pub use finetune::{FineTuneConfig, FineTuner, StepReport};
pub use float::Float;
pub use loss::{ranking_loss, regression_loss};
pub use mlp::{EdgeMlp, EdgeMlpConfig, Gradients, KernelChoice, Workspace};
