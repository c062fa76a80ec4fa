//! The loops of the forward and backward passes, on row-major batches of edge rows.
//!
//! Conventions: `E` edges, width `W`; activations and deltas are `E × W` row-major; a weight `w`
//! is PyTorch's `[out, in]` and `wt` its transpose `[in, out]`. The forward pass streams rows of
//! `wt`, the backward pass rows of `w`, so both inner loops are contiguous `axpy`s that the
//! compiler vectorises across the output units.
//!
//! Every multiply-accumulate is fused (`mul_add`, one rounding) and every sum runs in a fixed
//! order, never reassociated, so results do not depend on the CPU: the AVX-512 and AVX2+FMA
//! builds, the baseline build (where `mul_add` becomes a call to the C library's `fma` — exact, but slow)
//! and other architectures (native FMA) agree bit for bit. The vector width only changes how
//! many independent output units are computed at once.
//!
//! Two implementations of [`Kernels`]: [`Fixed`] with the width as a const generic (the
//! accumulators of a block of rows live in registers; fastest at the default width 32), each
//! operation compiled three times — for the baseline instruction set, AVX2+FMA and AVX-512F,
//! the best the CPU has chosen at run time — and [`Gemm`] on `matrixmultiply` for any other width (faster from about 128 on).

// Index loops over const-size arrays read like the maths and compile to the same code.
#![allow(clippy::needless_range_loop)]

use super::edges::EDGE_FEATURES;
use super::float::Float;

mod portable;

use portable::relu;

/// Rows processed together by the fixed-size hidden-layer kernels in the baseline build; each
/// build picks its own (the `ROWS` of `avx2` and `avx512`) so that a block's accumulators fill
/// its vector registers and hide the latency of the multiply-adds.
const BASELINE_ROWS: usize = 2;
/// Columns of such a block in the baseline build (whole rows at width 32).
const BASELINE_COLUMNS: usize = 32;

/// The operations of a forward and backward pass, layer by layer over a whole batch.
pub(crate) trait Kernels<T: Float> {
    /// Input layer: `h = relu(x · W₀ᵀ + b₀)` with `w0t = W₀ᵀ` (`26 × W`).
    fn input_forward(&self, x: &[T], w0t: &[T], b0: &[T], h: &mut [T]);
    /// Hidden layer: `h_out = relu(h_in · Wᵀ + b)`.
    fn hidden_forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]);
    /// Output layer: `y = h · w + b` per edge.
    fn output_forward(&self, h: &[T], w: &[T], b: T, y: &mut [T]);
    /// Output layer's gradients from `dy = ∂L/∂y`: `∂w += Σ dy·h`, `∂b += Σ dy`.
    fn output_weight_grad(&self, dy: &[T], h: &[T], grad_w: &mut [T], grad_b: &mut T);
    /// Delta of the last hidden layer: `δ = (dy·w) ⊙ 1[h > 0]`.
    fn output_delta(&self, dy: &[T], w: &[T], h: &[T], delta: &mut [T]);
    /// Hidden layer's gradients: `∂W += δᵀ · h_in`, `∂b += Σ_rows δ`.
    fn hidden_weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]);
    /// Delta of the layer below a hidden layer: `δ_in = (δ_out · W) ⊙ 1[h_in > 0]`.
    fn hidden_delta(&self, delta_out: &[T], w: &[T], h_in: &[T], delta_in: &mut [T]);
    /// Input layer's gradients, the weight's transposed: `∂W₀ᵀ += xᵀ · δ`, `∂b₀ += Σ δ`.
    fn input_weight_grad(&self, delta: &[T], x: &[T], grad_w0t: &mut [T], grad_b0: &mut [T]);
    /// Gradient of the edge features: `∂x = δ · W₀` (`E × 26`, overwritten).
    fn input_grad(&self, delta: &[T], w0: &[T], d_x: &mut [T]);
}

