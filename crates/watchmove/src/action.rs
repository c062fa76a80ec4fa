//! The 11 per-object actions and the flat action encoding `object * 11 + action`.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Number of actions available to each object.
pub const ACTIONS_PER_OBJECT: usize = 11;

/// What the acting object does during one step. Directions are in the object's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Move {
    /// Push along the body's +y.
    Up,
    /// Push along the body's −y.
    Down,
    /// Push along the body's −x.
    Left,
    /// Push along the body's +x.
    Right,
    /// Push along (−x, +y), 0.707 of the impulse on each axis.
    UpLeft,
    /// Push along (+x, +y).
    UpRight,
    /// Push along (−x, −y).
    DownLeft,
    /// Push along (+x, −y).
    DownRight,
    /// Counter-clockwise torque.
    TurnLeft,
    /// Clockwise torque.
    TurnRight,
    /// Nothing.
    Stop,
}

impl Move {
    /// All moves in index order.
    pub const ALL: [Move; ACTIONS_PER_OBJECT] = [
        Move::Up,
        Move::Down,
        Move::Left,
        Move::Right,
        Move::UpLeft,
        Move::UpRight,
        Move::DownLeft,
        Move::DownRight,
        Move::TurnLeft,
        Move::TurnRight,
        Move::Stop,
    ];

    /// The eight pushes (every move but the turns and stop), in index order.
    pub const TRANSLATIONS: [Move; 8] = [
        Move::Up,
        Move::Down,
        Move::Left,
        Move::Right,
        Move::UpLeft,
        Move::UpRight,
        Move::DownLeft,
        Move::DownRight,
    ];

    /// Index of the move (0 … 10).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The move with this index, if it exists.
    pub fn from_index(index: usize) -> Option<Move> {
        Move::ALL.get(index).copied()
    }

    /// The name used in traces, demo files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Move::Up => "up",
            Move::Down => "down",
            Move::Left => "left",
            Move::Right => "right",
            Move::UpLeft => "upleft",
            Move::UpRight => "upright",
            Move::DownLeft => "downleft",
            Move::DownRight => "downright",
            Move::TurnLeft => "turnleft",
            Move::TurnRight => "turnright",
            Move::Stop => "stop",
        }
    }

    /// Unit push direction in the body frame (diagonals have 1/√2 per axis); zero for turns
    /// and stop. (The physics applies the original's 0.707 per axis itself.)
    pub fn body_direction(self) -> [f64; 2] {
        const D: f64 = std::f64::consts::FRAC_1_SQRT_2;
        match self {
            Move::Up => [0.0, 1.0],
            Move::Down => [0.0, -1.0],
            Move::Left => [-1.0, 0.0],
            Move::Right => [1.0, 0.0],
            Move::UpLeft => [-D, D],
            Move::UpRight => [D, D],
            Move::DownLeft => [-D, -D],
            Move::DownRight => [D, -D],
            Move::TurnLeft | Move::TurnRight | Move::Stop => [0.0, 0.0],
        }
    }

    /// Sign of the applied torque: +1 turn left, −1 turn right, 0 otherwise.
    pub fn turn_sign(self) -> f64 {
        match self {
            Move::TurnLeft => 1.0,
            Move::TurnRight => -1.0,
            _ => 0.0,
        }
    }
}

impl fmt::Display for Move {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Move {
    type Err = crate::shape::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Move::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| crate::shape::UnknownName {
                kind: "action",
                name: s.to_string(),
                expected: Move::ALL.map(Move::name).join(", "),
            })
    }
}

/// One step's action: which object acts, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Action {
    /// Index of the acting object.
    pub object: usize,
    /// What it does.
    pub kind: Move,
}

impl Action {
    /// An action of `object`.
    pub fn new(object: usize, kind: Move) -> Self {
        Action { object, kind }
    }

    /// The flat encoding `object * 11 + move`, Gymnasium's `Discrete(11 N)`.
    pub fn to_flat(self) -> usize {
        self.object * ACTIONS_PER_OBJECT + self.kind.index()
    }

    /// Decodes a flat action for a scenario of `num_objects`; `None` when out of range.
    pub fn from_flat(flat: usize, num_objects: usize) -> Option<Action> {
        let object = flat / ACTIONS_PER_OBJECT;
        (object < num_objects).then(|| Action {
            object,
            kind: Move::ALL[flat % ACTIONS_PER_OBJECT],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_encoding_round_trips() {
        for flat in 0..44 {
            let action = Action::from_flat(flat, 4).expect("in range");
            assert_eq!(action.to_flat(), flat);
        }
        assert_eq!(Action::from_flat(44, 4), None);
        assert_eq!(Action::new(2, Move::Stop).to_flat(), 32);
    }

    #[test]
    fn names_round_trip() {
        for m in Move::ALL {
            assert_eq!(m.name().parse::<Move>(), Ok(m));
        }
    }
}
