"""The vector form: Gymnasium's vector API, next-step autoreset, agreement with single
environments, threads."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import watchmove

STOP = watchmove.MOVES.index("stop")


def test_make_vec_uses_the_rust_vector_env():
    envs = gymnasium.make_vec("watchmove/Task7-v0", num_envs=5, threads=2)
    assert isinstance(envs, watchmove.WatchMoveVectorEnv)
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert envs.single_observation_space.shape == (4, 13)
    assert envs.observation_space.shape == (5, 4, 13)
    assert envs.single_action_space == gymnasium.spaces.Discrete(44)
    assert envs.action_space == gymnasium.spaces.MultiDiscrete([44] * 5)
    obs, info = envs.reset(seed=3)
    assert obs.shape == (5, 4, 13) and obs.dtype == np.float32 and info == {}
    assert obs in envs.observation_space
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rewards.dtype == np.float64 and rewards.shape == (5,)
    assert terminations.dtype == np.bool_ and truncations.dtype == np.bool_
    assert infos == {}


def test_sub_environments_match_single_environments_with_seed_plus_index():
    envs = watchmove.make_vector_env(4, "task6", start="random", threads=2)
    singles = [watchmove.make_env("task6", start="random") for _ in range(4)]
    obs, _ = envs.reset(seed=20)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=20 + i)[0])
    rng = np.random.default_rng(0)
    for _ in range(5):
        actions = rng.integers(44, size=4)
        obs, *_ = envs.step(actions)
        for i, env in enumerate(singles):
            np.testing.assert_array_equal(obs[i], env.step(int(actions[i]))[0])


def test_next_step_autoreset():
    envs = watchmove.WatchMoveVectorEnv(2, "task1", max_episode_steps=3)
    start, _ = envs.reset(seed=0)
    up = np.array([0, 0])
    for step in range(3):
        obs, rewards, terminations, truncations, _ = envs.step(up)
        assert truncations.tolist() == [step == 2] * 2
    assert not np.array_equal(obs, start)
    # The step after the truncation resets: its actions are ignored.
    obs, rewards, terminations, truncations, _ = envs.step(up)
    np.testing.assert_array_equal(obs, start)
    assert rewards.tolist() == [0.0, 0.0]
    assert not terminations.any() and not truncations.any()
    obs, *_ = envs.step(up)
    assert not np.array_equal(obs, start)


def test_goal_termination_autoresets_too():
    envs = watchmove.WatchMoveVectorEnv(1, "task1", goal_reward=True, max_episode_steps=None)
    envs.reset(seed=0)
    # Roll the orange ball (object 0) down past the green one: right_of(0, 1) holds at x 18.
    for _ in range(40):
        obs, rewards, terminations, truncations, _ = envs.step(np.array([1]))
        if terminations[0]:
            break
    assert terminations[0] and rewards[0] == 1.0 and not truncations[0]
    obs, rewards, terminations, _, _ = envs.step(np.array([1]))
    assert rewards[0] == 0.0 and not terminations[0]
    np.testing.assert_array_equal(obs[0, :, :2], [[18, 20], [16, 12], [18, 8]])


def test_one_thread_and_two_threads_agree():
    results = []
    for threads in (1, 2):
        envs = watchmove.WatchMoveVectorEnv(7, "task8", start="random", threads=threads)
        assert envs.threads == threads
        obs, _ = envs.reset(seed=5)
        rng = np.random.default_rng(1)
        trajectory = [obs]
        for _ in range(10):
            trajectory.append(envs.step(rng.integers(44, size=7))[0])
        results.append(np.stack(trajectory))
    np.testing.assert_array_equal(results[0], results[1])


def test_bad_actions_raise_before_anything_moves():
    envs = watchmove.WatchMoveVectorEnv(3, "task1")
    envs.reset(seed=0)
    before = envs.get_state()
    with pytest.raises(ValueError, match=r"actions\[2\]: action 33 is out of range"):
        envs.step(np.array([0, 1, 33]))
    with pytest.raises(ValueError, match=r"actions\[0\]: action -1 is out of range"):
        envs.step(np.array([-1, 1, 2]))
    with pytest.raises(ValueError, match="actions must be 3 integers"):
        envs.step(np.array([0, 1]))
    with pytest.raises(ValueError, match="actions must be 3 integers"):
        envs.step(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_array_equal(envs.get_state(), before)


def test_vector_errors():
    with pytest.raises(ValueError, match="num_envs must be at least 1"):
        watchmove.WatchMoveVectorEnv(0, "task1")
    with pytest.raises(watchmove.TaskError, match="unknown task"):
        watchmove.WatchMoveVectorEnv(2, "nope")
    envs = watchmove.WatchMoveVectorEnv(2, "task1")
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.array([0, 0]))
    with pytest.raises(ValueError, match="3 seeds for 2 sub-environments"):
        envs.reset(seed=[1, 2, 3])


def test_render_gives_one_frame_per_sub_environment():
    envs = watchmove.WatchMoveVectorEnv(2, "task3", render_mode="rgb_array", render_width=128)
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape[1:] == (128, 3) and frames[0].dtype == np.uint8
