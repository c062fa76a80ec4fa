//! [`Driver`]: one run, from its directory's checks to its summary.

use crate::error::bad_input;
use crate::files::{read_text, write_atomic};
use crate::learner::{Learner, RewardCopy, Step};
use crate::phase1;
use crate::run_dir::{RunDir, RunLock};
use crate::spec::ResolvedRun;
use crate::summary::{
    edges_json, mappings_json, ExecutedScore, Metrics, Summary, TrueHypothesisScore,
};
use anyhow::{bail, Context, Result};
use gem_learn::goal_search::{self, GoalChoice, GoalSearchConfig};
use gem_learn::graph::Graph;
use gem_learn::nn::EdgeMlp;
use gem_learn::oracle::{Answer, Oracle, Query};
use gem_learn::scoring::{self, Evaluation, OracleLine, OracleLineConfig};
use gem_learn::seed::Seeds;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::VecDeque;
use std::sync::{Arc, OnceLock};
use std::time::Instant;
use watchmove::render::{render_gif, render_png, Animation, EdgeMark, Frame, Scene};
use watchmove::state::state_json;
use watchmove::{Demonstration, Goal, Scenario, State};

/// Width of the run's pictures, in pixels.
const PICTURE_PX: u32 = 480;

/// Whether a run directory that already holds a run may be continued.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// A new run: the directory must not hold one.
    Fresh,
    /// Continue the run in the directory if there is one (with the same configuration).
    Resume,
}

/// A run in progress: its settings, its learner and its logs.
pub struct Driver {
    /// The run's settings and directory.
    pub run: ResolvedRun,
    /// The expert demonstration.
    pub demo: Demonstration,
    r0: Option<EdgeMlp<f32>>,
    learner: Learner,
    logs: Logs,
    /// Every answered query's record and evaluation, in order.
    logged: Vec<(serde_json::Value, Metrics)>,
    /// Wall time of the earlier sessions of a resumed run, and when this one began.
    wall: (f64, Instant),
    /// Whether the learner's state before each answer is kept, so that [`Driver::undo`] can
    /// take the answer back.
    keep_undo_point: bool,
    /// The learner's checkpoint before the last answer, while it may be taken back.
    undo_point: Option<String>,
    /// Answers applied to the learner whose scoring, logs and checkpoint wait for
    /// [`Driver::record_answer`], oldest first.
    unrecorded: VecDeque<Unrecorded>,
    /// What every scoring reads besides the learned goal: the scenario and the true goal.
    scored_on: Arc<(Scenario, Goal)>,
    /// The run directory, held for this driver alone until it is dropped or closed
    /// ([`Driver::close`]).
    lock: Option<RunLock>,
}

/// An answer applied to the learner, not logged yet: [`Driver::apply_answer`].
struct Unrecorded {
    step: Step,
    /// The learner's checkpoint before the answer, when undo points are kept.
    before: Option<String>,
    scoring: Arc<Scoring>,
    /// The learner's test hypothesis after the answer.
    test_graph: Option<Graph>,
    /// The run's wall time when the answer was applied.
    wall_s: f64,
}

/// A line of the journal of answers not recorded yet ([`RunDir::UNRECORDED`]), as written.
#[derive(Serialize)]
struct JournalLineRef<'a> {
    step: &'a Step,
    before: &'a Option<String>,
    reward: &'a RewardCopy,
    test_graph: &'a Option<Graph>,
    wall_s: f64,
}

/// The same, as read.
#[derive(Deserialize)]
struct JournalLine {
    step: Step,
    before: Option<String>,
    reward: RewardCopy,
    test_graph: Option<Graph>,
    wall_s: f64,
}

impl Unrecorded {
    /// Its line in the journal.
    fn journal_line(&self) -> Result<String> {
        Ok(serde_json::to_string(&JournalLineRef {
            step: &self.step,
            before: &self.before,
            reward: &self.scoring.reward,
            test_graph: &self.test_graph,
            wall_s: self.wall_s,
        })?)
    }
}

/// The evaluation of the learned goal after one answer ([`Driver::evaluate`]), holding a copy
/// of that goal so that it runs on any thread, at any time after; once.
pub struct Scoring {
    reward: RewardCopy,
    scored_on: Arc<(Scenario, Goal)>,
    search: GoalSearchConfig,
    rng: ChaCha8Rng,
    evaluation: OnceLock<Evaluation>,
}

