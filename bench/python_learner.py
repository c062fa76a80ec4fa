#!/usr/bin/env python3
"""Wall time of a GEM run from Python (``gem.run`` with a Python oracle) against ``gem run``.

    pip install ./python && cargo build --release     # both in release mode
    python bench/python_learner.py                    # about a minute; --repeat N, --json

Each measurement is a fresh run directory, so phase 1 (M-AIRL's R0) is trained every time, in
the same process for Python and in a new process for the CLI (its start-up included). Cases:

- ``quick``: the tests' run, task 9, 4 queries, 5 000 M-AIRL steps, 40 fine-tune steps;
- ``task1``: ``gem run task1`` as it is (25 queries, the default 500 000 M-AIRL steps).

The Python oracle answers as the exact simulated oracle (``task.goal.holds``), so both sides
make the same run, query for query.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import gem
import watchmove

REPO = Path(__file__).resolve().parents[1]
CASES = {
    "quick": ("task9", {"queries": 4, "mairl_steps": 5000, "finetune_steps": 40}),
    "task1": ("task1", {}),
}


def cli_flags(settings: dict) -> list:
    """``gem run``'s flags of the same settings."""
    flags = []
    for key, value in settings.items():
        flags += [f"--{key.replace('_', '-')}", str(value)]
    return flags


def time_python(task_name: str, settings: dict) -> float:
    task = watchmove.load_task(task_name)
    with tempfile.TemporaryDirectory() as runs:
        start = time.perf_counter()
        gem.run(task, oracle=lambda q: task.goal.holds(q.state), runs_dir=runs, **settings)
        return time.perf_counter() - start


def time_cli(binary: Path, task_name: str, settings: dict) -> float:
    with tempfile.TemporaryDirectory() as runs:
        command = [str(binary), "run", task_name, *cli_flags(settings), "--runs-dir", runs]
        start = time.perf_counter()
        subprocess.run(command + ["--json"], check=True, capture_output=True)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per case and side (median)")
    parser.add_argument("--binary", type=Path, default=REPO / "target/release/gem")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    results = {}
    for case, (task_name, settings) in CASES.items():
        python, cli = [], []
        for _ in range(args.repeat):  # alternated, so that the machine's load drifts alike
            python.append(time_python(task_name, settings))
            cli.append(time_cli(args.binary, task_name, settings))
        results[case] = {
            "python_s": statistics.median(python),
            "cli_s": statistics.median(cli),
            "python_all_s": python,
            "cli_all_s": cli,
        }
        if not args.json:
            print(
                f"{case:6} python {statistics.median(python):6.2f} s   "
                f"gem run {statistics.median(cli):6.2f} s   (median of {args.repeat})"
            )
    if args.json:
        print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
