//! The results of many runs: one row per evaluation point, gathered from finished run
//! directories into `results.csv`, and their summaries — curves of mean ± standard error over
//! seeds, and the markdown table of the final query.

use crate::error::bad_input;
use crate::files::read_text;
use anyhow::{Context, Result};
use gem_driver::MethodName;
use gem_driver::{Metrics, RunConfig, RunDir};
use gem_learn::graph::Graph;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The header of `results.csv`.
pub const CSV_HEADER: &str = "task,method,seed,queries,r_eval,success,lenient_success,\
displacement,graph,mappings,wall_s,oracle_r_eval,true_hypothesis_r_eval,true_hypothesis_success,\
executed_r_eval,executed_success,random_layouts_success_rate,random_layouts_r_eval,\
random_layouts_oracle_r_eval";

/// Headers of older `results.csv` files, which still load: before the executed and
/// random-layout columns, and before the true-hypothesis columns too.
const OLDER_HEADERS: [&str; 2] = [
    "task,method,seed,queries,r_eval,success,lenient_success,displacement,graph,mappings,\
wall_s,oracle_r_eval,true_hypothesis_r_eval,true_hypothesis_success",
    "task,method,seed,queries,r_eval,success,lenient_success,displacement,graph,mappings,\
wall_s,oracle_r_eval",
];

/// One evaluation point of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The task's name.
    pub task: String,
    /// The method's name.
    pub method: String,
    /// The run seed.
    pub seed: u64,
    /// Queries so far.
    pub queries: usize,
    /// R_eval of the point's goal choice.
    pub r_eval: f64,
    /// Whether the goal held there (strict).
    pub success: bool,
    /// Whether the goal held there (lenient).
    pub lenient_success: bool,
    /// Displacement of the chosen state.
    pub displacement: f64,
    /// Edges of the graph used at test time, `0-1 1-2` (empty for a method without a graph).
    pub graph: String,
    /// Its mapping flags, `0-1:rotation+scale` (empty when none).
    pub mappings: String,
    /// Wall time of the run so far, seconds.
    pub wall_s: f64,
    /// The run's oracle line (the best achievable R_eval; NaN when none was found).
    pub oracle_r_eval: f64,
    /// The final test with the true hypothesis in place of the method's (R_eval, success);
    /// `None` for a method without hypotheses.
    pub true_hypothesis: Option<TrueHypothesisScore>,
    /// The final goals carried out by the expert (R_eval, success); `None` in older files.
    pub executed: Option<TrueHypothesisScore>,
    /// The final goal choice on random layouts; `None` when none were scored.
    pub random_layouts: Option<RandomLayoutScore>,
}

/// The final goal choice on a run's random layouts (see `gem run --eval-layouts`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomLayoutScore {
    /// Fraction of the layouts solved.
    pub success_rate: f64,
    /// Mean R_eval.
    pub r_eval: f64,
    /// Mean oracle line over them.
    pub oracle_r_eval: f64,
}

/// A final score of a run: R_eval and success (the true hypothesis's, the executed goal's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueHypothesisScore {
    /// Its R_eval.
    pub r_eval: f64,
    /// Whether its goal choice satisfied the goal.
    pub success: bool,
}

/// `graph` and `mappings` columns of a test graph.
fn graph_columns(graph: Option<&Graph>) -> (String, String) {
    let Some(graph) = graph else {
        return (String::new(), String::new());
    };
    let edges: Vec<String> = graph.edges().map(|(a, b)| format!("{a}-{b}")).collect();
    let mappings: Vec<String> = graph
        .edges_with_mappings()
        .filter(|(_, m)| !m.is_empty())
        .map(|((a, b), m)| format!("{a}-{b}:{}", m.names().join("+")))
        .collect();
    (edges.join(" "), mappings.join(" "))
}

