//! The edge MLP against PyTorch float64 golden vectors (tests/data/edge_mlp_golden.json, see
//! its `note`): rewards of 48 states on a two-edge graph of 4 objects, the fine-tune loss
//! (regression + ranking), every parameter's gradient, and the parameters after three clipped
//! Adam steps.

use gem_learn::nn::{
    bias_name, ranking_loss, regression_loss, weight_name, EdgeBatch, EdgeMlp, EdgeMlpConfig,
    FineTuneConfig, FineTuner, Float, Gradients, Workspace,
};
use serde_json::Value;

const GOLDEN: &str = include_str!("data/edge_mlp_golden.json");

struct Golden {
    json: Value,
}

impl Golden {
    fn load() -> Self {
        Golden {
            json: serde_json::from_str(GOLDEN).expect("golden JSON parses"),
        }
    }

    fn numbers(value: &Value) -> Vec<f64> {
        match value {
            Value::Array(items) => items.iter().flat_map(Self::numbers).collect(),
            Value::Number(n) => vec![n.as_f64().expect("finite number")],
            other => panic!("not a number or array: {other}"),
        }
    }

    fn get(&self, key: &str) -> &Value {
        self.json.get(key).unwrap_or_else(|| panic!("key {key}"))
    }

    fn flat(&self, key: &str) -> Vec<f64> {
        Self::numbers(self.get(key))
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        self.get("pairs")
            .as_array()
            .expect("pairs array")
            .iter()
            .map(|p| {
                let p = Self::numbers(p);
                (p[0] as usize, p[1] as usize)
            })
            .collect()
    }

    /// A state dict (`"0.weight"` → nested lists) flattened in the network's parameter order.
    fn state_dict(dict: &Value, config: &EdgeMlpConfig) -> Vec<f64> {
        (0..config.num_linear_layers())
            .flat_map(|l| {
                let weight = Self::numbers(&dict[weight_name(l)]);
                let bias = Self::numbers(&dict[bias_name(l)]);
                weight.into_iter().chain(bias)
            })
            .collect()
    }

    fn net<T: Float>(&self) -> EdgeMlp<T> {
        let config = EdgeMlpConfig::with_input(gem_learn::nn::EdgeInput::Absolute);
        let params = Self::state_dict(self.get("params0"), &config);
        EdgeMlp::from_params(config, params.into_iter().map(T::from_f64).collect())
            .expect("golden parameters fit the default network")
    }

    /// Regression states, then positives, then negatives, as one batch.
    fn batch<T: Float>(&self) -> EdgeBatch<T> {
        let observations: Vec<T> = ["reg", "pos", "neg"]
            .iter()
            .flat_map(|key| self.flat(key))
            .map(T::from_f64)
            .collect();
        EdgeBatch::from_states(&observations, 4, &self.pairs())
    }

    fn steps(&self) -> &[Value] {
        self.get("adam_steps").as_array().expect("adam_steps array")
    }
}

/// `|actual − expected| ≤ tol · max(1, max |expected|)` for every entry, with a message naming
/// the worst entry.
fn assert_close<T: Float>(what: &str, actual: &[T], expected: &[f64], tol: f64) {
    assert_eq!(actual.len(), expected.len(), "{what}: length");
    let scale = expected.iter().fold(1.0f64, |m, e| m.max(e.abs()));
    let (worst, err) = actual
        .iter()
        .zip(expected)
        .map(|(a, e)| (a.to_f64() - e).abs())
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, e)| if e > best.1 { (i, e) } else { best },
        );
    assert!(
        err <= tol * scale,
        "{what}: entry {worst} is {} but PyTorch has {} (error {err:e}, tolerance {:e})",
        actual[worst],
        expected[worst],
        tol * scale
    );
}

fn check_rewards<T: Float>(tol: f64) {
    let golden = Golden::load();
    let net = golden.net::<T>();
    let batch = golden.batch::<T>();
    let mut rewards = vec![T::ZERO; 48];
    net.forward(&batch, &mut Workspace::new(), &mut rewards);
    assert_close(
        "reward_reg",
        &rewards[..16],
        &golden.flat("reward_reg"),
        tol,
    );
    assert_close(
        "reward_pos",
        &rewards[16..32],
        &golden.flat("reward_pos"),
        tol,
    );
    assert_close(
        "reward_neg",
        &rewards[32..],
        &golden.flat("reward_neg"),
        tol,
    );
}

