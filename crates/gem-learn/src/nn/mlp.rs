//! The edge MLP: parameters, forward and backward passes, batched scoring.
//!
//! For an edge row `x = [x_i ‖ x_j]` (26 numbers) and `L` hidden layers of width `W`:
//!
//! ```text
//! h_0 = relu(W_0 x + b_0)                      W_0: W × 26
//! h_l = relu(W_l h_{l-1} + b_l),  l = 1..L-1   W_l: W × W
//! y   = w_L · h_{L-1} + b_L                    w_L: 1 × W
//! R(s) = (1/P) Σ_{p ∈ pairs(s)} y_p
//! ```
//!
//! (`x` is the row as given or, for an input that caps the centres' offset
//! ([`EdgeInput::BoundedOffset`]), the row with that offset scaled down to the cap, whose
//! Jacobian then carries `∂L/∂x` back to the row), and backward, from `g_s = ∂L/∂R(s)`:
//!
//! ```text
//! ∂L/∂y_p   = g_s / P
//! δ_{L-1}   = (∂L/∂y · w_L) ⊙ 1[h_{L-1} > 0]
//! ∂W_l      = Σ_p δ_l h_{l-1}ᵀ,  ∂b_l = Σ_p δ_l        (h_{-1} = x)
//! δ_{l-1}   = (W_lᵀ δ_l) ⊙ 1[h_{l-1} > 0]
//! ∂L/∂x     = W_0ᵀ δ_0
//! ```

use std::ops::Range;

use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use watchmove::OBS_PER_OBJECT;

use super::edges::{
    bound_offsets, bound_offsets_grad, EdgeBatch, EdgeInput, EDGE_FEATURES, FIRST_POSITION,
    ORIENTATIONS, SECOND_POSITION,
};
use super::error::NnError;
use super::float::Float;
use super::kernels::{Fixed, Gemm, Kernels};

/// Shape of an edge MLP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EdgeMlpConfig {
    /// Units per hidden layer (default 32).
    pub width: usize,
    /// Number of `Linear + ReLU` hidden layers before the final `Linear → 1` (default 4).
    pub hidden_layers: usize,
    /// What the first layer reads of an edge row (default: the two centres' offset capped at
    /// 10 m, colours and shapes — [`EdgeInput::BoundedOffset`]; the paper's network reads
    /// everything, [`EdgeInput::Absolute`], which is also what files written before this
    /// setting existed hold).
    #[serde(default)]
    pub input: EdgeInput,
}

impl Default for EdgeMlpConfig {
    fn default() -> Self {
        EdgeMlpConfig {
            width: 32,
            hidden_layers: 4,
            input: EdgeInput::BoundedOffset,
        }
    }
}

impl EdgeMlpConfig {
    /// The default shape with the first layer reading `input`.
    pub fn with_input(input: EdgeInput) -> Self {
        EdgeMlpConfig {
            input,
            ..EdgeMlpConfig::default()
        }
    }

    /// Checks that the configuration describes a network.
    pub fn validate(&self) -> Result<(), NnError> {
        if self.width == 0 {
            return Err(NnError::InvalidConfig("width must be positive".into()));
        }
        if self.hidden_layers == 0 {
            return Err(NnError::InvalidConfig(
                "at least one hidden layer is needed".into(),
            ));
        }
        Ok(())
    }

    /// Number of `Linear` layers (hidden layers plus the output layer).
    pub fn num_linear_layers(&self) -> usize {
        self.hidden_layers + 1
    }

    /// `(outputs, inputs)` of linear layer `layer` — PyTorch's weight shape.
    pub fn layer_shape(&self, layer: usize) -> (usize, usize) {
        assert!(layer <= self.hidden_layers, "layer {layer} out of range");
        let inputs = if layer == 0 {
            EDGE_FEATURES
        } else {
            self.width
        };
        let outputs = if layer == self.hidden_layers {
            1
        } else {
            self.width
        };
        (outputs, inputs)
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        (0..self.num_linear_layers())
            .map(|l| {
                let (outputs, inputs) = self.layer_shape(l);
                outputs * inputs + outputs
            })
            .sum()
    }

    /// Range of layer `layer`'s weight (row-major `[out, in]`) in the flat parameter vector.
    /// The flat order is `W_0, b_0, W_1, b_1, …`, PyTorch's state-dict order.
    pub fn weight_range(&self, layer: usize) -> Range<usize> {
        let start = self.layer_start(layer);
        let (outputs, inputs) = self.layer_shape(layer);
        start..start + outputs * inputs
    }