/// The rows of every finished run under `runs_dir` (`<task>/<method>/seed<S>/` holding a
/// `config.toml` and a `summary.json` of the full budget); unfinished runs are left out.
/// Returns the rows and the directories left out.
pub fn collect(runs_dir: &Path) -> Result<(Vec<Row>, Vec<PathBuf>)> {
    let mut rows = Vec::new();
    let mut unfinished = Vec::new();
    for dir in run_dirs(runs_dir)? {
        match rows_of_run(&dir)? {
            Some(run_rows) => rows.extend(run_rows),
            None => unfinished.push(dir),
        }
    }
    sort(&mut rows);
    Ok((rows, unfinished))
}

/// Directories `runs_dir/*/*/seed*` that hold a `config.toml`.
fn run_dirs(runs_dir: &Path) -> Result<Vec<PathBuf>> {
    let list = |dir: &Path| -> Result<Vec<PathBuf>> {
        let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        out.sort();
        Ok(out)
    };
    if !runs_dir.is_dir() {
        return Err(bad_input(format!(
            "{} is not a directory of runs",
            runs_dir.display()
        )));
    }
    let named = |dir: &Path, prefix: &str| {
        dir.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(prefix))
    };
    let mut dirs = Vec::new();
    for task in list(runs_dir)? {
        for method in list(&task)? {
            // A method's runs with the exact oracle, then those with simulated people
            // (`oracle-<spec>/`); a person's sessions (`human-<annotator>/`) are not results.
            let mut parents = vec![method.clone()];
            parents.extend(list(&method)?.into_iter().filter(|d| named(d, "oracle-")));
            for parent in parents {
                for seed in list(&parent)? {
                    if named(&seed, "seed") && seed.join(RunDir::CONFIG).exists() {
                        dirs.push(seed);
                    }
                }
            }
        }
    }
    Ok(dirs)
}

/// The rows of one run directory, `None` when the run is not finished.
fn rows_of_run(dir: &Path) -> Result<Option<Vec<Row>>> {
    let dir = RunDir::new(dir);
    let config_path = dir.config();
    let config: RunConfig = toml::from_str(&read_text(&config_path)?)
        .with_context(|| format!("{} is not a run configuration", config_path.display()))?;
    let summary_path = dir.summary();
    if !summary_path.exists() {
        return Ok(None);
    }
    let summary: serde_json::Value = serde_json::from_str(&read_text(&summary_path)?)
        .with_context(|| format!("{} is damaged", summary_path.display()))?;
    if summary["queries"].as_u64() != Some(config.queries as u64) {
        return Ok(None);
    }
    let oracle_r_eval = summary["oracle_r_eval"].as_f64().unwrap_or(f64::NAN);
    let with_truth = &summary["true_hypothesis"];
    let true_hypothesis = with_truth["r_eval"]
        .as_f64()
        .zip(with_truth["success"].as_bool())
        .map(|(r_eval, success)| TrueHypothesisScore { r_eval, success });
    let executed = &summary["executed"];
    let executed = executed["r_eval"]
        .as_f64()
        .zip(executed["success"].as_bool())
        .map(|(r_eval, success)| TrueHypothesisScore { r_eval, success });
    let random = &summary["random_layouts"];
    let random_layouts = random["success_rate"]
        .as_f64()
        .zip(random["r_eval"].as_f64())
        .map(|(success_rate, r_eval)| RandomLayoutScore {
            success_rate,
            r_eval,
            oracle_r_eval: random["oracle_r_eval"].as_f64().unwrap_or(f64::NAN),
        });
    let log_path = dir.queries();
    let rows = read_text(&log_path)?
        .lines()
        .map(|line| {
            let mut value: serde_json::Value = serde_json::from_str(line)?;
            let m: Metrics = serde_json::from_value(value["metrics"].take())?;
            let (graph, mappings) = graph_columns(m.test_graph.as_ref());
            Ok(Row {
                task: config.task.clone(),
                method: method_label(&config),
                seed: config.seed,
                queries: m.queries,
                r_eval: m.r_eval,
                success: m.success,
                lenient_success: m.lenient_success,
                displacement: m.displacement,
                graph,
                mappings,
                wall_s: m.wall_s,
                oracle_r_eval,
                true_hypothesis,
                executed,
                random_layouts,
            })
        })
        .collect::<Result<Vec<Row>, serde_json::Error>>()
        .with_context(|| format!("{} is damaged", log_path.display()))?;
    Ok(Some(rows))
}

