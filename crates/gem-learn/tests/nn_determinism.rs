//! Reproducibility: the same seed gives the same network and the same training result bit for
//! bit, whichever instruction set or entry point computes it.

mod nn_support;

use gem_learn::nn::{
    EdgeBatch, EdgeMlp, EdgeMlpConfig, FineTuneConfig, FineTuner, Float, KernelChoice, StepReport,
    Workspace,
};
use nn_support::{bits, dense_pairs, random_net, random_observations, rng};
use rand::Rng;

/// A short fine-tune from seed `seed` on freshly drawn batches (8 regression states, 4 ranked
/// pairs, 3 objects, dense graph): the final parameters and every step's report.
fn train<T: Float>(seed: u64, kernels: KernelChoice, steps: usize) -> (Vec<T>, Vec<StepReport>) {
    let mut net = random_net::<T>(seed, EdgeMlpConfig::default());
    net.set_kernel_choice(kernels);
    let mut data = rng(seed ^ 0xDA7A);
    let pairs = dense_pairs(3);
    let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
    let mut batch = EdgeBatch::new(pairs.len());
    let reports = (0..steps)
        .map(|_| {
            let observations = random_observations::<T>(&mut data, 16, 3);
            batch.reset(pairs.len());
            for state in observations.chunks_exact(3 * 13) {
                batch.push_state(state, &pairs);
            }
            let targets: Vec<T> = (0..8)
                .map(|_| T::from_f64(data.gen_range(-1.0..1.0)))
                .collect();
            tuner
                .step(&mut net, &batch, &targets, 4)
                .expect("finite training")
        })
        .collect();
    (net.params().to_vec(), reports)
}

#[test]
fn same_seed_same_initialisation() {
    let config = EdgeMlpConfig::default();
    let a = random_net::<f32>(1, config);
    let b = random_net::<f32>(1, config);
    let c = random_net::<f32>(2, config);
    assert_eq!(bits(a.params()), bits(b.params()));
    assert_ne!(bits(a.params()), bits(c.params()));
    // Drawn in f64 and rounded: the f32 network is the rounded f64 one.
    let wide = random_net::<f64>(1, config);
    assert_eq!(bits(wide.cast::<f32>().params()), bits(a.params()));
}

#[test]
fn initialisation_follows_pytorch_bounds() {
    let config = EdgeMlpConfig::default();
    let net = random_net::<f64>(8, config);
    for layer in 0..config.num_linear_layers() {
        let (_, fan_in) = config.layer_shape(layer);
        let bound = 1.0 / (fan_in as f64).sqrt();
        let values: Vec<f64> = net
            .weight(layer)
            .iter()
            .chain(net.bias(layer))
            .copied()
            .collect();
        assert!(
            values.iter().all(|v| v.abs() < bound),
            "layer {layer} within ±{bound}"
        );
        if values.len() > 100 {
            // Uniform: the extremes come close to the bound, the mean close to 0.
            let max = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            assert!(
                max > 0.95 * bound && mean.abs() < 0.1 * bound,
                "layer {layer}"
            );
        }
    }
}

#[test]
fn same_seed_same_training_result() {
    let (params_a, reports_a) = train::<f32>(5, KernelChoice::Auto, 40);
    let (params_b, reports_b) = train::<f32>(5, KernelChoice::Auto, 40);
    assert_eq!(bits(&params_a), bits(&params_b));
    assert_eq!(reports_a, reports_b);
    let (params_c, _) = train::<f32>(6, KernelChoice::Auto, 40);
    assert_ne!(bits(&params_a), bits(&params_c));
    // Training did something.
    let initial = random_net::<f32>(5, EdgeMlpConfig::default());
    assert_ne!(bits(&params_a), bits(initial.params()));
}

#[test]
fn simd_and_portable_builds_agree_bit_for_bit() {
    let (simd32, reports32) = train::<f32>(7, KernelChoice::Auto, 25);
    let (portable32, portable_reports32) = train::<f32>(7, KernelChoice::Portable, 25);
    assert_eq!(bits(&simd32), bits(&portable32));
    assert_eq!(reports32, portable_reports32);
    let (simd64, _) = train::<f64>(7, KernelChoice::Auto, 10);
    let (portable64, _) = train::<f64>(7, KernelChoice::Portable, 10);
    assert_eq!(bits(&simd64), bits(&portable64));
}

#[test]
fn gemm_kernels_compute_the_same_function() {
    // Different summation order, so equal to rounding only.
    let (fixed, _) = train::<f64>(9, KernelChoice::Auto, 10);
    let (gemm, _) = train::<f64>(9, KernelChoice::Gemm, 10);
    let worst = fixed
        .iter()
        .zip(&gemm)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-12,
        "fixed-size and GEMM kernels differ by {worst:e}"
    );
}

#[test]
fn scoring_equals_forward_and_parallel_equals_serial() {
    let net = random_net::<f32>(10, EdgeMlpConfig::default());
    let pairs = dense_pairs(4);
    // 1000 states: several parallel jobs and scoring chunks, with ragged ends.
    let observations = random_observations::<f32>(&mut rng(11), 1000, 4);
    let mut serial = vec![0.0; 1000];
    net.score_states(&observations, 4, &pairs, &mut Workspace::new(), &mut serial);
    let mut parallel = vec![0.0; 1000];
    net.score_states_parallel(&observations, 4, &pairs, &mut parallel);
    assert_eq!(bits(&serial), bits(&parallel));

    let batch = EdgeBatch::from_states(&observations, 4, &pairs);
    let mut forward = vec![0.0; 1000];
    net.forward(&batch, &mut Workspace::new(), &mut forward);
    assert_eq!(bits(&serial), bits(&forward));
    assert!(serial.iter().all(|r| r.is_finite()));
}

#[test]
fn a_reused_workspace_gives_the_results_of_a_fresh_one() {
    let net = random_net::<f32>(12, EdgeMlpConfig::default());
    let pairs = dense_pairs(3);
    let big = EdgeBatch::from_states(&random_observations(&mut rng(13), 30, 3), 3, &pairs);
    let small = EdgeBatch::from_states(&random_observations(&mut rng(14), 3, 3), 3, &pairs);
    let mut reused = Workspace::new();
    let mut out_big = vec![0.0; 30];
    net.forward(&big, &mut reused, &mut out_big);
    let mut out_reused = vec![0.0; 3];
    net.forward(&small, &mut reused, &mut out_reused);
    let mut out_fresh = vec![0.0; 3];
    net.forward(&small, &mut Workspace::new(), &mut out_fresh);
    assert_eq!(bits(&out_reused), bits(&out_fresh));
}

#[test]
fn reward_is_the_mean_over_the_graph_pairs() {
    // One edge: R = (y(x0, x1) + y(x1, x0)) / 2, each y being the reward of a one-pair state.
    let net: EdgeMlp<f64> = random_net(15, EdgeMlpConfig::default());
    let observation = random_observations::<f64>(&mut rng(16), 1, 2);
    let mut ws = Workspace::new();
    let mut both = [0.0];
    net.score_states(&observation, 2, &[(0, 1), (1, 0)], &mut ws, &mut both);
    let mut forward = [0.0];
    let mut backward = [0.0];
    net.score_states(&observation, 2, &[(0, 1)], &mut ws, &mut forward);
    net.score_states(&observation, 2, &[(1, 0)], &mut ws, &mut backward);
    assert_eq!(both[0], (forward[0] + backward[0]) / 2.0);
    assert_ne!(forward[0], backward[0], "the edge MLP is not symmetric");
}