    /// Range of layer `layer`'s bias in the flat parameter vector.
    pub fn bias_range(&self, layer: usize) -> Range<usize> {
        let (outputs, _) = self.layer_shape(layer);
        let start = self.weight_range(layer).end;
        start..start + outputs
    }

    fn layer_start(&self, layer: usize) -> usize {
        (0..layer)
            .map(|l| {
                let (outputs, inputs) = self.layer_shape(l);
                outputs * inputs + outputs
            })
            .sum()
    }
}

/// Which implementation of the layer loops to run. All choices compute the same function;
/// `Auto` and `Portable` agree bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum KernelChoice {
    /// Fixed-size kernels where the width has one (16, 32, 64), built for the CPU's best
    /// instruction set (AVX-512F, else AVX2+FMA, else the baseline); GEMM otherwise.
    #[default]
    Auto,
    /// The same fixed-size kernels built for the baseline instruction set only; on x86-64
    /// their fused multiply-adds go through the C library, so this is slow — it exists to check
    /// that results do not depend on the instruction set.
    Portable,
    /// `matrixmultiply` GEMM at any width (rounding differs from the fixed-size kernels, and
    /// may differ between CPUs because it uses FMA where available).
    Gemm,
}

/// Per-layer offsets into a flat parameter (or gradient) vector, computed once.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Layout {
    weights: Vec<Range<usize>>,
    biases: Vec<Range<usize>>,
    len: usize,
}

impl Layout {
    fn new(config: &EdgeMlpConfig) -> Self {
        let layers = 0..config.num_linear_layers();
        Layout {
            weights: layers.clone().map(|l| config.weight_range(l)).collect(),
            biases: layers.map(|l| config.bias_range(l)).collect(),
            len: config.num_params(),
        }
    }

    /// The weight and bias of layer `layer`, both mutable (they are adjacent, weight first).
    fn layer_mut<'a, T>(&self, values: &'a mut [T], layer: usize) -> (&'a mut [T], &'a mut [T]) {
        let weight = self.weights[layer].clone();
        let bias = self.biases[layer].clone();
        values[weight.start..bias.end].split_at_mut(weight.len())
    }
}

/// The graph reward network: one MLP applied to every ordered pair of a state's graph, the
/// reward being the mean of its outputs.
///
/// Cloning is cheap (4 065 parameters at the default size): a fine-tune works on a copy.
#[derive(Debug, Clone)]
pub struct EdgeMlp<T: Float> {
    config: EdgeMlpConfig,
    layout: Layout,
    params: Vec<T>,
    /// `W_lᵀ` for every layer at the offsets of `W_l` (bias slots unused); kept in step with
    /// `params` because the forward pass streams rows of `Wᵀ` and the backward pass rows of `W`.
    transposed: Vec<T>,
    kernels: KernelChoice,
}

impl<T: Float> EdgeMlp<T> {
    /// A network with PyTorch's default `Linear` initialisation: every weight and bias drawn
    /// from `U(−1/√fan_in, 1/√fan_in)`, layer by layer, weight (row-major) before bias.
    ///
    /// Values are drawn in `f64` and rounded, so an `f32` and an `f64` network from the same
    /// random stream agree to `f32` precision.
    pub fn new<R: Rng + ?Sized>(config: EdgeMlpConfig, rng: &mut R) -> Result<Self, NnError> {
        config.validate()?;
        let mut params = vec![T::ZERO; config.num_params()];
        for layer in 0..config.num_linear_layers() {
            let (_, fan_in) = config.layer_shape(layer);
            let bound = 1.0 / (fan_in as f64).sqrt();
            let range = config.weight_range(layer).start..config.bias_range(layer).end;
            for p in &mut params[range] {
                *p = T::from_f64(rng.gen_range(-bound..bound));
            }
        }
        for row in params[config.weight_range(0)].chunks_exact_mut(EDGE_FEATURES) {
            constrain_first_layer_row(config.input, row);
        }
        Self::from_params(config, params)
    }

