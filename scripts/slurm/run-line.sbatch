#!/bin/bash
# One line of a `gem experiment --plan` manifest per Slurm array task.
# Submitted by scripts/slurm/experiment.sh; by hand:
#   sbatch --array=0-191 scripts/slurm/run-line.sbatch runs/manifest.jsonl
# A line whose run is complete does nothing; an interrupted one resumes, so the array (or any
# of its tasks) can simply be submitted again after a failure or a timeout.
#SBATCH --job-name=gem-run
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=12:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

manifest=${1:?usage: sbatch --array=FIRST-LAST run-line.sbatch MANIFEST}
gem=${GEM:-target/release/gem}
# The run scores query and goal candidates on rayon's pool: give it the cores Slurm granted.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "$gem" run --manifest "$manifest" --index "$SLURM_ARRAY_TASK_ID" --json
