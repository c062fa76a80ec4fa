//! Random feasible states: perturbations of a state (query and goal candidates) and uniform
//! layouts (random queries, oracle-line search).

use crate::feasibility::Feasibility;
use crate::state::{Pose, State};
use crate::world::Rect;
use rand::Rng;

/// How many draws per requested state a sampler may spend before giving up.
pub const ATTEMPTS_PER_STATE: usize = 200;

/// Redraws the positions of the `movable` objects of `candidate` around `origin` by
/// U(−radius, radius) per axis (angles kept) and says whether the result is feasible.
fn redraw<R: Rng + ?Sized>(
    feasibility: &Feasibility,
    origin: &State,
    movable: &[usize],
    radius: f64,
    rng: &mut R,
    candidate: &mut State,
) -> bool {
    for &i in movable {
        let base = origin.poses[i];
        candidate.poses[i] = Pose::new(
            base.x + rng.gen_range(-radius..=radius),
            base.y + rng.gen_range(-radius..=radius),
            base.angle,
        );
    }
    feasibility.is_feasible(candidate)
}

/// `state` translated as a whole by a shift drawn uniformly from [−max_shift, max_shift]² cut
/// to the shifts that keep every centre inside `bounds` (no shift on an axis where none fits).
/// Relations between objects do not change; feasibility is the caller's to check.
pub fn translate_within<R: Rng + ?Sized>(
    bounds: &Rect,
    state: &State,
    max_shift: f64,
    rng: &mut R,
) -> State {
    let axis = |values: &mut dyn Iterator<Item = f64>, low: f64, high: f64, rng: &mut R| {
        let (min, max) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let from = (low - min).max(-max_shift);
        let to = (high - max).min(max_shift);
        if from < to {
            rng.gen_range(from..=to)
        } else {
            0.0
        }
    };
    let dx = axis(
        &mut state.poses.iter().map(|p| p.x),
        bounds.x_min,
        bounds.x_max,
        rng,
    );
    let dy = axis(
        &mut state.poses.iter().map(|p| p.y),
        bounds.y_min,
        bounds.y_max,
        rng,
    );
    State::new(
        state
            .poses
            .iter()
            .map(|p| Pose::new(p.x + dx, p.y + dy, p.angle))
            .collect(),
    )
}

/// Moves each object listed in `movable` by U(−radius, radius) on each axis (angles kept, the
/// others stay) until the result is feasible. `None` when `ATTEMPTS_PER_STATE` draws all fail.
pub fn perturb<R: Rng + ?Sized>(
    feasibility: &Feasibility,
    origin: &State,
    movable: &[usize],
    radius: f64,
    rng: &mut R,
) -> Option<State> {
    let mut candidate = origin.clone();
    (0..ATTEMPTS_PER_STATE)
        .any(|_| redraw(feasibility, origin, movable, radius, rng, &mut candidate))
        .then_some(candidate)
}

/// `count` feasible perturbations of `origin` (see [`perturb`]), drawn from a shared budget of
/// `count × ATTEMPTS_PER_STATE` draws, so that a neighbourhood that is mostly infeasible (near a
/// wall or a corner) still yields `count` states; fewer only when the budget runs out.
pub fn perturb_many<R: Rng + ?Sized>(
    feasibility: &Feasibility,
    origin: &State,
    movable: &[usize],
    radius: f64,
    count: usize,
    rng: &mut R,
) -> Vec<State> {
    let mut states = Vec::with_capacity(count);
    let mut candidate = origin.clone();
    for _ in 0..count.saturating_mul(ATTEMPTS_PER_STATE) {
        if states.len() == count {
            break;
        }
        if redraw(feasibility, origin, movable, radius, rng, &mut candidate) {
            states.push(candidate.clone());
        }
    }
    states
}

