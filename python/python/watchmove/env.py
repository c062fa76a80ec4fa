"""Watch&Move as a Gymnasium environment: :class:`WatchMoveEnv`."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Tuple, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _core

PathLike = Union[str, "os.PathLike[str]"]


class WatchMoveEnv(gymnasium.Env):
    """One Watch&Move world of a task, stepped in Rust.

    Observation: an ``(N, 13)`` float32 array, one row per object: x, y (metres, y up), angle
    (radians, counter-clockwise, unwrapped), colour one-hot (blue, orange, green, red, purple:
    :data:`watchmove.COLOURS`) and shape one-hot (circle, trapezoid, square, triangle,
    rectangle: :data:`watchmove.SHAPES`). Action: ``Discrete(11 N)``,
    the flat ``object * 11 + move`` with moves up, down, left, right, upleft, upright, downleft,
    downright, turnleft, turnright, stop (:data:`watchmove.MOVES`), in the object's own frame.

    The environment knows no goal: the reward is 0.0 and episodes never terminate; they end by
    truncation, from the ``TimeLimit`` wrapper that ``gymnasium.make`` adds (6 steps, the
    original environment's episode, for the registered ids). Only the task's owner may pass
    ``goal_reward=True``: the reward is then 1.0 and ``terminated`` true in states that satisfy
    the task's goal, evaluated in Rust; the goal's relations are never exposed.

    Args:
        task: a built-in task, ``"task1"`` .. ``"task9"`` (or ``"5"``); or give ``task_file``.
        task_file: a task file (docs/task-format.md).
        start: where :meth:`reset` puts the objects: ``"train"`` (the train layout, where the
            demonstration starts), ``"random"`` (a uniformly random feasible layout drawn from
            the reset seed) or ``"testK"`` (the task's K-th test layout).
        goal_reward: reward and terminate on the task's goal (for the task's owner only).
        render_mode: ``None`` or ``"rgb_array"``.
        render_width: width in pixels of :meth:`render`'s picture.

    Raises:
        watchmove.TaskError: the task is unknown or its file cannot be read or is malformed;
            the message is the loader's (file, key, what is wrong).
        ValueError: a bad option.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        task: Optional[str] = None,
        *,
        task_file: Optional[PathLike] = None,
        start: str = "train",
        goal_reward: bool = False,
        render_mode: Optional[str] = None,
        render_width: int = 640,
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        self._config = make_config(task, task_file, start, goal_reward, render_width)
        self._core = _core.Env(self._config)
        self.render_mode = render_mode
        low, high = self._config.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self._config.num_actions)
        # Whether the Rust stream was ever seeded; the first unseeded reset seeds it from
        # Gymnasium's `np_random` (from entropy), as Gymnasium's own environments do.
        self._seeded = False

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode; returns ``(observation, info)``.

        ``seed`` re-seeds the random layouts of ``start="random"`` (and Gymnasium's
        ``np_random``); without one the stream continues. ``options={"state": S}`` starts the
        episode at state ``S`` (``(N, 3)``: x, y, angle per object), which must be feasible.
        """
        super().reset(seed=seed)
        state = _start_state(options)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        observation = self._core.reset(seed, state)
        self._seeded = True
        return observation, {}

    def step(self, action: int) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Applies the flat action ``object * 11 + move``.

        Returns ``(observation, reward, terminated, truncated, info)``. An action outside
        ``0 .. 11 N`` raises ``ValueError`` and changes nothing.
        """
        observation, reward, terminated, truncated = self._core.step(action)
        return observation, reward, terminated, truncated, {}

    def render(self) -> Optional[np.ndarray]:
        """An ``(H, W, 3)`` uint8 picture of the current state, the one the CLI draws
        (``gem show``); ``None`` unless ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() was called without a render mode: make the environment with "
                "render_mode='rgb_array'"
            )
            return None
        return self._core.render()

    def get_state(self) -> np.ndarray:
        """The current state, an ``(N, 3)`` float64 array of x, y, angle per object."""
        return self._core.get_state()

    def set_state(self, state: Any, strict: bool = True) -> None:
        """Moves the objects to ``state`` (``(N, 3)`` x, y, angle, or ``(N, 2)`` x, y), at rest.

        The episode's clock is untouched, so a one-step look-ahead is ``s = env.get_state()``,
        then for each action ``env.set_state(s, strict=False); env.step(a)``. ``strict=True``
        requires a feasible state (centres inside the sampling bounds, at least 1.6 apart, no
        overlap); ``strict=False`` only finite poses with centres inside the walls, such as the
        states the physics reaches with objects in contact. A wrong shape or a refused state
        raises ``ValueError`` and changes nothing.
        """
        self._core.set_state(np.asarray(state, dtype=np.float64), strict)

    @property
    def task_name(self) -> str:
        """The task's name."""
        return self._config.task_name

    @property
    def description(self) -> Optional[str]:
        """The task's one-line description, if it has one."""
        return self._config.description

    @property
    def objects(self) -> List[Tuple[str, str, float]]:
        """The objects in index order, as ``(shape, colour, size)``."""
        return self._config.objects

    @property
    def num_objects(self) -> int:
        """Number of objects N."""
        return self._config.num_objects

    @property
    def walls(self) -> Tuple[float, float, float, float]:
        """The room's walls, ``(x_min, y_min, x_max, y_max)``."""
        return self._config.walls

    @property
    def bounds(self) -> Tuple[float, float, float, float]:
        """The sampling bounds feasible centres lie in, ``(x_min, y_min, x_max, y_max)``."""
        return self._config.bounds

    @property
    def goal_reward(self) -> bool:
        """Whether the task's goal decides reward and termination."""
        return self._config.goal_reward


def check_render_mode(render_mode: Optional[str], metadata: Dict[str, Any]) -> None:
    """A ``ValueError`` unless ``render_mode`` is ``None`` or one of ``metadata``'s."""
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(
            f"render_mode {render_mode!r} is not supported: use None or one of "
            f"{metadata['render_modes']}"
        )


def make_config(
    task: Optional[str],
    task_file: Optional[PathLike],
    start: str,
    goal_reward: bool,
    render_width: int,
    max_episode_steps: Optional[int] = None,
) -> _core.EnvConfig:
    """The native configuration: loads the task and checks the options (see
    :class:`WatchMoveEnv` for their meaning)."""
    return _core.EnvConfig(
        task,
        task_file=None if task_file is None else os.fspath(task_file),
        start=start,
        goal_reward=goal_reward,
        max_episode_steps=max_episode_steps,
        render_width=render_width,
    )


def _start_state(options: Optional[Dict[str, Any]]) -> Optional[np.ndarray]:
    """The ``state`` reset option as a float64 array, or ``None``; unknown options are errors."""
    if not options:
        return None
    unknown = sorted(set(options) - {"state"})
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}: the only option is 'state'")
    state = options.get("state")
    return None if state is None else np.asarray(state, dtype=np.float64)
