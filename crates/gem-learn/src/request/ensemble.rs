//! ReQueST's reward model: an ensemble of graph classifiers over {neutral, good}.
//!
//! Each member is an edge network over the full graph. The benchmark's classifier is "sum-pooled edge
//! embeddings → Linear → softmax over {neutral, good}"; with two classes the softmax only sees
//! the difference of the two logits, which is one linear function of the pooled embedding, so
//! the classifier is `p(good | s) = σ(Σ_p w·e_p + c)` over the ordered pairs `p`. The edge MLP
//! computes exactly such a function when its last hidden layer is read as the embedding `e_p`
//! and its output layer as `w`: `R(s) = (1/P) Σ_p (w·e_p + b)`, hence the logit is `P · R(s)`
//! (with `c = P·b`). Reusing the network keeps one forward/backward implementation in the crate.

use rand::Rng;
use serde::{Deserialize, Serialize};
use watchmove::{ObjectSpec, State, OBS_PER_OBJECT};

use crate::graph::Graph;
use crate::nn::{
    clip_grad_norm, Adam, AdamConfig, EdgeBatch, EdgeMlp, EdgeMlpConfig, Gradients, NnError,
    Workspace,
};
use crate::reward::rewards;

/// A state with its label: `good` (a demo state or an accepted query) or neutral (rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Labelled {
    /// The state.
    pub state: State,
    /// Whether it is labelled "good" (else "neutral").
    pub good: bool,
}

/// How one training round updates every member.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainingConfig {
    /// Optimiser (Adam, lr 3e-4); fresh for each round.
    pub adam: AdamConfig,
    /// Labelled states per member and update, drawn with replacement (32).
    pub batch: usize,
    /// Gradient-norm clip; `None` = no clipping (the benchmark names none for ReQueST).
    pub max_grad_norm: Option<f64>,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        TrainingConfig {
            adam: AdamConfig::with_lr(3e-4),
            batch: 32,
            max_grad_norm: None,
        }
    }
}

/// The logistic function, written so that large |x| neither overflows nor loses the tail.
pub fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Binary cross-entropy of a logit `z` against label `y`, `softplus(z) − y·z`, stable for any z.
fn bce_from_logit(z: f32, good: bool) -> f32 {
    let softplus = z.max(0.0) + (-z.abs()).exp().ln_1p();
    softplus - if good { z } else { 0.0 }
}

/// p(good | s) of every state under one member (the full graph's pairs).
pub fn member_probabilities(
    member: &EdgeMlp<f32>,
    objects: &[ObjectSpec],
    states: &[State],
) -> Vec<f32> {
    let full = Graph::full(objects.len());
    let pairs = full.num_ordered_pairs() as f32;
    rewards(member, objects, &full, states)
        .into_iter()
        .map(|r| sigmoid(pairs * r))
        .collect()
}

/// Per state: the mean over members of p(good) and the members' variance of it (their
/// disagreement).
pub fn mean_and_variance(
    members: &[EdgeMlp<f32>],
    objects: &[ObjectSpec],
    states: &[State],
) -> (Vec<f32>, Vec<f32>) {
    let per_member: Vec<Vec<f32>> = members
        .iter()
        .map(|m| member_probabilities(m, objects, states))
        .collect();
    let n = per_member.len().max(1) as f32;
    let mean: Vec<f32> = (0..states.len())
        .map(|s| per_member.iter().map(|p| p[s]).sum::<f32>() / n)
        .collect();
    let variance = (0..states.len())
        .map(|s| {
            per_member
                .iter()
                .map(|p| (p[s] - mean[s]).powi(2))
                .sum::<f32>()
                / n
        })
        .collect();
    (mean, variance)
}

/// Fresh members with the network's default initialisation, each from its own draws of `rng`.
pub fn init_members<R: Rng + ?Sized>(
    count: usize,
    network: EdgeMlpConfig,
    rng: &mut R,
) -> Result<Vec<EdgeMlp<f32>>, NnError> {
    (0..count).map(|_| EdgeMlp::new(network, rng)).collect()
}