impl Scoring {
    fn new(
        reward: RewardCopy,
        scored_on: &Arc<(Scenario, Goal)>,
        search: GoalSearchConfig,
        rng: ChaCha8Rng,
    ) -> Scoring {
        Scoring {
            reward,
            scored_on: Arc::clone(scored_on),
            search,
            rng,
            evaluation: OnceLock::new(),
        }
    }

    /// Runs the evaluation, unless it has run. A thread that finds it running elsewhere runs
    /// it too rather than wait (the other may be a low-priority one; both get the same result,
    /// from the same stream, and the first kept).
    pub fn run(&self) -> &Evaluation {
        if let Some(evaluation) = self.evaluation.get() {
            return evaluation;
        }
        let (scenario, goal) = &*self.scored_on;
        let evaluation = scoring::evaluate(
            scenario,
            goal,
            self.reward.reward().as_ref(),
            &self.search,
            1,
            &mut self.rng.clone(),
        );
        self.evaluation.get_or_init(|| evaluation)
    }

    /// Whether it has run.
    pub fn is_done(&self) -> bool {
        self.evaluation.get().is_some()
    }

    fn into_evaluation(self) -> Evaluation {
        self.run();
        self.evaluation
            .into_inner()
            .expect("an evaluation that has run holds its result")
    }
}

/// What [`Driver::finish`] produced.
pub struct Finished {
    /// The summary, as written to `summary.json`.
    pub summary: Summary,
    /// The final goal choice in every test layout.
    pub evaluation: Evaluation,
}

impl Driver {
    /// Opens the run: the directory taken for this driver (refused while another process, or
    /// another driver, holds it) and checked (a fresh run needs it free of a run; resuming
    /// needs the same configuration and the same task), the demonstration, R0 (trained once
    /// for its inputs, with a progress bar unless `quiet`), and the learner, restored from
    /// `state.json` when the directory holds one.
    pub fn open(run: ResolvedRun, start: Start, quiet: bool) -> Result<Self> {
        let lock = run.dir.lock()?;
        let checkpoint = prepare_directory(&run, start)?;
        let demo = run
            .scenario
            .demonstration(run.config.seed)
            .with_context(|| format!("cannot plan the demonstration of `{}`", run.scenario.name))?;
        let r0 = if run.method.uses_r0() {
            Some(phase1::reward(
                &run.runs_dir,
                &run.scenario,
                &demo,
                run.config.seed,
                &run.config.mairl,
                quiet,
            )?)
        } else {
            None
        };
        let learner = match &checkpoint {
            Some(text) => Learner::restore(&run.method_config, &run.scenario, r0.as_ref(), text)
                .with_context(|| format!("{} is damaged", run.dir.state().display()))?,
            None => Learner::new(
                &run.method_config,
                &run.scenario,
                &demo,
                r0.as_ref(),
                Seeds::new(run.config.seed),
            )?,
        };
        let logged = read_history(&run, learner.iteration())?;
        let scored_on = Arc::new((run.scenario.clone(), run.goal.clone()));
        let unrecorded = read_journal(&run, &scored_on, logged.len(), learner.iteration())?;
        if logged.len() + unrecorded.len() < learner.iteration() {
            return Err(bad_input(format!(
                "{}: state.json has {} answered queries, the log only {} and {} more in {}",
                run.dir.queries().display(),
                learner.iteration(),
                logged.len(),
                unrecorded.len(),
                RunDir::UNRECORDED
            )));
        }
        let logs = Logs::of(&logged)?;
        let previous_wall = unrecorded
            .back()
            .map(|u: &Unrecorded| u.wall_s)
            .or_else(|| logged.last().map(|(_, m)| m.wall_s))
            .unwrap_or(0.0);
        if checkpoint.is_none() && !run.dir.task().exists() {
            for (path, text) in run.task_copy() {
                write_atomic(&path, text.as_bytes())?;
            }
        }
        Ok(Driver {
            run,
            demo,
            r0,
            learner,
            logs,
            logged,
            wall: (previous_wall, Instant::now()),
            keep_undo_point: false,
            undo_point: None,
            unrecorded,
            scored_on,
            lock: Some(lock),
        })
    }

    /// From now on, keeps the learner's state before each answer (in memory and in
    /// `state.before.json`), so that the last answer can be taken back ([`Driver::undo`]); a
    /// kept state from before a restart is picked up. `gem serve` does this; a simulated run
    /// has no use for it.
    pub fn keep_undo_points(&mut self) -> Result<()> {
        self.held()?;
        self.keep_undo_point = true;
        let path = self.run.dir.undo_point();
        if path.exists() {
            self.undo_point = Some(read_text(&path)?);
        }
        Ok(())
    }

