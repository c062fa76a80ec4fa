//! Helpers shared by the `nn_*` tests: random networks, observations and graphs.

#![allow(dead_code)]

use gem_learn::nn::{EdgeMlp, EdgeMlpConfig, Float};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Features per object.
pub const OBJECT_FEATURES: usize = 13;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_net<T: Float>(seed: u64, config: EdgeMlpConfig) -> EdgeMlp<T> {
    EdgeMlp::new(config, &mut rng(seed)).expect("valid configuration")
}

/// Observations of `states` states of `objects` objects: positions in ±15, angles in ±π, one
/// colour and one shape set per object.
pub fn random_observations<T: Float>(rng: &mut impl Rng, states: usize, objects: usize) -> Vec<T> {
    let mut out = vec![T::ZERO; states * objects * OBJECT_FEATURES];
    for object in out.chunks_exact_mut(OBJECT_FEATURES) {
        object[0] = T::from_f64(rng.gen_range(-15.0..15.0));
        object[1] = T::from_f64(rng.gen_range(-15.0..15.0));
        object[2] = T::from_f64(rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI));
        object[3 + rng.gen_range(0..5)] = T::ONE;
        object[8 + rng.gen_range(0..5)] = T::ONE;
    }
    out
}

/// Ordered pairs of the complete graph on `n` objects, `(i, j)` then `(j, i)` per edge.
pub fn dense_pairs(n: usize) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            pairs.push((i, j));
            pairs.push((j, i));
        }
    }
    pairs
}

pub fn bits<T: Float>(values: &[T]) -> Vec<u64> {
    values.iter().map(|v| v.to_f64().to_bits()).collect()
}
