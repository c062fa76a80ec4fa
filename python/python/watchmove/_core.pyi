"""Type stubs of ``watchmove._core``, the native (Rust) half of the package.

Use :class:`watchmove.WatchMoveEnv` and :class:`watchmove.WatchMoveVectorEnv`; these classes
are their per-step engines.
"""

from typing import List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

ACTIONS_PER_OBJECT: int
"""Actions per object: 11."""
OBS_PER_OBJECT: int
"""Observation features per object: 13."""
DEFAULT_MAX_EPISODE_STEPS: int
"""The original environment's episode length: 6."""
MOVES: List[str]
"""The 11 moves in action order: up, down, left, right, upleft, upright, downleft, downright,
turnleft, turnright, stop."""
COLOURS: List[str]
"""The colours in the order of the observation's colour one-hot: blue, orange, green, red,
purple."""
SHAPES: List[str]
"""The shapes in the order of the observation's shape one-hot: circle, trapezoid, square,
triangle, rectangle."""

class TaskError(ValueError):
    """A task could not be loaded; the message is the loader's (file, key, what is wrong)."""

def builtin_tasks() -> List[str]:
    """The names of the built-in tasks, ``["task1", ..., "task9"]``."""

Observation = npt.NDArray[np.float32]
State = npt.NDArray[np.float64]
Frame = npt.NDArray[np.uint8]

class EnvConfig:
    """A loaded task and the options of the environments made from it."""

    def __init__(
        self,
        task: Optional[str] = None,
        *,
        task_file: Optional[str] = None,
        start: str = "train",
        goal_reward: bool = False,
        max_episode_steps: Optional[int] = None,
        render_width: int = 640,
    ) -> None: ...
    def observation_bounds(self) -> Tuple[Observation, Observation]:
        """``(low, high)`` of the observation space, each ``(N, 13)``."""
    @property
    def task_name(self) -> str: ...
    @property
    def description(self) -> Optional[str]: ...
    @property
    def objects(self) -> List[Tuple[str, str, float]]: ...
    @property
    def num_objects(self) -> int: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def walls(self) -> Tuple[float, float, float, float]: ...
    @property
    def bounds(self) -> Tuple[float, float, float, float]: ...
    @property
    def max_episode_steps(self) -> Optional[int]: ...
    @property
    def goal_reward(self) -> bool: ...
    @property
    def render_width(self) -> int: ...

class Env:
    """One Watch&Move environment of a configuration, stepped in Rust."""

    def __init__(self, config: EnvConfig) -> None: ...
    def reset(self, seed: Optional[int] = None, state: Optional[State] = None) -> Observation:
        """Starts an episode (at ``state`` if given) and returns the ``(N, 13)`` observation."""
    def step(self, action: int) -> Tuple[Observation, float, bool, bool]:
        """``(observation, reward, terminated, truncated)`` after the flat action."""
    def get_state(self) -> State:
        """The ``(N, 3)`` poses: x, y, angle per object."""
    def set_state(self, state: State, strict: bool = True) -> None:
        """Moves the objects to ``state`` after checking it; the step count is kept."""
    def render(self, width: Optional[int] = None, caption: Optional[str] = None) -> Frame:
        """An ``(H, W, 3)`` picture of the current state."""
    @property
    def config(self) -> EnvConfig: ...
    @property
    def elapsed_steps(self) -> int: ...

class VectorEnv:
    """``num_envs`` environments stepped together on Rust threads, next-step autoreset."""

    def __init__(self, config: EnvConfig, num_envs: int, threads: Optional[int] = None) -> None: ...
    def reset(self, seeds: Optional[Sequence[int]] = None) -> npt.NDArray[np.float32]:
        """Resets every sub-environment; ``(num_envs, N, 13)`` observations."""
    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> Tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]:
        """``(observations, rewards, terminations, truncations)``, batched."""
    def get_state(self) -> npt.NDArray[np.float64]:
        """``(num_envs, N, 3)`` poses."""
    def get_state_of(self, index: int) -> State:
        """The ``(N, 3)`` poses of one sub-environment."""
    def render(self, index: int, width: Optional[int] = None) -> Frame:
        """An ``(H, W, 3)`` picture of one sub-environment."""
    @property
    def config(self) -> EnvConfig: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def threads(self) -> int: ...