    /// The evaluation after every answered query, in order.
    pub fn metrics(&self) -> impl DoubleEndedIterator<Item = &Metrics> + ExactSizeIterator {
        self.logged.iter().map(|(_, m)| m)
    }

    /// Whether the last answer can be taken back.
    pub fn can_undo(&self) -> bool {
        match self.unrecorded.back() {
            Some(last) => last.before.is_some(),
            None => self.undo_point.is_some() && !self.logged.is_empty(),
        }
    }

    /// Takes the last answer back: the learner returns exactly to its state before that
    /// answer (with that query pending, so it is asked again), and the logs, the query's
    /// picture and the checkpoint follow. One answer only: the one before it stays.
    pub fn undo(&mut self) -> Result<()> {
        self.held()?;
        if let Some(last) = self.unrecorded.back() {
            return self.undo_unrecorded(last.before.clone());
        }
        let Some(before) = self.undo_point.take() else {
            return Err(bad_input("there is no answer to take back"));
        };
        let undone = self.learner.iteration();
        self.learner = self.restore_before(&before)?;
        self.logged.truncate(self.learner.iteration());
        self.logs = Logs::of(&self.logged)?;
        self.logs.write(&self.run)?;
        remove_if_there(&self.run.dir.query_picture(undone))?;
        self.checkpoint()?;
        remove_if_there(&self.run.dir.undo_point())
    }

    /// [`Driver::undo`] of an answer not recorded yet: only the checkpoint and the journal
    /// hold it, and the undo point goes.
    fn undo_unrecorded(&mut self, before: Option<String>) -> Result<()> {
        let Some(before) = before else {
            return Err(bad_input("there is no answer to take back"));
        };
        self.learner = self.restore_before(&before)?;
        self.unrecorded.pop_back();
        // One answer only: the ones before it can no longer be taken back.
        for earlier in &mut self.unrecorded {
            earlier.before = None;
        }
        self.undo_point = None;
        // The checkpoint first: a journal longer than the learner's state is cut on resume.
        self.checkpoint()?;
        self.rewrite_journal()?;
        remove_if_there(&self.run.dir.undo_point())
    }

    /// The learner restored from `before`, its state kept before the last answer.
    fn restore_before(&self, before: &str) -> Result<Learner> {
        let restored = Learner::restore(
            &self.run.method_config,
            &self.run.scenario,
            self.r0.as_ref(),
            before,
        )
        .context("the state kept before the last answer is damaged")?;
        if restored.iteration() + 1 != self.learner.iteration() {
            bail!("the state kept is not the one before the last answer");
        }
        Ok(restored)
    }

    /// The learner.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Queries answered so far (skips included).
    pub fn answered(&self) -> usize {
        self.learner.iteration()
    }

    /// The run's budget of queries.
    pub fn budget(&self) -> usize {
        self.run.config.queries
    }

    /// Whether the budget is used up.
    pub fn done(&self) -> bool {
        self.answered() >= self.budget()
    }

    /// The query waiting for an answer, computed first if none is waiting; `None` for a
    /// method that asks nothing.
    pub fn prepare(&mut self) -> Result<Option<&Query>> {
        self.held()?;
        self.learner.prepare()
    }

    /// Writes the learner's whole state (with a pending query, if any) to `state.json`. It may
    /// be ahead of the logs by the answers not recorded yet: the journal of those
    /// ([`RunDir::UNRECORDED`]) is written before it.
    pub fn checkpoint(&self) -> Result<()> {
        self.held()?;
        write_atomic(&self.run.dir.state(), self.learner.checkpoint()?.as_bytes())
    }

    /// Applies `answer` to the waiting query, scores the learned goal, and writes the query's
    /// picture, the logs and the checkpoint — in this order, so that a checkpoint never holds
    /// an answer whose log line is missing.
    pub fn resolve(&mut self, answer: Answer) -> Result<&Metrics> {
        self.held()?;
        self.record_answer()?;
        let before = self.undo_point_now()?;
        let step = self.learner.resolve(answer)?;
        self.record_now(step, before)
    }

