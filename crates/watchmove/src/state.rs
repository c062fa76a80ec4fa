//! Poses, states and the observation vector.

use crate::shape::ObjectSpec;
use serde::{Deserialize, Serialize};

/// Number of observation features per object: x, y, angle, colour one-hot (5), shape one-hot (5).
pub const OBS_PER_OBJECT: usize = 13;

/// Position of an object's body origin (metres) and its angle (radians, unwrapped).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// x of the body origin.
    pub x: f64,
    /// y of the body origin (y points up).
    pub y: f64,
    /// Rotation in radians, counter-clockwise, not wrapped.
    pub angle: f64,
}

impl Pose {
    /// A pose from its three numbers.
    pub fn new(x: f64, y: f64, angle: f64) -> Self {
        Pose { x, y, angle }
    }

    /// The centre as a point.
    pub fn position(&self) -> [f64; 2] {
        [self.x, self.y]
    }

    /// Euclidean distance between two centres.
    pub fn distance(&self, other: &Pose) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// The poses of all objects of a scenario, in object order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct State {
    /// One pose per object.
    pub poses: Vec<Pose>,
}

impl State {
    /// A state from its poses.
    pub fn new(poses: Vec<Pose>) -> Self {
        State { poses }
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the state has no objects.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Sum over objects of the distance each centre moved from `origin`'s (the evaluation's
    /// displacement term).
    pub fn displacement_from(&self, origin: &State) -> f64 {
        self.poses
            .iter()
            .zip(&origin.poses)
            .map(|(a, b)| a.distance(b))
            .sum()
    }

    /// Whether every number in the state is finite.
    pub fn is_finite(&self) -> bool {
        self.poses
            .iter()
            .all(|p| p.x.is_finite() && p.y.is_finite() && p.angle.is_finite())
    }

    /// The N × 13 observation, flattened row by row: `[x, y, angle, colour one-hot, shape
    /// one-hot]` per object, with no scaling.
    pub fn observation(&self, objects: &[ObjectSpec]) -> Vec<f32> {
        let mut out = vec![0.0; self.poses.len() * OBS_PER_OBJECT];
        write_observation(self, objects, &mut out);
        out
    }
}

/// Writes the observation of `state` into `out` (length N × 13), so that batches can reuse buffers.
pub fn write_observation(state: &State, objects: &[ObjectSpec], out: &mut [f32]) {
    assert_eq!(state.len(), objects.len(), "state and objects disagree");
    assert_eq!(
        out.len(),
        state.len() * OBS_PER_OBJECT,
        "observation buffer size"
    );
    for ((pose, object), row) in state
        .poses
        .iter()
        .zip(objects)
        .zip(out.chunks_exact_mut(OBS_PER_OBJECT))
    {
        row.fill(0.0);
        row[0] = pose.x as f32;
        row[1] = pose.y as f32;
        row[2] = pose.angle as f32;
        row[3 + object.color.index()] = 1.0;
        row[8 + object.shape.index()] = 1.0;
    }
}

/// The observations of `states` one after another: [`write_observation`] for a batch, the
/// form the reward networks score.
pub fn observations(states: &[State], objects: &[ObjectSpec]) -> Vec<f32> {
    let state_len = objects.len() * OBS_PER_OBJECT;
    let mut out = vec![0.0; states.len() * state_len];
    for (state, chunk) in states.iter().zip(out.chunks_exact_mut(state_len.max(1))) {
        write_observation(state, objects, chunk);
    }
    out
}

/// A state as JSON rows, `[[x, y, angle], ...]`: the form run logs, summaries and the web app
/// write states in.
pub fn state_json(state: &State) -> serde_json::Value {
    serde_json::Value::from(
        state
            .poses
            .iter()
            .map(|p| vec![p.x, p.y, p.angle])
            .collect::<Vec<_>>(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Color, Shape};

    #[test]
    fn observation_layout_is_colour_then_shape() {
        let objects = [ObjectSpec::new(Shape::Trapezoid, Color::Red)];
        let state = State::new(vec![Pose::new(18.0, 8.0, 0.5)]);
        let obs = state.observation(&objects);
        let mut expected = vec![0.0f32; 13];
        expected[0] = 18.0;
        expected[1] = 8.0;
        expected[2] = 0.5;
        expected[3 + 3] = 1.0;
        expected[8 + 1] = 1.0;
        assert_eq!(obs, expected);
    }
}