    /// A network with the given flat parameters, in the order `W_0, b_0, W_1, b_1, …` with
    /// weights row-major `[out, in]` (PyTorch's state-dict order and layout).
    pub fn from_params(config: EdgeMlpConfig, params: Vec<T>) -> Result<Self, NnError> {
        config.validate()?;
        let layout = Layout::new(&config);
        if params.len() != layout.len {
            return Err(NnError::ParameterCount {
                expected: layout.len,
                found: params.len(),
            });
        }
        let w0 = &params[config.weight_range(0)];
        if !w0.chunks_exact(EDGE_FEATURES).all(|row| {
            let mut constrained: [T; EDGE_FEATURES] = row.try_into().expect("a whole row");
            constrain_first_layer_row(config.input, &mut constrained);
            constrained == row
        }) {
            return Err(NnError::InvalidConfig(format!(
                "the first-layer weights do not fit a network of {} input (weights on the \
                 second centre must be minus those on the first; on orientations, zero)",
                config.input.name()
            )));
        }
        let mut net = EdgeMlp {
            config,
            transposed: vec![T::ZERO; layout.len],
            layout,
            params,
            kernels: KernelChoice::Auto,
        };
        net.refresh_transposed();
        Ok(net)
    }

    /// The same network in another precision (each parameter rounded to nearest).
    pub fn cast<U: Float>(&self) -> EdgeMlp<U> {
        let params = self
            .params
            .iter()
            .map(|p| U::from_f64(p.to_f64()))
            .collect();
        let mut net =
            EdgeMlp::from_params(self.config, params).expect("same configuration, same length");
        net.kernels = self.kernels;
        net
    }

