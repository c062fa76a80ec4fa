//! Central finite differences in f64 against the analytic backward pass, for sampled entries
//! of every parameter tensor and for the edge features, under both fine-tune losses and for
//! both kernel families.

mod nn_support;

use gem_learn::nn::{
    ranking_loss, regression_loss, EdgeBatch, EdgeInput, EdgeMlp, EdgeMlpConfig, Gradients,
    KernelChoice, Workspace, EDGE_FEATURES,
};
use nn_support::{bits, dense_pairs, random_net, random_observations, rng};
use rand::Rng;

const STATES: usize = 4;
const STEP: f64 = 1e-5;

#[derive(Clone, Copy, Debug)]
enum Objective {
    /// `mean((R − r)²)` over all states.
    Regression,
    /// `mean(max(0, m + R(s⁻) − R(s⁺)))` with states 0, 1 positive and 2, 3 negative.
    Ranking { margin: f64 },
}

struct Problem {
    batch: EdgeBatch<f64>,
    targets: Vec<f64>,
    objective: Objective,
}

impl Problem {
    fn new(seed: u64, objective: Objective) -> Self {
        let mut r = rng(seed);
        let observations = random_observations(&mut r, STATES, 3);
        let batch = EdgeBatch::from_states(&observations, 3, &dense_pairs(3));
        let targets = (0..STATES).map(|_| r.gen_range(-2.0..2.0)).collect();
        Problem {
            batch,
            targets,
            objective,
        }
    }

    /// Loss and `∂loss/∂R` of the objective at `rewards`.
    fn loss(&self, rewards: &[f64]) -> (f64, Vec<f64>) {
        let mut d = vec![0.0; rewards.len()];
        let loss = match self.objective {
            Objective::Regression => regression_loss(rewards, &self.targets, &mut d),
            Objective::Ranking { margin } => {
                let (d_pos, d_neg) = d.split_at_mut(2);
                ranking_loss(&rewards[2..], &rewards[..2], margin, d_neg, d_pos)
            }
        };
        (loss, d)
    }

    fn value(&self, net: &EdgeMlp<f64>, batch: &EdgeBatch<f64>) -> f64 {
        let mut rewards = vec![0.0; STATES];
        net.forward(batch, &mut Workspace::new(), &mut rewards);
        self.loss(&rewards).0
    }

    /// Analytic parameter and feature gradients.
    fn gradients(&self, net: &EdgeMlp<f64>) -> (Gradients<f64>, Vec<f64>) {
        let mut ws = Workspace::new();
        let mut rewards = vec![0.0; STATES];
        net.forward(&self.batch, &mut ws, &mut rewards);
        let (loss, d_rewards) = self.loss(&rewards);
        assert!(loss > 0.0, "the objective must be active to check anything");
        let mut grads = Gradients::zeros_like(net);
        let mut d_features = vec![0.0; self.batch.features.len()];
        net.backward_with_input_grad(
            &self.batch,
            &mut ws,
            &d_rewards,
            &mut grads,
            &mut d_features,
        );
        (grads, d_features)
    }
}

fn assert_matches(what: &str, analytic: f64, numeric: f64) {
    let tol = 1e-7 + 1e-5 * analytic.abs().max(numeric.abs());
    assert!(
        (analytic - numeric).abs() <= tol,
        "{what}: analytic {analytic:e}, finite difference {numeric:e}"
    );
}

/// What a flat parameter index is under the network's input constraint.
enum Entry {
    /// A parameter of its own.
    Free,
    /// A first-layer weight on a centre coordinate of an offset-reading network, tied to
    /// `partner` (the same unit's weight on the other centre): the real parameter moves both,
    /// one by minus the other.
    Tied { partner: usize },
    /// A first-layer weight on an orientation that the network holds at zero.
    Fixed,
}

fn entry(config: &EdgeMlpConfig, index: usize) -> Entry {
    let w0 = config.weight_range(0);
    if !w0.contains(&index) {
        return Entry::Free;
    }
    let column = (index - w0.start) % EDGE_FEATURES;
    let half = EDGE_FEATURES / 2;
    let input = config.input;
    match column {
        0 | 1 if input.reads_offset() => Entry::Tied {
            partner: index + half,
        },
        c if (c == half || c == half + 1) && input.reads_offset() => Entry::Tied {
            partner: index - half,
        },
        c if (c == 2 || c == half + 2) && input.reads_offset() => Entry::Fixed,
        _ => Entry::Free,
    }
}