/// Trains every member for `steps` updates on `data` (fresh optimisers), each member on its own
/// batches drawn from `rng` in member order. Returns the mean over members of the last update's
/// loss (`None` without data or steps). A non-finite loss or gradient is an error.
pub fn train<R: Rng + ?Sized>(
    members: &mut [EdgeMlp<f32>],
    objects: &[ObjectSpec],
    data: &[Labelled],
    steps: usize,
    config: &TrainingConfig,
    rng: &mut R,
) -> Result<Option<f64>, NnError> {
    if data.is_empty() || steps == 0 || config.batch == 0 {
        return Ok(None);
    }
    let full = Graph::full(objects.len());
    let pairs: Vec<(usize, usize)> = full.ordered_pairs().collect();
    let mut buffers = Buffers::new(objects.len(), config.batch);
    let mut last_losses = 0.0;
    for member in members.iter_mut() {
        let mut adam = Adam::new(config.adam, member);
        let mut grads = Gradients::zeros_like(member);
        let mut loss = 0.0;
        for _ in 0..steps {
            let batch: Vec<&Labelled> = (0..config.batch)
                .map(|_| &data[rng.gen_range(0..data.len())])
                .collect();
            loss = buffers.update(
                member, &mut adam, &mut grads, objects, &pairs, &batch, config,
            )?;
        }
        last_losses += loss;
    }
    Ok(Some(last_losses / members.len().max(1) as f64))
}

/// Reusable buffers of one training round.
struct Buffers {
    observations: Vec<f32>,
    ws: Workspace<f32>,
    rewards: Vec<f32>,
    d_rewards: Vec<f32>,
    state_len: usize,
}

impl Buffers {
    fn new(num_objects: usize, batch: usize) -> Self {
        let state_len = num_objects * OBS_PER_OBJECT;
        Buffers {
            observations: vec![0.0; batch * state_len],
            ws: Workspace::new(),
            rewards: vec![0.0; batch],
            d_rewards: vec![0.0; batch],
            state_len,
        }
    }

    /// One Adam update of the mean cross-entropy on `batch`; returns that loss.
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        member: &mut EdgeMlp<f32>,
        adam: &mut Adam<f32>,
        grads: &mut Gradients<f32>,
        objects: &[ObjectSpec],
        pairs: &[(usize, usize)],
        batch: &[&Labelled],
        config: &TrainingConfig,
    ) -> Result<f64, NnError> {
        for (example, out) in batch
            .iter()
            .zip(self.observations.chunks_exact_mut(self.state_len))
        {
            watchmove::state::write_observation(&example.state, objects, out);
        }
        let edges = EdgeBatch::from_states(&self.observations, objects.len(), pairs);
        member.forward(&edges, &mut self.ws, &mut self.rewards);
        let scale = pairs.len() as f32;
        let n = batch.len() as f32;
        let mut loss = 0.0f64;
        for ((example, &reward), d) in batch.iter().zip(&self.rewards).zip(&mut self.d_rewards) {
            let logit = scale * reward;
            loss += f64::from(bce_from_logit(logit, example.good));
            // ∂BCE/∂logit = σ(z) − y, and ∂logit/∂R = P.
            let target = if example.good { 1.0 } else { 0.0 };
            *d = scale * (sigmoid(logit) - target) / n;
        }
        let loss = loss / f64::from(n);
        if !loss.is_finite() {
            return Err(NnError::NonFiniteLoss { loss });
        }
        grads.zero();
        member.backward(&edges, &mut self.ws, &self.d_rewards, grads);
        if let Some(max_norm) = config.max_grad_norm {
            clip_grad_norm(grads, max_norm);
        }
        adam.step(member, grads)?;
        Ok(loss)
    }
}

/// `#[serde(with = "members")]` for the ensemble inside a run's state: each member's shape and
/// flat parameters (`f32` values round-trip exactly through JSON with `float_roundtrip`).
pub(crate) mod members {
    use super::*;
    use serde::{Deserializer, Serializer};

    #[derive(Serialize)]
    struct MemberRef<'a> {
        config: EdgeMlpConfig,
        params: &'a [f32],
    }

    #[derive(Deserialize)]
    struct MemberOwned {
        config: EdgeMlpConfig,
        params: Vec<f32>,
    }

    pub(crate) fn serialize<S: Serializer>(
        members: &[EdgeMlp<f32>],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(members.iter().map(|m| MemberRef {
            config: m.config(),
            params: m.params(),
        }))
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Vec<EdgeMlp<f32>>, D::Error> {
        Vec::<MemberOwned>::deserialize(deserializer)?
            .into_iter()
            .map(|m| {
                if m.params.iter().any(|p| !p.is_finite()) {
                    return Err(serde::de::Error::custom("network parameter is not finite"));
                }
                EdgeMlp::from_params(m.config, m.params).map_err(serde::de::Error::custom)
            })
            .collect()
    }
}