    /// The network's shape.
    pub fn config(&self) -> EdgeMlpConfig {
        self.config
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters, flat, in the order of [`EdgeMlp::from_params`].
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// Weight of linear layer `layer`, row-major `[out, in]`.
    pub fn weight(&self, layer: usize) -> &[T] {
        &self.params[self.layout.weights[layer].clone()]
    }

    /// Bias of linear layer `layer`.
    pub fn bias(&self, layer: usize) -> &[T] {
        &self.params[self.layout.biases[layer].clone()]
    }

    /// Changes parameters in place through `update` (given the flat vector), then brings the
    /// network's derived state up to date. This is how optimisers step the network.
    pub fn update_params(&mut self, update: impl FnOnce(&mut [T])) {
        update(&mut self.params);
        self.refresh_transposed();
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.params.iter().all(|p| p.is_finite())
    }

    /// The hidden-layer implementation in use.
    pub fn kernel_choice(&self) -> KernelChoice {
        self.kernels
    }

    /// Selects the hidden-layer implementation (not part of the model; not saved).
    pub fn set_kernel_choice(&mut self, choice: KernelChoice) {
        self.kernels = choice;
    }

    fn refresh_transposed(&mut self) {
        for layer in 0..self.config.num_linear_layers() {
            let (outputs, inputs) = self.config.layer_shape(layer);
            let range = self.layout.weights[layer].clone();
            let w = &self.params[range.clone()];
            let wt = &mut self.transposed[range];
            for (i, wt_row) in wt.chunks_exact_mut(outputs).enumerate() {
                for (o, value) in wt_row.iter_mut().enumerate() {
                    *value = w[o * inputs + i];
                }
            }
        }
    }

    fn weight_t(&self, layer: usize) -> &[T] {
        &self.transposed[self.layout.weights[layer].clone()]
    }

    /// Rewards of the batch's states, `R(s) = mean of the edge MLP over the state's rows`,
    /// written to `rewards` (one per state). Keeps the activations in `ws` for
    /// [`EdgeMlp::backward`].
    pub fn forward(&self, batch: &EdgeBatch<T>, ws: &mut Workspace<T>, rewards: &mut [T]) {
        batch.assert_well_formed();
        assert_eq!(rewards.len(), batch.num_states(), "one reward per state");
        let edges = batch.num_edges();
        self.run_forward(&batch.features, ws, true);
        mean_per_state(&ws.outputs[..edges], batch.pairs_per_state, rewards);
        ws.cached = Some(CachedForward {
            edges,
            pairs_per_state: batch.pairs_per_state,
            config: self.config,
        });
    }

    /// Accumulates into `grads` the parameter gradient of a loss whose derivative with respect
    /// to each state's reward is `d_rewards`. Must follow [`EdgeMlp::forward`] of this network
    /// on the same batch and workspace (the workspace holds that pass's activations).
    ///
    /// States whose entry of `d_rewards` is zero are left out of the pass: they would add
    /// exact zeros, so with the fixed-size kernels the bits are those of the full pass whenever
    /// `grads` holds no −0 (zeroed gradients hold none).
    pub fn backward(
        &self,
        batch: &EdgeBatch<T>,
        ws: &mut Workspace<T>,
        d_rewards: &[T],
        grads: &mut Gradients<T>,
    ) {
        self.run_backward(batch, ws, d_rewards, Some(grads), None);
    }

    /// [`EdgeMlp::backward`] that also writes `∂L/∂features` (overwriting `d_features`, laid
    /// out like `batch.features`).
    pub fn backward_with_input_grad(
        &self,
        batch: &EdgeBatch<T>,
        ws: &mut Workspace<T>,
        d_rewards: &[T],
        grads: &mut Gradients<T>,
        d_features: &mut [T],
    ) {
        self.run_backward(batch, ws, d_rewards, Some(grads), Some(d_features));
    }

    /// Only `∂L/∂features` (overwriting `d_features`), skipping the parameter gradients — for
    /// refining a state by gradient ascent on its reward.
    pub fn input_grad(
        &self,
        batch: &EdgeBatch<T>,
        ws: &mut Workspace<T>,
        d_rewards: &[T],
        d_features: &mut [T],
    ) {
        self.run_backward(batch, ws, d_rewards, None, Some(d_features));
    }

    /// Rewards of many whole states at once, allocation-free once `ws` has grown:
    /// `observations` holds states of `num_objects × 13` one after another, each scored on the
    /// ordered `pairs`; `rewards` gets one value per state. Does not keep activations.
    pub fn score_states(
        &self,
        observations: &[T],
        num_objects: usize,
        pairs: &[(usize, usize)],
        ws: &mut Workspace<T>,
        rewards: &mut [T],
    ) {
        let state_len = num_objects * OBS_PER_OBJECT;
        assert!(state_len > 0, "states need objects");
        assert_eq!(observations.len() % state_len, 0, "whole states");
        assert_eq!(
            rewards.len(),
            observations.len() / state_len,
            "one reward per state"
        );
        ws.cached = None;
        let mut batch = std::mem::take(&mut ws.scoring);
        for (states, out) in observations
            .chunks(SCORING_CHUNK_STATES * state_len)
            .zip(rewards.chunks_mut(SCORING_CHUNK_STATES))
        {
            batch.reset(pairs.len());
            for state in states.chunks_exact(state_len) {
                batch.push_state(state, pairs);
            }
            self.run_forward(&batch.features, ws, false);
            mean_per_state(&ws.outputs[..batch.num_edges()], pairs.len(), out);
        }
        ws.scoring = batch;
    }

    /// [`EdgeMlp::score_states`] spread over rayon's thread pool; bit-identical to it.
    pub fn score_states_parallel(
        &self,
        observations: &[T],
        num_objects: usize,
        pairs: &[(usize, usize)],
        rewards: &mut [T],
    ) {
        let state_len = num_objects * OBS_PER_OBJECT;
        assert!(state_len > 0, "states need objects");
        assert_eq!(
            rewards.len() * state_len,
            observations.len(),
            "one reward per state"
        );
        observations
            .par_chunks(PARALLEL_CHUNK_STATES * state_len)
            .zip(rewards.par_chunks_mut(PARALLEL_CHUNK_STATES))
            .for_each_init(Workspace::new, |ws, (states, out)| {
                self.score_states(states, num_objects, pairs, ws, out)
            });
    }

    fn run_forward(&self, features: &[T], ws: &mut Workspace<T>, keep: bool) {
        let edges = features.len() / EDGE_FEATURES;
        ws.prepare_forward(edges, &self.config, keep);
        let kernels = KernelSet::new(self.kernels, self.config.width);
        match self.config.input.offset_bound() {
            None => self.forward_pass(kernels.get(), features, ws, keep),
            Some(bound) => {
                let mut bounded = std::mem::take(&mut ws.bounded);
                bound_offsets(features, T::from_f64(bound), &mut bounded);
                self.forward_pass(kernels.get(), &bounded, ws, keep);
                ws.bounded = bounded;
            }
        }
    }

    fn run_backward(
        &self,
        batch: &EdgeBatch<T>,
        ws: &mut Workspace<T>,
        d_rewards: &[T],
        grads: Option<&mut Gradients<T>>,
        d_features: Option<&mut [T]>,
    ) {
        batch.assert_well_formed();
        let edges = batch.num_edges();
        let pairs = batch.pairs_per_state;
        assert_eq!(
            ws.cached,
            Some(CachedForward {
                edges,
                pairs_per_state: pairs,
                config: self.config
            }),
            "backward needs the activations of forward on the same batch"
        );
        assert_eq!(
            d_rewards.len(),
            batch.num_states(),
            "one gradient per state"
        );
        if let Some(g) = &grads {
            assert_eq!(g.config, self.config, "gradients of another network shape");
        }
        if let Some(d) = &d_features {
            assert_eq!(d.len(), batch.features.len(), "input gradient size");
        }
        let kernels = KernelSet::new(self.kernels, self.config.width);
        let grads = grads.map(|g| g.values.as_mut_slice());
        // The input gradient is wanted for every state, so only a parameter gradient may leave
        // states out.
        let mut kept = std::mem::take(&mut ws.kept);
        if d_features.is_none() && kept.gather(batch, &ws.hidden, d_rewards, &self.config) {
            self.backward_pass(
                kernels.get(),
                &kept.batch,
                &kept.hidden,
                ws,
                &kept.d_rewards,
                grads,
                None,
            );
        } else {
            let hidden = std::mem::take(&mut ws.hidden);
            self.backward_pass(
                kernels.get(),
                batch,
                &hidden,
                ws,
                d_rewards,
                grads,
                d_features,
            );
            ws.hidden = hidden;
        }
        ws.kept = kept;
    }
}

/// The states of a batch whose reward gradient is not zero, with their edge rows and hidden
/// activations, for a backward pass that leaves the others out.
///
/// A state with `∂L/∂R = 0` (a ranking pair the network already orders) adds exact zeros to
/// every parameter gradient, and adding a zero changes no sum that starts at +0 (a sum from +0
/// never reaches −0), so leaving it out gives the same bits — and late in a fine-tune most
/// ranking pairs are satisfied, so the backward pass shrinks to little more than the
/// regression states. That holds for the fixed-size kernels, whose sums run in edge order; the
/// GEMM kernels block their sums over the edges, so there the result moves by rounding (and
/// is as deterministic as before). Finite activations assumed: the fine-tune checks the loss
/// first.
#[derive(Debug, Clone, Default)]
struct Kept<T> {
    batch: EdgeBatch<T>,
    hidden: Vec<T>,
    d_rewards: Vec<T>,
}

impl<T: Float> Kept<T> {
    /// Gathers the states of `batch` with a non-zero (or NaN) gradient and their activations
    /// from `hidden`; false, gathering nothing, when that is every state.
    fn gather(
        &mut self,
        batch: &EdgeBatch<T>,
        hidden: &[T],
        d_rewards: &[T],
        config: &EdgeMlpConfig,
    ) -> bool {
        let states = d_rewards.len();
        let kept = d_rewards.iter().filter(|&&g| g != T::ZERO).count();
        if kept == states {
            return false;
        }
        let pairs = batch.pairs_per_state;
        let (width, layers) = (config.width, config.hidden_layers);
        let (edges, kept_edges) = (states * pairs, kept * pairs);
        let (state_rows, state_acts) = (pairs * EDGE_FEATURES, pairs * width);
        self.batch.pairs_per_state = pairs;
        self.batch.features.clear();
        self.d_rewards.clear();
        self.hidden.clear();
        self.hidden.resize(layers * kept_edges * width, T::ZERO);
        for (s, &g) in d_rewards.iter().enumerate() {
            if g == T::ZERO {
                continue;
            }
            let j = self.d_rewards.len();
            self.d_rewards.push(g);
            self.batch
                .features
                .extend_from_slice(&batch.features[s * state_rows..(s + 1) * state_rows]);
            for l in 0..layers {
                let from = l * edges * width + s * state_acts;
                let to = l * kept_edges * width + j * state_acts;
                self.hidden[to..to + state_acts].copy_from_slice(&hidden[from..from + state_acts]);
            }
        }
        true
    }
}

/// States per forward call when scoring (keeps the activations in L2).
const SCORING_CHUNK_STATES: usize = 64;
/// States per rayon job when scoring in parallel.
const PARALLEL_CHUNK_STATES: usize = 256;

/// `rewards[s] = mean of outputs[s·P .. (s+1)·P]`.
fn mean_per_state<T: Float>(outputs: &[T], pairs: usize, rewards: &mut [T]) {
    let count = T::from_f64(pairs as f64);
    for (reward, ys) in rewards.iter_mut().zip(outputs.chunks_exact(pairs)) {
        let mut sum = T::ZERO;
        for &y in ys {
            sum += y;
        }
        *reward = sum / count;
    }
}

/// Parameter gradients, in the layout of the network's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients<T> {
    config: EdgeMlpConfig,
    values: Vec<T>,
}

