"""The package as a user meets it: registration, docstrings, and the README's example."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys

import gymnasium
from conftest import REPO

import watchmove
from watchmove import _core


def test_the_module_form_of_an_id_imports_the_package():
    code = "import gymnasium; print(gymnasium.make('watchmove:watchmove/Task5-v0').unwrapped)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "WatchMoveEnv" in done.stdout


def test_every_task_and_the_generic_id_are_registered():
    ids = [f"watchmove/Task{k}-v0" for k in range(1, 10)]
    assert list(watchmove.TASK_IDS) == ids
    for env_id in ids + ["watchmove/WatchMove-v0"]:
        spec = gymnasium.spec(env_id)
        assert spec.max_episode_steps == 6
        assert spec.vector_entry_point == "watchmove.vector:WatchMoveVectorEnv"
    gymnasium.register_envs(watchmove)  # the linter-friendly spelling is a no-op


def test_public_names_and_native_methods_have_docstrings():
    for name in watchmove.__all__:
        obj = getattr(watchmove, name)
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj):
            assert obj.__doc__, name
    classes = (watchmove.WatchMoveEnv, watchmove.WatchMoveVectorEnv, _core.Env, _core.VectorEnv)
    for cls in classes + (_core.EnvConfig,):
        for name, member in vars(cls).items():
            if not name.startswith("_") and callable(member):
                assert member.__doc__, f"{cls.__name__}.{name}"
    assert "Observation" in watchmove.WatchMoveEnv.__doc__


def test_the_readme_training_loop_runs():
    readme = (REPO / "README.md").read_text()
    section = readme.split("## From Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    # The same loop, shorter.
    short = code.replace("range(400)", "range(5)")
    assert short != code
    exec(compile(short, "README.md", "exec"), {})


def test_the_readme_gem_snippet_runs(tmp_path):
    readme = (REPO / "README.md").read_text()
    section = readme.split("## From Python", 1)[1].split("\n## ", 1)[0]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[1]
    # The same run, quick: a tiny phase 1 and budget, in a temporary directory.
    quick = code.replace("queries=25", "queries=3").replace(
        'runs_dir="runs"', f"runs_dir={str(tmp_path)!r}, mairl_steps=5000, finetune_steps=40"
    )
    assert quick.count("mairl_steps") == 2
    exec(compile(quick, "README.md", "exec"), {})
    assert (tmp_path / "task1" / "gem" / "seed0" / "summary.json").exists()


def test_the_gem_package_documents_everything_public():
    import gem

    for name in gem.__all__:
        obj = getattr(gem, name)
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj):
            assert obj.__doc__, name
    native = (_core.Learner, _core.Query, _core.Graph, _core.SimulatedOracle, _core.Task)
    for cls in (gem.Learner,) + native + (_core.Scenario, _core.Goal):
        for name, member in vars(cls).items():
            documented = callable(member) or isinstance(member, property)
            if not name.startswith("_") and (documented or inspect.isgetsetdescriptor(member)):
                assert member.__doc__, f"{cls.__name__}.{name}"
    stubs = (REPO / "python/python/watchmove/_core.pyi").read_text()
    for cls in native + (_core.Scenario, _core.Goal):
        assert f"class {cls.__name__}:" in stubs, cls.__name__
    assert (REPO / "python/python/gem/py.typed").exists()


def test_the_learner_example_of_docs_python_runs(tmp_path):
    section = (REPO / "docs/python.md").read_text().split("## The learner", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    quick = re.sub(r"queries=\d+", "queries=2", code).replace(
        'runs_dir="runs"', f"runs_dir={str(tmp_path)!r}, mairl_steps=5000, finetune_steps=40"
    )
    assert quick.count("mairl_steps") == 2
    helpers = {"ask_a_person": lambda frame: bool(frame.mean() > 0), "my_oracle": lambda q: None}
    exec(compile(quick, "docs/python.md", "exec"), helpers)
    assert helpers["summary"]["skipped"] == 2 and helpers["learner"].done
