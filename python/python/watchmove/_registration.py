"""The Gymnasium ids of Watch&Move, and the two factory functions over them."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium

from . import _core
from .env import PathLike

NAMESPACE = "watchmove"
GENERIC_ID = f"{NAMESPACE}/WatchMove-v0"
ENTRY_POINT = "watchmove.env:WatchMoveEnv"
VECTOR_ENTRY_POINT = "watchmove.vector:WatchMoveVectorEnv"


def task_id(task: str) -> str:
    """The Gymnasium id of a built-in task: ``"task5"`` -> ``"watchmove/Task5-v0"``."""
    return f"{NAMESPACE}/{task[0].upper()}{task[1:]}-v0"


#: The ids of the built-in tasks, ``watchmove/Task1-v0`` .. ``watchmove/Task9-v0``.
TASK_IDS = tuple(task_id(name) for name in _core.builtin_tasks())


def register_envs() -> None:
    """Registers every built-in task, and the generic ``watchmove/WatchMove-v0`` (which takes
    ``task=`` or ``task_file=``), with Gymnasium; ``import watchmove`` does it. Each id has the
    original environment's 6-step episodes (``max_episode_steps``) and a vector entry point,
    so ``gymnasium.make_vec`` steps in Rust."""
    common = dict(
        entry_point=ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        max_episode_steps=_core.DEFAULT_MAX_EPISODE_STEPS,
    )
    for name, env_id in zip(_core.builtin_tasks(), TASK_IDS):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, kwargs={"task": name}, **common)
    if GENERIC_ID not in gymnasium.registry:
        gymnasium.register(id=GENERIC_ID, **common)


def make_env(
    task: Optional[str] = None, *, task_file: Optional[PathLike] = None, **kwargs: Any
) -> gymnasium.Env:
    """``gymnasium.make`` of a built-in task or of any task file.

    ``make_env("task5")`` is ``gymnasium.make("watchmove/Task5-v0")``; ``make_env(task_file=P)``
    makes ``watchmove/WatchMove-v0`` on that file. Other keyword arguments go to
    ``gymnasium.make`` (``max_episode_steps``, ``render_mode``) or to
    :class:`watchmove.WatchMoveEnv` (``start``, ``goal_reward``, ``render_width``).
    """
    if task is not None and task_file is None:
        return gymnasium.make(GENERIC_ID, task=task, **kwargs)
    return gymnasium.make(GENERIC_ID, task=task, task_file=task_file, **kwargs)


def make_vector_env(
    num_envs: int,
    task: Optional[str] = None,
    *,
    task_file: Optional[PathLike] = None,
    **kwargs: Any,
) -> gymnasium.vector.VectorEnv:
    """``gymnasium.make_vec`` of a task: a :class:`watchmove.WatchMoveVectorEnv` stepping
    ``num_envs`` worlds in Rust. Keyword arguments as for :func:`make_env`, plus ``threads``."""
    return gymnasium.make_vec(
        GENERIC_ID,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        task=task,
        task_file=task_file,
        **kwargs,
    )
