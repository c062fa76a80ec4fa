//! A Gymnasium-style interface to Watch&Move, so that algorithms other than ours can use the
//! world: a seeded `reset`, a `step` on the flat action `object * 11 + move` that returns the
//! observation, a reward, `terminated` and `truncated`.
//!
//! The environment has no goal: reward and termination come from functions the caller supplies
//! (a learned reward, say). By default the reward is 0 and episodes only end by truncation.
//!
//! Besides the Gymnasium calls it offers what bindings and look-ahead need: `step_into` and
//! `reset_into` write the observation into a caller's buffer (a NumPy array, a batch), and
//! `set_state` teleports the objects after checking the state (strictly, or only that the
//! simulator can represent it). Many of them stepped as one batch, with autoreset:
//! [`crate::vector::VectorEnv`].

use crate::action::{Action, ACTIONS_PER_OBJECT};
use crate::feasibility::Infeasible;
use crate::physics::World;
use crate::sampler;
use crate::shape::ObjectSpec;
use crate::state::{write_observation, State};
use crate::task::Scenario;
use crate::Feasibility;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A function of the state reached by a step. `Sync` too, so that an environment can be shared
/// with (and stepped from) other threads, as Python bindings require.
pub type StateFn<T> = Box<dyn Fn(&State) -> T + Send + Sync>;

/// Where `reset` puts the objects.
#[derive(Debug, Clone, PartialEq)]
pub enum StartLayout {
    /// Always this state.
    Fixed(State),
    /// A uniformly random feasible layout, drawn from the reset seed's stream.
    Random,
}

/// What one `step` returns, as in Gymnasium.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    /// The N × 13 observation after the step, flattened.
    pub observation: Vec<f32>,
    /// The reward function's value at the new state.
    pub reward: f64,
    /// Whether the termination predicate holds at the new state.
    pub terminated: bool,
    /// Whether the episode reached `max_episode_steps`.
    pub truncated: bool,
}

/// What one [`WatchMoveEnv::step_into`] returns besides the observation it wrote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSignals {
    /// The reward function's value at the new state.
    pub reward: f64,
    /// Whether the termination predicate holds at the new state.
    pub terminated: bool,
    /// Whether the episode reached `max_episode_steps`.
    pub truncated: bool,
}

/// How strictly [`WatchMoveEnv::set_state`] checks a state before the objects are moved there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateCheck {
    /// The state must be feasible ([`Feasibility::check`]: centres in the sampling bounds and
    /// apart, no overlap), as for a state read from a file.
    Feasible,
    /// One finite pose per object with every centre inside the walls: any state the simulator
    /// can step from, such as one it reached with two objects in contact.
    InsideWalls,
}

/// Why [`WatchMoveEnv::set_state`] refused a state (the environment is left unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// The state breaks a feasibility rule (also: wrong object count, a non-finite pose).
    #[error("infeasible state: {0}")]
    Infeasible(Infeasible),
    /// A centre lies outside the room's walls.
    #[error("object {0} lies outside the walls")]
    OutsideWalls(usize),
}

/// An action outside `0 .. 11 N`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("action {action} is out of range: the action space is 0..{size}")]
pub struct InvalidAction {
    /// The flat action given.
    pub action: usize,
    /// Size of the action space.
    pub size: usize,
}

/// Watch&Move as a Gymnasium-style environment.
pub struct WatchMoveEnv {
    objects: Vec<ObjectSpec>,
    world: World,
    feasibility: Feasibility,
    start: StartLayout,
    template: State,
    rng: ChaCha8Rng,
    max_episode_steps: usize,
    steps: usize,
    reward: Option<StateFn<f64>>,
    termination: Option<StateFn<bool>>,
}

impl WatchMoveEnv {
    /// The default episode length of the original environment.
    pub const DEFAULT_MAX_EPISODE_STEPS: usize = 6;

    /// An environment over the scenario's objects and room, starting at its train layout.
    pub fn new(scenario: &Scenario) -> Self {
        WatchMoveEnv {
            objects: scenario.objects.clone(),
            world: World::new(&scenario.objects, scenario.world),
            feasibility: Feasibility::new(&scenario.objects, scenario.world),
            start: StartLayout::Fixed(scenario.train.clone()),
            template: scenario.train.clone(),
            rng: ChaCha8Rng::seed_from_u64(0),
            max_episode_steps: Self::DEFAULT_MAX_EPISODE_STEPS,
            steps: 0,
            reward: None,
            termination: None,
        }
    }

    /// Sets where `reset` puts the objects.
    pub fn with_start(mut self, start: StartLayout) -> Self {
        self.start = start;
        self
    }

    /// Sets the episode length after which `truncated` is reported.
    pub fn with_max_episode_steps(mut self, steps: usize) -> Self {
        self.max_episode_steps = steps;
        self
    }