impl<T: Float> Gradients<T> {
    /// Zero gradients for `net`.
    pub fn zeros_like(net: &EdgeMlp<T>) -> Self {
        Gradients {
            config: net.config,
            values: vec![T::ZERO; net.num_params()],
        }
    }

    /// Sets every gradient to zero (PyTorch's `zero_grad`); backward passes accumulate.
    pub fn zero(&mut self) {
        self.values.fill(T::ZERO);
    }

    /// All gradients, flat, in the network's parameter order.
    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// All gradients, flat and mutable.
    pub fn values_mut(&mut self) -> &mut [T] {
        &mut self.values
    }

    /// Gradient of layer `layer`'s weight, row-major `[out, in]`.
    pub fn weight(&self, layer: usize) -> &[T] {
        &self.values[self.config.weight_range(layer)]
    }

    /// Gradient of layer `layer`'s bias.
    pub fn bias(&self, layer: usize) -> &[T] {
        &self.values[self.config.bias_range(layer)]
    }

    /// Whether every gradient is finite.
    pub fn is_finite(&self) -> bool {
        // A fold rather than `all`: without the early exit the loop vectorises.
        self.values
            .iter()
            .fold(true, |finite, g| finite & g.is_finite())
    }

    /// The shape of the network these gradients belong to.
    pub fn config(&self) -> EdgeMlpConfig {
        self.config
    }
}

