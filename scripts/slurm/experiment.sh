#!/bin/bash
# The paper's experiment on a Slurm cluster: plan the sweep, then submit
#   1. a job array of the phase-1 lines (one run per task × seed; each trains and caches R0),
#   2. a job array of every other line, after the first array has ended,
#   3. one job that collects results.csv, results.md and the figure.
# Arguments are passed to `gem experiment` (tasks, methods, seeds, queries, ...):
#   scripts/slurm/experiment.sh --tasks 1-8 --methods all --seeds 3
# Environment: GEM (the binary, default target/release/gem), RUNS (default runs), and
# ARRAY_LIMIT (at most this many array tasks at once, default 64).
# Relative paths in the manifest are taken from the directory the jobs start in: submit from
# the directory you ran this script in (sbatch does so by default).
set -euo pipefail

gem=${GEM:-target/release/gem}
runs=${RUNS:-runs}
limit=${ARRAY_LIMIT:-64}
here=$(dirname "$0")
manifest="$runs/manifest.jsonl"

mkdir -p "$runs"
plan=$("$gem" experiment --runs-dir "$runs" --plan "$manifest" --json "$@")
# {"manifest": ..., "phase1_runs": L, "runs": N}
total=$(printf '%s' "$plan" | grep -o '"runs":[0-9]*' | cut -d: -f2)
leaders=$(printf '%s' "$plan" | grep -o '"phase1_runs":[0-9]*' | cut -d: -f2)
echo "planned $total runs in $manifest, of which $leaders train phase 1"

export GEM="$gem"
dependency=()
if [ "$leaders" -gt 0 ]; then
    first=$(sbatch --parsable --job-name=gem-phase1 --array="0-$((leaders - 1))%$limit" \
        "$here/run-line.sbatch" "$manifest")
    echo "phase 1: job array $first (lines 0-$((leaders - 1)))"
    # afterany, not afterok: a failed phase-1 line should not cancel the others' runs (a run
    # that finds no R0 trains it itself).
    dependency=(--dependency="afterany:$first")
fi
last=""
if [ "$total" -gt "$leaders" ]; then
    last=$(sbatch --parsable "${dependency[@]}" --array="$leaders-$((total - 1))%$limit" \
        "$here/run-line.sbatch" "$manifest")
    echo "methods: job array $last (lines $leaders-$((total - 1)))"
    dependency=(--dependency="afterany:$last")
fi
collect=$(sbatch --parsable "${dependency[@]}" --job-name=gem-collect --time=00:30:00 \
    --output="$runs/collect-%j.out" --wrap "'$gem' experiment --collect '$runs'")
echo "results: job $collect writes $runs/results.csv, results.md, figure.png and figure.svg"