/// Instruction sets the fixed-size kernels are built for, best last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
    /// x86-64 with AVX2 and FMA: 256-bit vectors.
    Avx2,
    /// x86-64 with AVX-512F: 512-bit vectors.
    Avx512,
}

impl Isa {
    /// The best instruction set of the running CPU.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma");
            if avx2 && std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if avx2 {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }
}

/// Fixed-size kernels for width `W`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fixed<const W: usize> {
    /// The build to run; never one the running CPU lacks.
    isa: Isa,
}

impl<const W: usize> Fixed<W> {
    /// Kernels built for the CPU's best instruction set if `allow_simd`, else the baseline.
    pub(crate) fn new(allow_simd: bool) -> Self {
        let isa = if allow_simd {
            Isa::detect()
        } else {
            Isa::Baseline
        };
        Fixed { isa }
    }
}

/// Calls kernel `$kernel::<T, W, rows>` through its build for `$self.isa` (modules `avx2`,
/// `avx512`).
macro_rules! best_build {
    ($self:ident, $kernel:ident($($arg:expr),* $(,)?)) => {{
        match $self.isa {
            // SAFETY: `isa` is only ever an instruction set that `Isa::detect` found.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::$kernel::<T, W>($($arg),*) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::$kernel::<T, W>($($arg),*) },
            _ => portable::$kernel::<T, W, BASELINE_ROWS, BASELINE_COLUMNS>($($arg),*),
        }
    }};
}

impl<T: Float, const W: usize> Kernels<T> for Fixed<W> {
    fn input_forward(&self, x: &[T], w0t: &[T], b0: &[T], h: &mut [T]) {
        best_build!(self, input_forward(x, w0t, b0, h))
    }
    fn hidden_forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]) {
        best_build!(self, hidden_forward(h_in, wt, b, h_out))
    }
    fn output_forward(&self, h: &[T], w: &[T], b: T, y: &mut [T]) {
        best_build!(self, output_forward(h, w, b, y))
    }
    fn output_weight_grad(&self, dy: &[T], h: &[T], grad_w: &mut [T], grad_b: &mut T) {
        best_build!(self, output_weight_grad(dy, h, grad_w, grad_b))
    }
    fn output_delta(&self, dy: &[T], w: &[T], h: &[T], delta: &mut [T]) {
        best_build!(self, output_delta(dy, w, h, delta))
    }
    fn hidden_weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]) {
        best_build!(self, hidden_weight_grad(delta, h_in, grad_w, grad_b))
    }
    fn hidden_delta(&self, delta_out: &[T], w: &[T], h_in: &[T], delta_in: &mut [T]) {
        best_build!(self, hidden_delta(delta_out, w, h_in, delta_in))
    }
    fn input_weight_grad(&self, delta: &[T], x: &[T], grad_w0t: &mut [T], grad_b0: &mut [T]) {
        best_build!(self, input_weight_grad(delta, x, grad_w0t, grad_b0))
    }
    fn input_grad(&self, delta: &[T], w0: &[T], d_x: &mut [T]) {
        best_build!(self, input_grad(delta, w0, d_x))
    }
}

/// Modules `avx2` and `avx512`: the fixed-size kernels compiled with those target features.
/// Each wrapper's body is the `inline(always)` generic kernel, so it is code-generated for that
/// instruction set (wider vectors; `mul_add` one instruction).
macro_rules! isa_builds {
    ($(fn $name:ident($($arg:ident: $ty:ty),*);)*) => {
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use crate::nn::float::Float;
            /// 6 rows × 16 f32 = twelve 256-bit accumulators, two registers for a weight row
            /// and one for a broadcast input: the sixteen registers, no spills.
            const ROWS: usize = 6;
            const COLUMNS: usize = 16;
            $(
                #[target_feature(enable = "avx2,fma")]
                pub(super) fn $name<T: Float, const W: usize>($($arg: $ty),*) {
                    super::portable::$name::<T, W, ROWS, COLUMNS>($($arg),*)
                }
            )*
        }

        #[cfg(target_arch = "x86_64")]
        mod avx512 {
            use crate::nn::float::Float;
            /// 4 rows × 32 f32 = eight 512-bit accumulators.
            const ROWS: usize = 4;
            const COLUMNS: usize = 32;
            $(
                #[target_feature(enable = "avx512f,avx2,fma")]
                pub(super) fn $name<T: Float, const W: usize>($($arg: $ty),*) {
                    super::portable::$name::<T, W, ROWS, COLUMNS>($($arg),*)
                }
            )*
        }
    };
}