/// What the last forward pass left in a workspace, so that backward can check it matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct CachedForward {
    edges: usize,
    pairs_per_state: usize,
    config: EdgeMlpConfig,
}

/// Scratch memory for forward and backward passes. Buffers grow to the largest batch seen and
/// are then reused, so the training loop allocates nothing. One per thread.
#[derive(Debug, Clone)]
pub struct Workspace<T> {
    /// Hidden activations `h_l`, `E × W` per layer (or two alternating slots when scoring).
    hidden: Vec<T>,
    /// Edge outputs `y`.
    outputs: Vec<T>,
    /// `∂L/∂y` per edge.
    d_outputs: Vec<T>,
    /// Delta of the current layer and of the layer below, swapped as backward descends.
    delta: Vec<T>,
    delta_below: Vec<T>,
    /// `∂W_0ᵀ`, accumulated transposed (see `kernels::input_weight_grad`).
    grad_w0t: Vec<T>,
    /// The states a backward pass keeps (see [`Kept`]).
    kept: Kept<T>,
    /// Edge rows built by `score_states`.
    scoring: EdgeBatch<T>,
    /// Edge rows with their offsets capped, for an input that caps them.
    bounded: Vec<T>,
    cached: Option<CachedForward>,
}

impl<T: Float> Default for Workspace<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Float> Workspace<T> {
    /// An empty workspace; it grows on first use.
    pub fn new() -> Self {
        Workspace {
            hidden: Vec::new(),
            outputs: Vec::new(),
            d_outputs: Vec::new(),
            delta: Vec::new(),
            delta_below: Vec::new(),
            grad_w0t: Vec::new(),
            kept: Kept::default(),
            scoring: EdgeBatch {
                features: Vec::new(),
                pairs_per_state: 1,
            },
            bounded: Vec::new(),
            cached: None,
        }
    }

    fn prepare_forward(&mut self, edges: usize, config: &EdgeMlpConfig, keep: bool) {
        let slots = if keep {
            config.hidden_layers
        } else {
            config.hidden_layers.min(2)
        };
        grow(&mut self.hidden, slots * edges * config.width);
        grow(&mut self.outputs, edges);
        self.cached = None;
    }

    fn prepare_backward(&mut self, edges: usize, config: &EdgeMlpConfig) {
        grow(&mut self.d_outputs, edges);
        grow(&mut self.delta, edges * config.width);
        grow(&mut self.delta_below, edges * config.width);
        grow(&mut self.grad_w0t, EDGE_FEATURES * config.width);
    }
}