fn check(config: EdgeMlpConfig, kernels: KernelChoice, objective: Objective, seed: u64) {
    let mut net = random_net::<f64>(seed, config);
    net.set_kernel_choice(kernels);
    let problem = Problem::new(seed + 1, objective);
    let (grads, d_features) = problem.gradients(&net);
    let mut pick = rng(seed + 2);
    let mut nonzero = 0;

    for layer in 0..config.num_linear_layers() {
        for (kind, range) in [
            ("weight", config.weight_range(layer)),
            ("bias", config.bias_range(layer)),
        ] {
            // Six random entries, and in the first layer's weight the centre and orientation
            // columns of one unit (the constrained ones of an offset-reading network).
            let unit = pick.gen_range(0..config.width);
            let half = EDGE_FEATURES / 2;
            let special = [0, 1, 2, half, half + 1, half + 2]
                .map(|column| range.start + unit * EDGE_FEATURES + column);
            let extra = if layer == 0 && kind == "weight" { 6 } else { 0 };
            for k in 0..6 + extra {
                let index = if k < 6 {
                    pick.gen_range(range.clone())
                } else {
                    special[k - 6]
                };
                let partner = match entry(&config, index) {
                    Entry::Free => None,
                    Entry::Tied { partner } => Some(partner),
                    Entry::Fixed => {
                        assert_eq!(grads.values()[index], 0.0, "a fixed weight has no gradient");
                        continue;
                    }
                };
                let at = |delta: f64| {
                    let mut moved = net.clone();
                    moved.update_params(|p| {
                        p[index] += delta;
                        if let Some(partner) = partner {
                            p[partner] -= delta;
                        }
                    });
                    problem.value(&moved, &problem.batch)
                };
                let numeric = (at(STEP) - at(-STEP)) / (2.0 * STEP);
                let analytic = grads.values()[index];
                nonzero += usize::from(analytic != 0.0);
                assert_matches(
                    &format!("{objective:?} {kernels:?} layer {layer} {kind} [{index}]"),
                    analytic,
                    numeric,
                );
            }
        }
    }

    // Every feature of the first edge (one-hot entries included) and a sample of the rest.
    let features = problem.batch.features.len();
    let indices = (0..26).chain((0..20).map(|_| pick.gen_range(26..features)));
    for index in indices {
        let at = |delta: f64| {
            let mut moved = problem.batch.clone();
            moved.features[index] += delta;
            problem.value(&net, &moved)
        };
        let numeric = (at(STEP) - at(-STEP)) / (2.0 * STEP);
        nonzero += usize::from(d_features[index] != 0.0);
        assert_matches(
            &format!("{objective:?} {kernels:?} feature [{index}]"),
            d_features[index],
            numeric,
        );
    }
    assert!(
        nonzero > 40,
        "too few non-zero gradients ({nonzero}) to mean anything"
    );
}

const RANKING: Objective = Objective::Ranking { margin: 3.0 };

#[test]
fn regression_gradients_match_finite_differences() {
    check(
        EdgeMlpConfig::default(),
        KernelChoice::Auto,
        Objective::Regression,
        11,
    );
}

#[test]
fn ranking_gradients_match_finite_differences() {
    check(EdgeMlpConfig::default(), KernelChoice::Auto, RANKING, 21);
}

#[test]
fn bounded_offset_input_gradients_match_finite_differences() {
    // The tied first-layer weights (a finite difference moves a weight and its partner),
    // orientation weights held at zero (they get no gradient), and the offset capped at 10 m:
    // most random rows lie farther apart, some nearer.
    let bounded = EdgeMlpConfig::with_input(EdgeInput::BoundedOffset);
    check(bounded, KernelChoice::Auto, RANKING, 101);
    check(bounded, KernelChoice::Gemm, Objective::Regression, 111);
    check(bounded, KernelChoice::Auto, Objective::Regression, 71);
    check(bounded, KernelChoice::Gemm, RANKING, 81);
}