/// A uniformly random feasible layout: every centre uniform in the bounds, angles taken from
/// `template`. `None` when `ATTEMPTS_PER_STATE` draws all fail.
pub fn uniform<R: Rng + ?Sized>(
    feasibility: &Feasibility,
    template: &State,
    rng: &mut R,
) -> Option<State> {
    let bounds = feasibility.world().bounds;
    let mut candidate = template.clone();
    for _ in 0..ATTEMPTS_PER_STATE {
        for pose in &mut candidate.poses {
            pose.x = rng.gen_range(bounds.x_min..=bounds.x_max);
            pose.y = rng.gen_range(bounds.y_min..=bounds.y_max);
        }
        if feasibility.is_feasible(&candidate) {
            return Some(candidate);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Color, ObjectSpec, Shape};
    use crate::world::WorldConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn translations_keep_offsets_and_centres_in_bounds() {
        let bounds = WorldConfig::DEFAULT.bounds;
        let state = State::new(vec![
            Pose::new(8.0, 16.0, 0.2),
            Pose::new(9.5, 4.0, 0.0),
            Pose::new(12.0, 10.0, -1.0),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut moved_left = false;
        for _ in 0..200 {
            let t = translate_within(&bounds, &state, 10.0, &mut rng);
            let (dx, dy) = (t.poses[0].x - 8.0, t.poses[0].y - 16.0);
            assert!((0.0..=10.0).contains(&dx), "x_min is reached already: {dx}");
            assert!(
                (0.0..=4.0).contains(&dy),
                "4 up to y_max, none below y_min: {dy}"
            );
            moved_left |= dx < 0.0;
            for (p, q) in t.poses.iter().zip(&state.poses) {
                assert!(((p.x - q.x) - dx).abs() < 1e-12 && ((p.y - q.y) - dy).abs() < 1e-12);
                assert_eq!(p.angle, q.angle);
                assert!(bounds.contains(p.x, p.y));
            }
        }
        assert!(!moved_left);
        let wide = State::new(vec![Pose::new(8.0, 4.0, 0.0), Pose::new(24.0, 20.0, 0.0)]);
        assert_eq!(
            translate_within(&bounds, &wide, 10.0, &mut rng),
            wide,
            "no room to move"
        );
    }

    #[test]
    fn perturbations_are_feasible_and_move_only_the_movable() {
        let objects = [
            ObjectSpec::new(Shape::Square, Color::Purple),
            ObjectSpec::new(Shape::Circle, Color::Orange),
            ObjectSpec::new(Shape::Rectangle, Color::Red),
        ];
        let feas = Feasibility::new(&objects, WorldConfig::DEFAULT);
        let origin = State::new(vec![
            Pose::new(14.0, 16.0, 0.0),
            Pose::new(8.0, 4.0, 0.0),
            Pose::new(18.0, 8.0, 0.3),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let states = perturb_many(&feas, &origin, &[0, 2], 6.0, 300, &mut rng);
        assert_eq!(states.len(), 300);
        for s in &states {
            assert!(feas.is_feasible(s));
            assert_eq!(s.poses[1], origin.poses[1]);
            assert!((s.poses[0].x - 14.0).abs() <= 6.0 && (s.poses[2].y - 8.0).abs() <= 6.0);
            assert_eq!(s.poses[2].angle, 0.3);
        }
        let u = uniform(&feas, &origin, &mut rng).expect("room is mostly empty");
        assert!(feas.is_feasible(&u));
    }

    #[test]
    fn a_mostly_infeasible_neighbourhood_still_yields_every_state() {
        // A radius of 60 around a corner of the 16 × 16 bounds keeps under 2 % of the draws
        // inside: runs of `ATTEMPTS_PER_STATE` failures are then common, yet every state comes.
        let objects = [ObjectSpec::new(Shape::Circle, Color::Blue); 2];
        let feas = Feasibility::new(&objects, WorldConfig::DEFAULT);
        let corner = State::new(vec![Pose::new(24.0, 20.0, 0.0), Pose::new(8.0, 4.0, 0.0)]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let states = perturb_many(&feas, &corner, &[0], 60.0, 5000, &mut rng);
        assert_eq!(states.len(), 5000);
        assert!(states.iter().all(|s| feas.is_feasible(s)));
    }

    #[test]
    fn same_seed_same_samples() {
        let objects = [ObjectSpec::new(Shape::Circle, Color::Blue); 2];
        let feas = Feasibility::new(&objects, WorldConfig::DEFAULT);
        let origin = State::new(vec![Pose::new(10.0, 10.0, 0.0), Pose::new(14.0, 10.0, 0.0)]);
        let a = perturb_many(
            &feas,
            &origin,
            &[0, 1],
            6.0,
            20,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let b = perturb_many(
            &feas,
            &origin,
            &[0, 1],
            6.0,
            20,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(a, b);
    }
}
