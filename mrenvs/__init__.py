"""mrenvs: multi-robot control tasks from control-theory papers.

Each task is a PettingZoo parallel environment (``mrenvs.<task>_v0.parallel_env``)
with an AEC view (``env``), Gymnasium faces registered under ``mrenvs/...`` and the
paper's controller as an expert in :mod:`baselines`. The simulation never imports
:mod:`baselines` (the ego faces find the expert through :mod:`mrenvs.faces.policies`);
the apps :mod:`mrenvs.apps.grade`, :mod:`mrenvs.apps.play` and :mod:`baselines.reproduce` sit on top
of both (the import contracts are in ``pyproject.toml``).

>>> import mrenvs
>>> env = mrenvs.parallel_env("target_enclosing", n_agents=6)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import catalog
from .catalog import TASK_MODULES, TASK_VERSIONS, TASKS, task_entry, task_module, version_entries
from .core.config import ConfigError
from .core.registry import TaskEntry
from .core.validation import ActionError


def _package_version() -> str:
    """The installed distribution's version: ``pyproject.toml`` is its single source."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mrenvs")
    except PackageNotFoundError:  # a source tree that was never installed (not even with -e)
        return "0+unknown"


__version__ = _package_version()


def parallel_env(name: str, **kwargs: Any):
    """Build the PettingZoo parallel env of any task."""
    return task_module(name).parallel_env(**kwargs)


def aec_env(name: str, **kwargs: Any):
    """Build the PettingZoo AEC env of any task."""
    return task_module(name).env(**kwargs)


def make_vec(name: str, num_envs: int, mode: str = "shared", **kwargs: Any):
    """A stable-baselines3 ``VecEnv`` over ``num_envs`` batched copies of a task.

    ``mode="shared"``: every (env, agent) pair is one row (parameter sharing);
    ``"team"``/``"ego"``: one row per env. Needs stable-baselines3 (the ``rl`` extra).
    See :class:`mrenvs.sb3.BatchedVecEnv`.
    """
    from .sb3 import BatchedVecEnv

    return BatchedVecEnv(name, num_envs, mode=mode, **kwargs)


def _register_gymnasium() -> None:
    """Register every version's Gymnasium ids, and the experts the entries name."""
    import gymnasium

    from .core.registry import parse_face
    from .faces import gym_env
    from .faces.policies import declare_expert
    from .faces.residual import FACE_CLASSES

    for entry in version_entries():  # every version's ids, the earlier ones too
        if entry.expert is not None:  # named, not imported (mrenvs.faces.policies)
            declare_expert(entry.name, entry.expert)
        task_cls = entry.task
        for gym_id, face in entry.gym_ids.items():
            if gym_id in gymnasium.registry:
                continue
            face, kwargs, learner = parse_face(face)  # (face, default kwargs, ego's learner)
            single, vector = FACE_CLASSES[face]
            # no limit registered: the single faces come inside a TimeLimit at their configured
            # horizon, so the EnvSpec's limit follows max_cycles / episode_time (mrenvs.faces.gym_env)
            gymnasium.register(
                id=gym_id,
                entry_point=gym_env.FaceFactory(single, task_cls),
                vector_entry_point=gym_env.FaceFactory(vector, task_cls),
                max_episode_steps=None,
                disable_env_checker=False,
                kwargs=dict(kwargs) if learner is None else {**kwargs, "learner": learner},
            )


_register_gymnasium()


def add_task_folder(folder: str | Path) -> tuple[str, ...]:
    """Make the tasks of a folder laid out like this package tasks of this process.

    ``folder`` holds versioned modules ``<task>_v<N>.py`` and, in ``folder/tasks/``, their task
    modules, exactly the files a task has in the package (``mrenvs/<task>_v<N>.py``,
    ``mrenvs/tasks/<task>.py``), importable then as ``mrenvs.<task>_v<N>`` and
    ``mrenvs.tasks.<task>``. The catalogue is derived again (:data:`TASKS` and the rest, in
    this module and in :mod:`mrenvs.catalog`) and the new Gymnasium ids are registered. A task
    inside the package needs none of this: it is found when ``mrenvs`` is imported. Returns the
    tasks; raises ``FileNotFoundError`` for a folder that is not there.
    """
    global TASKS
    from . import tasks as task_package

    folder = Path(folder).resolve()
    if not folder.is_dir():
        raise FileNotFoundError(f"add_task_folder: no folder {folder}")
    for package, path in ((__path__, folder), (task_package.__path__, folder / "tasks")):
        if path.is_dir() and str(path) not in package:
            package.append(str(path))
    TASKS = catalog.refresh()
    _register_gymnasium()
    return TASKS

__all__ = ["TASKS", "TASK_MODULES", "TASK_VERSIONS", "ActionError", "ConfigError", "TaskEntry",
           "add_task_folder", "aec_env", "make_vec", "parallel_env", "task_entry", "task_module"]