isa_builds! {
    fn input_forward(x: &[T], w0t: &[T], b0: &[T], h: &mut [T]);
    fn hidden_forward(h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]);
    fn output_forward(h: &[T], w: &[T], b: T, y: &mut [T]);
    fn output_weight_grad(dy: &[T], h: &[T], grad_w: &mut [T], grad_b: &mut T);
    fn output_delta(dy: &[T], w: &[T], h: &[T], delta: &mut [T]);
    fn hidden_weight_grad(delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]);
    fn hidden_delta(delta_out: &[T], w: &[T], h_in: &[T], delta_in: &mut [T]);
    fn input_weight_grad(delta: &[T], x: &[T], grad_w0t: &mut [T], grad_b0: &mut [T]);
    fn input_grad(delta: &[T], w0: &[T], d_x: &mut [T]);
}

/// Kernels for any width, the hidden layers on `matrixmultiply`'s GEMM.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Gemm {
    pub(crate) width: usize,
}

impl<T: Float> Kernels<T> for Gemm {
    fn input_forward(&self, x: &[T], w0t: &[T], b0: &[T], h: &mut [T]) {
        for out in h.chunks_exact_mut(self.width) {
            out.copy_from_slice(b0);
        }
        let edges = x.len() / EDGE_FEATURES;
        gemm(
            edges,
            EDGE_FEATURES,
            self.width,
            (x, EDGE_FEATURES, 1),
            (w0t, self.width, 1),
            T::ONE,
            h,
        );
        relu_in_place(h);
    }

    fn hidden_forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]) {
        let w = self.width;
        for out in h_out.chunks_exact_mut(w) {
            out.copy_from_slice(b);
        }
        let edges = h_in.len() / w;
        gemm(edges, w, w, (h_in, w, 1), (wt, w, 1), T::ONE, h_out);
        relu_in_place(h_out);
    }

    fn output_forward(&self, h: &[T], w: &[T], b: T, y: &mut [T]) {
        for (h_e, y_e) in h.chunks_exact(self.width).zip(y.iter_mut()) {
            // Plain multiply and add: outside the fixed-size builds `mul_add` is a libm call.
            let sum = h_e
                .iter()
                .zip(w)
                .fold(T::ZERO, |acc, (&a, &w_j)| acc + a * w_j);
            *y_e = sum + b;
        }
    }

    fn output_weight_grad(&self, dy: &[T], h: &[T], grad_w: &mut [T], grad_b: &mut T) {
        for (&dy_e, h_e) in dy.iter().zip(h.chunks_exact(self.width)) {
            *grad_b += dy_e;
            for (g, &a) in grad_w.iter_mut().zip(h_e) {
                *g += dy_e * a;
            }
        }
    }

    fn output_delta(&self, dy: &[T], w: &[T], h: &[T], delta: &mut [T]) {
        for ((&dy_e, h_e), d_e) in dy
            .iter()
            .zip(h.chunks_exact(self.width))
            .zip(delta.chunks_exact_mut(self.width))
        {
            for ((d, &w_j), &a) in d_e.iter_mut().zip(w).zip(h_e) {
                *d = if a > T::ZERO { dy_e * w_j } else { T::ZERO };
            }
        }
    }

    fn hidden_weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]) {
        let w = self.width;
        let edges = delta.len() / w;
        // δᵀ is δ read with swapped strides.
        gemm(w, edges, w, (delta, 1, w), (h_in, w, 1), T::ONE, grad_w);
        sum_rows_into_any(delta, grad_b);
    }

    fn hidden_delta(&self, delta_out: &[T], w_matrix: &[T], h_in: &[T], delta_in: &mut [T]) {
        let w = self.width;
        let edges = delta_out.len() / w;
        gemm(
            edges,
            w,
            w,
            (delta_out, w, 1),
            (w_matrix, w, 1),
            T::ZERO,
            delta_in,
        );
        mask_by_active(delta_in, h_in);
    }

    fn input_weight_grad(&self, delta: &[T], x: &[T], grad_w0t: &mut [T], grad_b0: &mut [T]) {
        let w = self.width;
        let edges = delta.len() / w;
        gemm(
            EDGE_FEATURES,
            edges,
            w,
            (x, 1, EDGE_FEATURES),
            (delta, w, 1),
            T::ONE,
            grad_w0t,
        );
        sum_rows_into_any(delta, grad_b0);
    }

    fn input_grad(&self, delta: &[T], w0: &[T], d_x: &mut [T]) {
        let w = self.width;
        let edges = delta.len() / w;
        gemm(
            edges,
            w,
            EDGE_FEATURES,
            (delta, w, 1),
            (w0, EDGE_FEATURES, 1),
            T::ZERO,
            d_x,
        );
    }
}

