//! Recorded demonstrations: the JSON file format of `task-format.md`.

use crate::action::{Action, Move};
use crate::state::{Pose, State};
use serde::{Deserialize, Serialize};

/// How far (metres, or radians) an object must move in a state-only demonstration to count as
/// acting rather than being nudged by a push.
pub const ACTIVE_MOTION: f64 = 0.1;

/// A demonstration: the expert's states, and the actions between them when known.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// `states[0]` is the initial state; one more state than actions.
    pub states: Vec<State>,
    /// The action taken from each state but the last; `None` for state-only demonstrations.
    pub actions: Option<Vec<Action>>,
}

/// The on-disk form: `{"format": 1, "task": "...", "states": [...], "actions": [[object, "move"], ...]}`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DemoFile {
    format: u32,
    task: String,
    states: Vec<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    actions: Option<Vec<(usize, Move)>>,
}

/// Why a demonstration file was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemoError {
    /// Not JSON of the expected shape.
    #[error("not a demonstration file: {0}")]
    Parse(String),
    /// A `format` other than 1.
    #[error("`format` must be 1, got {0}")]
    Format(u32),
    /// No states.
    #[error("`states` is empty")]
    Empty,
    /// A state with the wrong number of objects.
    #[error("`states[{index}]` has {got} objects, the task has {expected}")]
    ObjectCount {
        /// Which state.
        index: usize,
        /// Objects in the task.
        expected: usize,
        /// Poses in the state.
        got: usize,
    },
    /// A pose that is not `[x, y]` or `[x, y, angle]` of finite numbers.
    #[error("`states[{index}][{object}]` must be [x, y] or [x, y, angle] of finite numbers")]
    BadPose {
        /// Which state.
        index: usize,
        /// Which object.
        object: usize,
    },
    /// Actions do not number one fewer than states.
    #[error("`actions` has {actions} entries for {states} states (needs one fewer)")]
    ActionCount {
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
    /// An action of an object that does not exist.
    #[error("`actions[{index}]` names object {object}, the task has {objects}")]
    ActionObject {
        /// Which action.
        index: usize,
        /// The object named.
        object: usize,
        /// Objects in the task.
        objects: usize,
    },
}

/// Parses a pose written as `[x, y]` or `[x, y, angle]`; `None` for anything else.
pub fn pose_from_slice(values: &[f64]) -> Option<Pose> {
    let pose = match *values {
        [x, y] => Pose::new(x, y, 0.0),
        [x, y, angle] => Pose::new(x, y, angle),
        _ => return None,
    };
    (pose.x.is_finite() && pose.y.is_finite() && pose.angle.is_finite()).then_some(pose)
}

impl Demonstration {
    /// Number of steps (actions) in the demonstration.
    pub fn len(&self) -> usize {
        self.states.len().saturating_sub(1)
    }

    /// Whether the demonstration has no step.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The first state.
    pub fn initial(&self) -> &State {
        &self.states[0]
    }

    /// The last state.
    pub fn last(&self) -> &State {
        self.states
            .last()
            .expect("a demonstration has at least one state")
    }

    /// The objects the expert acts with — the "active" objects of M-AIRL's policy, derived from
    /// the demonstration, never from the goal: those named by its actions, or, for a state-only
    /// demonstration, those that move more than [`ACTIVE_MOTION`] (m or rad) from their start at
    /// some point (so that a neighbour nudged by a push does not count).
    pub fn moving_objects(&self) -> Vec<usize> {
        let first = self.initial();
        let mut objects: Vec<usize> = match &self.actions {
            Some(actions) => actions.iter().map(|a| a.object).collect(),
            None => (0..first.len())
                .filter(|&i| {
                    self.states.iter().any(|s| {
                        let (p, q) = (&s.poses[i], &first.poses[i]);
                        p.distance(q) > ACTIVE_MOTION || (p.angle - q.angle).abs() > ACTIVE_MOTION
                    })
                })
                .collect(),
        };
        objects.sort_unstable();
        objects.dedup();
        objects
    }

