//! The AIRL discriminator `D = exp f / (exp f + π)` with `f(s, s') = g(s) + γ·h(s') − h(s)`,
//! and its binary cross-entropy update.
//!
//! In logit form `D = σ(f − log π)`, so with `z = f − log π` the loss of an expert transition is
//! `softplus(−z)` and of a generated one `softplus(z)`. `log π` comes from the policy and is a
//! constant here (AIRL does not differentiate through it). The gradient flows into `g(s)`
//! (`∂z = 1`), `h(s)` (`−1`), `h(s')` (`γ`) and, at a terminal transition, into the learned
//! terminal value that replaces `h(s')` (`γ`).

use watchmove::state::write_observation;
use watchmove::{ObjectSpec, State, OBS_PER_OBJECT};

use crate::nn::{clip_grad_norm, Adam, AdamConfig, EdgeBatch, EdgeMlp, Gradients, Workspace};

use super::error::MairlError;
use super::successors::{state_key, BitsMap, StateKey};

/// One transition as the discriminator sees it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Transition<'a> {
    pub(crate) state: &'a State,
    pub(crate) next: &'a State,
    /// The episode ends here: `h(s')` is replaced by the terminal value.
    pub(crate) terminal: bool,
    /// `log π(s' | s)` under the policy of this round.
    pub(crate) log_pi: f64,
}

/// What one update measured on its batch, before changing anything.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct UpdateStats {
    pub(crate) loss: f64,
    pub(crate) expert_accuracy: f64,
    pub(crate) generated_accuracy: f64,
    pub(crate) mean_g_expert: f64,
    pub(crate) mean_g_generated: f64,
}

/// Adam on one scalar, the same update as [`Adam`] (PyTorch's), for the terminal value.
#[derive(Debug, Clone)]
struct ScalarAdam {
    config: AdamConfig,
    steps: i32,
    exp_avg: f64,
    exp_avg_sq: f64,
}

impl ScalarAdam {
    fn new(config: AdamConfig) -> Self {
        ScalarAdam {
            config,
            steps: 0,
            exp_avg: 0.0,
            exp_avg_sq: 0.0,
        }
    }

    fn step(&mut self, value: &mut f64, grad: f64) {
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        self.steps += 1;
        self.exp_avg += (1.0 - beta1) * (grad - self.exp_avg);
        self.exp_avg_sq = self.exp_avg_sq * beta2 + (1.0 - beta2) * grad * grad;
        let bias_correction1 = 1.0 - beta1.powi(self.steps);
        let bias_correction2_sqrt = (1.0 - beta2.powi(self.steps)).sqrt();
        let denom = self.exp_avg_sq.sqrt() / bias_correction2_sqrt + eps;
        *value -= lr / bias_correction1 * self.exp_avg / denom;
    }
}

/// The discriminator's parameters (`g`, `h`, the terminal value), their optimisers and every
/// buffer an update needs.
#[derive(Debug)]
pub(crate) struct Discriminator {
    pub(crate) g: EdgeMlp<f32>,
    pub(crate) h: EdgeMlp<f32>,
    pub(crate) terminal_value: f64,
    gamma: f64,
    max_grad_norm: Option<f64>,
    objects: Vec<ObjectSpec>,
    pairs: Vec<(usize, usize)>,
    adam_g: Adam<f32>,
    adam_h: Adam<f32>,
    adam_terminal: ScalarAdam,
    grads_g: Gradients<f32>,
    grads_h: Gradients<f32>,
    ws_g: Workspace<f32>,
    ws_h: Workspace<f32>,
    batch_g: EdgeBatch<f32>,
    batch_h: EdgeBatch<f32>,
    g_states: DistinctStates,
    h_states: DistinctStates,
    /// Per transition of the batch: its slots for g(s), h(s) and h(s') (none when terminal).
    slots: Vec<(usize, usize, Option<usize>)>,
    g_values: Vec<f32>,
    h_values: Vec<f32>,
    d_g: Vec<f32>,
    d_h: Vec<f32>,
}

