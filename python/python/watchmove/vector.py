"""Many Watch&Move worlds stepped together in Rust: :class:`WatchMoveVectorEnv`."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from .env import PathLike, check_render_mode, make_config


class WatchMoveVectorEnv(VectorEnv):
    """``num_envs`` Watch&Move worlds of one task behind Gymnasium's vector API.

    Each :meth:`step` steps every sub-environment on Rust threads (``threads``, default one
    per core) with the GIL released; there is no Python loop. Observations are
    ``(num_envs, N, 13)`` float32, actions a ``MultiDiscrete`` of ``11 N`` per sub-environment.
    Autoreset is Gymnasium's default, next-step: the step after a sub-environment terminated or
    was truncated resets it (its action is ignored, reward 0, neither flag set).

    The other arguments are those of :class:`watchmove.WatchMoveEnv`; ``max_episode_steps``
    (default 6) truncates inside Rust, and ``None`` never truncates.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        task: Optional[str] = None,
        *,
        task_file: Optional[PathLike] = None,
        start: str = "train",
        goal_reward: bool = False,
        max_episode_steps: Optional[int] = _core.DEFAULT_MAX_EPISODE_STEPS,
        render_mode: Optional[str] = None,
        render_width: int = 640,
        threads: Optional[int] = None,
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        config = make_config(task, task_file, start, goal_reward, render_width, max_episode_steps)
        self._core = _core.VectorEnv(config, num_envs, threads)
        self.num_envs = num_envs
        self.render_mode = render_mode
        low, high = config.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(config.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._seeded = False

    def reset(
        self,
        *,
        seed: Optional[Union[int, Sequence[int]]] = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Resets every sub-environment; returns ``(observations, info)``.

        ``seed`` an int seeds sub-environment ``i`` with ``seed + i`` (as Gymnasium's
        ``SyncVectorEnv`` does), a sequence gives one seed each; without, the streams continue.
        """
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}: there are none")
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
        if seed is None:
            seeds = None
            if not self._seeded:
                seeds = [int(s) for s in self.np_random.integers(2**63, size=self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            seeds = int(seed)  # sub-environment i gets seed + i
        else:
            seeds = [int(s) for s in seed]
        observations = self._core.reset(seeds)
        self._seeded = True
        return observations, {}

    def step(
        self, actions: Any
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Steps every sub-environment; returns ``(observations, rewards, terminations,
        truncations, infos)``, each batched. Actions out of range raise ``ValueError`` before
        anything moves."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or actions.dtype.kind not in "iu":
            raise ValueError(
                f"actions must be {self.num_envs} integers, one per sub-environment; got an "
                f"array of shape {actions.shape} and dtype {actions.dtype}"
            )
        observations, rewards, terminations, truncations = self._core.step(
            actions.astype(np.int64, copy=False)
        )
        return observations, rewards, terminations, truncations, {}

    def render(self) -> Optional[Tuple[np.ndarray, ...]]:
        """One ``(H, W, 3)`` uint8 picture per sub-environment; ``None`` without a render mode."""
        if self.render_mode is None:
            return None
        return tuple(self._core.render(i) for i in range(self.num_envs))

    def get_state(self) -> np.ndarray:
        """The current states, ``(num_envs, N, 3)`` float64: x, y, angle per object."""
        return self._core.get_state()

    @property
    def threads(self) -> int:
        """Rust threads that step the batch."""
        return self._core.threads