    /// Parses the JSON form and checks its structure against a task of `num_objects` objects.
    pub fn from_json(text: &str, num_objects: usize) -> Result<Demonstration, DemoError> {
        let file: DemoFile =
            serde_json::from_str(text).map_err(|e| DemoError::Parse(e.to_string()))?;
        if file.format != 1 {
            return Err(DemoError::Format(file.format));
        }
        if file.states.is_empty() {
            return Err(DemoError::Empty);
        }
        let mut states = Vec::with_capacity(file.states.len());
        for (index, raw) in file.states.iter().enumerate() {
            if raw.len() != num_objects {
                return Err(DemoError::ObjectCount {
                    index,
                    expected: num_objects,
                    got: raw.len(),
                });
            }
            let poses = raw
                .iter()
                .enumerate()
                .map(|(object, v)| pose_from_slice(v).ok_or(DemoError::BadPose { index, object }))
                .collect::<Result<Vec<_>, _>>()?;
            states.push(State::new(poses));
        }
        let actions = match file.actions {
            None => None,
            Some(raw) => {
                if raw.len() + 1 != states.len() {
                    return Err(DemoError::ActionCount {
                        states: states.len(),
                        actions: raw.len(),
                    });
                }
                let mut actions = Vec::with_capacity(raw.len());
                for (index, (object, kind)) in raw.into_iter().enumerate() {
                    if object >= num_objects {
                        return Err(DemoError::ActionObject {
                            index,
                            object,
                            objects: num_objects,
                        });
                    }
                    actions.push(Action::new(object, kind));
                }
                Some(actions)
            }
        };
        Ok(Demonstration { states, actions })
    }

    /// The JSON form, for the task named `task`.
    pub fn to_json(&self, task: &str) -> String {
        let file = DemoFile {
            format: 1,
            task: task.to_string(),
            states: self
                .states
                .iter()
                .map(|s| s.poses.iter().map(|p| vec![p.x, p.y, p.angle]).collect())
                .collect(),
            actions: self
                .actions
                .as_ref()
                .map(|acts| acts.iter().map(|a| (a.object, a.kind)).collect()),
        };
        let mut text = serde_json::to_string(&file).expect("demonstrations always serialise");
        text.push('\n');
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip() {
        let demo = Demonstration {
            states: vec![
                State::new(vec![Pose::new(1.0, 2.0, 0.0), Pose::new(3.0, 4.0, 0.5)]),
                State::new(vec![Pose::new(1.5, 2.0, 0.0), Pose::new(3.0, 4.0, 0.5)]),
            ],
            actions: Some(vec![Action::new(0, Move::Right)]),
        };
        let text = demo.to_json("t");
        assert_eq!(Demonstration::from_json(&text, 2), Ok(demo.clone()));
        assert_eq!(demo.moving_objects(), vec![0]);
        // Without actions: object 0 moved 0.5, past the threshold; a 0.05 nudge does not count.
        let mut state_only = demo.clone();
        state_only.actions = None;
        state_only.states[1].poses[1].x += 0.05;
        assert_eq!(state_only.moving_objects(), vec![0]);
        assert!(matches!(
            Demonstration::from_json(&text, 3),
            Err(DemoError::ObjectCount { .. })
        ));
    }

    #[test]
    fn rejects_bad_files() {
        let bad = [
            (r#"{"format":2,"task":"t","states":[[[1,2]]]}"#, "format"),
            (r#"{"format":1,"task":"t","states":[]}"#, "empty"),
            (r#"{"format":1,"task":"t","states":[[[1]]]}"#, "pose"),
            (
                r#"{"format":1,"task":"t","states":[[[1,2]]],"actions":[[0,"up"]]}"#,
                "count",
            ),
            (
                r#"{"format":1,"task":"t","states":[[[1,2]],[[1,2]]],"actions":[[3,"up"]]}"#,
                "object",
            ),
            (
                r#"{"format":1,"task":"t","states":[[[1,2]],[[1,2]]],"actions":[[0,"jump"]]}"#,
                "parse",
            ),
            (r#"{"format":1,"states":[[[1,2]]]}"#, "parse"),
            ("not json", "parse"),
        ];
        for (text, what) in bad {
            assert!(Demonstration::from_json(text, 1).is_err(), "{what}: {text}");
        }
    }
}
