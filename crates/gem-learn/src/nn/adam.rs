//! Adam and gradient-norm clipping, following PyTorch's `torch.optim.Adam` (single-tensor
//! path, no weight decay, no AMSGrad) and `torch.nn.utils.clip_grad_norm_` operation for
//! operation, so that a PyTorch run is reproduced to rounding.

use serde::{Deserialize, Serialize};

use super::error::NnError;
use super::float::Float;
use super::kernels::Isa;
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
        assert_eq!(
            self.exp_avg.len(),
            net.num_params(),
            "optimiser of another network"
        );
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
        // Scalars in f64, as PyTorch computes them in Python floats, then rounded to T.
        let step = self.steps as f64;
        let bias_correction1 = 1.0 - beta1.powf(step);
        let bias_correction2_sqrt = (1.0 - beta2.powf(step)).sqrt();
        let scalars = AdamScalars {
            avg_weight: T::from_f64(1.0 - beta1),
            avg_weight_complement: T::from_f64(beta1),
            lerp_from_start: 1.0 - beta1 < 0.5,
            beta2: T::from_f64(beta2),
            one_minus_beta2: T::from_f64(1.0 - beta2),
            bias_correction2_sqrt: T::from_f64(bias_correction2_sqrt),
            eps: T::from_f64(eps),
            neg_step_size: T::from_f64(-(lr / bias_correction1)),
        };
        let (exp_avg, exp_avg_sq) = (&mut self.exp_avg, &mut self.exp_avg_sq);
        net.update_params(|params| {
            adam_update_best_build(params, grads.values(), exp_avg, exp_avg_sq, &scalars)
        });
        Ok(())
    }
}

/// The per-step constants of the update, in the parameters' precision.
struct AdamScalars<T> {
    avg_weight: T,
    avg_weight_complement: T,
    /// Which of PyTorch's two `lerp` formulas applies (it switches at weight 0.5).
    lerp_from_start: bool,
    beta2: T,
    one_minus_beta2: T,
    bias_correction2_sqrt: T,
    eps: T,
    neg_step_size: T,
}

/// [`adam_update`] built for the CPU's best instruction set. The result is the same in every
/// build: the update has no multiply-add to fuse, and square root and division are exact.
fn adam_update_best_build<T: Float>(
    params: &mut [T],
    grads: &[T],
    exp_avg: &mut [T],
    exp_avg_sq: &mut [T],
    c: &AdamScalars<T>,
) {
    match Isa::detect() {
        // SAFETY: `Isa::detect` found AVX-512F (and AVX2, FMA) on this CPU.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { adam_update_avx512(params, grads, exp_avg, exp_avg_sq, c) },
        // SAFETY: `Isa::detect` found AVX2 and FMA on this CPU.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { adam_update_avx2(params, grads, exp_avg, exp_avg_sq, c) },
        _ => adam_update(params, grads, exp_avg, exp_avg_sq, c),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn adam_update_avx512<T: Float>(
    params: &mut [T],
    grads: &[T],
    exp_avg: &mut [T],
    exp_avg_sq: &mut [T],
    c: &AdamScalars<T>,
) {
    adam_update(params, grads, exp_avg, exp_avg_sq, c)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn adam_update_avx2<T: Float>(
    params: &mut [T],
    grads: &[T],
    exp_avg: &mut [T],
    exp_avg_sq: &mut [T],
    c: &AdamScalars<T>,
) {
    adam_update(params, grads, exp_avg, exp_avg_sq, c)
}

/// One Adam update of every parameter, PyTorch's operations in PyTorch's order.
#[inline(always)]
fn adam_update<T: Float>(
    params: &mut [T],
    grads: &[T],
    exp_avg: &mut [T],
    exp_avg_sq: &mut [T],
    c: &AdamScalars<T>,
) {
    let n = params.len();
    let (grads, exp_avg, exp_avg_sq) = (&grads[..n], &mut exp_avg[..n], &mut exp_avg_sq[..n]);
    // m.lerp_(g, 1 − β1); the formula choice is hoisted so the loops vectorise.
    if c.lerp_from_start {
        for (m, &g) in exp_avg.iter_mut().zip(grads) {
            *m = *m + c.avg_weight * (g - *m);
        }
    } else {
        for (m, &g) in exp_avg.iter_mut().zip(grads) {
            *m = g - (g - *m) * c.avg_weight_complement;
        }
    }
    for i in 0..n {
        let g = grads[i];
        // v.mul_(β2).addcmul_(g, g, value = 1 − β2)
        let v = exp_avg_sq[i] * c.beta2 + c.one_minus_beta2 * g * g;
        exp_avg_sq[i] = v;
        // p.addcdiv_(m, √v / √(1 − β2^t) + ε, value = −lr / (1 − β1^t))
        let denom = v.sqrt() / c.bias_correction2_sqrt + c.eps;
        params[i] += c.neg_step_size * exp_avg[i] / denom;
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

/// 2-norm of all values, accumulated in f64 over eight interleaved partial sums (so that the
/// loop vectorises in a fixed order).
fn global_norm<T: Float>(values: &[T]) -> f64 {
    const LANES: usize = 8;
    let mut partial = [0.0f64; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (p, v) in partial.iter_mut().zip(chunk) {
            let v = v.to_f64();
            *p += v * v;
        }
    }
    for (p, v) in partial.iter_mut().zip(chunks.remainder()) {
        let v = v.to_f64();
        *p += v * v;
    }
    partial.iter().sum::<f64>().sqrt()
}
