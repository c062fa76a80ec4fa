//! Random feasible states: perturbations of a state (query and goal candidates) and uniform
//! layouts (random queries, oracle-line search).

use crate::feasibility::Feasibility;
use crate::state::{Pose, State};
use rand::Rng;

/// How many draws per requested state a sampler may spend before giving up.
pub const ATTEMPTS_PER_STATE: usize = 200;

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
    for _ in 0..ATTEMPTS_PER_STATE {
        for &i in movable {
            let base = origin.poses[i];
            candidate.poses[i] = Pose::new(
                base.x + rng.gen_range(-radius..=radius),
                base.y + rng.gen_range(-radius..=radius),
                base.angle,
            );
        }
        if feasibility.is_feasible(&candidate) {
            return Some(candidate);
        }
    }
    None
}

/// `count` feasible perturbations of `origin` (see [`perturb`]); fewer only if the
/// neighbourhood is almost entirely infeasible.
pub fn perturb_many<R: Rng + ?Sized>(
    feasibility: &Feasibility,
    origin: &State,
    movable: &[usize],
    radius: f64,
    count: usize,
    rng: &mut R,
) -> Vec<State> {
    (0..count)
        .map_while(|_| perturb(feasibility, origin, movable, radius, rng))
        .collect()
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
