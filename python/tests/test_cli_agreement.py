"""The Python environment against the `gem` binary: the same physics (`gem trace`) bit for bit,
and the same pictures (`gem show`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from png import read_png

import watchmove

MOVE = {name: k for k, name in enumerate(watchmove.MOVES)}


def trace(run_gem, task, obj, moves, start=None, tmp_path=None):
    args = ["trace", task, "--object", str(obj), "--actions", ",".join(moves)]
    if start is not None:
        path = tmp_path / "start.json"
        path.write_text(json.dumps(start))
        args += ["--from", str(path)]
    return np.array(run_gem(*args)["steps"], dtype=np.float64)


@pytest.mark.parametrize(
    "task, obj, moves, start",
    [
        ("task1", 0, ["up", "right", "turnleft", "downleft", "stop", "upright"], None),
        # Task 7's crowded train layout: the rectangle pushes its neighbours.
        ("task7", 2, ["left", "left", "turnright", "down", "upleft", "right", "turnleft"], None),
        (
            "task6",
            3,
            ["downright", "turnleft", "up", "up", "left", "down"],
            [[9.0, 18.0, 0.3], [14.0, 12.0, 0.0], [20.0, 6.0, 1.0], [16.0, 15.0, -0.5]],
        ),
    ],
)
def test_steps_match_gem_trace_bit_for_bit(run_gem, tmp_path, task, obj, moves, start):
    expected = trace(run_gem, task, obj, moves, start, tmp_path)
    env = watchmove.WatchMoveEnv(task)
    env.reset(seed=0, options=None if start is None else {"state": start})
    for k, move in enumerate(moves):
        obs, *_ = env.step(obj * 11 + MOVE[move])
        np.testing.assert_array_equal(env.get_state(), expected[k], err_msg=f"step {k + 1}")
        np.testing.assert_array_equal(obs[:, :3], expected[k].astype(np.float32))


def test_the_vector_form_matches_gem_trace(run_gem, tmp_path):
    moves = ["left", "left", "turnright", "down", "upleft"]
    expected = trace(run_gem, "task7", 2, moves)
    envs = watchmove.WatchMoveVectorEnv(3, "task7", max_episode_steps=None, threads=2)
    envs.reset(seed=0)
    for k, move in enumerate(moves):
        obs, *_ = envs.step(np.full(3, 2 * 11 + MOVE[move]))
        for i in range(3):
            np.testing.assert_array_equal(envs.get_state()[i], expected[k])
            np.testing.assert_array_equal(obs[i, :, :3], expected[k].astype(np.float32))


def test_render_is_the_picture_gem_show_draws(gem_binary, tmp_path):
    import subprocess

    subprocess.run(
        [str(gem_binary), "show", "task5", "--out", str(tmp_path)], check=True, capture_output=True
    )
    shown = read_png(tmp_path / "task5_train.png")
    env = watchmove.WatchMoveEnv("task5", render_mode="rgb_array")
    env.reset(seed=0)
    # `gem show` captions its pictures; the environment's render() has no caption.
    captioned = env.unwrapped._core.render(shown.shape[1], "task5 train")
    np.testing.assert_array_equal(captioned, shown[:, :, :3])
    plain = env.render()
    assert plain.shape[1] == shown.shape[1] and plain.shape[2] == 3