/// The name a run's rows go by: its method, with `@<oracle>` (the spec's directory form) for
/// a simulated person other than the exact oracle, e.g. `gem@mistakes-0.1`.
pub fn method_label(config: &RunConfig) -> String {
    if config.oracle.is_exact() {
        config.method.clone()
    } else {
        format!("{}@{}", config.method, config.oracle.slug())
    }
}

/// Task names in their natural order (`task2` before `task10`), then by name.
fn task_key(task: &str) -> (u64, String) {
    let digits: String = task.chars().filter(char::is_ascii_digit).collect();
    (digits.parse().unwrap_or(u64::MAX), task.to_string())
}

/// Methods in the benchmark's order, other names after them.
fn method_key(method: &str) -> (usize, String) {
    let base = method.split('@').next().unwrap_or(method);
    let position = MethodName::ALL
        .iter()
        .position(|m| m.name() == base)
        .unwrap_or(usize::MAX);
    (position, method.to_string())
}

fn sort(rows: &mut [Row]) {
    rows.sort_by(|a, b| {
        (task_key(&a.task), method_key(&a.method), a.seed, a.queries).cmp(&(
            task_key(&b.task),
            method_key(&b.method),
            b.seed,
            b.queries,
        ))
    });
}

/// `results.csv`'s text. No field can hold a comma (task and method names are `[a-z0-9_-]+`,
/// graphs are written with spaces), so nothing is quoted.
pub fn to_csv(rows: &[Row]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{:.3},{},{},{},{},{},{},{},{}\n",
            r.task,
            r.method,
            r.seed,
            r.queries,
            r.r_eval,
            r.success,
            r.lenient_success,
            r.displacement,
            r.graph,
            r.mappings,
            r.wall_s,
            r.oracle_r_eval,
            r.true_hypothesis
                .map_or_else(String::new, |t| t.r_eval.to_string()),
            r.true_hypothesis
                .map_or_else(String::new, |t| t.success.to_string()),
            r.executed
                .map_or_else(String::new, |t| t.r_eval.to_string()),
            r.executed
                .map_or_else(String::new, |t| t.success.to_string()),
            r.random_layouts
                .map_or_else(String::new, |t| t.success_rate.to_string()),
            r.random_layouts
                .map_or_else(String::new, |t| t.r_eval.to_string()),
            r.random_layouts
                .map_or_else(String::new, |t| t.oracle_r_eval.to_string()),
        ));
    }
    out
}

/// The rows of a `results.csv` text; `origin` names it in errors.
pub fn from_csv(text: &str, origin: &str) -> Result<Vec<Row>> {
    let mut lines = text.lines();
    let header = lines.next().map(str::trim).unwrap_or("");
    let columns = header.split(',').count();
    if header != CSV_HEADER && !OLDER_HEADERS.contains(&header) {
        return Err(bad_input(format!(
            "{origin}: not a results.csv (its first line must be `{CSV_HEADER}`)"
        )));
    }
    let mut rows: Vec<Row> = lines
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            parse_row(line, columns)
                .ok_or_else(|| bad_input(format!("{origin} line {}: not a row of results", i + 2)))
        })
        .collect::<Result<_>>()?;
    sort(&mut rows);
    Ok(rows)
}

