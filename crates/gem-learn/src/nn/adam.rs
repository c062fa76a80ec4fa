//! Adam and gradient-norm clipping, following PyTorch's `torch.optim.Adam` (single-tensor
//! path, no weight decay, no AMSGrad) and `torch.nn.utils.clip_grad_norm_` operation for
//! operation, so that a PyTorch run is reproduced to rounding.

use serde::{Deserialize, Serialize};

use super::error::NnError;
use super::float::Float;
use super::mlp::{EdgeMlp, Gradients};

/// Adam's hyper-parameters; the defaults are PyTorch's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first-moment estimate.
    pub beta1: f64,
    /// Decay of the second-moment estimate.
    pub beta2: f64,
    /// Added to the denominator for stability.
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

impl AdamConfig {
    /// The default betas and eps with learning rate `lr`.
    pub fn with_lr(lr: f64) -> Self {
        AdamConfig {
            lr,
            ..Self::default()
        }
    }
}

/// Adam's state for one network: the moment estimates and the step count.
#[derive(Debug, Clone)]
pub struct Adam<T> {
    config: AdamConfig,
    steps: u64,
    exp_avg: Vec<T>,
    exp_avg_sq: Vec<T>,
}

impl<T: Float> Adam<T> {
    /// A fresh optimiser for `net`'s parameters.
    pub fn new(config: AdamConfig, net: &EdgeMlp<T>) -> Self {
        Adam {
            config,
            steps: 0,
            exp_avg: vec![T::ZERO; net.num_params()],
            exp_avg_sq: vec![T::ZERO; net.num_params()],
        }
    }

    /// The hyper-parameters.
    pub fn config(&self) -> AdamConfig {
        self.config
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One update of `net` with `grads`. A non-finite gradient is refused with
    /// [`NnError::NonFiniteGradient`], leaving the network and the optimiser untouched.
    pub fn step(&mut self, net: &mut EdgeMlp<T>, grads: &Gradients<T>) -> Result<(), NnError> {
        assert_eq!(grads.config(), net.config(), "gradients of another network");
        assert_eq!(self.exp_avg.len(), net.num_params(), "optimiser of another network");
        if !grads.is_finite() {
            return Err(NnError::NonFiniteGradient {
                norm: global_norm(grads.values()),
            });
        }
        self.steps += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        // Scalars in f64 as PyTorch computes them in Python floats, then rounded to T.
        let step = self.steps as f64;
        let bias_correction1 = 1.0 - beta1.powf(step);
        let bias_correction2_sqrt = (1.0 - beta2.powf(step)).sqrt();
        let neg_step_size = T::from_f64(-(lr / bias_correction1));
        let avg_weight = 1.0 - beta1;
        let (lerp_weight, lerp_from_end) = (T::from_f64(avg_weight), T::from_f64(1.0 - avg_weight));
        let beta2 = T::from_f64(beta2);
        let one_minus_beta2 = T::from_f64(1.0 - self.config.beta2);
        let bias_correction2_sqrt = T::from_f64(bias_correction2_sqrt);
        let eps = T::from_f64(eps);

        let exp_avg = &mut self.exp_avg;
        let exp_avg_sq = &mut self.exp_avg_sq;
        net.update_params(|params| {
            for (((p, &g), m), v) in params
                .iter_mut()
                .zip(grads.values())
                .zip(exp_avg.iter_mut())
                .zip(exp_avg_sq.iter_mut())
            {
                // m.lerp_(g, 1 − β1): PyTorch's lerp switches formula at weight 0.5.
                *m = if avg_weight < 0.5 {
                    *m + lerp_weight * (g - *m)
                } else {
                    g - (g - *m) * lerp_from_end
                };
                // v.mul_(β2).addcmul_(g, g, value = 1 − β2)
                *v = *v * beta2 + one_minus_beta2 * g * g;
                // p.addcdiv_(m, √v / √(1 − β2^t) + ε, value = −lr / (1 − β1^t))
                let denom = v.sqrt() / bias_correction2_sqrt + eps;
                *p += neg_step_size * *m / denom;
            }
        });
        Ok(())
    }
}

/// Rescales `grads` so that their total 2-norm is at most `max_norm`, as
/// `torch.nn.utils.clip_grad_norm_`: the factor `max_norm / (norm + 1e-6)` is applied when it is
/// below 1. Returns the norm before clipping; a non-finite norm leaves the gradients as they are
/// (and [`Adam::step`] will refuse them).
pub fn clip_grad_norm<T: Float>(grads: &mut Gradients<T>, max_norm: f64) -> f64 {
    let norm = global_norm(grads.values());
    if !norm.is_finite() {
        return norm;
    }
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let coef = T::from_f64(coef);
        for g in grads.values_mut() {
            *g *= coef;
        }
    }
    norm
}

/// 2-norm of all values, accumulated in f64.
fn global_norm<T: Float>(values: &[T]) -> f64 {
    values
        .iter()
        .map(|v| {
            let v = v.to_f64();
            v * v
        })
        .sum::<f64>()
        .sqrt()
}
