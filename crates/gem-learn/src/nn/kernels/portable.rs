//! The fixed-size kernels, generic over the width `W` and the block of `R` rows × `C` columns
//! whose sums live in registers. Every build (the baseline, `avx2`, `avx512`) compiles these same
//! `inline(always)` bodies with its own instruction set and block, so all builds agree bit for bit.

// Index loops over const-size arrays read like the maths and compile to the same code.
#![allow(clippy::needless_range_loop)]

use crate::nn::edges::EDGE_FEATURES;
use crate::nn::float::Float;

/// Edges per tile of the weight-gradient kernel, so that the tile's deltas and inputs stay in L1
/// while every block of gradient rows sweeps over them.
const GRAD_TILE_EDGES: usize = 64;

/// ReLU that lets NaN through (unlike `max`), so that a diverging network stays detectable.
// `!(a <= 0)` rather than `a > 0`: it is true for NaN.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub(super) fn relu<T: Float>(a: T) -> T {
    a.keep_if(!(a <= T::ZERO))
}

/// Row `i` of a row-major matrix with `N` columns, as an array reference.
#[inline(always)]
fn row<T, const N: usize>(m: &[T], i: usize) -> &[T; N] {
    row_part::<T, N, N>(m, i, 0)
}

#[inline(always)]
fn row_mut<T, const N: usize>(m: &mut [T], i: usize) -> &mut [T; N] {
    row_part_mut::<T, N, N>(m, i, 0)
}

/// Columns `c0..c0 + N` of row `i` of a row-major matrix with `M` columns.
#[inline(always)]
fn row_part<T, const M: usize, const N: usize>(m: &[T], i: usize, c0: usize) -> &[T; N] {
    m[i * M + c0..i * M + c0 + N]
        .try_into()
        .expect("a slice of N elements")
}

#[inline(always)]
fn row_part_mut<T, const M: usize, const N: usize>(
    m: &mut [T],
    i: usize,
    c0: usize,
) -> &mut [T; N] {
    (&mut m[i * M + c0..i * M + c0 + N])
        .try_into()
        .expect("a slice of N elements")
}

/// `acc[r][j] += Σ_k inputs[r·K + k] · m[k][c0 + j]` for `R` consecutive rows and `C` columns
/// at once, `m` row-major `K × N`: a block of `R × C` sums that lives in registers.
#[inline(always)]
fn accumulate_block<T: Float, const K: usize, const N: usize, const R: usize, const C: usize>(
    inputs: &[T],
    m: &[T],
    c0: usize,
    acc: &mut [[T; C]; R],
) {
    let inputs = &inputs[..R * K];
    assert!(m.len() == K * N && c0 + C <= N);
    for k in 0..K {
        let m_k: &[T; C] = row_part::<T, N, C>(m, k, c0);
        for r in 0..R {
            let x = inputs[r * K + k];
            for j in 0..C {
                acc[r][j] = x.mul_add(m_k[j], acc[r][j]);
            }
        }
    }
}

/// What a layer does to its sums on their way out of the registers. Fused into the store, so
/// that no second pass rewrites the output in place: LLVM compiles such a pass to masked stores,
/// which AMD's Zen microcodes (a third of the hidden layers' time there, measured).
#[derive(Clone, Copy)]
enum Activation<'a, T> {
    /// `relu(sum)`: the forward pass.
    Relu,
    /// `sum ⊙ 1[h > 0]` for the rows `h` of the layer's input: the backward pass through the
    /// ReLU below.
    ReluGate(&'a [T]),
}

impl<T: Float> Activation<'_, T> {
    /// Writes columns `c0..c0 + C` of row `e` of the `W`-column output from their sums.
    #[inline(always)]
    fn write<const W: usize, const C: usize>(
        self,
        sums: &[T; C],
        e: usize,
        c0: usize,
        out: &mut [T],
    ) {
        let out: &mut [T; C] = row_part_mut::<T, W, C>(out, e, c0);
        match self {
            Activation::Relu => {
                for j in 0..C {
                    out[j] = relu(sums[j]);
                }
            }
            Activation::ReluGate(h) => {
                let h: &[T; C] = row_part::<T, W, C>(h, e, c0);
                for j in 0..C {
                    out[j] = sums[j].keep_if(h[j] > T::ZERO);
                }
            }
        }
    }
}

