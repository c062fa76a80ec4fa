//! A person's session seen from the learner's side: the run driver, fed the answers the page's
//! [`Session`](super::session::Session) logged, publishing each query it computes. `gem serve` drives one on a thread of
//! its own; a study drives many from a shared pool of worker threads, one step at a time.
//!
//! The order on disk is what makes a restart exact: a query is checkpointed (pending) before it
//! is shown, an answer is logged before the learner applies it. [`SessionLearner::open`]
//! restores the checkpoint and applies the answers logged after it.

use super::api::Page;
use super::pictures;
use super::session::{Message, Outcome, ShownQuery};
use anyhow::{bail, Context, Result};
use gem_driver::{state_json, Driver, ResolvedRun, Scoring, Start};
use std::sync::Arc;
use std::time::Instant;

/// The learner of one session.
pub struct SessionLearner {
    /// The run driver (its directory held while this lives).
    pub driver: Driver,
    /// When the learner last took up an answer, for the page's estimate of its pace.
    since: Instant,
}

impl SessionLearner {
    /// Opens the run, restoring its checkpoint if it has one, with undo points kept. Opening
    /// plans the demonstration and trains R0 when it is not cached yet (about ten seconds,
    /// once per task and seed, for the methods that use one).
    pub fn open(run: ResolvedRun) -> Result<Self> {
        let mut driver = Driver::open(run, Start::Resume, true)?;
        driver.keep_undo_points()?;
        Ok(SessionLearner {
            driver,
            since: Instant::now(),
        })
    }

    /// Applies the answers `page`'s session logged after the checkpoint: the server stopped
    /// between logging an answer and checkpointing its effect (or between logging an undo and
    /// taking it back). Their scorings, and those of the answers the run's journal held, wait
    /// in `driver.unscored()`.
    pub fn catch_up(&mut self, page: &impl Page) -> Result<()> {
        let logged = page.session().logged().to_vec();
        let driver = &mut self.driver;
        let log_name = driver.run.dir.display().to_string();
        if driver.answered() == logged.len() + 1 && driver.can_undo() {
            driver.undo()?;
        }
        let done = driver.answered();
        if done > logged.len() {
            bail!(
                "{log_name}: the learner has {done} answers, the log only {}",
                logged.len()
            );
        }
        for record in &logged[done..] {
            page.session()
                .think(format!("replaying answer {}", record.query_id + 1));
            let query = driver.prepare()?.context("this method asks no query")?;
            if query.iteration != record.query_id || state_json(&query.state) != record.state {
                bail!(
                    "{log_name}: answer {} is to another query than the learner's",
                    record.query_id + 1
                );
            }
            driver.apply_answer(record.answer)?;
        }
        Ok(())
    }

    /// Whether the budget is used up.
    pub fn done(&self) -> bool {
        self.driver.done()
    }

    /// Computes the next query, checkpoints it pending (a restart asks this very query) and
    /// shows it on `page`. The scoring and log lines of the answers before it are the
    /// caller's (`driver.record_answer()`, or a scorer and `driver.record_scored()`).
    pub fn ask_next(&mut self, page: &impl Page) -> Result<()> {
        page.session().think(format!(
            "computing query {} of {}",
            self.driver.answered() + 1,
            self.driver.budget()
        ));
        let query = ShownQuery::of(
            self.driver
                .prepare()?
                .context("this method asks no query")?,
        );
        // Checkpointed pending first: a restart asks this very query. The last answer's
        // scoring and logs follow, by the caller.
        self.driver.checkpoint()?;
        let mut session = page.session();
        session.record_pace(self.since.elapsed().as_secs_f64());
        session.ask(query);
        Ok(())
    }

    /// Applies what the page handed over; an answer's scoring, still to run or to leave to
    /// `driver.record_answer()`.
    pub fn apply(&mut self, message: Message) -> Result<Option<Arc<Scoring>>> {
        self.since = Instant::now();
        match message {
            Message::Answer(answer) => self.driver.apply_answer(answer).map(Some),
            Message::Undo => self.driver.undo().map(|()| None),
        }
    }

    /// Ends the run (the driver's PNGs and `summary.json`) and returns the learned goal in
    /// every test layout and the inferred graph as pictures for the page.
    pub fn finish(&mut self) -> Result<Outcome> {
        let finished = self.driver.finish()?;
        let scenario = &self.driver.run.scenario;
        let graph = self.driver.learner().inferred_graph();
        let test_svgs = finished
            .evaluation
            .trials
            .iter()
            .map(|trial| {
                pictures::goal_svg(
                    scenario,
                    &scenario.tests[trial.layout],
                    &trial.choice.state,
                    graph,
                    format!("test layout {}: learned goal", trial.layout),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let graph_svg = graph
            .map(|g| pictures::graph_svg(scenario, &self.driver.demo, g))
            .transpose()?;
        Ok(Outcome {
            graph: finished.summary.graph_text,
            graph_svg,
            test_svgs,
        })
    }
}
