"""Watch&Move from Python: the GEM benchmark's 2D physics world as a Gymnasium environment.

A few rigid objects on a floor are pushed, one per step, into spatial arrangements. The world
is simulated in Rust (the ``gem`` workspace's ``watchmove`` crate); this package is a thin
layer over it.

Importing the package registers the built-in tasks with Gymnasium::

    import gymnasium
    import watchmove

    env = gymnasium.make("watchmove/Task5-v0")           # or watchmove.make_env("task5")
    env = watchmove.make_env(task_file="my_task.toml")   # any task file
    envs = gymnasium.make_vec("watchmove/Task7-v0", num_envs=16)   # stepped on Rust threads

Observations are ``(N, 13)`` float32 (x, y, angle, colour one-hot in :data:`COLOURS` order,
shape one-hot in :data:`SHAPES` order, per object),
actions ``Discrete(11 N)`` (``object * 11 + move``). The environment has no goal: reward 0,
no termination; the task's owner may opt in with ``goal_reward=True``.

:func:`load_task` loads a task as a learner must see it: ``task.scenario`` (objects, room,
layouts, demonstration) and ``task.goal``, an opaque handle that judges states but never shows
its relations, for the experimenter alone. The GEM learner is the ``gem`` package beside this
one. See docs/python.md.
"""

from ._core import (
    ACTIONS_PER_OBJECT,
    COLOURS,
    MOVES,
    OBS_PER_OBJECT,
    SHAPES,
    Goal,
    Scenario,
    Task,
    TaskError,
    builtin_tasks,
    load_task,
)
from ._registration import TASK_IDS, make_env, make_vector_env, register_envs, task_id
from .env import WatchMoveEnv
from .vector import WatchMoveVectorEnv

register_envs()

__all__ = [
    "ACTIONS_PER_OBJECT",
    "COLOURS",
    "MOVES",
    "OBS_PER_OBJECT",
    "SHAPES",
    "TASK_IDS",
    "Goal",
    "Scenario",
    "Task",
    "TaskError",
    "WatchMoveEnv",
    "WatchMoveVectorEnv",
    "builtin_tasks",
    "load_task",
    "make_env",
    "make_vector_env",
    "register_envs",
    "task_id",
]