    /// Applies `answer` to the waiting query and returns at once, leaving its scoring, logs
    /// and checkpoint to [`Driver::record_answer`]: a front end shows the next query first,
    /// since scoring the learned goal (which nobody waits for) is most of an answer's time.
    /// Answers may pile up unrecorded: each is kept, with a copy of the learned goal it
    /// leaves, in the run's journal ([`RunDir::UNRECORDED`]) and then in the checkpoint, so
    /// that a restart continues from the last answer taken and scores the rest; [`Driver::finish`]
    /// records them first. The returned scoring may be run on any thread
    /// ([`Scoring::run`]) before [`Driver::record_scored`] logs it.
    pub fn apply_answer(&mut self, answer: Answer) -> Result<Arc<Scoring>> {
        self.held()?;
        let before = self.undo_point_now()?;
        let step = self.learner.resolve(answer)?;
        let unrecorded = self.unrecorded_step(step, before);
        append_line(&self.run.dir.unrecorded(), &unrecorded.journal_line()?)?;
        let scoring = Arc::clone(&unrecorded.scoring);
        self.unrecorded.push_back(unrecorded);
        self.checkpoint()?;
        Ok(scoring)
    }

    /// The scorings of the answers not recorded yet that have not run: after a restart, those
    /// the journal held.
    pub fn unscored(&self) -> Vec<Arc<Scoring>> {
        self.unrecorded
            .iter()
            .filter(|u| !u.scoring.is_done())
            .map(|u| Arc::clone(&u.scoring))
            .collect()
    }

    /// Whether an answer waits for [`Driver::record_answer`].
    pub fn has_unrecorded_answer(&self) -> bool {
        !self.unrecorded.is_empty()
    }

    /// Scores (where no thread has yet), logs and checkpoints every answer
    /// [`Driver::apply_answer`] applied, in order; the last one's metrics, if any waited.
    pub fn record_answer(&mut self) -> Result<Option<&Metrics>> {
        if self.unrecorded.is_empty() {
            return Ok(None);
        }
        while let Some(unrecorded) = self.unrecorded.pop_front() {
            self.record(unrecorded)?;
        }
        Ok(self.logged.last().map(|(_, m)| m))
    }

    /// Logs the unrecorded answers whose scoring has run, oldest first, up to the first that
    /// has not (the logs stay in order); checkpoints once none is left. How many it logged.
    pub fn record_scored(&mut self) -> Result<usize> {
        self.held()?;
        let mut recorded = 0;
        while self.unrecorded.front().is_some_and(|u| u.scoring.is_done()) {
            let unrecorded = self.unrecorded.pop_front().context("one waits")?;
            self.record(unrecorded)?;
            recorded += 1;
        }
        Ok(recorded)
    }

    /// One query with `oracle` answering: prepare, ask, resolve.
    pub fn step(&mut self, oracle: &mut dyn Oracle) -> Result<&Metrics> {
        self.held()?;
        self.record_answer()?;
        self.learner.prepare()?;
        let before = self.undo_point_now()?;
        let step = self.learner.step(oracle)?;
        self.record_now(step, before)
    }

    /// Scores and logs `step` at once (no journal line: the checkpoint follows the logs).
    fn record_now(&mut self, step: Step, before: Option<String>) -> Result<&Metrics> {
        let unrecorded = self.unrecorded_step(step, before);
        self.record(unrecorded)?;
        Ok(&self.logged.last().expect("just recorded").1)
    }

    /// A step just taken, with what its scoring and log line need from this moment.
    fn unrecorded_step(&self, step: Step, before: Option<String>) -> Unrecorded {
        Unrecorded {
            step,
            before,
            scoring: Arc::new(self.scoring_now()),
            test_graph: self.learner.inferred_graph().cloned(),
            wall_s: self.wall.0 + self.wall.1.elapsed().as_secs_f64(),
        }
    }

    /// Lets go of the run directory before the driver is dropped, so that another process
    /// (or driver) may open the run: a front end whose driver may outlive its use (a Python
    /// learner kept alive by a traceback) closes it. What it has read stays readable; what
    /// would write to the directory is refused from now on.
    pub fn close(&mut self) {
        self.lock = None;
    }

    /// Whether the driver still holds its run directory ([`Driver::close`]).
    pub fn is_open(&self) -> bool {
        self.lock.is_some()
    }

    /// An error once the driver is closed: it no longer owns the directory.
    fn held(&self) -> Result<()> {
        if self.lock.is_none() {
            return Err(anyhow::anyhow!(
                "the run in {} is closed: open it again to continue",
                self.run.dir.display()
            ));
        }
        Ok(())
    }

    /// The learner's state now, kept in memory before an answer when undo points are kept
    /// (on disk with the checkpoint that follows it: [`Driver::record`]).
    fn undo_point_now(&self) -> Result<Option<String>> {
        if !self.keep_undo_point {
            return Ok(None);
        }
        self.learner.checkpoint().map(Some)
    }