#[inline(always)]
fn relu_in_place<T: Float>(values: &mut [T]) {
    for v in values.iter_mut() {
        *v = relu(*v);
    }
}

/// `c (m × n, row-major, contiguous) ← a · b + beta · c`, with `a` (`m × k`) and `b` (`k × n`)
/// given as `(data, row stride, column stride)`.
fn gemm<T: Float>(
    m: usize,
    k: usize,
    n: usize,
    a: (&[T], usize, usize),
    b: (&[T], usize, usize),
    beta: T,
    c: &mut [T],
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert_eq!(c.len(), m * n, "gemm output size");
    if k == 0 {
        for value in c.iter_mut() {
            *value *= beta;
        }
        return;
    }
    assert!(last(m, k, a.1, a.2) < a.0.len(), "gemm: A out of bounds");
    assert!(last(k, n, b.1, b.2) < b.0.len(), "gemm: B out of bounds");
    let stride = |s: usize| isize::try_from(s).expect("matrix stride fits isize");
    // SAFETY: the asserts above keep every addressed element of A, B and C inside their
    // slices, and `c` is a unique borrow, so it aliases neither input.
    unsafe {
        T::gemm(
            m,
            k,
            n,
            T::ONE,
            a.0.as_ptr(),
            stride(a.1),
            stride(a.2),
            b.0.as_ptr(),
            stride(b.1),
            stride(b.2),
            beta,
            c.as_mut_ptr(),
            stride(n),
            1,
        );
    }
}

/// `δ ⊙= 1[h > 0]`, the derivative of ReLU written in terms of its output.
#[inline(always)]
fn mask_by_active<T: Float>(delta: &mut [T], h: &[T]) {
    assert_eq!(delta.len(), h.len());
    for (d, &a) in delta.iter_mut().zip(h) {
        *d = d.keep_if(a > T::ZERO);
    }
}

