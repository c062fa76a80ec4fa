//! Optimiser and clipping semantics, and the detection of a diverged network.

mod nn_support;

use gem_learn::nn::{
    clip_grad_norm, Adam, AdamConfig, EdgeBatch, EdgeInput, EdgeMlp, EdgeMlpConfig, FineTuneConfig,
    FineTuner, Gradients, NnError, Workspace, OFFSET_BOUND,
};
use nn_support::{bits, dense_pairs, random_net, random_observations, rng, OBJECT_FEATURES};

fn small_net() -> EdgeMlp<f64> {
    random_net(20, EdgeMlpConfig::default())
}

fn gradients_filled(net: &EdgeMlp<f64>, value: f64) -> Gradients<f64> {
    let mut grads = Gradients::zeros_like(net);
    grads.values_mut().fill(value);
    grads
}

#[test]
fn clip_scales_only_above_the_limit_and_returns_the_norm_before() {
    let net = small_net();
    let n = net.num_params() as f64;
    // Norm 0.5: unchanged.
    let mut grads = gradients_filled(&net, 0.5 / n.sqrt());
    let before = grads.clone();
    let norm = clip_grad_norm(&mut grads, 1.0);
    assert!((norm - 0.5).abs() < 1e-12);
    assert_eq!(grads, before);
    // Norm 4: scaled by 1 / (4 + 1e-6).
    let mut grads = gradients_filled(&net, 4.0 / n.sqrt());
    let norm = clip_grad_norm(&mut grads, 1.0);
    assert!((norm - 4.0).abs() < 1e-12);
    let expected = 4.0 / n.sqrt() * (1.0 / (4.0 + 1e-6));
    assert!(grads.values().iter().all(|&g| (g - expected).abs() < 1e-15));
}

#[test]
fn first_adam_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
    // After one step m̂ = g and v̂ = g², so the update is −lr·g/(|g| + ε) ≈ −lr·sign(g).
    let mut net = small_net();
    let start = net.params().to_vec();
    let mut grads = Gradients::zeros_like(&net);
    for (i, g) in grads.values_mut().iter_mut().enumerate() {
        *g = if i % 3 == 0 {
            0.0
        } else if i % 3 == 1 {
            0.25
        } else {
            -2.0
        };
    }
    let mut adam = Adam::new(AdamConfig::with_lr(1e-2), &net);
    adam.step(&mut net, &grads).expect("finite");
    assert_eq!(adam.steps(), 1);
    for (i, (after, before)) in net.params().iter().zip(&start).enumerate() {
        let expected = match i % 3 {
            0 => 0.0,
            1 => -1e-2,
            _ => 1e-2,
        };
        assert!((after - before - expected).abs() < 1e-8, "parameter {i}");
    }
}

#[test]
fn non_finite_gradients_are_refused_and_change_nothing() {
    let mut net = small_net();
    let start = bits(net.params());
    let mut adam = Adam::new(AdamConfig::default(), &net);
    let mut grads = Gradients::zeros_like(&net);
    grads.values_mut()[17] = f64::NAN;
    assert!(!clip_grad_norm(&mut grads, 1.0).is_finite());
    assert!(matches!(
        adam.step(&mut net, &grads),
        Err(NnError::NonFiniteGradient { .. })
    ));
    assert_eq!(adam.steps(), 0);
    assert_eq!(bits(net.params()), start);
}

#[test]
fn a_diverged_network_is_reported_by_the_fine_tuner() {
    let mut net = small_net();
    // An infinite weight in the first layer makes every reward non-finite.
    let first_weight = net.config().weight_range(0).start;
    net.update_params(|p| p[first_weight] = f64::INFINITY);
    assert!(!net.is_finite());
    let pairs = dense_pairs(3);
    let batch = EdgeBatch::from_states(&random_observations(&mut rng(21), 3, 3), 3, &pairs);
    let mut rewards = [0.0; 3];
    net.forward(&batch, &mut Workspace::new(), &mut rewards);
    assert!(
        rewards.iter().any(|r| !r.is_finite()),
        "NaN/inf reaches the rewards"
    );

    let start = bits(net.params());
    let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
    let result = tuner.step(&mut net, &batch, &[0.0], 1);
    assert!(
        matches!(result, Err(NnError::NonFiniteLoss { .. })),
        "{result:?}"
    );
    assert_eq!(bits(net.params()), start);
}

#[test]
fn fine_tuning_fits_a_regression_target() {
    // 300 steps on a fixed batch drive the regression loss down by orders of magnitude.
    let mut net: EdgeMlp<f32> = random_net(22, EdgeMlpConfig::default());
    let pairs = dense_pairs(3);
    let batch = EdgeBatch::from_states(&random_observations(&mut rng(23), 4, 3), 3, &pairs);
    let targets = [1.0f32, -1.0, 0.5, 0.0];
    let config = FineTuneConfig {
        adam: AdamConfig::with_lr(3e-3),
        ..FineTuneConfig::default()
    };
    let mut tuner = FineTuner::new(config, &net);
    let first = tuner.step(&mut net, &batch, &targets, 0).expect("finite");
    let mut last = first;
    for _ in 0..300 {
        last = tuner.step(&mut net, &batch, &targets, 0).expect("finite");
    }
    assert!(
        last.loss < first.loss * 1e-2,
        "loss {} → {}",
        first.loss,
        last.loss
    );
}

