//! The loops of the forward and backward passes, on row-major batches of edge rows.
//!
//! Conventions: `E` edges, width `W`; activations and deltas are `E × W` row-major; a weight `w`
//! is PyTorch's `[out, in]` and `wt` its transpose `[in, out]`. The forward pass streams rows of
//! `wt`, the backward pass rows of `w`, so both inner loops are contiguous `axpy`s that the
//! compiler vectorises across the output units.
//!
//! No `mul_add` anywhere and a fixed summation order: a product is rounded before it is added,
//! so the result does not depend on whether the CPU has FMA or on the vector width chosen at
//! run time — the SIMD and portable builds of these loops agree bit for bit.
//!
//! The hidden `W → W` layers, where nearly all the time goes, come in two implementations of
//! [`HiddenKernels`]: [`Fixed`] with the width as a const generic (the accumulators of a block of
//! rows live in registers; fastest at the default width 32) and [`Gemm`] on `matrixmultiply`
//! for any other width (faster from about 128 on).

// Index loops over const-size arrays read like the maths and compile to the same code.
#![allow(clippy::needless_range_loop)]

use super::edges::EDGE_FEATURES;
use super::float::Float;

/// Rows processed together by the fixed-size kernels: two rows share each load of a weight row.
const BLOCK_ROWS: usize = 2;

/// Edges per tile of the weight-gradient kernel, so that the tile's deltas and inputs stay in L1
/// while every pair of gradient rows sweeps over them.
const GRAD_TILE_EDGES: usize = 64;

/// ReLU that lets NaN through (unlike `max`), so that a diverging network stays detectable.
#[inline(always)]
fn relu<T: Float>(a: T) -> T {
    if a <= T::ZERO {
        T::ZERO
    } else {
        a
    }
}

/// Row `i` of a row-major matrix with `N` columns, as an array reference.
#[inline(always)]
fn row<T, const N: usize>(m: &[T], i: usize) -> &[T; N] {
    m[i * N..(i + 1) * N]
        .try_into()
        .expect("a slice of N elements")
}

#[inline(always)]
fn row_mut<T, const N: usize>(m: &mut [T], i: usize) -> &mut [T; N] {
    (&mut m[i * N..(i + 1) * N])
        .try_into()
        .expect("a slice of N elements")
}

/// `acc[r] += Σ_k inputs[r·K + k] · m[k]` for `R` consecutive rows at once, `m` row-major
/// `K × N`.
#[inline(always)]
fn accumulate_rows<T: Float, const K: usize, const N: usize, const R: usize>(
    inputs: &[T],
    m: &[T],
    acc: &mut [[T; N]; R],
) {
    let inputs = &inputs[..R * K];
    for k in 0..K {
        let m_k: &[T; N] = row(m, k);
        for r in 0..R {
            let x = inputs[r * K + k];
            for j in 0..N {
                acc[r][j] += x * m_k[j];
            }
        }
    }
}

/// `output[e] = init + input[e] · m` for every row `e`, `m` row-major `W × W`; rows go in
/// blocks of [`BLOCK_ROWS`], then singly for the remainder.
#[inline(always)]
fn rows_times_matrix<T: Float, const W: usize>(
    input: &[T],
    m: &[T],
    init: &[T; W],
    output: &mut [T],
) {
    assert_eq!(m.len(), W * W);
    assert_eq!(input.len(), output.len());
    let mut input_blocks = input.chunks_exact(BLOCK_ROWS * W);
    let mut output_blocks = output.chunks_exact_mut(BLOCK_ROWS * W);
    for (inp, out) in (&mut input_blocks).zip(&mut output_blocks) {
        let mut acc = [*init; BLOCK_ROWS];
        accumulate_rows::<T, W, W, BLOCK_ROWS>(inp, m, &mut acc);
        out.copy_from_slice(acc.as_flattened());
    }
    let rest_in = input_blocks.remainder().chunks_exact(W);
    let rest_out = output_blocks.into_remainder().chunks_exact_mut(W);
    for (inp, out) in rest_in.zip(rest_out) {
        let mut acc = [*init; 1];
        accumulate_rows::<T, W, W, 1>(inp, m, &mut acc);
        out.copy_from_slice(acc.as_flattened());
    }
}

/// The three `W → W` operations of a hidden layer.
pub(crate) trait HiddenKernels<T: Float> {
    /// `h_out = relu(h_in · Wᵀ + b)`.
    fn forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]);
    /// `δ_in = (δ_out · W) ⊙ 1[h_in > 0]`: the delta of the layer below.
    fn backward(&self, delta_out: &[T], w: &[T], h_in: &[T], delta_in: &mut [T]);
    /// `∂W += δᵀ · h_in` and `∂b += Σ_rows δ`.
    fn weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]);
}