/// One row of a file whose header has `columns` columns (older files have fewer).
fn parse_row(line: &str, columns: usize) -> Option<Row> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != columns {
        return None;
    }
    // An optional score from two columns, both empty when the run has none.
    let score = |at: usize| -> Option<Option<TrueHypothesisScore>> {
        match (f.get(at), f.get(at + 1)) {
            (None, _) | (Some(&""), Some(&"")) => Some(None),
            (Some(r), Some(s)) => Some(Some(TrueHypothesisScore {
                r_eval: r.parse().ok()?,
                success: s.parse().ok()?,
            })),
            _ => None,
        }
    };
    let true_hypothesis = score(12)?;
    let executed = score(14)?;
    let random_layouts = match f.get(16..19) {
        None | Some(["", "", ""]) => None,
        Some([success_rate, r_eval, oracle_r_eval]) => Some(RandomLayoutScore {
            success_rate: success_rate.parse().ok()?,
            r_eval: r_eval.parse().ok()?,
            oracle_r_eval: oracle_r_eval.parse().ok()?,
        }),
        Some(_) => return None,
    };
    Some(Row {
        task: f[0].to_string(),
        method: f[1].to_string(),
        seed: f[2].parse().ok()?,
        queries: f[3].parse().ok()?,
        r_eval: f[4].parse().ok()?,
        success: f[5].parse().ok()?,
        lenient_success: f[6].parse().ok()?,
        displacement: f[7].parse().ok()?,
        graph: f[8].to_string(),
        mappings: f[9].to_string(),
        wall_s: f[10].parse().ok()?,
        oracle_r_eval: f[11].parse().ok()?,
        true_hypothesis,
        executed,
        random_layouts,
    })
}

/// Mean and standard error (sample standard deviation / √n; 0 for one value).
pub fn mean_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (variance / n).sqrt())
}

/// One point of a curve: mean ± s.e. over the seeds that reached it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Queries.
    pub queries: usize,
    /// Mean R_eval.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// Seeds averaged.
    pub seeds: usize,
}

/// The curves and oracle line of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskCurves {
    /// The task.
    pub task: String,
    /// One curve per method, in the benchmark's order.
    pub methods: Vec<(String, Vec<CurvePoint>)>,
    /// Mean over its runs of the oracle line (NaN when none).
    pub oracle: f64,
}

/// Rows by task, then by method, both in their natural order.
type Grouped<'a> = BTreeMap<(u64, String), BTreeMap<(usize, String), Vec<&'a Row>>>;

fn grouped<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Grouped<'a> {
    let mut out = Grouped::new();
    for row in rows {
        out.entry(task_key(&row.task))
            .or_default()
            .entry(method_key(&row.method))
            .or_default()
            .push(row);
    }
    out
}

/// Per task and method, R_eval against queries (mean ± s.e. over seeds).
pub fn curves(rows: &[Row]) -> Vec<TaskCurves> {
    grouped(rows)
        .into_iter()
        .map(|((_, task), methods)| {
            let mut oracles = BTreeMap::new();
            let methods = methods
                .into_iter()
                .map(|((_, method), rows)| {
                    let mut by_queries: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
                    for row in rows {
                        by_queries.entry(row.queries).or_default().push(row.r_eval);
                        // One oracle value per run (method × seed), whatever its row count.
                        oracles.insert((method.clone(), row.seed), row.oracle_r_eval);
                    }
                    let points = by_queries
                        .into_iter()
                        .map(|(queries, values)| {
                            let (mean, se) = mean_se(&values);
                            CurvePoint {
                                queries,
                                mean,
                                se,
                                seeds: values.len(),
                            }
                        })
                        .collect();
                    (method, points)
                })
                .collect();
            let finite: Vec<f64> = oracles.into_values().filter(|v| v.is_finite()).collect();
            TaskCurves {
                task,
                methods,
                oracle: mean_se(&finite).0,
            }
        })
        .collect()
}

/// One cell of the table: a task × method at its final query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalCell {
    /// Mean final R_eval.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// Seeds whose final goal choice held the goal.
    pub successes: usize,
    /// Seeds.
    pub seeds: usize,
}

/// A run's final score: R_eval and whether the goal held.
type Scored = fn(&Row) -> Option<(f64, bool)>;

