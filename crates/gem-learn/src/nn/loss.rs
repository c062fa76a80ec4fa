//! The fine-tune losses on state rewards, each returning the loss and adding `∂loss/∂R` into
//! caller-provided slices (so several losses can share one batch's gradient vector).

use super::float::Float;

/// Regression `mean((R(s) − r)²)`; adds `2(R(s) − r)/n` to `d_rewards`. Empty input: loss 0.
pub fn regression_loss<T: Float>(rewards: &[T], targets: &[T], d_rewards: &mut [T]) -> T {
    assert_eq!(rewards.len(), targets.len(), "one target per reward");
    assert_eq!(rewards.len(), d_rewards.len(), "one gradient per reward");
    if rewards.is_empty() {
        return T::ZERO;
    }
    let n = T::from_f64(rewards.len() as f64);
    let two = T::from_f64(2.0);
    let mut sum = T::ZERO;
    for ((&reward, &target), d) in rewards.iter().zip(targets).zip(d_rewards.iter_mut()) {
        let error = reward - target;
        sum += error * error;
        *d += two * error / n;
    }
    sum / n
}

/// Ranking hinge `mean(max(0, margin + R(s⁻) − R(s⁺)))` over pairs `(negatives[k],
/// positives[k])`; `margin = 0` is the paper's fine-tune loss. Adds `±1/n` to the gradients of
/// the pairs that violate the margin (none at the hinge itself, as PyTorch's ReLU).
pub fn ranking_loss<T: Float>(
    negatives: &[T],
    positives: &[T],
    margin: T,
    d_negatives: &mut [T],
    d_positives: &mut [T],
) -> T {
    assert_eq!(
        negatives.len(),
        positives.len(),
        "negatives and positives pair up"
    );
    assert_eq!(
        negatives.len(),
        d_negatives.len(),
        "one gradient per negative"
    );
    assert_eq!(
        positives.len(),
        d_positives.len(),
        "one gradient per positive"
    );
    if negatives.is_empty() {
        return T::ZERO;
    }
    let n = T::from_f64(negatives.len() as f64);
    let share = T::ONE / n;
    let mut sum = T::ZERO;
    for (k, (&neg, &pos)) in negatives.iter().zip(positives).enumerate() {
        let violation = margin + neg - pos;
        // Written so that a NaN violation is added to the loss (and shows) rather than dropped.
        if violation <= T::ZERO {
            continue;
        }
        sum += violation;
        d_negatives[k] += share;
        d_positives[k] -= share;
    }
    sum / n
}