/// `sums[j] += Σ_rows m[row][j]` for a row-major matrix with `sums.len()` columns.
fn sum_rows_into_any<T: Float>(m: &[T], sums: &mut [T]) {
    for r in m.chunks_exact(sums.len()) {
        for (s, &v) in sums.iter_mut().zip(r) {
            *s += v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Every build this CPU can run.
    fn available() -> Vec<Isa> {
        let best = Isa::detect();
        [Isa::Baseline, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|isa| match isa {
                Isa::Baseline => true,
                Isa::Avx2 => best != Isa::Baseline,
                Isa::Avx512 => best == Isa::Avx512,
            })
            .collect()
    }

    fn random<T: Float>(rng: &mut impl Rng, len: usize, zero_share: f64) -> Vec<T> {
        (0..len)
            .map(|_| {
                if rng.gen_bool(zero_share) {
                    T::ZERO
                } else {
                    T::from_f64(rng.gen_range(-2.0..2.0))
                }
            })
            .collect()
    }

    /// Runs every kernel once on random data (7 edges: blocks and a remainder for every
    /// `ROWS`) and returns all outputs, for comparison across builds.
    fn all_outputs<T: Float, const W: usize>(k: &dyn Kernels<T>) -> Vec<T> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(W as u64);
        let edges = 7;
        let x = random::<T>(&mut rng, edges * EDGE_FEATURES, 0.6);
        let w0t = random::<T>(&mut rng, EDGE_FEATURES * W, 0.0);
        let w = random::<T>(&mut rng, W * W, 0.0);
        let b = random::<T>(&mut rng, W, 0.0);
        let h_in = random::<T>(&mut rng, edges * W, 0.5);
        let dy = random::<T>(&mut rng, edges, 0.0);
        let mut out = Vec::new();
        let mut h = vec![T::ZERO; edges * W];
        k.input_forward(&x, &w0t, &b, &mut h);
        out.extend_from_slice(&h);
        k.hidden_forward(&h_in, &w, &b, &mut h);
        out.extend_from_slice(&h);
        let mut y = vec![T::ZERO; edges];
        k.output_forward(&h_in, &b, T::ONE, &mut y);
        out.extend_from_slice(&y);
        let (mut gw, mut gb) = (b.clone(), T::ONE);
        k.output_weight_grad(&dy, &h_in, &mut gw, &mut gb);
        out.extend_from_slice(&gw);
        out.push(gb);
        let mut delta = vec![T::ZERO; edges * W];
        k.output_delta(&dy, &b, &h_in, &mut delta);
        out.extend_from_slice(&delta);
        let (mut gw, mut gb) = (w.clone(), b.clone());
        k.hidden_weight_grad(&h_in, &h, &mut gw, &mut gb);
        out.extend_from_slice(&gw);
        out.extend_from_slice(&gb);
        k.hidden_delta(&h_in, &w, &h, &mut delta);
        out.extend_from_slice(&delta);
        let (mut gw0t, mut gb) = (w0t.clone(), b.clone());
        k.input_weight_grad(&h_in, &x, &mut gw0t, &mut gb);
        out.extend_from_slice(&gw0t);
        out.extend_from_slice(&gb);
        let mut dx = vec![T::ZERO; edges * EDGE_FEATURES];
        k.input_grad(&h_in, &w0t, &mut dx);
        out.extend_from_slice(&dx);
        out
    }

    fn assert_builds_agree<T: Float, const W: usize>() {
        let bits = |v: Vec<T>| v.iter().map(|x| x.to_f64().to_bits()).collect::<Vec<_>>();
        let reference = bits(all_outputs::<T, W>(&Fixed::<W> { isa: Isa::Baseline }));
        for isa in available() {
            let outputs = all_outputs::<T, W>(&Fixed::<W> { isa });
            assert_eq!(bits(outputs), reference, "{isa:?}, width {W}");
        }
    }

    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        assert_builds_agree::<f32, 16>();
        assert_builds_agree::<f32, 32>();
        assert_builds_agree::<f32, 64>();
        assert_builds_agree::<f64, 32>();
    }

    #[test]
    fn gemm_kernels_agree_with_fixed_ones_to_rounding() {
        let fixed = all_outputs::<f64, 32>(&Fixed::<32> { isa: Isa::detect() });
        let gemm = all_outputs::<f64, 32>(&Gemm { width: 32 });
        assert_eq!(fixed.len(), gemm.len());
        for (a, b) in fixed.iter().zip(&gemm) {
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{a} vs {b}");
        }
    }
}
