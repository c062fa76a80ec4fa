"""Bad input becomes a Python exception carrying the reason, and changes nothing."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from conftest import TASKS, malformed_task_file

import watchmove


def test_a_malformed_task_file_raises_the_loaders_message(tmp_path):
    path = malformed_task_file(tmp_path)
    message = r"broken\.toml: object\[2\]\.shape: unknown shape"
    with pytest.raises(watchmove.TaskError, match=message):
        watchmove.make_env(task_file=path)
    assert issubclass(watchmove.TaskError, ValueError)


def test_invalid_toml_names_the_line(tmp_path):
    path = tmp_path / "syntax.toml"
    path.write_text("format = 1\nname = \n")
    with pytest.raises(watchmove.TaskError, match=r"syntax\.toml: line 2"):
        watchmove.WatchMoveEnv(task_file=path)


def test_unknown_tasks_and_missing_files(tmp_path):
    with pytest.raises(watchmove.TaskError, match="unknown task `task10`"):
        watchmove.WatchMoveEnv("task10")
    with pytest.raises(watchmove.TaskError, match="cannot read the task file"):
        watchmove.WatchMoveEnv(task_file=tmp_path / "absent.toml")
    with pytest.raises(ValueError, match="no task"):
        watchmove.WatchMoveEnv()
    with pytest.raises(ValueError, match="not both"):
        watchmove.WatchMoveEnv("task1", task_file=TASKS / "task1.toml")


def test_bad_options():
    with pytest.raises(ValueError, match='start "middle" is not one of'):
        watchmove.WatchMoveEnv("task1", start="middle")
    with pytest.raises(ValueError, match="test0"):
        watchmove.WatchMoveEnv("task1", start="test3")
    with pytest.raises(ValueError, match="render_mode 'human'"):
        watchmove.WatchMoveEnv("task1", render_mode="human")
    env = watchmove.WatchMoveEnv("task1")
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"layout": "train"})


@pytest.mark.parametrize("action", [-1, 33, 10**6])
def test_an_action_out_of_range_raises_and_changes_nothing(action):
    env = gymnasium.make("watchmove/Task1-v0")
    env.reset(seed=0)
    before = env.unwrapped.get_state()
    message = r"action .* is out of range: the action space is 0\.\.33"
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.get_state(), before)


def test_a_non_integer_action_raises():
    env = watchmove.WatchMoveEnv("task1")
    env.reset(seed=0)
    with pytest.raises(TypeError):
        env.step(2.5)


def test_stepping_before_reset_raises():
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        watchmove.WatchMoveEnv("task1").step(0)


@pytest.mark.parametrize(
    "state, message",
    [
        (np.zeros((2, 3)), r"shape \(3, 3\).*got an array of shape \[2, 3\]"),
        (np.zeros((3, 4)), r"got an array of shape \[3, 4\]"),
        (np.zeros(9), r"got an array of shape \[9\]"),
        ([[18, 20], [18, 20], [18, 8]], "infeasible state: objects 0 and 1 are closer than 1.6"),
        ([[18, 20], [16, 12], [40, 8]], "infeasible state: object 2 is outside the bounds"),
        ([[18, 20], [16, 12], [18, float("nan")]], "object 2 has a non-finite pose"),
    ],
)
def test_a_wrong_or_infeasible_state_raises_and_changes_nothing(state, message):
    env = watchmove.WatchMoveEnv("task1")
    env.reset(seed=0)
    env.step(0)
    before = env.get_state()
    with pytest.raises(ValueError, match=message):
        env.set_state(state)
    np.testing.assert_array_equal(env.get_state(), before)
    with pytest.raises(ValueError, match=message):
        env.reset(options={"state": state})
    np.testing.assert_array_equal(env.get_state(), before)


def test_a_state_outside_the_walls_is_refused_even_when_not_strict():
    env = watchmove.WatchMoveEnv("task1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="object 1 lies outside the walls"):
        env.set_state([[18, 20], [-5, 12], [18, 8]], strict=False)


def test_ragged_states_raise_numpys_error():
    env = watchmove.WatchMoveEnv("task1")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.set_state([[18, 20], [16], [18, 8]])