/// `output[e] = activation(init + input[e] · m)` for every row `e`, `m` row-major `W × W`.
///
/// Rows go in blocks of `R` rows × `C` columns (`C` divides `W`), then the remainder in whole
/// rows, two and then one at a time.
#[inline(always)]
fn rows_times_matrix<T: Float, const W: usize, const R: usize, const C: usize>(
    input: &[T],
    m: &[T],
    init: &[T; W],
    activation: Activation<'_, T>,
    output: &mut [T],
) {
    assert_eq!(m.len(), W * W);
    assert_eq!(input.len(), output.len());
    let rows = input.len() / W;
    let mut e = 0;
    while e + R <= rows {
        row_block::<T, W, R, C>(input, m, init, activation, output, e);
        e += R;
    }
    while e + 2 <= rows {
        row_block::<T, W, 2, W>(input, m, init, activation, output, e);
        e += 2;
    }
    if e < rows {
        row_block::<T, W, 1, W>(input, m, init, activation, output, e);
    }
}

/// Whether blocks of `C` columns tile a row of `W`.
#[inline(always)]
const fn divides<const C: usize, const W: usize>() -> bool {
    C <= W && W.is_multiple_of(C)
}

/// Rows `e0..e0 + R` of [`rows_times_matrix`], `C` columns at a time.
#[inline(always)]
fn row_block<T: Float, const W: usize, const R: usize, const C: usize>(
    input: &[T],
    m: &[T],
    init: &[T; W],
    activation: Activation<'_, T>,
    output: &mut [T],
    e0: usize,
) {
    let inputs = &input[e0 * W..(e0 + R) * W];
    for c0 in (0..W).step_by(C) {
        let mut acc = [*row_part::<T, W, C>(init, 0, c0); R];
        accumulate_block::<T, W, W, R, C>(inputs, m, c0, &mut acc);
        for (r, sums) in acc.iter().enumerate() {
            activation.write::<W, C>(sums, e0 + r, c0, output);
        }
    }
}

#[inline(always)]
pub(super) fn hidden_forward<T: Float, const W: usize, const R: usize, const C: usize>(
    h_in: &[T],
    wt: &[T],
    b: &[T],
    h_out: &mut [T],
) {
    let b = row(b, 0);
    if divides::<C, W>() {
        rows_times_matrix::<T, W, R, C>(h_in, wt, b, Activation::Relu, h_out);
    } else {
        rows_times_matrix::<T, W, R, W>(h_in, wt, b, Activation::Relu, h_out);
    }
}

#[inline(always)]
pub(super) fn hidden_delta<T: Float, const W: usize, const R: usize, const C: usize>(
    delta_out: &[T],
    w: &[T],
    h_in: &[T],
    delta_in: &mut [T],
) {
    assert_eq!(h_in.len(), delta_in.len());
    let (zero, gate) = (&[T::ZERO; W], Activation::ReluGate(h_in));
    if divides::<C, W>() {
        rows_times_matrix::<T, W, R, C>(delta_out, w, zero, gate, delta_in);
    } else {
        rows_times_matrix::<T, W, R, W>(delta_out, w, zero, gate, delta_in);
    }
}

#[inline(always)]
pub(super) fn hidden_weight_grad<T: Float, const W: usize, const R: usize, const C: usize>(
    delta: &[T],
    h_in: &[T],
    grad_w: &mut [T],
    grad_b: &mut [T],
) {
    if divides::<C, W>() {
        weight_grad_blocks::<T, W, R, C>(delta, h_in, grad_w);
    } else {
        weight_grad_blocks::<T, W, R, W>(delta, h_in, grad_w);
    }
    sum_rows_into::<T, W>(delta, grad_b);
}