/// Per task and method, the final (largest-queries) row of every run scored by `scored`; runs
/// it gives no score are left out, and so are methods left with none.
fn final_cells(
    rows: &[Row],
    scored: Scored,
) -> BTreeMap<(u64, String), BTreeMap<(usize, String), FinalCell>> {
    let mut last: BTreeMap<(String, String, u64), &Row> = BTreeMap::new();
    for row in rows {
        let key = (row.task.clone(), row.method.clone(), row.seed);
        if last.get(&key).is_none_or(|r| r.queries <= row.queries) {
            last.insert(key, row);
        }
    }
    grouped(last.into_values())
        .into_iter()
        .map(|(task, methods)| {
            let cells = methods
                .into_iter()
                .filter_map(|(method, rows)| {
                    let scores: Vec<(f64, bool)> = rows.iter().filter_map(|r| scored(r)).collect();
                    let values: Vec<f64> = scores.iter().map(|&(r_eval, _)| r_eval).collect();
                    let (mean, se) = mean_se(&values);
                    let cell = FinalCell {
                        mean,
                        se,
                        successes: scores.iter().filter(|&&(_, success)| success).count(),
                        seeds: scores.len(),
                    };
                    (!scores.is_empty()).then_some((method, cell))
                })
                .collect();
            (task, cells)
        })
        .collect()
}

/// The markdown table: per task (rows) and method (columns), the final R_eval mean ± s.e.
/// over seeds and the seeds that succeeded, with the oracle line beside; a last row counts the
/// successes over all tasks.
pub fn markdown_table(rows: &[Row]) -> String {
    table(rows, |r| Some((r.r_eval, r.success)))
}

/// The same table for the final test with the experimenter's true hypothesis fitted on each
/// run's evidence (the methods that hold hypotheses); `None` when no run has one.
pub fn true_hypothesis_table(rows: &[Row]) -> Option<String> {
    let scored: Scored = |r| r.true_hypothesis.map(|t| (t.r_eval, t.success));
    rows.iter()
        .any(|r| scored(r).is_some())
        .then(|| table(rows, scored))
}

/// A run's place in the per-run table: task, method (in their natural orders), seed.
pub(super) type RunKey = ((u64, String), (usize, String), u64);

/// Query counts at which the per-run table reports whether the goal choice held.
const SUCCESS_AT: [usize; 2] = [10, 30];

/// Each run's rows (one per query count on its curve), keyed in the tables' order of task,
/// method and seed, each run's rows by query count.
pub(super) fn runs(rows: &[Row]) -> BTreeMap<RunKey, Vec<&Row>> {
    let mut runs: BTreeMap<RunKey, Vec<&Row>> = BTreeMap::new();
    for row in rows {
        let key = (task_key(&row.task), method_key(&row.method), row.seed);
        runs.entry(key).or_default().push(row);
    }
    for points in runs.values_mut() {
        points.sort_by_key(|r| r.queries);
    }
    runs
}

/// Whether a run's goal choice held after `queries` answers (its latest row at or before that
/// count); `None` when the run is shorter or has no row that early.
pub(super) fn held_at(points: &[&Row], queries: usize) -> Option<bool> {
    let last = points.last()?;
    if last.queries < queries {
        return None;
    }
    points
        .iter()
        .rev()
        .find(|r| r.queries <= queries)
        .map(|r| r.success)
}

/// The per-run table: whether the goal choice held at 10 and 30 queries and at the last one,
/// the query from which it holds to the end (the answers a person must give before the
/// learner's goal stops flipping), the final R_eval beside the oracle line and the true
/// hypothesis's, and the random layouts' solved fraction when they were scored.
pub fn runs_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| task | method | seed | at 10 | at 30 | final (queries) | holds from | R_eval | oracle \
         | true hypothesis | random layouts solved (R_eval / oracle) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for points in runs(rows).into_values() {
        let Some(last) = points.last() else { continue };
        let verdict = |held: bool| if held { "yes" } else { "no" };
        let at = |queries: usize| held_at(&points, queries).map_or("–", verdict);
        let failing_after = points.iter().rposition(|r| !r.success);
        let holds_from = match failing_after {
            None => points[0].queries.to_string(),
            Some(k) if k + 1 < points.len() => points[k + 1].queries.to_string(),
            Some(_) => "–".into(),
        };
        let truth = last.true_hypothesis.map_or("–".into(), |t| {
            format!("{} ({})", number(t.r_eval), verdict(t.success))
        });
        let layouts = last.random_layouts.map_or("–".into(), |l| {
            format!(
                "{} ({} / {})",
                number(l.success_rate),
                number(l.r_eval),
                number(l.oracle_r_eval)
            )
        });
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} ({}) | {holds_from} | {} | {} | {truth} | {layouts} |\n",
            last.task,
            last.method,
            last.seed,
            at(SUCCESS_AT[0]),
            at(SUCCESS_AT[1]),
            verdict(last.success),
            last.queries,
            number(last.r_eval),
            number(last.oracle_r_eval),
        ));
    }
    out
}