fn grow<T: Float>(buffer: &mut Vec<T>, len: usize) {
    if buffer.len() < len {
        buffer.resize(len, T::ZERO);
    }
}

/// Slot of hidden layer `layer` in the activation buffer: its own when the activations are
/// kept for backward, otherwise one of two alternating slots.
fn slot(layer: usize, keep: bool) -> usize {
    if keep {
        layer
    } else {
        layer % 2
    }
}

/// `(&slot src, &mut slot dst)` of a buffer of equal slots.
fn src_dst<T>(buffer: &mut [T], stride: usize, src: usize, dst: usize) -> (&[T], &mut [T]) {
    debug_assert_ne!(src, dst);
    if src < dst {
        let (low, high) = buffer.split_at_mut(dst * stride);
        (&low[src * stride..(src + 1) * stride], &mut high[..stride])
    } else {
        let (low, high) = buffer.split_at_mut(src * stride);
        (&high[..stride], &mut low[dst * stride..(dst + 1) * stride])
    }
}

/// The kernels for a width and a [`KernelChoice`].
enum KernelSet {
    W16(Fixed<16>),
    W32(Fixed<32>),
    W64(Fixed<64>),
    Gemm(Gemm),
}

impl KernelSet {
    fn new(choice: KernelChoice, width: usize) -> Self {
        let simd = choice == KernelChoice::Auto;
        match (choice, width) {
            (KernelChoice::Gemm, _) => KernelSet::Gemm(Gemm { width }),
            (_, 16) => KernelSet::W16(Fixed::new(simd)),
            (_, 32) => KernelSet::W32(Fixed::new(simd)),
            (_, 64) => KernelSet::W64(Fixed::new(simd)),
            _ => KernelSet::Gemm(Gemm { width }),
        }
    }

    fn get<T: Float>(&self) -> &dyn Kernels<T> {
        match self {
            KernelSet::W16(k) => k,
            KernelSet::W32(k) => k,
            KernelSet::W64(k) => k,
            KernelSet::Gemm(k) => k,
        }
    }
}

impl<T: Float> EdgeMlp<T> {
    /// Forward pass over all edge rows into `ws.hidden` (every layer kept when `keep`) and
    /// `ws.outputs`.
    fn forward_pass(&self, k: &dyn Kernels<T>, features: &[T], ws: &mut Workspace<T>, keep: bool) {
        let layers = self.config.hidden_layers;
        let edges = features.len() / EDGE_FEATURES;
        let stride = edges * self.config.width;
        let acts = &mut ws.hidden;

        // h_0 = relu(W_0 x + b_0)
        k.input_forward(
            features,
            self.weight_t(0),
            self.bias(0),
            &mut acts[..stride],
        );

        // h_l = relu(W_l h_{l-1} + b_l)
        for l in 1..layers {
            let (h_prev, h_l) = src_dst(acts, stride, slot(l - 1, keep), slot(l, keep));
            k.hidden_forward(h_prev, self.weight_t(l), self.bias(l), h_l);
        }

        // y = w_L · h_{L-1} + b_L
        let last = slot(layers - 1, keep);
        let h_last = &acts[last * stride..(last + 1) * stride];
        let y = &mut ws.outputs[..edges];
        k.output_forward(h_last, self.weight(layers), self.bias(layers)[0], y);
    }