#[test]
fn invalid_configurations_are_errors() {
    for config in [
        EdgeMlpConfig {
            width: 0,
            hidden_layers: 4,
            ..EdgeMlpConfig::default()
        },
        EdgeMlpConfig {
            width: 32,
            hidden_layers: 0,
            ..EdgeMlpConfig::default()
        },
    ] {
        assert!(matches!(
            EdgeMlp::<f32>::new(config, &mut rng(0)),
            Err(NnError::InvalidConfig(_))
        ));
    }
    assert!(matches!(
        EdgeMlp::<f32>::from_params(EdgeMlpConfig::default(), vec![0.0; 10]),
        Err(NnError::ParameterCount { .. })
    ));
}

/// The rewards of `observations` (states of 3 objects, dense pairs) under `net`.
fn rewards_of(net: &EdgeMlp<f32>, observations: &[f32]) -> Vec<f32> {
    let batch = EdgeBatch::from_states(observations, 3, &dense_pairs(3));
    let mut rewards = vec![0.0; batch.num_states()];
    net.forward(&batch, &mut Workspace::new(), &mut rewards);
    rewards
}

/// The same states with every object moved by `(dx, dy)`.
fn shifted(observations: &[f32], dx: f32, dy: f32) -> Vec<f32> {
    let mut out = observations.to_vec();
    for object in out.chunks_exact_mut(13) {
        object[0] += dx;
        object[1] += dy;
    }
    out
}

/// The same states with every object turned by `angle`.
fn turned(observations: &[f32], angle: f32) -> Vec<f32> {
    let mut out = observations.to_vec();
    for object in out.chunks_exact_mut(13) {
        object[2] += angle;
    }
    out
}

/// Whether `net` gives `a` and `b` the same rewards (to f32 rounding of a sum).
fn same_rewards(net: &EdgeMlp<f32>, a: &[f32], b: &[f32]) -> bool {
    let (ra, rb) = (rewards_of(net, a), rewards_of(net, b));
    ra.iter()
        .zip(&rb)
        .all(|(x, y)| (x - y).abs() <= 1e-4 * x.abs().max(1.0))
}

#[test]
fn offset_reading_networks_ignore_a_common_shift_before_and_after_training() {
    let observations = random_observations(&mut rng(25), 6, 3);
    let moved = shifted(&observations, 7.25, -3.5);
    let rotated = turned(&observations, 1.2);
    // The paper's network reads positions and orientations as they are.
    let absolute: EdgeMlp<f32> = random_net(24, EdgeMlpConfig::with_input(EdgeInput::Absolute));
    assert!(!same_rewards(&absolute, &observations, &moved));
    assert!(!same_rewards(&absolute, &observations, &rotated));
    {
        let input = EdgeInput::BoundedOffset;
        let mut net: EdgeMlp<f32> = random_net(24, EdgeMlpConfig::with_input(input));
        let batch = EdgeBatch::from_states(&observations, 3, &dense_pairs(3));
        let targets = [1.0f32, -1.0, 0.5, 0.0, 2.0, -0.5];
        let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
        for step in 0..=200 {
            assert!(
                same_rewards(&net, &observations, &moved),
                "{input:?}, step {step}"
            );
            assert!(
                same_rewards(&net, &observations, &rotated),
                "{input:?}, step {step}"
            );
            tuner.step(&mut net, &batch, &targets, 0).expect("finite");
        }
        // Still constrained bit for bit: the constructor that checks it accepts the weights.
        EdgeMlp::from_params(net.config(), net.params().to_vec()).expect("still constrained");
    }
}

#[test]
fn a_bounded_offset_network_reads_far_pairs_by_direction_only() {
    // Two objects along one direction: past the bound every distance reads alike; 3 m and 6 m
    // apart (inside it) they do not.
    let net: EdgeMlp<f64> = random_net(27, EdgeMlpConfig::with_input(EdgeInput::BoundedOffset));
    let pair_at = |distance: f64| {
        let mut observations = random_observations(&mut rng(28), 1, 2);
        let direction = (0.6, -0.8);
        observations[OBJECT_FEATURES] = observations[0] - direction.0 * distance;
        observations[OBJECT_FEATURES + 1] = observations[1] - direction.1 * distance;
        let mut reward = [0.0];
        net.score_states(
            &observations,
            2,
            &dense_pairs(2),
            &mut Workspace::new(),
            &mut reward,
        );
        reward[0]
    };
    assert_ne!(pair_at(3.0), pair_at(6.0));
    let at_bound = pair_at(OFFSET_BOUND);
    for beyond in [OFFSET_BOUND + 1.0, OFFSET_BOUND + 10.0] {
        assert!((pair_at(beyond) - at_bound).abs() < 1e-12, "{beyond} m");
    }
}

#[test]
fn untied_weights_are_refused_for_an_offset_network() {
    let net: EdgeMlp<f32> = random_net(26, EdgeMlpConfig::with_input(EdgeInput::Absolute));
    let offset = EdgeMlpConfig::with_input(EdgeInput::BoundedOffset);
    assert!(matches!(
        EdgeMlp::from_params(offset, net.params().to_vec()),
        Err(NnError::InvalidConfig(_))
    ));
}
