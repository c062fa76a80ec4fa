"""GEM from Python: learn what a person wants from one demonstration and a few yes/no answers.

The learner half of the ``gem`` workspace (the environment half is :mod:`watchmove`), over the
run driver of ``gem run``: the same methods (the default ``gem`` keeps a belief over GEM's
graph hypotheses and trains nothing; ``gem-paper`` and the other network methods start from
phase 1's M-AIRL reward, cached), the same run directory, logs and checkpoints, with Python
answering the queries::

    import gem, watchmove

    task = watchmove.load_task("task9")      # task.scenario (public) and task.goal (opaque)
    learner = gem.Learner(task, queries=5)   # the default method (or resume=True)
    while not learner.done:
        query = learner.next_query()         # query.state: (N, 3) x, y, angle; query.picture()
        learner.answer(my_verdict(query))    # True accept, False reject, None skip
    summary = learner.finish()               # summary.json as a dict
    learner.graph, learner.goal_state(0), learner.reward(states)

    summary = gem.run(task, oracle=my_oracle, queries=30)   # the whole loop, oracle(query) -> bool

:class:`SimulatedOracle` is ``gem run``'s simulated oracle as such a callable (built from the
task's goal: the experimenter's side). A learner never sees the goal's relations. See
docs/python.md.
"""

from watchmove import Goal, Scenario, Task, load_task
from watchmove._core import METHODS, Graph, Query, SimulatedOracle

from .learner import Learner, Oracle, TaskLike, run

__all__ = [
    "METHODS",
    "Goal",
    "Graph",
    "Learner",
    "Oracle",
    "Query",
    "Scenario",
    "SimulatedOracle",
    "Task",
    "TaskLike",
    "load_task",
    "run",
]