fn table(rows: &[Row], scored: Scored) -> String {
    let cells = final_cells(rows, scored);
    let oracles: BTreeMap<String, f64> = curves(rows)
        .into_iter()
        .map(|c| (c.task, c.oracle))
        .collect();
    let mut methods: Vec<(usize, String)> =
        cells.values().flat_map(|m| m.keys().cloned()).collect();
    methods.sort();
    methods.dedup();
    let mut out = String::from("| task | oracle |");
    for (_, method) in &methods {
        out.push_str(&format!(" {method} |"));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(methods.len()));
    out.push('\n');
    let mut totals = vec![(0usize, 0usize); methods.len()];
    for ((_, task), by_method) in &cells {
        let oracle = oracles.get(task).copied().unwrap_or(f64::NAN);
        out.push_str(&format!("| {task} | {} |", number(oracle)));
        for (k, method) in methods.iter().enumerate() {
            match by_method.get(method) {
                Some(c) => {
                    totals[k].0 += c.successes;
                    totals[k].1 += c.seeds;
                    out.push_str(&format!(
                        " {} ± {} ({}/{}) |",
                        number(c.mean),
                        number(c.se),
                        c.successes,
                        c.seeds
                    ));
                }
                None => out.push_str(" – |"),
            }
        }
        out.push('\n');
    }
    out.push_str("| successes | |");
    for (successes, seeds) in totals {
        out.push_str(&format!(" {successes}/{seeds} |"));
    }
    out.push('\n');
    out
}