/// Fixed-size kernels for width `W`. Everything is `inline(always)` so that the whole pass
/// compiles inside the caller's instruction-set context (see `mlp::run_fixed_avx2`); closures
/// are avoided for the same reason, as they could be left out of line.
pub(crate) struct Fixed<const W: usize>;

impl<T: Float, const W: usize> HiddenKernels<T> for Fixed<W> {
    #[inline(always)]
    fn forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]) {
        rows_times_matrix::<T, W>(h_in, wt, row(b, 0), h_out);
        for h in h_out.iter_mut() {
            *h = relu(*h);
        }
    }

    #[inline(always)]
    fn backward(&self, delta_out: &[T], w: &[T], h_in: &[T], delta_in: &mut [T]) {
        rows_times_matrix::<T, W>(delta_out, w, &[T::ZERO; W], delta_in);
        mask_by_active(delta_in, h_in);
    }

    #[inline(always)]
    fn weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]) {
        assert_eq!(grad_w.len(), W * W);
        assert_eq!(delta.len(), h_in.len());
        for (delta_tile, h_tile) in delta
            .chunks(GRAD_TILE_EDGES * W)
            .zip(h_in.chunks(GRAD_TILE_EDGES * W))
        {
            // Two gradient rows stay in registers while the tile's edges stream past.
            for j0 in (0..W).step_by(BLOCK_ROWS) {
                let rows_here = BLOCK_ROWS.min(W - j0);
                let mut acc = [[T::ZERO; W]; BLOCK_ROWS];
                for (r, acc_r) in acc.iter_mut().enumerate().take(rows_here) {
                    *acc_r = *row(grad_w, j0 + r);
                }
                for (d, h) in delta_tile.chunks_exact(W).zip(h_tile.chunks_exact(W)) {
                    let h: &[T; W] = row(h, 0);
                    for (r, acc_r) in acc.iter_mut().enumerate().take(rows_here) {
                        let d_j = d[j0 + r];
                        for k in 0..W {
                            acc_r[k] += d_j * h[k];
                        }
                    }
                }
                for (r, acc_r) in acc.iter().enumerate().take(rows_here) {
                    *row_mut(grad_w, j0 + r) = *acc_r;
                }
            }
        }
        sum_rows_into(delta, grad_b);
    }
}

/// Kernels for any width on `matrixmultiply`'s GEMM.
pub(crate) struct Gemm {
    pub(crate) width: usize,
}

impl<T: Float> HiddenKernels<T> for Gemm {
    fn forward(&self, h_in: &[T], wt: &[T], b: &[T], h_out: &mut [T]) {
        let w = self.width;
        for out in h_out.chunks_exact_mut(w) {
            out.copy_from_slice(b);
        }
        let edges = h_in.len() / w;
        gemm(edges, w, w, (h_in, w, 1), (wt, w, 1), T::ONE, h_out);
        for h in h_out.iter_mut() {
            *h = relu(*h);
        }
    }

