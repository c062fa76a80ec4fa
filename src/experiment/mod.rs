//! The paper's experiment: every task × method × seed as separate runs, their results merged
//! into one CSV, a markdown table and a figure.

pub mod chart;
pub mod figure;
pub mod manifest;
pub mod noise_figure;
pub mod plan;
pub mod results;
pub mod runner;

use crate::files::write_atomic;
use anyhow::Result;
use results::Row;
use std::path::{Path, PathBuf};

/// The files an experiment's results are written to.
pub struct Outputs {
    /// `results.csv`.
    pub csv: PathBuf,
    /// `results.md`.
    pub table: PathBuf,
    /// `figure.png`.
    pub png: PathBuf,
    /// `figure.svg`.
    pub svg: PathBuf,
}

/// Writes `results.csv`, then the table and the figure, into `dir`.
pub fn write_outputs(dir: &Path, rows: &[Row]) -> Result<Outputs> {
    let csv = dir.join("results.csv");
    write_atomic(&csv, results::to_csv(rows).as_bytes())?;
    let (table, png, svg) = write_summaries(dir, rows)?;
    Ok(Outputs {
        csv,
        table,
        png,
        svg,
    })
}

/// Writes `results.md` and `figure.png` / `figure.svg` into `dir` from the rows of
/// `results.csv`; returns their paths.
pub fn write_summaries(dir: &Path, rows: &[Row]) -> Result<(PathBuf, PathBuf, PathBuf)> {
    let table_path = dir.join("results.md");
    let mut text = format!(
        "# Results\n\nR_eval at the final query: mean ± standard error over seeds; in brackets, \
         the seeds whose final goal choice satisfies the goal (strict relations). `oracle` is the \
         best achievable R_eval (mean over the runs of the task). Made by `gem experiment` (or \
         `gem plot`) from `results.csv`.\n\n{}\n![R_eval against queries](figure.png)\n",
        results::markdown_table(rows)
    );
    if let Some(table) = results::true_hypothesis_table(rows) {
        text.push_str(&format!(
            "\n## With the true hypothesis\n\nThe same final test, with the experimenter's true \
             hypothesis (the goal's graph, each edge with the mappings its relations admit) fitted \
             from R0 on each run's evidence in place of the method's own choice: what the \
             method's reward and goal search reach when the hypothesis is not what is missing.\n\n\
             {table}"
        ));
    }
    text.push_str(&format!(
        "\n## Per run\n\nWhether each run's goal choice held at 10 and 30 queries and at its last \
         query, and from which query on it holds to the end (`–`: it does not hold at the end); \
         R_eval at the last query beside the oracle line and the true hypothesis's score; the \
         random layouts (`--eval-layouts`): the fraction solved, their mean R_eval and mean \
         oracle line.\n\n{}",
        results::runs_table(rows)
    ));
    if noise_figure::write(dir, rows)?.is_some() {
        text.push_str(
            "\n## Against the mistake rate\n\nThe fraction of runs solved at 30 queries and at \
             the final query, per simulated mistake rate (`--oracle mistakes:P`; exact answers \
             are rate 0), with the counts beside each point.\n\n![Runs solved against the \
             mistake rate](noise.png)\n",
        );
    }
    write_atomic(&table_path, text.as_bytes())?;
    let (svg, png) = figure::write(dir, &results::curves(rows))?;
    Ok((table_path, png, svg))
}