#[test]
fn gemm_kernels_match_finite_differences() {
    check(
        EdgeMlpConfig::default(),
        KernelChoice::Gemm,
        Objective::Regression,
        31,
    );
    check(EdgeMlpConfig::default(), KernelChoice::Gemm, RANKING, 41);
}

#[test]
fn other_shapes_match_finite_differences() {
    // Width 20 has no fixed-size kernel (GEMM); width 16 has one; one and two hidden layers.
    let narrow = EdgeMlpConfig {
        width: 20,
        hidden_layers: 2,
        ..EdgeMlpConfig::default()
    };
    let shallow = EdgeMlpConfig {
        width: 16,
        hidden_layers: 1,
        input: EdgeInput::Absolute,
    };
    check(narrow, KernelChoice::Auto, Objective::Regression, 51);
    check(shallow, KernelChoice::Auto, RANKING, 61);
}

#[test]
fn input_gradient_alone_equals_the_full_backward() {
    let net = random_net::<f64>(71, EdgeMlpConfig::default());
    let problem = Problem::new(72, Objective::Regression);
    let (_, with_params) = problem.gradients(&net);
    let mut ws = Workspace::new();
    let mut rewards = vec![0.0; STATES];
    net.forward(&problem.batch, &mut ws, &mut rewards);
    let (_, d_rewards) = problem.loss(&rewards);
    let mut alone = vec![f64::NAN; problem.batch.features.len()];
    net.input_grad(&problem.batch, &mut ws, &d_rewards, &mut alone);
    assert_eq!(alone, with_params);
}

#[test]
fn ranking_hinge_is_flat_when_satisfied() {
    let (mut d_neg, mut d_pos) = ([0.0; 2], [0.0; 2]);
    let loss = ranking_loss(&[0.0, 1.0], &[2.0, 1.5], 0.25, &mut d_neg, &mut d_pos);
    // Pair 0: 0.25 + 0 − 2 < 0, inactive; pair 1: 0.25 + 1 − 1.5 = −0.25, inactive.
    assert_eq!(loss, 0.0);
    assert_eq!((d_neg, d_pos), ([0.0; 2], [0.0; 2]));
    let loss = ranking_loss(&[0.0, 1.0], &[2.0, 0.5], 0.25, &mut d_neg, &mut d_pos);
    assert_eq!(loss, 0.75 / 2.0);
    assert_eq!((d_neg, d_pos), ([0.0, 0.5], [0.0, -0.5]));
}

/// Leaving out the states whose reward gradient is zero keeps every sum of the fixed-size
/// kernels (which run in edge order) bit for bit; the GEMM kernels block their sums over the
/// edges, so there it agrees only to rounding and is not checked here.
#[test]
fn states_without_a_gradient_are_left_out_of_backward_bit_for_bit() {
    let net = random_net::<f32>(81, EdgeMlpConfig::default());
    let mut r = rng(82);
    let states = 9;
    let observations = random_observations::<f32>(&mut r, states, 3);
    let batch = EdgeBatch::from_states(&observations, 3, &dense_pairs(3));
    let mut ws = Workspace::new();
    let mut rewards = vec![0.0; states];
    net.forward(&batch, &mut ws, &mut rewards);
    for zeros in [vec![1, 4, 5, 8], vec![0], (0..states).collect(), vec![]] {
        let d_rewards: Vec<f32> = (0..states)
            .map(|s| {
                let g = r.gen_range(-1.0..1.0);
                if zeros.contains(&s) {
                    0.0
                } else {
                    g
                }
            })
            .collect();
        let mut left_out = Gradients::zeros_like(&net);
        net.backward(&batch, &mut ws, &d_rewards, &mut left_out);
        // With the input gradient wanted, backward keeps every state.
        let mut full = Gradients::zeros_like(&net);
        let mut d_features = vec![0.0; batch.features.len()];
        net.backward_with_input_grad(&batch, &mut ws, &d_rewards, &mut full, &mut d_features);
        assert_eq!(
            bits(left_out.values()),
            bits(full.values()),
            "zero gradients at {zeros:?}"
        );
    }
}
