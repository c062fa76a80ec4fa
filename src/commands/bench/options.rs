//! What `gem bench` is asked to do: its command line, the parts of the suite, and how many
//! times each figure is measured.

use std::path::PathBuf;

/// Measure the performance suite: env step, look-ahead, fine-tune, scoring, M-AIRL, GEM
/// iterations and a whole run, against the project's targets (docs/performance.md).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  gem bench --quick          # under a minute: skips the M-AIRL phase and the task-5 run\n  \
                  gem bench --json           # the whole suite (several minutes), one JSON object\n  \
                  gem bench --threads 2      # the parallel figures\n  \
                  gem bench --only study     # a study's server under 20 scripted participants"
)]
pub struct Args {
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub(super) json: bool,
    /// Threads of the parallel pool (rayon) for this process and the runs it starts. The
    /// default, 1, keeps figures comparable across machines.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    pub(super) threads: u16,
    /// Skip the M-AIRL phase and the whole task-5 run, and time GEM iterations on a short
    /// task-8 run: finishes in under a minute.
    #[arg(long)]
    pub(super) quick: bool,
    /// The Python interpreter for the PyTorch comparison (skipped when it cannot import torch).
    #[arg(long, default_value = "python3")]
    pub(super) python: PathBuf,
    /// The PyTorch comparison script (default: bench/finetune_torch.py of the source tree).
    #[arg(long)]
    pub(super) torch_script: Option<PathBuf>,
    /// Only these parts of the suite (e.g. for profiling one of them); `study` runs only when
    /// named here.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub(super) only: Vec<Part>,
}

/// The parts of the suite, in the order they run.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Part {
    /// Env step, look-ahead and physics step.
    Environment,
    /// The 5000-update fine-tunes.
    Finetune,
    /// Batched scoring of candidates.
    Scoring,
    /// M-AIRL rounds and phase.
    Mairl,
    /// Whole `gem run`s.
    Runs,
    /// The iteration at 3 to 8 objects, and phase 1 on a 100-step demonstration.
    Scaling,
    /// The PyTorch comparison (needs the fine-tune part for the ratio).
    Torch,
    /// A study's server under load: 20 scripted participants at once (quick: 4). Minutes of
    /// think time, so only when named (`--only study`).
    Study,
}

/// How many times each kind of figure is measured (the median is reported).
pub(super) struct Repetitions {
    pub(super) micro: usize,
    pub(super) finetune: usize,
}

impl Repetitions {
    pub(super) fn new(quick: bool) -> Self {
        if quick {
            Repetitions {
                micro: 5,
                finetune: 3,
            }
        } else {
            Repetitions {
                micro: 9,
                finetune: 5,
            }
        }
    }
}