/// The loss and raw (unclipped) gradients through the low-level API: forward, both losses,
/// backward.
fn loss_and_gradients<T: Float>(
    net: &EdgeMlp<T>,
    batch: &EdgeBatch<T>,
    targets: &[T],
) -> (f64, Gradients<T>) {
    let mut ws = Workspace::new();
    let mut rewards = vec![T::ZERO; 48];
    let mut d_rewards = vec![T::ZERO; 48];
    net.forward(batch, &mut ws, &mut rewards);
    let (d_reg, d_ranked) = d_rewards.split_at_mut(16);
    let (d_pos, d_neg) = d_ranked.split_at_mut(16);
    let loss = regression_loss(&rewards[..16], targets, d_reg)
        + ranking_loss(&rewards[32..], &rewards[16..32], T::ZERO, d_neg, d_pos);
    let mut grads = Gradients::zeros_like(net);
    net.backward(batch, &mut ws, &d_rewards, &mut grads);
    (loss.to_f64(), grads)
}

/// Three fine-tune steps with the library's `FineTuner`, checked after each against the
/// recorded loss, gradient norm and updated parameters; before each, the gradients of the
/// low-level API are checked against the recorded ones.
fn check_adam_steps<T: Float>(tol: f64) {
    let golden = Golden::load();
    let config = EdgeMlpConfig::with_input(gem_learn::nn::EdgeInput::Absolute);
    let mut net = golden.net::<T>();
    let batch = golden.batch::<T>();
    let targets: Vec<T> = golden
        .flat("targets")
        .into_iter()
        .map(T::from_f64)
        .collect();
    let mut tuner = FineTuner::new(FineTuneConfig::default(), &net);
    assert_eq!(golden.steps().len(), 3);
    for (k, step) in golden.steps().iter().enumerate() {
        let expected_loss = step["loss"].as_f64().expect("loss");
        let expected_norm = step["grad_norm_before_clip"].as_f64().expect("norm");

        let (loss, grads) = loss_and_gradients(&net, &batch, &targets);
        assert_close(&format!("step {k} loss"), &[loss], &[expected_loss], tol);
        for l in 0..config.num_linear_layers() {
            for (name, actual) in [
                (weight_name(l), grads.weight(l)),
                (bias_name(l), grads.bias(l)),
            ] {
                let expected = Golden::numbers(&step["grads"][&name]);
                assert_close(&format!("step {k} grad {name}"), actual, &expected, tol);
            }
        }

        let report = tuner
            .step(&mut net, &batch, &targets, 16)
            .expect("finite step");
        assert_close(
            &format!("step {k} tuner loss"),
            &[report.loss],
            &[expected_loss],
            tol,
        );
        assert_close(
            &format!("step {k} grad norm"),
            &[report.grad_norm],
            &[expected_norm],
            tol,
        );
        let expected_params = Golden::state_dict(&step["params_after"], &config);
        assert_close(
            &format!("step {k} params"),
            net.params(),
            &expected_params,
            tol,
        );
    }
}

#[test]
fn rewards_match_pytorch_in_f64() {
    check_rewards::<f64>(1e-9);
}

#[test]
fn rewards_match_pytorch_in_f32() {
    check_rewards::<f32>(1e-4);
}

#[test]
fn loss_gradients_and_adam_steps_match_pytorch_in_f64() {
    check_adam_steps::<f64>(1e-9);
}

#[test]
fn loss_gradients_and_adam_steps_match_pytorch_in_f32() {
    check_adam_steps::<f32>(1e-4);
}

#[test]
fn golden_clip_is_active() {
    // The golden run exercises the clip: its gradient norms exceed 1.
    let golden = Golden::load();
    for step in golden.steps() {
        assert!(step["grad_norm_before_clip"].as_f64().expect("norm") > 1.0);
    }
}
