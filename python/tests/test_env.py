"""The Gymnasium environment: the checker, spaces, seeding, the goal opt-in, rendering, state
get/set."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from conftest import TASKS, demo_final_state
from gymnasium.utils.env_checker import check_env

import watchmove

STOP = watchmove.MOVES.index("stop")


@pytest.mark.parametrize("env_id", watchmove.TASK_IDS)
def test_every_task_passes_the_env_checker_without_warnings(env_id, no_warnings):
    env = gymnasium.make(env_id)
    check_env(env.unwrapped)
    check_env(gymnasium.make(env_id, render_mode="rgb_array").unwrapped)


def test_a_task_file_and_random_starts_pass_the_checker(no_warnings):
    env = watchmove.make_env(task_file=TASKS / "task6.toml", start="random")
    check_env(env.unwrapped)
    assert env.unwrapped.task_name == "task6"


def test_spaces_follow_the_objects():
    env = gymnasium.make("watchmove/Task7-v0")
    assert env.observation_space.shape == (4, 13)
    assert env.observation_space.dtype == np.float32
    assert env.action_space == gymnasium.spaces.Discrete(44)
    obs, info = env.reset(seed=0)
    assert info == {} and obs.dtype == np.float32 and obs.shape == (4, 13)
    # Colour one-hot then shape one-hot, per object, in the documented orders.
    colours = ["blue", "orange", "green", "red", "purple"]
    shapes = ["circle", "trapezoid", "square", "triangle", "rectangle"]
    assert (watchmove.COLOURS, watchmove.SHAPES) == (colours, shapes)
    for row, (shape, colour, _size) in zip(obs, env.unwrapped.objects):
        assert row[3:8].tolist() == [float(c == colour) for c in colours]
        assert row[8:13].tolist() == [float(s == shape) for s in shapes]
    np.testing.assert_array_equal(obs[:, :3], env.unwrapped.get_state().astype(np.float32))


def test_registered_episodes_are_six_steps_and_make_env_matches_the_ids():
    env = watchmove.make_env("task2")
    assert env.spec.max_episode_steps == 6
    env.reset(seed=1)
    flags = [env.step(STOP)[3] for _ in range(6)]
    assert flags == [False] * 5 + [True]
    longer = gymnasium.make("watchmove/Task2-v0", max_episode_steps=20)
    longer.reset(seed=1)
    assert not any(longer.step(STOP)[3] for _ in range(19))


def test_seeded_random_starts_are_reproducible():
    a = watchmove.WatchMoveEnv("task8", start="random")
    b = watchmove.WatchMoveEnv("task8", start="random")
    first, _ = a.reset(seed=11)
    np.testing.assert_array_equal(first, b.reset(seed=11)[0])
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    assert not np.array_equal(first, a.reset(seed=12)[0])
    # Unseeded environments draw their stream from entropy, like Gymnasium's.
    c = watchmove.WatchMoveEnv("task8", start="random")
    d = watchmove.WatchMoveEnv("task8", start="random")
    assert not np.array_equal(c.reset()[0], d.reset()[0])


def test_test_layouts_can_be_the_start():
    env = watchmove.WatchMoveEnv("task1", start="test0")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:, :2], [[8, 10], [14, 16], [8, 4]])


def test_the_learner_sees_no_goal_unless_the_owner_asks():
    goal_state = demo_final_state("task1")
    learner = gymnasium.make("watchmove/Task1-v0")
    learner.reset(seed=0, options={"state": goal_state})
    _, reward, terminated, _, info = learner.step(STOP)
    assert (reward, terminated, info) == (0.0, False, {})
    assert not learner.unwrapped.goal_reward
    public = [name for name in dir(learner.unwrapped) if "goal" in name.lower()]
    assert public == ["goal_reward"]

    owner = gymnasium.make("watchmove/Task1-v0", goal_reward=True)
    owner.reset(seed=0)
    _, reward, terminated, _, _ = owner.step(STOP)
    assert (reward, terminated) == (0.0, False), "the train layout does not satisfy the goal"
    owner.reset(seed=0, options={"state": goal_state})
    _, reward, terminated, _, _ = owner.step(STOP)
    assert (reward, terminated) == (1.0, True)


def test_render_is_an_rgb_array_of_the_state():
    env = gymnasium.make("watchmove/Task5-v0", render_mode="rgb_array", render_width=320)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[1:] == (320, 3)
    env.step(2 * 11)  # the rectangle moves up: the picture changes
    assert not np.array_equal(frame, env.render())
    no_mode = gymnasium.make("watchmove/Task5-v0")
    no_mode.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert no_mode.render() is None


def test_get_and_set_state_make_a_one_step_look_ahead():
    env = gymnasium.make("watchmove/Task7-v0")
    env.reset(seed=0)
    env.step(3 * 11)  # the trapezoid moves up, so the state is not a layout
    here = env.unwrapped.get_state()
    assert here.dtype == np.float64 and here.shape == (4, 3)
    core = env.unwrapped
    ahead = []
    for action in range(core.action_space.n):
        core.set_state(here, strict=False)
        ahead.append(core.step(action)[0])
    core.set_state(here, strict=False)
    np.testing.assert_array_equal(core.get_state(), here)
    # The look-ahead left the episode's clock alone: 5 steps remain of the 6.
    assert [env.step(STOP)[3] for _ in range(5)] == [False] * 4 + [True]
    # Each successor is what stepping from `here` gives.
    fresh = watchmove.WatchMoveEnv("task7")
    fresh.reset()
    for action in (0, 13, 30, 43):
        fresh.set_state(here, strict=False)
        np.testing.assert_array_equal(fresh.step(action)[0], ahead[action])


def test_set_state_accepts_xy_only_and_contact_states_when_not_strict():
    env = watchmove.WatchMoveEnv("task1")
    env.reset(seed=0)
    env.set_state([[18, 12], [16, 12], [18, 8]])
    np.testing.assert_array_equal(env.get_state(), [[18, 12, 0], [16, 12, 0], [18, 8, 0]])
    overlapping = [[18, 12], [17, 12], [18, 8]]
    with pytest.raises(ValueError, match="infeasible state: objects 0 and 1"):
        env.set_state(overlapping)
    env.set_state(overlapping, strict=False)
    assert env.get_state()[1, 0] == 17