fn number(value: f64) -> String {
    if value.is_finite() {
        format!("{value:.2}")
    } else {
        "–".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(task: &str, method: &str, seed: u64, queries: usize, r_eval: f64) -> Row {
        Row {
            task: task.into(),
            method: method.into(),
            seed,
            queries,
            r_eval,
            success: r_eval > 0.5,
            lenient_success: r_eval > 0.5,
            displacement: 1.0,
            graph: "0-1 1-2".into(),
            mappings: "0-1:rotation+scale".into(),
            wall_s: 1.5,
            oracle_r_eval: 0.9,
            true_hypothesis: (method != "mairl").then_some(TrueHypothesisScore {
                r_eval: 0.85,
                success: true,
            }),
            executed: Some(TrueHypothesisScore {
                r_eval: r_eval - 0.01,
                success: r_eval > 0.5,
            }),
            random_layouts: Some(RandomLayoutScore {
                success_rate: 0.75,
                r_eval: 0.5,
                oracle_r_eval: 0.875,
            }),
        }
    }

    #[test]
    fn csv_round_trips_and_sorts_tasks_naturally() {
        let rows = vec![
            row("task10", "gem", 0, 1, 0.25),
            row("task2", "request", 1, 2, -0.5),
            row("task2", "mairl", 0, 1, 0.75),
        ];
        let text = to_csv(&rows);
        let back = from_csv(&text, "test").expect("parse");
        let order: Vec<(&str, &str)> = back
            .iter()
            .map(|r| (r.task.as_str(), r.method.as_str()))
            .collect();
        assert_eq!(
            order,
            [("task2", "mairl"), ("task2", "request"), ("task10", "gem")]
        );
        assert_eq!(back[2], rows[0]);
        assert!(from_csv("a,b\n", "x").is_err());
        let bad = format!("{CSV_HEADER}\ntask1,gem,zero,1,0,true,true,0,,,0,0\n");
        let err = from_csv(&bad, "x").expect_err("bad row");
        assert!(err.to_string().contains("line 2"), "{err}");
    }

    #[test]
    fn mean_and_standard_error_over_seeds() {
        let (mean, se) = mean_se(&[1.0, 2.0, 3.0]);
        assert!((mean - 2.0).abs() < 1e-12);
        assert!((se - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_se(&[4.0]), (4.0, 0.0));
    }

    #[test]
    fn the_table_reports_the_final_query_per_task_and_method() {
        let rows = vec![
            row("task1", "gem", 0, 1, 0.0),
            row("task1", "gem", 0, 2, 0.9),
            row("task1", "gem", 1, 2, 0.7),
            row("task1", "mairl", 0, 2, -0.1),
        ];
        let table = markdown_table(&rows);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines[0], "| task | oracle | mairl | gem |");
        assert_eq!(
            lines[2],
            "| task1 | 0.90 | -0.10 ± 0.00 (0/1) | 0.80 ± 0.10 (2/2) |"
        );
        assert_eq!(lines[3], "| successes | | 0/1 | 2/2 |");
        let curves = curves(&rows);
        let gem = &curves[0].methods[1];
        assert_eq!(gem.0, "gem");
        assert_eq!(gem.1.len(), 2);
        assert_eq!((gem.1[0].seeds, gem.1[1].seeds), (1, 2));
        assert!((gem.1[1].mean - 0.8).abs() < 1e-12);
        assert!((curves[0].oracle - 0.9).abs() < 1e-12);
        // mairl holds no hypothesis: its column is left out of the true-hypothesis table.
        let with_truth = true_hypothesis_table(&rows).expect("gem has the line");
        let lines: Vec<&str> = with_truth.lines().collect();
        assert_eq!(lines[0], "| task | oracle | gem |");
        assert_eq!(lines[2], "| task1 | 0.90 | 0.85 ± 0.00 (2/2) |");
        let mairl_only: Vec<Row> = rows.into_iter().filter(|r| r.method == "mairl").collect();
        assert_eq!(true_hypothesis_table(&mairl_only), None);
    }

    #[test]
    fn the_runs_table_says_from_which_query_a_goal_holds() {
        let mut rows: Vec<Row> = [0.9, 0.1, 0.9, 0.9]
            .iter()
            .enumerate()
            .map(|(k, &r)| row("task1", "gem", 0, (k + 1) * 10, r))
            .collect();
        rows.push(row("task1", "gem", 1, 10, 0.1));
        let table = runs_table(&rows);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[2],
            "| task1 | gem | 0 | yes | yes | yes (40) | 30 | 0.90 | 0.90 | 0.85 (yes) | 0.75 (0.50 / 0.88) |"
        );
        assert_eq!(
            lines[3],
            "| task1 | gem | 1 | no | – | no (10) | – | 0.10 | 0.90 | 0.85 (yes) | 0.75 (0.50 / 0.88) |"
        );
    }

    #[test]
    fn older_results_csv_files_still_load() {
        let old = format!(
            "{}\ntask1,gem,0,1,0.5,true,true,2,0-1,,1.000,0.9\n",
            OLDER_HEADERS[1]
        );
        let rows = from_csv(&old, "old").expect("loads");
        assert_eq!(rows[0].true_hypothesis, None);
        assert!((rows[0].oracle_r_eval - 0.9).abs() < 1e-12);
        let newer = format!(
            "{}\ntask1,gem,0,1,0.5,true,true,2,0-1,,1.000,0.9,0.8,true\n",
            OLDER_HEADERS[0]
        );
        let rows = from_csv(&newer, "newer").expect("loads");
        assert_eq!(rows[0].true_hypothesis.map(|t| t.success), Some(true));
        assert_eq!((rows[0].executed, rows[0].random_layouts), (None, None));
        // A row must have the columns its header names.
        let mixed = format!("{CSV_HEADER}\ntask1,gem,0,1,0.5,true,true,2,0-1,,1.000,0.9\n");
        assert!(from_csv(&mixed, "mixed").is_err());
    }
}