/// `∂W[j][k] += Σ_e δ[e][j] · h[e][k]`: blocks of `R` gradient rows × `C` columns (`C` divides
/// `W`) stay in registers while a tile of edges streams past; the rows left over go two and then
/// one at a time, whole.
#[inline(always)]
fn weight_grad_blocks<T: Float, const W: usize, const R: usize, const C: usize>(
    delta: &[T],
    h_in: &[T],
    grad_w: &mut [T],
) {
    assert_eq!(grad_w.len(), W * W);
    assert_eq!(delta.len(), h_in.len());
    for (delta_tile, h_tile) in delta
        .chunks(GRAD_TILE_EDGES * W)
        .zip(h_in.chunks(GRAD_TILE_EDGES * W))
    {
        let mut j0 = 0;
        while j0 + R <= W {
            grad_block::<T, W, R, C>(delta_tile, h_tile, grad_w, j0);
            j0 += R;
        }
        while j0 + 2 <= W {
            grad_block::<T, W, 2, W>(delta_tile, h_tile, grad_w, j0);
            j0 += 2;
        }
        if j0 < W {
            grad_block::<T, W, 1, W>(delta_tile, h_tile, grad_w, j0);
        }
    }
}

/// Gradient rows `j0..j0 + R` of [`hidden_weight_grad`] over one tile of edges, `C` columns at a
/// time.
#[inline(always)]
fn grad_block<T: Float, const W: usize, const R: usize, const C: usize>(
    delta_tile: &[T],
    h_tile: &[T],
    grad_w: &mut [T],
    j0: usize,
) {
    for c0 in (0..W).step_by(C) {
        let mut acc = [[T::ZERO; C]; R];
        for r in 0..R {
            acc[r] = *row_part::<T, W, C>(grad_w, j0 + r, c0);
        }
        for (d, h) in delta_tile.chunks_exact(W).zip(h_tile.chunks_exact(W)) {
            let d: &[T; R] = row_part::<T, W, R>(d, 0, j0);
            let h: &[T; C] = row_part::<T, W, C>(h, 0, c0);
            for r in 0..R {
                for k in 0..C {
                    acc[r][k] = d[r].mul_add(h[k], acc[r][k]);
                }
            }
        }
        for r in 0..R {
            *row_part_mut::<T, W, C>(grad_w, j0 + r, c0) = acc[r];
        }
    }
}

/// `sums[j] += Σ_rows m[row][j]` for a row-major matrix with `W` columns.
#[inline(always)]
fn sum_rows_into<T: Float, const W: usize>(m: &[T], sums: &mut [T]) {
    let mut acc: [T; W] = *row(sums, 0);
    for r in m.chunks_exact(W) {
        let r: &[T; W] = row(r, 0);
        for j in 0..W {
            acc[j] += r[j];
        }
    }
    *row_mut(sums, 0) = acc;
}

/// The indices of the non-zero entries of an edge row, in increasing order.
///
/// The colour and shape blocks of an edge row are one-hot, so about two thirds of its entries
/// are zero; skipping them is exact (they would add `0 · w`) and makes the input layer cheap.
/// The entries' flags are gathered into a bit mask by compares that vectorise, then read off
/// lowest bit first: a few instructions per non-zero entry, none per zero one.
struct NonZero(u32);

const _: () = assert!(
    EDGE_FEATURES <= u32::BITS as usize,
    "an edge row fits a u32 mask"
);

impl NonZero {
    #[inline(always)]
    fn of<T: Float>(x: &[T; EDGE_FEATURES]) -> Self {
        let mut mask = 0;
        for k in 0..EDGE_FEATURES {
            mask |= u32::from(x[k] != T::ZERO) << k;
        }
        NonZero(mask)
    }
}

impl Iterator for NonZero {
    type Item = usize;

    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        if self.0 == 0 {
            return None;
        }
        let k = self.0.trailing_zeros() as usize;
        self.0 &= self.0 - 1;
        Some(k)
    }
}

#[inline(always)]
pub(super) fn input_forward<T: Float, const W: usize, const R: usize, const C: usize>(
    x: &[T],
    w0t: &[T],
    b0: &[T],
    h: &mut [T],
) {
    assert_eq!(w0t.len(), EDGE_FEATURES * W);
    let b0: &[T; W] = row(b0, 0);
    for (x_e, h_e) in x.chunks_exact(EDGE_FEATURES).zip(h.chunks_exact_mut(W)) {
        let x_e: &[T; EDGE_FEATURES] = row(x_e, 0);
        let mut acc = *b0;
        for k in NonZero::of(x_e) {
            let x_k = x_e[k];
            let w_k: &[T; W] = row(w0t, k);
            for j in 0..W {
                acc[j] = x_k.mul_add(w_k[j], acc[j]);
            }
        }
        let h_e: &mut [T; W] = row_mut(h_e, 0);
        for j in 0..W {
            h_e[j] = relu(acc[j]);
        }
    }
}