    /// Sets the reward function of the reached state.
    pub fn with_reward(mut self, reward: StateFn<f64>) -> Self {
        self.reward = Some(reward);
        self
    }

    /// Sets the termination predicate of the reached state.
    pub fn with_termination(mut self, termination: StateFn<bool>) -> Self {
        self.termination = Some(termination);
        self
    }

    /// Number of discrete actions: 11 per object.
    pub fn action_space_size(&self) -> usize {
        self.objects.len() * ACTIONS_PER_OBJECT
    }

    /// Length of an observation: 13 per object.
    pub fn observation_size(&self) -> usize {
        self.objects.len() * crate::state::OBS_PER_OBJECT
    }

    /// The objects, in index order.
    pub fn objects(&self) -> &[ObjectSpec] {
        &self.objects
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.steps
    }

    /// Starts an episode. A seed re-seeds the environment's random stream (used by
    /// [`StartLayout::Random`]); without one the stream continues.
    pub fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        let mut observation = vec![0.0; self.observation_size()];
        self.reset_into(seed, &mut observation);
        observation
    }

    /// [`WatchMoveEnv::reset`], writing the observation into `out` (length N × 13).
    ///
    /// # Panics
    /// If `out` has the wrong length.
    pub fn reset_into(&mut self, seed: Option<u64>, out: &mut [f32]) {
        if let Some(seed) = seed {
            self.seed(seed);
        }
        let start = match &self.start {
            StartLayout::Fixed(state) => state.clone(),
            StartLayout::Random => {
                sampler::uniform(&self.feasibility, &self.template, &mut self.rng)
                    .unwrap_or_else(|| self.template.clone())
            }
        };
        self.world.set_state(&start);
        self.steps = 0;
        write_observation(&start, &self.objects, out);
    }

    /// Re-seeds the random stream [`StartLayout::Random`] draws from, without starting an
    /// episode (for a seeded reset to a given state).
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// Starts an episode at `state`, which must be feasible, instead of the start layout (the
    /// random stream is untouched). On an error nothing changes.
    pub fn reset_to(&mut self, state: &State) -> Result<Vec<f32>, StateError> {
        self.set_state(state, StateCheck::Feasible)?;
        self.steps = 0;
        Ok(state.observation(&self.objects))
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.world.state()
    }

    /// Borrows the current state.
    pub fn state_ref(&self) -> &State {
        self.world.state_ref()
    }

    /// Whether `state` passes `check` for this environment's objects and room.
    pub fn check_state(&self, state: &State, check: StateCheck) -> Result<(), StateError> {
        match check {
            StateCheck::Feasible => self
                .feasibility
                .check(state)
                .map_err(StateError::Infeasible),
            StateCheck::InsideWalls => {
                if state.len() != self.objects.len() {
                    return Err(StateError::Infeasible(Infeasible::WrongCount {
                        expected: self.objects.len(),
                        got: state.len(),
                    }));
                }
                let walls = self.world.config().walls;
                for (i, p) in state.poses.iter().enumerate() {
                    if !(p.x.is_finite() && p.y.is_finite() && p.angle.is_finite()) {
                        return Err(StateError::Infeasible(Infeasible::NotFinite(i)));
                    }
                    if !walls.contains(p.x, p.y) {
                        return Err(StateError::OutsideWalls(i));
                    }
                }
                Ok(())
            }
        }
    }

    /// Moves the objects to `state` (at rest) after checking it; the episode's step count is
    /// kept, so a look-ahead can step and come back. On an error nothing changes.
    pub fn set_state(&mut self, state: &State, check: StateCheck) -> Result<(), StateError> {
        self.check_state(state, check)?;
        self.world.set_state(state);
        Ok(())
    }

    /// Applies the flat action `object * 11 + move`.
    pub fn step(&mut self, action: usize) -> Result<StepOutcome, InvalidAction> {
        let mut observation = vec![0.0; self.observation_size()];
        let signals = self.step_into(action, &mut observation)?;
        Ok(StepOutcome {
            observation,
            reward: signals.reward,
            terminated: signals.terminated,
            truncated: signals.truncated,
        })
    }

    /// [`WatchMoveEnv::step`], writing the observation into `out` (length N × 13) instead of
    /// allocating one. An invalid action changes nothing.
    ///
    /// # Panics
    /// If `out` has the wrong length.
    pub fn step_into(
        &mut self,
        action: usize,
        out: &mut [f32],
    ) -> Result<StepSignals, InvalidAction> {
        let decoded = Action::from_flat(action, self.objects.len()).ok_or(InvalidAction {
            action,
            size: self.action_space_size(),
        })?;
        let state = self.world.step(decoded);
        self.steps += 1;
        write_observation(&state, &self.objects, out);
        Ok(StepSignals {
            reward: self.reward.as_ref().map_or(0.0, |r| r(&state)),
            terminated: self.termination.as_ref().is_some_and(|t| t(&state)),
            truncated: self.steps >= self.max_episode_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Move;
    use crate::task::builtin;

    #[test]
    fn gymnasium_style_episode() {
        let task = builtin("task1").expect("task1");
        let mut env = WatchMoveEnv::new(&task.scenario)
            .with_max_episode_steps(3)
            .with_reward(Box::new(|s: &State| s.poses[0].y))
            .with_termination(Box::new(|s: &State| s.poses[0].y < 19.5));
        assert_eq!(env.action_space_size(), 33);
        assert_eq!(env.observation_size(), 39);
        let obs = env.reset(Some(1));
        assert_eq!(obs, task.scenario.train.observation(&task.scenario.objects));
        let down = Action::new(0, Move::Down).to_flat();
        let first = env.step(down).expect("valid action");
        assert!(first.reward < 20.0 && !first.terminated && !first.truncated);
        let second = env.step(down).expect("valid action");
        assert!(second.terminated && !second.truncated);
        let third = env.step(down).expect("valid action");
        assert!(third.truncated);
        assert_eq!(
            env.step(33),
            Err(InvalidAction {
                action: 33,
                size: 33
            })
        );
        // Reset starts over from the same layout.
        assert_eq!(env.reset(None), obs);
    }

    #[test]
    fn random_starts_follow_the_seed() {
        let task = builtin("task6").expect("task6");
        let mut env = WatchMoveEnv::new(&task.scenario).with_start(StartLayout::Random);
        let a = env.reset(Some(9));
        let b = env.reset(Some(9));
        let c = env.reset(Some(10));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(task.scenario.feasibility().is_feasible(&env.state()));
    }

    #[test]
    fn step_into_and_reset_into_match_the_allocating_calls() {
        let task = builtin("task7").expect("task7");
        let mut a = WatchMoveEnv::new(&task.scenario).with_start(StartLayout::Random);
        let mut b = WatchMoveEnv::new(&task.scenario).with_start(StartLayout::Random);
        let mut out = vec![f32::NAN; b.observation_size()];
        b.reset_into(Some(4), &mut out);
        assert_eq!(a.reset(Some(4)), out);
        for action in [3, 17, 25, 40] {
            let outcome = a.step(action).expect("valid action");
            let signals = b.step_into(action, &mut out).expect("valid action");
            assert_eq!(outcome.observation, out);
            assert!(!signals.terminated && signals.reward == 0.0);
        }
        assert_eq!(b.elapsed_steps(), 4);
        let before = b.state();
        assert!(b.step_into(44, &mut out).is_err());
        assert_eq!(b.state(), before);
    }

    #[test]
    fn set_state_checks_and_keeps_the_step_count() {
        let task = builtin("task1").expect("task1");
        let mut env = WatchMoveEnv::new(&task.scenario);
        env.reset(None);
        env.step(0).expect("valid action");
        let moved = task.scenario.tests[0].clone();
        env.set_state(&moved, StateCheck::Feasible)
            .expect("a feasible state");
        assert_eq!(env.state(), moved);
        assert_eq!(env.elapsed_steps(), 1);

        // Two centres on top of each other: infeasible, but inside the walls.
        let mut stacked = moved.clone();
        stacked.poses[1] = stacked.poses[0];
        assert!(matches!(
            env.set_state(&stacked, StateCheck::Feasible),
            Err(StateError::Infeasible(Infeasible::TooClose(0, 1)))
        ));
        assert_eq!(env.state(), moved, "a refused state changes nothing");
        env.set_state(&stacked, StateCheck::InsideWalls)
            .expect("representable");

        let walls = task.scenario.world.walls;
        let mut outside = moved.clone();
        outside.poses[2].x = walls.x_max + 0.5;
        assert_eq!(
            env.set_state(&outside, StateCheck::InsideWalls),
            Err(StateError::OutsideWalls(2))
        );
        let mut short = moved.clone();
        short.poses.pop();
        assert!(env.set_state(&short, StateCheck::InsideWalls).is_err());
        let mut nan = moved;
        nan.poses[0].angle = f64::NAN;
        assert!(env.set_state(&nan, StateCheck::InsideWalls).is_err());
        assert_eq!(env.state(), stacked);
    }

    #[test]
    fn reset_to_starts_an_episode_at_a_feasible_state() {
        let task = builtin("task1").expect("task1");
        let mut env = WatchMoveEnv::new(&task.scenario).with_max_episode_steps(2);
        env.reset(None);
        env.step(0).expect("valid action");
        let start = task.scenario.tests[0].clone();
        let obs = env.reset_to(&start).expect("a test layout is feasible");
        assert_eq!(obs, start.observation(&task.scenario.objects));
        assert_eq!(env.elapsed_steps(), 0);
        assert_eq!(env.state(), start);
    }
}