    /// Scores `unrecorded` (unless a thread has), writes its picture and log line, and, once no
    /// answer is left unrecorded, the undo point and the checkpoint.
    fn record(&mut self, unrecorded: Unrecorded) -> Result<()> {
        let Unrecorded {
            step,
            before,
            scoring,
            test_graph,
            wall_s,
        } = unrecorded;
        let evaluation = scoring.run();
        let accepted = self.metrics().last().map_or(0, |m| m.accepted)
            + usize::from(step.answer == Some(Answer::Accept));
        let metrics = Metrics {
            queries: step.iteration + 1,
            answer: step.answer,
            verdict: step.query.as_ref().map(|q| self.run.goal.holds(q)),
            accepted,
            graph: step.current.to_string(),
            test_graph,
            r_eval: evaluation.r_eval,
            success: evaluation.success_rate == 1.0,
            lenient_success: evaluation.lenient_success_rate == 1.0,
            displacement: evaluation.displacement,
            wall_s,
        };
        self.write_query_picture(&step)?;
        self.logs.push(&step.record, &metrics)?;
        self.logs.write(&self.run)?;
        self.logged.push((step.record, metrics));
        self.undo_point = before;
        if self.unrecorded.is_empty() {
            // The undo point and the learner's state before the journal goes: a run killed
            // before this line logs what the journal still holds again... never twice, since
            // the journal's lines already logged are passed over on resume.
            if let Some(before) = &self.undo_point {
                write_atomic(&self.run.dir.undo_point(), before.as_bytes())?;
            }
            self.checkpoint()?;
            remove_if_there(&self.run.dir.unrecorded())?;
        }
        Ok(())
    }

    /// Writes the journal afresh with the answers not recorded yet.
    fn rewrite_journal(&self) -> Result<()> {
        let path = self.run.dir.unrecorded();
        if self.unrecorded.is_empty() {
            return remove_if_there(&path);
        }
        let mut text = String::new();
        for unrecorded in &self.unrecorded {
            text.push_str(&unrecorded.journal_line()?);
            text.push('\n');
        }
        write_atomic(&path, text.as_bytes())
    }

    /// The learned goal in every test layout, scored against the true goal: the experimenter's
    /// evaluation after the latest answer, its candidates drawn from the run's
    /// [`scoring::EVALUATION_STREAM`] indexed by the query.
    pub fn evaluate(&self) -> Evaluation {
        self.scoring_now().into_evaluation()
    }

    /// The evaluation after the latest answer, to be run now or later.
    fn scoring_now(&self) -> Scoring {
        Scoring::new(
            self.learner.test_reward_copy(),
            &self.scored_on,
            self.run.config.goal_search,
            self.evaluation_rng(),
        )
    }

    /// The learner's test-time goal choice from any feasible `layout`, with the method's goal
    /// search and its candidates drawn as [`evaluate`](Self::evaluate) draws them for the first
    /// test layout — so in that layout it is the evaluation's choice. It reads no goal: the
    /// learner's side, for front ends that ask for the goal state in a layout of their own.
    pub fn choose_goal(&self, layout: &State) -> GoalChoice {
        let scenario = &self.run.scenario;
        goal_search::choose_goal(
            self.learner.test_reward().as_ref(),
            &scenario.objects,
            &scenario.feasibility(),
            layout,
            &self.run.config.goal_search,
            &mut self.evaluation_rng(),
        )
    }

    /// The stream the goal choices after the latest answer draw from.
    fn evaluation_rng(&self) -> ChaCha8Rng {
        evaluation_stream(self.run.config.seed, self.answered().saturating_sub(1))
    }