    fn backward(&self, delta_out: &[T], w_matrix: &[T], h_in: &[T], delta_in: &mut [T]) {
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

    fn weight_grad(&self, delta: &[T], h_in: &[T], grad_w: &mut [T], grad_b: &mut [T]) {
        let w = self.width;
        let edges = delta.len() / w;
        // δᵀ is δ read with swapped strides.
        gemm(w, edges, w, (delta, 1, w), (h_in, w, 1), T::ONE, grad_w);
        sum_rows_into(delta, grad_b);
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
    for (d, &a) in delta.iter_mut().zip(h) {
        *d = if a > T::ZERO { *d } else { T::ZERO };
    }
}

/// `sums[j] += Σ_rows m[row][j]` for a row-major matrix with `sums.len()` columns.
#[inline(always)]
fn sum_rows_into<T: Float>(m: &[T], sums: &mut [T]) {
    for r in m.chunks_exact(sums.len()) {
        for (s, &v) in sums.iter_mut().zip(r) {
            *s += v;
        }
    }
}

/// Input layer: `h = relu(x · W₀ᵀ + b₀)` with `w0t = W₀ᵀ` (`26 × W`).
///
/// The colour and shape blocks of `x` are one-hot, so about two thirds of its entries are
/// zero; skipping them is exact (they would add `0 · w`) and makes this layer cheap.
#[inline(always)]
pub(crate) fn input_forward<T: Float>(x: &[T], w0t: &[T], b0: &[T], h: &mut [T]) {
    let width = b0.len();
    for (x_e, h_e) in x.chunks_exact(EDGE_FEATURES).zip(h.chunks_exact_mut(width)) {
        h_e.copy_from_slice(b0);
        for (&x_k, w_k) in x_e.iter().zip(w0t.chunks_exact(width)) {
            if x_k != T::ZERO {
                for (h_j, &w_kj) in h_e.iter_mut().zip(w_k) {
                    *h_j += x_k * w_kj;
                }
            }
        }
        for h_j in h_e.iter_mut() {
            *h_j = relu(*h_j);
        }
    }
}

/// Input layer's weight gradient in transposed form: `∂W₀ᵀ += xᵀ · δ` (`26 × W`, zero entries of
/// `x` skipped), and `∂b₀ += Σ δ`.
#[inline(always)]
pub(crate) fn input_weight_grad<T: Float>(
    delta: &[T],
    x: &[T],
    grad_w0t: &mut [T],
    grad_b0: &mut [T],
) {
    let width = grad_b0.len();
    for (x_e, d_e) in x.chunks_exact(EDGE_FEATURES).zip(delta.chunks_exact(width)) {
        for (&x_k, g_k) in x_e.iter().zip(grad_w0t.chunks_exact_mut(width)) {
            if x_k != T::ZERO {
                for (g, &d) in g_k.iter_mut().zip(d_e) {
                    *g += x_k * d;
                }
            }
        }
    }
    sum_rows_into(delta, grad_b0);
}

/// Gradient of the edge inputs: `∂x = δ · W₀` (`E × 26`, overwritten).
#[inline(always)]
pub(crate) fn input_grad<T: Float>(delta: &[T], w0: &[T], d_x: &mut [T]) {
    let width = w0.len() / EDGE_FEATURES;
    for (d_e, dx_e) in delta
        .chunks_exact(width)
        .zip(d_x.chunks_exact_mut(EDGE_FEATURES))
    {
        let mut acc = [T::ZERO; EDGE_FEATURES];
        for (&d_j, w_j) in d_e.iter().zip(w0.chunks_exact(EDGE_FEATURES)) {
            for (a, &w) in acc.iter_mut().zip(w_j) {
                *a += d_j * w;
            }
        }
        dx_e.copy_from_slice(&acc);
    }
}

/// Dot product with eight interleaved partial sums, so that it vectorises despite the fixed
/// (non-reassociated) floating-point order.
#[inline(always)]
fn dot<T: Float>(a: &[T], b: &[T]) -> T {
    const LANES: usize = 8;
    let mut partial = [T::ZERO; LANES];
    let whole = a.len() - a.len() % LANES;
    for (ca, cb) in a[..whole]
        .chunks_exact(LANES)
        .zip(b[..whole].chunks_exact(LANES))
    {
        for l in 0..LANES {
            partial[l] += ca[l] * cb[l];
        }
    }
    for (l, (&x, &y)) in a[whole..].iter().zip(&b[whole..]).enumerate() {
        partial[l] += x * y;
    }
    let [p0, p1, p2, p3, p4, p5, p6, p7] = partial;
    ((p0 + p1) + (p2 + p3)) + ((p4 + p5) + (p6 + p7))
}

/// Output layer: `y = h · w + b` per edge.
#[inline(always)]
pub(crate) fn output_forward<T: Float>(h: &[T], w: &[T], b: T, y: &mut [T]) {
    for (h_e, y_e) in h.chunks_exact(w.len()).zip(y.iter_mut()) {
        *y_e = dot(h_e, w) + b;
    }
}

/// Output layer's gradients, given `dy = ∂L/∂y` per edge: `∂w += Σ dy·h`, `∂b += Σ dy`.
#[inline(always)]
pub(crate) fn output_weight_grad<T: Float>(dy: &[T], h: &[T], grad_w: &mut [T], grad_b: &mut T) {
    for (&dy_e, h_e) in dy.iter().zip(h.chunks_exact(grad_w.len())) {
        *grad_b += dy_e;
        for (g, &a) in grad_w.iter_mut().zip(h_e) {
            *g += dy_e * a;
        }
    }
}

/// Delta of the last hidden layer: `δ = (dy·w) ⊙ 1[h > 0]`.
#[inline(always)]
pub(crate) fn output_delta<T: Float>(dy: &[T], w: &[T], h: &[T], delta: &mut [T]) {
    let width = w.len();
    for ((&dy_e, h_e), d_e) in dy
        .iter()
        .zip(h.chunks_exact(width))
        .zip(delta.chunks_exact_mut(width))
    {
        for ((d, &w_j), &a) in d_e.iter_mut().zip(w).zip(h_e) {
            *d = if a > T::ZERO { dy_e * w_j } else { T::ZERO };
        }
    }
}