impl Discriminator {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        g: EdgeMlp<f32>,
        h: EdgeMlp<f32>,
        objects: &[ObjectSpec],
        pairs: &[(usize, usize)],
        gamma: f64,
        adam: AdamConfig,
        max_grad_norm: Option<f64>,
    ) -> Self {
        Discriminator {
            adam_g: Adam::new(adam, &g),
            adam_h: Adam::new(adam, &h),
            adam_terminal: ScalarAdam::new(adam),
            grads_g: Gradients::zeros_like(&g),
            grads_h: Gradients::zeros_like(&h),
            g,
            h,
            terminal_value: 0.0,
            gamma,
            max_grad_norm,
            objects: objects.to_vec(),
            pairs: pairs.to_vec(),
            ws_g: Workspace::new(),
            ws_h: Workspace::new(),
            batch_g: EdgeBatch::new(pairs.len()),
            batch_h: EdgeBatch::new(pairs.len()),
            g_states: DistinctStates::default(),
            h_states: DistinctStates::default(),
            slots: Vec::new(),
            g_values: Vec::new(),
            h_values: Vec::new(),
            d_g: Vec::new(),
            d_h: Vec::new(),
        }
    }

    /// One Adam step on the class-balanced binary cross-entropy
    /// `½·mean_expert softplus(−z) + ½·mean_generated softplus(z)`.
    pub(crate) fn update(
        &mut self,
        expert: &[Transition<'_>],
        generated: &[Transition<'_>],
    ) -> Result<UpdateStats, MairlError> {
        let (stats, terminal_grad) = self.loss_and_output_gradients(expert, generated)?;
        self.parameter_gradients();
        if let Some(max_norm) = self.max_grad_norm {
            clip_grad_norm(&mut self.grads_g, max_norm);
            clip_grad_norm(&mut self.grads_h, max_norm);
        }
        self.adam_g.step(&mut self.g, &self.grads_g)?;
        self.adam_h.step(&mut self.h, &self.grads_h)?;
        self.adam_terminal
            .step(&mut self.terminal_value, terminal_grad);
        Ok(stats)
    }

    /// Forward passes, the loss and `∂loss/∂g(s)`, `∂loss/∂h(s)` per batch state (in `d_g`,
    /// `d_h`); returns the statistics and `∂loss/∂terminal_value`.
    ///
    /// A state that occurs several times in the batch (the initial state of many generated
    /// episodes, an expert state that is also the next state of the transition before) is
    /// evaluated once and its gradients summed.
    fn loss_and_output_gradients(
        &mut self,
        expert: &[Transition<'_>],
        generated: &[Transition<'_>],
    ) -> Result<(UpdateStats, f64), MairlError> {
        assert!(
            !expert.is_empty() && !generated.is_empty(),
            "both classes are needed"
        );
        let all = || {
            expert
                .iter()
                .map(|t| (t, true))
                .chain(generated.iter().map(|t| (t, false)))
        };

        self.g_states.clear();
        self.h_states.clear();
        self.batch_g.reset(self.pairs.len());
        self.batch_h.reset(self.pairs.len());
        self.slots.clear();
        for (t, _) in all() {
            let g_slot = self
                .g_states
                .slot(t.state, &mut self.batch_g, &self.objects, &self.pairs);
            let h_slot = self
                .h_states
                .slot(t.state, &mut self.batch_h, &self.objects, &self.pairs);
            let next_slot = (!t.terminal).then(|| {
                self.h_states
                    .slot(t.next, &mut self.batch_h, &self.objects, &self.pairs)
            });
            self.slots.push((g_slot, h_slot, next_slot));
        }
        self.g_values.resize(self.batch_g.num_states(), 0.0);
        self.h_values.resize(self.batch_h.num_states(), 0.0);
        self.g
            .forward(&self.batch_g, &mut self.ws_g, &mut self.g_values);
        self.h
            .forward(&self.batch_h, &mut self.ws_h, &mut self.h_values);

        let weight_expert = 0.5 / expert.len() as f64;
        let weight_generated = 0.5 / generated.len() as f64;
        let mut d_g = vec![0.0f64; self.g_values.len()];
        let mut d_h = vec![0.0f64; self.h_values.len()];
        let mut stats = UpdateStats::default();
        let mut terminal_grad = 0.0;
        for ((t, is_expert), &(g_slot, h_slot, next_slot)) in all().zip(&self.slots) {
            let g_s = f64::from(self.g_values[g_slot]);
            let h_s = f64::from(self.h_values[h_slot]);
            let h_next = match next_slot {
                Some(j) => f64::from(self.h_values[j]),
                None => self.terminal_value,
            };
            let z = g_s + self.gamma * h_next - h_s - t.log_pi;
            // ∂loss/∂z: σ(z) − 1 for the expert (label 1), σ(z) for generated (label 0).
            let (loss, dz) = if is_expert {
                stats.expert_accuracy += f64::from(u8::from(z > 0.0));
                stats.mean_g_expert += g_s;
                (
                    softplus(-z) * weight_expert,
                    (sigmoid(z) - 1.0) * weight_expert,
                )
            } else {
                stats.generated_accuracy += f64::from(u8::from(z < 0.0));
                stats.mean_g_generated += g_s;
                (
                    softplus(z) * weight_generated,
                    sigmoid(z) * weight_generated,
                )
            };
            stats.loss += loss;
            d_g[g_slot] += dz;
            d_h[h_slot] -= dz;
            match next_slot {
                Some(j) => d_h[j] += self.gamma * dz,
                None => terminal_grad += self.gamma * dz,
            }
        }
        if !stats.loss.is_finite() {
            return Err(MairlError::Diverged(format!(
                "non-finite discriminator loss {}",
                stats.loss
            )));
        }
        stats.expert_accuracy /= expert.len() as f64;
        stats.mean_g_expert /= expert.len() as f64;
        stats.generated_accuracy /= generated.len() as f64;
        stats.mean_g_generated /= generated.len() as f64;
        self.d_g.clear();
        self.d_g.extend(d_g.iter().map(|&d| d as f32));
        self.d_h.clear();
        self.d_h.extend(d_h.iter().map(|&d| d as f32));
        Ok((stats, terminal_grad))
    }

    /// Backward passes of the last [`Self::loss_and_output_gradients`] into `grads_g`, `grads_h`.
    fn parameter_gradients(&mut self) {
        self.grads_g.zero();
        self.grads_h.zero();
        self.g
            .backward(&self.batch_g, &mut self.ws_g, &self.d_g, &mut self.grads_g);
        self.h
            .backward(&self.batch_h, &mut self.ws_h, &self.d_h, &mut self.grads_h);
    }
}

/// The distinct states of a batch, each pushed once into an edge batch.
#[derive(Debug, Default)]
struct DistinctStates {
    index: BitsMap<StateKey, usize>,
    observation: Vec<f32>,
}

impl DistinctStates {
    fn clear(&mut self) {
        self.index.clear();
    }

    /// The position of `state` in `batch`, appending its rows if it is new.
    fn slot(
        &mut self,
        state: &State,
        batch: &mut EdgeBatch<f32>,
        objects: &[ObjectSpec],
        pairs: &[(usize, usize)],
    ) -> usize {
        let next = self.index.len();
        *self.index.entry(state_key(state)).or_insert_with(|| {
            self.observation.resize(objects.len() * OBS_PER_OBJECT, 0.0);
            write_observation(state, objects, &mut self.observation);
            batch.push_state(&self.observation, pairs);
            next
        })
    }
}

/// `ln(1 + eˣ)` without overflow.
fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// `1 / (1 + e⁻ˣ)` without overflow.
fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Graph;
    use crate::nn::{EdgeInput, EdgeMlpConfig};
    use rand::SeedableRng;
    use watchmove::{Color, Pose, Shape};

    fn objects() -> Vec<ObjectSpec> {
        [
            (Shape::Circle, Color::Orange),
            (Shape::Square, Color::Green),
            (Shape::Triangle, Color::Blue),
        ]
        .into_iter()
        .map(|(shape, color)| ObjectSpec::new(shape, color))
        .collect()
    }

    fn state(x: f64, y: f64) -> State {
        State::new(vec![
            Pose::new(x, y, 0.3),
            Pose::new(12.0, 9.0, 0.0),
            Pose::new(20.0, 15.0, -1.0),
        ])
    }

    fn discriminator(adam: AdamConfig) -> Discriminator {
        let objects = objects();
        let pairs: Vec<_> = Graph::full(3).ordered_pairs().collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // The paper's network: these hand-made batches (one object moving along a line) were
        // chosen for it.
        let config = EdgeMlpConfig::with_input(EdgeInput::Absolute);
        let g = EdgeMlp::new(config, &mut rng).expect("network");
        let h = EdgeMlp::new(config, &mut rng).expect("network");
        let mut d = Discriminator::new(g, h, &objects, &pairs, 0.99, adam, None);
        d.terminal_value = 0.2;
        d
    }

    /// Loss of the batch with the output bias of g and h and the terminal value shifted.
    fn shifted_loss(
        d: &mut Discriminator,
        expert: &[Transition<'_>],
        generated: &[Transition<'_>],
        shift: [f64; 3],
    ) -> f64 {
        let shifted = |net: &mut EdgeMlp<f32>, by: f64| {
            let bias = net.config().bias_range(net.config().hidden_layers).start;
            net.update_params(|p| p[bias] += by as f32);
        };
        shifted(&mut d.g, shift[0]);
        shifted(&mut d.h, shift[1]);
        d.terminal_value += shift[2];
        let loss = d
            .loss_and_output_gradients(expert, generated)
            .expect("finite")
            .0
            .loss;
        shifted(&mut d.g, -shift[0]);
        shifted(&mut d.h, -shift[1]);
        d.terminal_value -= shift[2];
        loss
    }

    #[test]
    fn output_gradients_match_finite_differences_with_repeated_states_and_terminals() {
        let mut d = discriminator(AdamConfig::default());
        let states: Vec<State> = (0..5)
            .map(|i| state(8.0 + i as f64, 5.0 + 0.5 * i as f64))
            .collect();
        let t = |a: usize, b: usize, terminal: bool, log_pi: f64| Transition {
            state: &states[a],
            next: &states[b],
            terminal,
            log_pi,
        };
        // The expert's states chain (s1 is a next state and a first state); the generated
        // batch repeats a transition and shares states with the expert.
        let expert = [t(0, 1, false, -2.0), t(1, 2, true, -1.5)];
        let generated = [
            t(0, 3, false, -2.4),
            t(0, 3, false, -2.4),
            t(3, 4, true, -0.7),
        ];
        let (_, terminal_grad) = d
            .loss_and_output_gradients(&expert, &generated)
            .expect("finite");
        d.parameter_gradients();
        let last = d.g.config().hidden_layers;
        let analytic = [
            f64::from(d.grads_g.bias(last)[0]),
            f64::from(d.grads_h.bias(last)[0]),
            terminal_grad,
        ];
        let eps = 1e-2;
        for (k, &expected) in analytic.iter().enumerate() {
            let mut up = [0.0; 3];
            up[k] = eps;
            let down = up.map(|v| -v);
            let numeric = (shifted_loss(&mut d, &expert, &generated, up)
                - shifted_loss(&mut d, &expert, &generated, down))
                / (2.0 * eps);
            assert!(
                (numeric - expected).abs() < 1e-4 + 1e-3 * expected.abs(),
                "parameter {k}: numeric {numeric}, analytic {expected}"
            );
            assert!(expected.abs() > 1e-4, "parameter {k} has a gradient");
        }
    }

    #[test]
    fn an_update_lowers_the_loss_of_its_batch() {
        let mut d = discriminator(AdamConfig::with_lr(1e-3));
        let states: Vec<State> = (0..4).map(|i| state(8.0 + 2.0 * i as f64, 6.0)).collect();
        let t = |a: usize, b: usize, terminal: bool| Transition {
            state: &states[a],
            next: &states[b],
            terminal,
            log_pi: -2.0,
        };
        let expert = [t(0, 1, false), t(1, 2, true)];
        let generated = [t(0, 3, false), t(3, 0, true)];
        let first = d.update(&expert, &generated).expect("finite");
        for _ in 0..20 {
            d.update(&expert, &generated).expect("finite");
        }
        let later = d.update(&expert, &generated).expect("finite");
        assert!(later.loss < first.loss, "{} < {}", later.loss, first.loss);
        assert!(
            later.mean_g_expert - later.mean_g_generated
                > first.mean_g_expert - first.mean_g_generated
        );
    }

    #[test]
    fn softplus_and_sigmoid_are_stable_and_consistent() {
        for x in [-800.0, -30.0, -1.0, 0.0, 0.5, 30.0, 800.0] {
            let s = sigmoid(x);
            assert!((0.0..=1.0).contains(&s));
            assert!(softplus(x).is_finite());
            // d softplus / dx = σ(x), checked by central differences away from the tails.
            if x.abs() < 50.0 {
                let e = 1e-6;
                let numeric = (softplus(x + e) - softplus(x - e)) / (2.0 * e);
                assert!((numeric - s).abs() < 1e-6, "x = {x}");
            }
        }
        assert_eq!(softplus(0.0), 2f64.ln());
        assert_eq!(sigmoid(0.0), 0.5);
    }

    #[test]
    fn scalar_adam_first_step_moves_by_the_learning_rate_against_the_gradient() {
        let mut adam = ScalarAdam::new(AdamConfig::with_lr(1e-3));
        let mut value = 0.0;
        adam.step(&mut value, 0.25);
        assert!((value + 1e-3).abs() < 1e-9);
        adam.step(&mut value, -4.0);
        assert!(value > -1e-3, "a gradient of the other sign pulls back");
    }
}
