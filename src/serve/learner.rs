//! The one place where the web app talks to a learner: a thin adapter over the binary's
//! [`Learner`] (every method behind one type) for a person as the oracle.
//!
//! The server needs exactly five things of a method: start it (or restore it from a
//! checkpoint), compute the next query, apply an answer, checkpoint it, and choose goals at test
//! time. Everything else in `serve` goes through [`HumanLearner`].

use crate::learner::{Learner, MethodConfig, MethodName};
use anyhow::{Context, Result};
use gem_learn::evaluation::{self, Evaluation, GoalSearchConfig};
use gem_learn::graph::Graph;
use gem_learn::nn::EdgeMlp;
use gem_learn::oracle::Answer;
use gem_learn::seed::Seeds;
use serde_json::json;
use watchmove::{Demonstration, Goal, Scenario, State};

/// A query as the person sees it and as the answers log records it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShownQuery {
    /// Index of the query in the run, from 0 (also its id in the API).
    pub iteration: usize,
    /// The state the person judges.
    pub state: State,
    /// What the query tests, as JSON for the log: the change in words, the current and the
    /// proposed graph with their mappings. Never shown on the page, so as not to lead the person.
    pub proposal: serde_json::Value,
}

/// A method driven by a person's answers.
pub struct HumanLearner {
    learner: Learner,
}

impl HumanLearner {
    /// Whether a person can be the oracle of `method`: not of one that asks no query.
    pub fn check_method(method: MethodName) -> Result<(), String> {
        if method == MethodName::Mairl {
            return Err(format!(
                "method `{method}` asks no query: serve a method that learns from answers"
            ));
        }
        Ok(())
    }

    /// A new run from the demonstration and R0 (`None` for a method that does not use it).
    pub fn start(
        config: &MethodConfig,
        scenario: &Scenario,
        demo: &Demonstration,
        r0: Option<&EdgeMlp<f32>>,
        seed: u64,
    ) -> Result<Self> {
        let learner = Learner::new(config, scenario, demo, r0, Seeds::new(seed))?;
        Ok(HumanLearner { learner })
    }

    /// The run continued from a [`checkpoint`](Self::checkpoint), exactly.
    pub fn restore(config: &MethodConfig, scenario: &Scenario, checkpoint: &str) -> Result<Self> {
        // Only `mairl` needs R0 to restore, and it is never served.
        let learner = Learner::restore(config, scenario, None, checkpoint)?;
        Ok(HumanLearner { learner })
    }

    /// The whole state as text; a query computed and not answered yet is part of it, so a
    /// restored learner shows the very same query.
    pub fn checkpoint(&self) -> Result<String> {
        self.learner.checkpoint()
    }

    /// Queries answered so far (skips included).
    pub fn answered(&self) -> usize {
        self.learner.iteration()
    }

    /// The query waiting for an answer, computing it first if none is waiting (slow: a
    /// fine-tune and a search).
    pub fn prepare(&mut self) -> Result<ShownQuery> {
        let query = self
            .learner
            .prepare()?
            .context("this method asks no query")?;
        Ok(ShownQuery {
            iteration: query.iteration,
            state: query.state.clone(),
            proposal: json!({
                "change": query.proposal,
                "current": query.current,
                "proposed": query.proposed,
            }),
        })
    }

    /// Applies the person's answer to the waiting query.
    pub fn resolve(&mut self, answer: Answer) -> Result<()> {
        self.learner.resolve(answer)?;
        Ok(())
    }

    /// The graph the learner uses at test time, with its mappings; `None` for a method that has
    /// no graph.
    pub fn inferred_graph(&self) -> Option<&Graph> {
        self.learner.inferred_graph()
    }

    /// The learner's goal choice in every test layout, scored against `goal` (the
    /// experimenter's side: the learner never sees it), drawing candidates from the run's
    /// evaluation stream as `gem run` does.
    pub fn evaluate(
        &self,
        scenario: &Scenario,
        goal: &Goal,
        config: &GoalSearchConfig,
        seed: u64,
    ) -> Evaluation {
        let index = self.answered().saturating_sub(1) as u64;
        let mut rng = Seeds::new(seed).substream("evaluation", index);
        let reward = self.learner.test_reward();
        evaluation::evaluate(scenario, goal, reward.as_ref(), config, 1, &mut rng)
    }
}
