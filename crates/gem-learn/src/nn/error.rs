//! Errors of the reward network: invalid configurations, bad checkpoints, diverged training.

/// What can go wrong when building, loading or training a network.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// The configuration cannot describe a network (e.g. zero width).
    #[error("invalid network configuration: {0}")]
    InvalidConfig(String),
    /// A flat parameter vector of the wrong length.
    #[error("expected {expected} parameters, got {found}")]
    ParameterCount {
        /// Number the configuration needs.
        expected: usize,
        /// Number supplied.
        found: usize,
    },
    /// The bytes are not a readable safetensors file.
    #[error("malformed safetensors data: {0}")]
    Safetensors(#[from] safetensors::SafeTensorError),
    /// A tensor the network needs is absent from the checkpoint.
    #[error("checkpoint lacks tensor `{0}`")]
    MissingTensor(String),
    /// The checkpoint holds a tensor that is not part of an edge MLP.
    #[error("checkpoint holds unexpected tensor `{0}`")]
    UnexpectedTensor(String),
    /// A tensor's shape does not fit the network.
    #[error("tensor `{name}` has shape {found:?}, expected {expected:?}")]
    ShapeMismatch {
        /// Tensor name.
        name: String,
        /// Shape the network needs.
        expected: Vec<usize>,
        /// Shape in the checkpoint.
        found: Vec<usize>,
    },
    /// A tensor is stored in an element type other than F32 or F64.
    #[error("tensor `{name}` has element type {dtype}, expected F32 or F64")]
    UnsupportedDtype {
        /// Tensor name.
        name: String,
        /// The element type found, as safetensors names it.
        dtype: String,
    },
    /// A parameter is NaN or infinite.
    #[error("tensor `{name}` holds a non-finite value")]
    NonFiniteParameter {
        /// Tensor name (`{2k}.weight` / `{2k}.bias`).
        name: String,
    },
    /// The training loss is NaN or infinite (the network's outputs diverged).
    #[error("non-finite loss {loss}")]
    NonFiniteLoss {
        /// The loss value.
        loss: f64,
    },
    /// A gradient is NaN or infinite, so an optimiser step would destroy the network.
    #[error("non-finite gradient (norm {norm})")]
    NonFiniteGradient {
        /// The gradients' total 2-norm (NaN or infinite).
        norm: f64,
    },
}
