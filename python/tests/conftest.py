"""Shared fixtures: the repository's paths, the `gem` binary, and a few helpers."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import warnings
from pathlib import Path
from typing import Any, Callable, Iterator, List

import pytest

REPO = Path(__file__).resolve().parents[2]
TASKS = REPO / "crates" / "watchmove" / "tasks"


@pytest.fixture(scope="session")
def gem_binary() -> Path:
    """The `gem` binary: $GEM_BIN, else target/debug/gem or target/release/gem (the newer),
    else built with `cargo build --bin gem` (the test command builds it with `cargo test`)."""
    given = os.environ.get("GEM_BIN")
    if given:
        return Path(given)
    built = [p for p in (REPO / "target/debug/gem", REPO / "target/release/gem") if p.exists()]
    if built:
        return max(built, key=lambda p: p.stat().st_mtime)
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.fail("no gem binary: set GEM_BIN or build it with `cargo build --bin gem`")
    subprocess.run([cargo, "build", "--quiet", "--bin", "gem"], cwd=REPO, check=True)
    return REPO / "target/debug/gem"


@pytest.fixture
def run_gem(gem_binary: Path) -> Callable[..., Any]:
    """Runs `gem ARGS... --json` and returns the parsed JSON it prints."""

    def run(*args: str) -> Any:
        done = subprocess.run(
            [str(gem_binary), *args, "--json"], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    return run


@pytest.fixture
def no_warnings() -> Iterator[List[warnings.WarningMessage]]:
    """Records every warning raised inside the test; the test fails if there was one."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield caught
    assert [str(w.message) for w in caught] == []


def demo_final_state(task: str) -> List[List[float]]:
    """The last state of a built-in task's shipped demonstration (it satisfies the goal)."""
    demo = json.loads((TASKS / f"{task}.demo.json").read_text())
    return demo["states"][-1]


def malformed_task_file(directory: Path) -> Path:
    """`broken.toml` in `directory`: task 1 with an unknown shape, which the loader refuses with
    `broken.toml: object[2].shape: unknown shape `hexagon` (...)`."""
    source = (TASKS / "task1.toml").read_text().replace('shape = "trapezoid"', 'shape = "hexagon"')
    path = directory / "broken.toml"
    path.write_text(source)
    return path