#[inline(always)]
pub(super) fn input_weight_grad<T: Float, const W: usize, const R: usize, const C: usize>(
    delta: &[T],
    x: &[T],
    grad_w0t: &mut [T],
    grad_b0: &mut [T],
) {
    assert_eq!(grad_w0t.len(), EDGE_FEATURES * W);
    for (x_e, d_e) in x.chunks_exact(EDGE_FEATURES).zip(delta.chunks_exact(W)) {
        let x_e: &[T; EDGE_FEATURES] = row(x_e, 0);
        let d_e: &[T; W] = row(d_e, 0);
        for k in NonZero::of(x_e) {
            let x_k = x_e[k];
            let g_k: &mut [T; W] = row_mut(grad_w0t, k);
            for j in 0..W {
                g_k[j] = x_k.mul_add(d_e[j], g_k[j]);
            }
        }
    }
    sum_rows_into::<T, W>(delta, grad_b0);
}

#[inline(always)]
pub(super) fn input_grad<T: Float, const W: usize, const R: usize, const C: usize>(
    delta: &[T],
    w0: &[T],
    d_x: &mut [T],
) {
    assert_eq!(w0.len(), W * EDGE_FEATURES);
    for (d_e, dx_e) in delta
        .chunks_exact(W)
        .zip(d_x.chunks_exact_mut(EDGE_FEATURES))
    {
        let mut acc = [T::ZERO; EDGE_FEATURES];
        for j in 0..W {
            let d_j = d_e[j];
            let w_j: &[T; EDGE_FEATURES] = row(w0, j);
            for k in 0..EDGE_FEATURES {
                acc[k] = d_j.mul_add(w_j[k], acc[k]);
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
            partial[l] = ca[l].mul_add(cb[l], partial[l]);
        }
    }
    for (l, (&x, &y)) in a[whole..].iter().zip(&b[whole..]).enumerate() {
        partial[l] = x.mul_add(y, partial[l]);
    }
    let [p0, p1, p2, p3, p4, p5, p6, p7] = partial;
    ((p0 + p1) + (p2 + p3)) + ((p4 + p5) + (p6 + p7))
}

#[inline(always)]
pub(super) fn output_forward<T: Float, const W: usize, const R: usize, const C: usize>(
    h: &[T],
    w: &[T],
    b: T,
    y: &mut [T],
) {
    let w: &[T; W] = row(w, 0);
    for (h_e, y_e) in h.chunks_exact(W).zip(y.iter_mut()) {
        *y_e = dot(h_e, w) + b;
    }
}

#[inline(always)]
pub(super) fn output_weight_grad<T: Float, const W: usize, const R: usize, const C: usize>(
    dy: &[T],
    h: &[T],
    grad_w: &mut [T],
    grad_b: &mut T,
) {
    let mut acc: [T; W] = *row(grad_w, 0);
    for (&dy_e, h_e) in dy.iter().zip(h.chunks_exact(W)) {
        *grad_b += dy_e;
        let h_e: &[T; W] = row(h_e, 0);
        for j in 0..W {
            acc[j] = dy_e.mul_add(h_e[j], acc[j]);
        }
    }
    *row_mut(grad_w, 0) = acc;
}

#[inline(always)]
pub(super) fn output_delta<T: Float, const W: usize, const R: usize, const C: usize>(
    dy: &[T],
    w: &[T],
    h: &[T],
    delta: &mut [T],
) {
    assert_eq!(h.len(), delta.len());
    let w: &[T; W] = row(w, 0);
    for ((&dy_e, h_e), d_e) in dy
        .iter()
        .zip(h.chunks_exact(W))
        .zip(delta.chunks_exact_mut(W))
    {
        let h_e: &[T; W] = row(h_e, 0);
        let d_e: &mut [T; W] = row_mut(d_e, 0);
        for j in 0..W {
            d_e[j] = (dy_e * w[j]).keep_if(h_e[j] > T::ZERO);
        }
    }
}
