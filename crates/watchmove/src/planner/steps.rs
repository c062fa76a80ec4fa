//! The one-object steps both experts build on: how far an object is from its target, and the
//! short runs of translations that fine positioning tries.

use crate::action::{Action, Move};
use crate::physics::Dynamics;
use crate::state::State;

pub(crate) fn distance_to(state: &State, object: usize, target: [f64; 2]) -> f64 {
    let p = &state.poses[object];
    (p.x - target[0]).hypot(p.y - target[1])
}

/// The shortest sequence of two or three translations of `object` from `state` that lowers
/// `score` by at least `min_progress` (the best such of its length), with the states after
/// each step; `None` when there is none.
pub(crate) fn fine_steps(
    dynamics: &mut Dynamics,
    state: &State,
    object: usize,
    score: &dyn Fn(&State) -> f64,
    min_progress: f64,
) -> Option<Vec<(Action, State)>> {
    let start = score(state);
    let mut frontier: Vec<Vec<(Action, State)>> = vec![Vec::new()];
    for _depth in 0..3 {
        let mut next_frontier = Vec::with_capacity(frontier.len() * 8);
        let mut best: Option<(f64, Vec<(Action, State)>)> = None;
        for path in &frontier {
            let from = path.last().map_or(state, |(_, s)| s);
            for kind in Move::TRANSLATIONS {
                let action = Action::new(object, kind);
                let next = dynamics.next_state(from, action);
                let mut longer = path.clone();
                longer.push((action, next));
                let value = score(&longer[longer.len() - 1].1);
                if !path.is_empty() && best.as_ref().is_none_or(|(b, _)| value < *b) {
                    best = Some((value, longer.clone()));
                }
                next_frontier.push(longer);
            }
        }
        if let Some((value, path)) = best {
            if start - value >= min_progress {
                return Some(path);
            }
        }
        frontier = next_frontier;
    }
    None
}