    /// Ends the run: writes the test networks, the pictures of the inferred graph and of the
    /// final goal in every test layout, and `summary.json` with the oracle line and the true
    /// hypothesis's score.
    pub fn finish(&mut self) -> Result<Finished> {
        self.held()?;
        // Answers taken and not logged yet (a session resumed from its journal) first.
        self.record_answer()?;
        let run = &self.run;
        let scenario = &run.scenario;
        for (name, bytes) in self.learner.checkpoints()? {
            write_atomic(&run.dir.network(&name), &bytes)?;
        }
        let graph = self.learner.inferred_graph();
        let no_edges = Graph::empty(scenario.objects.len());
        let drawn = graph.unwrap_or(&no_edges);
        let caption = match graph {
            Some(graph) => format!("{} inferred graph {}", scenario.name, graph),
            None => format!(
                "{} {}: no graph (every pair is read)",
                scenario.name, run.config.method
            ),
        };
        let graph_scene = Scene::new(&scenario.objects, &scenario.world, self.demo.last())
            .with_edges(edge_marks(drawn))
            .with_caption(caption);
        write_atomic(
            &run.dir.graph_picture(),
            &render_png(&graph_scene, PICTURE_PX)?,
        )?;
        let evaluation = self.evaluate();
        for trial in &evaluation.trials {
            let layout = &scenario.tests[trial.layout];
            let scene = Scene::new(&scenario.objects, &scenario.world, &trial.choice.state)
                .with_ghost(layout)
                .with_edges(edge_marks(drawn))
                .with_frame(if trial.score.success {
                    Frame::Accepted
                } else {
                    Frame::Rejected
                })
                .with_caption(format!(
                    "test {}: R_eval {:+.3}",
                    trial.layout, trial.score.r_eval
                ));
            let path = run.dir.test_goal_picture(trial.layout);
            write_atomic(&path, &render_png(&scene, PICTURE_PX)?)?;
        }
        let executed = self.execute(&evaluation)?;
        let random_layouts = (run.config.eval_layouts > 0).then(|| {
            scoring::evaluate_random_layouts(
                scenario,
                &run.goal,
                self.learner.test_reward().as_ref(),
                &run.config.goal_search,
                run.config.eval_layouts,
                &Seeds::new(run.config.seed),
            )
        });
        let oracle_lines = self.oracle_lines()?;
        let count = |answer: Answer| self.metrics().filter(|m| m.answer == Some(answer)).count();
        let summary = Summary {
            task: run.config.task.clone(),
            method: run.config.method.clone(),
            seed: run.config.seed,
            annotator: run.config.annotator.clone(),
            queries: self.logged.len(),
            accepted: count(Answer::Accept),
            rejected: count(Answer::Reject),
            skipped: count(Answer::Skip),
            graph: graph.map(edges_json),
            mappings: graph.map(mappings_json),
            graph_text: graph.map(Graph::to_string),
            r_eval: evaluation.r_eval,
            success: evaluation.success_rate == 1.0,
            success_rate: evaluation.success_rate,
            lenient_success: evaluation.lenient_success_rate == 1.0,
            lenient_success_rate: evaluation.lenient_success_rate,
            displacement: evaluation.displacement,
            oracle_r_eval: mean(oracle_lines.iter().map(|l| l.r_eval)),
            executed,
            random_layouts,
            true_hypothesis: self.true_hypothesis_score()?,
            wall_s: self.metrics().last().map_or(0.0, |m| m.wall_s),
            goal_states: evaluation
                .trials
                .iter()
                .map(|t| state_json(&t.choice.state))
                .collect(),
            curve: Summary::curve_of(self.metrics()),
        };
        write_atomic(
            &run.dir.summary(),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        Ok(Finished {
            summary,
            evaluation,
        })
    }

    /// The chosen goal of every test layout carried out by the expert with the real dynamics,
    /// its trajectory drawn as `pictures/test<i>_executed.gif`.
    fn execute(&self, evaluation: &Evaluation) -> Result<ExecutedScore> {
        let run = &self.run;
        let scenario = &run.scenario;
        let weight = run.config.goal_search.displacement_weight;
        let mut scores = Vec::new();
        let mut failures = Vec::new();
        for trial in &evaluation.trials {
            let layout = &scenario.tests[trial.layout];
            // The expert's tie-breaks from the run seed, as for the demonstration.
            let execution = scoring::execute(
                scenario,
                &run.goal,
                layout,
                &trial.choice.state,
                weight,
                run.config.seed,
            );
            if let Some(trajectory) = &execution.trajectory {
                let mut animation =
                    Animation::new(&scenario.objects, &scenario.world, &trajectory.states);
                animation.caption = Some(format!(
                    "test {}: carried out, {}",
                    trial.layout,
                    if execution.score.success {
                        "goal reached"
                    } else {
                        "goal missed"
                    }
                ));
                let path = run.dir.test_executed_picture(trial.layout);
                write_atomic(&path, &render_gif(&animation, PICTURE_PX)?)?;
            }
            scores.push(execution.score);
            failures.push(execution.failure);
        }
        let n = scores.len().max(1) as f64;
        let solved = scores.iter().filter(|s| s.success).count();
        Ok(ExecutedScore {
            success: solved == scores.len(),
            success_rate: solved as f64 / n,
            r_eval: scores.iter().map(|s| s.r_eval).sum::<f64>() / n,
            displacement: scores.iter().map(|s| s.displacement).sum::<f64>() / n,
            failures,
        })
    }

    /// The method's own final test with the experimenter's true hypothesis (as the
    /// demonstration's end plays it) fitted from R0 on the method's evidence in place of its
    /// own choice.
    fn true_hypothesis_score(&self) -> Result<Option<TrueHypothesisScore>> {
        let run = &self.run;
        // As the demonstration's end plays it: among look-alikes, whichever object the
        // expert put in place.
        let hypothesis = scoring::played_true_hypothesis(&run.goal, self.demo.last())
            .context("the task's goal names an object it does not have")?;
        let evaluation = self.learner.evaluate_hypothesis(
            &hypothesis,
            self.r0.as_ref(),
            &run.scenario,
            &run.goal,
            &run.config.goal_search,
            &Seeds::new(run.config.seed),
        )?;
        Ok(evaluation.map(|e| TrueHypothesisScore {
            graph: edges_json(&hypothesis),
            mappings: mappings_json(&hypothesis),
            graph_text: hypothesis.to_string(),
            r_eval: e.r_eval,
            success: e.success_rate == 1.0,
        }))
    }

    /// The best achievable R_eval per test layout (the experimenter's reference), cached in
    /// `oracle.json`.
    fn oracle_lines(&self) -> Result<Vec<OracleLine>> {
        let path = self.run.dir.oracle_line();
        if path.exists() {
            return serde_json::from_str(&read_text(&path)?)
                .with_context(|| format!("{} is damaged", path.display()));
        }
        let scenario = &self.run.scenario;
        let feasibility = scenario.feasibility();
        let seeds = Seeds::new(self.run.config.seed);
        let lines: Vec<OracleLine> = scenario
            .tests
            .iter()
            .enumerate()
            .filter_map(|(i, layout)| {
                let mut rng = seeds.substream(scoring::ORACLE_LINE_STREAM, i as u64);
                scoring::oracle_line(
                    &self.run.goal,
                    &feasibility,
                    layout,
                    &OracleLineConfig::default(),
                    &mut rng,
                )
            })
            .collect();
        write_atomic(&path, serde_json::to_string_pretty(&lines)?.as_bytes())?;
        Ok(lines)
    }

    fn write_query_picture(&self, step: &Step) -> Result<()> {
        let (Some(query), Some(answer)) = (&step.query, step.answer) else {
            return Ok(());
        };
        let frame = match answer {
            Answer::Accept => Frame::Accepted,
            Answer::Reject => Frame::Rejected,
            Answer::Skip => Frame::Pending,
        };
        let scenario = &self.run.scenario;
        let scene = Scene::new(&scenario.objects, &scenario.world, query)
            .with_edges(edge_marks(&step.tested))
            .with_frame(frame)
            .with_caption(format!("query {}: {}", step.iteration + 1, step.caption));
        let path = self.run.dir.query_picture(step.iteration + 1);
        write_atomic(&path, &render_png(&scene, PICTURE_PX)?)
    }
}

/// A graph's edges as the renderer marks them, coloured by their mappings.
pub fn edge_marks(graph: &Graph) -> Vec<EdgeMark> {
    graph
        .edges_with_mappings()
        .map(|((a, b), m)| EdgeMark::new(a, b, m.rotation, m.scale))
        .collect()
}

/// Checks the run directory: a fresh run needs it free of a run; resuming needs the same
/// configuration and the same task. Writes `config.toml` for a new run; returns the learner's
/// checkpoint to resume from, if there is one.
fn prepare_directory(run: &ResolvedRun, start: Start) -> Result<Option<String>> {
    let dir: &RunDir = &run.dir;
    let config_path = dir.config();
    if !config_path.exists() {
        if dir.state().exists() || dir.answers().exists() {
            return Err(bad_input(format!(
                "{} holds a run but no config.toml: the run directory is incomplete",
                run.dir.display()
            )));
        }
        write_atomic(&config_path, run.config_text.as_bytes())?;
        return Ok(None);
    }
    if start == Start::Fresh {
        return Err(bad_input(format!(
            "{} already holds a run: pass --resume to continue it, or remove the directory",
            run.dir.display()
        )));
    }
    if read_text(&config_path)? != run.config_text {
        return Err(bad_input(format!(
            "{} holds a run of another configuration (queries, steps, method settings or \
             version): continue it with the same options, or use another run directory",
            run.dir.display()
        )));
    }
    if let Some(copy) = run.changed_task_file()? {
        return Err(bad_input(format!(
            "{} holds a run of another task `{}`: the task changed since the run began ({} \
             differs): resume it with the task as it was, or use another run directory",
            run.dir.display(),
            run.config.task,
            copy.display()
        )));
    }
    let state_path = dir.state();
    if !state_path.exists() {
        return Ok(None);
    }
    Ok(Some(read_text(&state_path)?))
}

/// The queries already logged (the method's record and the metrics), cut to the learner's
/// completed iterations (fewer when the journal of answers not recorded yet holds the rest).
fn read_history(run: &ResolvedRun, completed: usize) -> Result<Vec<(serde_json::Value, Metrics)>> {
    let path = run.dir.queries();
    if completed == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    let logged: Vec<(serde_json::Value, Metrics)> = read_text(&path)?
        .lines()
        .take(completed)
        .map(|line| {
            let mut value: serde_json::Value = serde_json::from_str(line)?;
            let metrics = serde_json::from_value(value["metrics"].take())?;
            Ok((value["record"].take(), metrics))
        })
        .collect::<Result<_, serde_json::Error>>()
        .with_context(|| format!("{} is damaged", path.display()))?;
    Ok(logged)
}

/// The journal's answers that follow the `logged` ones and that the learner's state of
/// `taken` answers holds, in order (lines logged since, or ahead of the state, are passed over).
fn read_journal(
    run: &ResolvedRun,
    scored_on: &Arc<(Scenario, Goal)>,
    logged: usize,
    taken: usize,
) -> Result<VecDeque<Unrecorded>> {
    let path = run.dir.unrecorded();
    let mut unrecorded = VecDeque::new();
    if !path.exists() {
        return Ok(unrecorded);
    }
    let damaged = || format!("{} is damaged", path.display());
    for line in read_text(&path)?.lines() {
        let line: JournalLine = serde_json::from_str(line).with_context(damaged)?;
        let iteration = line.step.iteration;
        if iteration < logged || iteration >= taken {
            continue;
        }
        if iteration != logged + unrecorded.len() {
            return Err(anyhow::anyhow!(
                "{}: answer {} is missing",
                damaged(),
                iteration
            ));
        }
        let rng = evaluation_stream(run.config.seed, iteration);
        let scoring = Scoring::new(line.reward, scored_on, run.config.goal_search, rng);
        unrecorded.push_back(Unrecorded {
            step: line.step,
            before: line.before,
            scoring: Arc::new(scoring),
            test_graph: line.test_graph,
            wall_s: line.wall_s,
        });
    }
    Ok(unrecorded)
}

/// The stream the goal choices after answer `index` (from 0) of a run of `seed` draw from.
fn evaluation_stream(seed: u64, index: usize) -> ChaCha8Rng {
    Seeds::new(seed).substream(scoring::EVALUATION_STREAM, index as u64)
}

/// Appends `line` to the file at `path`, on disk when this returns.
fn append_line(path: &std::path::Path, line: &str) -> Result<()> {
    use std::io::Write;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    writeln!(file, "{line}")
        .and_then(|()| file.sync_data())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Removes the file at `path`, if there is one.
fn remove_if_there(path: &std::path::Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(err) if err.kind() != std::io::ErrorKind::NotFound => {
            Err(err).with_context(|| format!("cannot remove {}", path.display()))
        }
        _ => Ok(()),
    }
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

/// `queries.jsonl` and `metrics.csv` as text, each query's lines rendered once when it is
/// logged: both files are rewritten (atomically) after every query, and rendering all of a
/// 300-query history again each time was a quadratic share of a run's time.
struct Logs {
    jsonl: String,
    csv: String,
}

impl Logs {
    /// The logs of `history`.
    fn of(history: &[(serde_json::Value, Metrics)]) -> Result<Self> {
        let mut logs = Logs {
            jsonl: String::new(),
            csv: format!("{}\n", Metrics::CSV_HEADER),
        };
        for (record, metrics) in history {
            logs.push(record, metrics)?;
        }
        Ok(logs)
    }

    /// Adds one query's lines.
    fn push(&mut self, record: &serde_json::Value, metrics: &Metrics) -> Result<()> {
        self.jsonl.push_str(&serde_json::to_string(
            &json!({ "record": record, "metrics": metrics }),
        )?);
        self.jsonl.push('\n');
        self.csv.push_str(&metrics.csv_line());
        Ok(())
    }

    /// Writes both files.
    fn write(&self, run: &ResolvedRun) -> Result<()> {
        write_atomic(&run.dir.queries(), self.jsonl.as_bytes())?;
        write_atomic(&run.dir.metrics(), self.csv.as_bytes())
    }
}
