#!/usr/bin/env python3
"""Steps per second of Watch&Move from Python, measured with Gymnasium's own benchmarks.

    pip install ./python               # a release build (the default of `pip install`)
    python bench/python_env.py         # about 45 s; --duration S per figure, --json

Figures (4 objects: task 7; 6-step episodes, resets included, as Rust's `env_step_us`):

- ``gymnasium.utils.performance.benchmark_step`` on ``gymnasium.make("watchmove/Task7-v0")``
  (the wrappers ``make`` adds, and ``action_space.sample()`` every step, included), from random
  layouts and from the crowded train layout, with the CPU time the process got per second;
- the same on the environment with only the ``TimeLimit`` wrapper (``raw_*``), and the
  median of single steps timed one by one;
- the native core alone (``core_*``: precomputed actions, no Gymnasium layer), and
  ``Discrete.sample()`` alone, which ``benchmark_step`` pays every step;
- ``benchmark_vector_step`` on ``gymnasium.make_vec`` with 1 and 2 Rust threads, and the same
  batches on precomputed actions with the CPU time the process got per second (``cpu_per_wall``:
  on a loaded machine the threads get less than a core each, and the steps per CPU-second tell
  how the work scales).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import gymnasium
import numpy as np
from gymnasium.utils.performance import benchmark_step, benchmark_vector_step

import watchmove

TASK = "watchmove/Task7-v0"
SEED = 0


def median_step_us(env: gymnasium.Env, steps: int) -> float:
    """The median duration of one `env.step`, each timed alone (resets not timed)."""
    rng = np.random.default_rng(SEED)
    actions = rng.integers(env.action_space.n, size=steps).tolist()
    env.reset(seed=SEED)
    durations = []
    clock = time.perf_counter_ns
    for action in actions:
        start = clock()
        _, _, terminated, truncated, _ = env.step(action)
        durations.append(clock() - start)
        if terminated or truncated:
            env.reset()
    return statistics.median(durations) / 1000.0


def core_steps_per_s(start: str, duration: float) -> float:
    """Steps per second of the native core alone (`watchmove._core.Env`, no Gymnasium layer):
    precomputed actions, a reset every 6 steps, the PyO3 call and the NumPy array included."""
    core = watchmove._core.Env(watchmove._core.EnvConfig("task7", start=start))
    actions = np.random.default_rng(SEED).integers(44, size=6000).tolist()
    core.reset(SEED, None)
    steps, began = 0, time.perf_counter()
    while time.perf_counter() - began < duration:
        for k, action in enumerate(actions):
            core.step(action)
            if k % 6 == 5:
                core.reset(None, None)
        steps += len(actions)
    return steps / (time.perf_counter() - began)


def vector_cpu_share(envs: gymnasium.vector.VectorEnv, duration: float) -> tuple[float, float]:
    """Steps per second of `envs` on precomputed actions, and the process's CPU time per
    wall-clock second meanwhile (2.0: both cores busy with it; less on a loaded machine)."""
    rng = np.random.default_rng(SEED)
    batches = [rng.integers(envs.single_action_space.n, size=envs.num_envs) for _ in range(50)]
    envs.reset(seed=SEED)
    steps, wall, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - wall < duration:
        for actions in batches:
            envs.step(actions)
        steps += len(batches) * envs.num_envs
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return steps / wall, cpu / wall


def sample_us(duration: float) -> float:
    """Microseconds per `Discrete(44).sample()`, which `benchmark_step` pays every step."""
    space = gymnasium.spaces.Discrete(44, seed=SEED)
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < duration:
        for _ in range(1000):
            space.sample()
        calls += 1000
    return (time.perf_counter() - start) / calls * 1e6


def unit_of(figure: str) -> str:
    """The unit a figure's name ends in."""
    units = (("_us", "µs"), ("_cpu_per_wall", "CPU-s/s"), ("_per_cpu_s", "steps/CPU-s"))
    for suffix, unit in units:
        if figure.endswith(suffix):
            return unit
    return "steps/s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="seconds per figure")
    parser.add_argument("--num-envs", type=int, default=64, help="vector form's batch size")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    d = args.duration

    figures: dict[str, float] = {}
    for start in ("random", "train"):
        made = gymnasium.make(TASK, start=start)
        wall, cpu = time.perf_counter(), time.process_time()
        figures[f"make_{start}_steps_per_s"] = benchmark_step(made, target_duration=d, seed=SEED)
        share = (time.process_time() - cpu) / (time.perf_counter() - wall)
        figures[f"make_{start}_cpu_per_wall"] = share
        # The unwrapped environment does not truncate (the TimeLimit wrapper does): give it
        # the same 6-step episodes so that resets are counted alike.
        episode = watchmove._core.DEFAULT_MAX_EPISODE_STEPS
        raw = gymnasium.wrappers.TimeLimit(made.unwrapped, episode)
        figures[f"raw_{start}_steps_per_s"] = benchmark_step(raw, target_duration=d, seed=SEED)
        figures[f"median_step_{start}_us"] = median_step_us(raw, 100_000)
        figures[f"core_{start}_steps_per_s"] = core_steps_per_s(start, d)
    figures["sample_us"] = sample_us(d / 3)
    for threads in (1, 2):
        envs = gymnasium.make_vec(TASK, num_envs=args.num_envs, start="random", threads=threads)
        figures[f"vector{args.num_envs}_random_{threads}threads_steps_per_s"] = (
            benchmark_vector_step(envs, target_duration=d, seed=SEED)
        )
        rate, share = vector_cpu_share(envs, d)
        figures[f"vector{args.num_envs}_random_{threads}threads_raw_steps_per_s"] = rate
        figures[f"vector{args.num_envs}_random_{threads}threads_cpu_per_wall"] = share
        figures[f"vector{args.num_envs}_random_{threads}threads_steps_per_cpu_s"] = rate / share
        envs = gymnasium.make_vec(TASK, num_envs=args.num_envs, start="train", threads=threads)
        figures[f"vector{args.num_envs}_train_{threads}threads_steps_per_s"] = (
            benchmark_vector_step(envs, target_duration=d, seed=SEED)
        )

    context = {
        "python": platform.python_version(),
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg()[0],
        "task": TASK,
        "objects": len(watchmove.WatchMoveEnv("task7").objects),
    }
    if args.json:
        print(json.dumps({"context": context, "figures": figures}, indent=2))
        return
    print(f"{TASK}, {context['objects']} objects; Python {context['python']}, "
          f"Gymnasium {context['gymnasium']}, load {context['load_average']:.1f}")
    for name, value in figures.items():
        print(f"  {name:<46} {value:>12,.1f} {unit_of(name)}")


if __name__ == "__main__":
    main()
