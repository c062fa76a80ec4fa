//! A Gymnasium-style interface to Watch&Move, so that algorithms other than ours can use the
//! world: a seeded `reset`, a `step` on the flat action `object * 11 + move` that returns the
//! observation, a reward, `terminated` and `truncated`.
//!
//! The environment has no goal: reward and termination come from functions the caller supplies
//! (a learned reward, say). By default the reward is 0 and episodes only end by truncation.

use crate::action::{Action, ACTIONS_PER_OBJECT};
use crate::physics::World;
use crate::sampler;
use crate::shape::ObjectSpec;
use crate::state::State;
use crate::task::Scenario;
use crate::Feasibility;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A function of the state reached by a step.
pub type StateFn<T> = Box<dyn Fn(&State) -> T + Send>;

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

    /// Starts an episode. A seed re-seeds the environment's random stream (used by
    /// [`StartLayout::Random`]); without one the stream continues.
    pub fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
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
        start.observation(&self.objects)
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.world.state()
    }

    /// Applies the flat action `object * 11 + move`.
    pub fn step(&mut self, action: usize) -> Result<StepOutcome, InvalidAction> {
        let decoded = Action::from_flat(action, self.objects.len()).ok_or(InvalidAction {
            action,
            size: self.action_space_size(),
        })?;
        let state = self.world.step(decoded);
        self.steps += 1;
        Ok(StepOutcome {
            observation: state.observation(&self.objects),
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
}