    /// Backward over `batch` whose hidden activations are `hidden` (`E × W` per layer), with
    /// `∂L/∂R = d_rewards` per state; the buffers are `ws`'s.
    #[allow(clippy::too_many_arguments)]
    fn backward_pass(
        &self,
        k: &dyn Kernels<T>,
        batch: &EdgeBatch<T>,
        hidden: &[T],
        ws: &mut Workspace<T>,
        d_rewards: &[T],
        mut grads: Option<&mut [T]>,
        d_features: Option<&mut [T]>,
    ) {
        let layers = self.config.hidden_layers;
        let width = self.config.width;
        let features = &batch.features[..];
        let edges = batch.num_edges();
        let pairs = batch.pairs_per_state;
        ws.prepare_backward(edges, &self.config);
        // The first layer read the rows with their offsets capped, if the input caps them.
        let bound = self.config.input.offset_bound().map(T::from_f64);
        let mut bounded = std::mem::take(&mut ws.bounded);
        let first_layer_rows = match bound {
            Some(bound) => {
                bound_offsets(features, bound, &mut bounded);
                &bounded[..]
            }
            None => features,
        };
        // ∂L/∂y_p = g_s / P: the mean's backward.
        let count = T::from_f64(pairs as f64);
        for (dy, &g) in ws.d_outputs[..edges].chunks_exact_mut(pairs).zip(d_rewards) {
            dy.fill(g / count);
        }
        let stride = edges * width;
        let h = |l: usize| &hidden[l * stride..(l + 1) * stride];
        let dy = &ws.d_outputs[..edges];
        let mut delta = &mut ws.delta[..stride];
        let mut delta_below = &mut ws.delta_below[..stride];

        // Output layer: ∂w_L += Σ dy·h_{L-1}, ∂b_L += Σ dy, δ_{L-1} = (dy·w_L) ⊙ 1[h_{L-1} > 0]
        if let Some(g) = grads.as_deref_mut() {
            let (grad_w, grad_b) = self.layout.layer_mut(g, layers);
            k.output_weight_grad(dy, h(layers - 1), grad_w, &mut grad_b[0]);
        }
        k.output_delta(dy, self.weight(layers), h(layers - 1), delta);

        // Hidden layers, top down: ∂W_l += δ_l h_{l-1}ᵀ, ∂b_l += Σ δ_l,
        // δ_{l-1} = (W_lᵀ δ_l) ⊙ 1[h_{l-1} > 0]
        for l in (1..layers).rev() {
            if let Some(g) = grads.as_deref_mut() {
                let (grad_w, grad_b) = self.layout.layer_mut(g, l);
                k.hidden_weight_grad(delta, h(l - 1), grad_w, grad_b);
            }
            k.hidden_delta(delta, self.weight(l), h(l - 1), delta_below);
            std::mem::swap(&mut delta, &mut delta_below);
        }

        // Input layer: ∂W_0 += δ_0 xᵀ (accumulated transposed, then added), ∂b_0 += Σ δ_0
        if let Some(g) = grads {
            let grad_w0t = &mut ws.grad_w0t[..EDGE_FEATURES * width];
            grad_w0t.fill(T::ZERO);
            let (grad_w, grad_b) = self.layout.layer_mut(g, 0);
            k.input_weight_grad(delta, first_layer_rows, grad_w0t, grad_b);
            constrain_first_layer_grad(self.config.input, grad_w0t, width);
            for (o, grad_row) in grad_w.chunks_exact_mut(EDGE_FEATURES).enumerate() {
                for (i, g) in grad_row.iter_mut().enumerate() {
                    *g += grad_w0t[i * width + o];
                }
            }
        }

        // ∂L/∂x = W_0ᵀ δ_0
        if let Some(d_x) = d_features {
            k.input_grad(delta, self.weight(0), d_x);
            if let Some(bound) = bound {
                bound_offsets_grad(features, bound, d_x);
            }
        }
        ws.bounded = bounded;
    }
}

/// Puts one first-layer weight row (one unit's weights on the 26 features) under the
/// constraint of `input`: the second centre's weights minus the first's, orientations zero.
fn constrain_first_layer_row<T: Float>(input: EdgeInput, row: &mut [T]) {
    if input.reads_offset() {
        for (first, second) in FIRST_POSITION.into_iter().zip(SECOND_POSITION) {
            row[second] = -row[first];
        }
        for column in ORIENTATIONS {
            row[column] = T::ZERO;
        }
    }
}

/// Turns the first layer's gradient (transposed, `[26, W]`) into the gradient of the
/// parameters `input` leaves free. With w_j = −w_i for the centre coordinates,
/// ∂L/∂w_i = g_i − g_j, and the tied copy gets its negative: gradients that are exact
/// negatives keep Adam's updates exact negatives too, so the weights stay tied bit for bit.
/// Orientation weights held at zero get a zero gradient, so they stay zero.
fn constrain_first_layer_grad<T: Float>(input: EdgeInput, grad_w0t: &mut [T], width: usize) {
    if input.reads_offset() {
        for (first, second) in FIRST_POSITION.into_iter().zip(SECOND_POSITION) {
            for o in 0..width {
                let tied = grad_w0t[first * width + o] - grad_w0t[second * width + o];
                grad_w0t[first * width + o] = tied;
                grad_w0t[second * width + o] = -tied;
            }
        }
        for column in ORIENTATIONS {
            grad_w0t[column * width..(column + 1) * width].fill(T::ZERO);
        }
    }
}
