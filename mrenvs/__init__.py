"""mrenvs: multi-robot control tasks from control-theory papers.

Each task is a PettingZoo parallel environment (``mrenvs.<task>_v0.parallel_env``)
with an AEC view (``env``), Gymnasium faces registered under ``mrenvs/...`` and the
paper's controller as an expert in :mod:`baselines`.

>>> import mrenvs
>>> env = mrenvs.parallel_env("target_enclosing", n_agents=6)
"""

from __future__ import annotations

import importlib
from typing import Any

from .core.config import ConfigError
from .core.registry import TaskEntry
from .core.validation import ActionError

__version__ = "0.1.0"

#: Every task, by name: the versioned module that implements it.
TASK_MODULES: dict[str, str] = {
    "target_enclosing": "mrenvs.target_enclosing_v0",
    "leader_following": "mrenvs.leader_following_v0",
    "manipulator_consensus": "mrenvs.manipulator_consensus_v0",
    "delayed_sync": "mrenvs.delayed_sync_v0",
    "dislodging": "mrenvs.dislodging_v0",
}
TASKS: tuple[str, ...] = tuple(TASK_MODULES)


def task_module(name: str):
    """The versioned module of a task (``parallel_env``, ``env``, ``raw_env``, ``Task``)."""
    if name not in TASK_MODULES:
        raise ValueError(f"unknown task {name!r}; tasks are {list(TASKS)}")
    return importlib.import_module(TASK_MODULES[name])


def task_entry(name: str) -> TaskEntry:
    """The registry entry of a task: Gymnasium ids, test and benchmark settings."""
    return task_module(name).ENTRY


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
    See :class:`mrenvs.core.sb3_vec.BatchedVecEnv`.
    """
    from .core.sb3_vec import BatchedVecEnv

    return BatchedVecEnv(name, num_envs, mode=mode, **kwargs)


def _register_gymnasium() -> None:
    import gymnasium

    from .core import gym_env

    for name in TASKS:
        task_cls = task_module(name).Task
        for gym_id, face in task_entry(name).gym_ids.items():
            if gym_id in gymnasium.registry:
                continue
            face, kwargs = (face, {}) if isinstance(face, str) else face  # (face, default kwargs)
            if face == "team":
                gymnasium.register(
                    id=gym_id,
                    entry_point=_bind(gym_env.TeamEnv, task_cls),
                    vector_entry_point=_bind(gym_env.TeamVectorEnv, task_cls),
                    disable_env_checker=False,
                    kwargs=kwargs,
                )
            elif face == "ego":
                gymnasium.register(id=gym_id, entry_point=_bind(gym_env.EgoEnv, task_cls),
                                   vector_entry_point=_bind(gym_env.EgoVectorEnv, task_cls),
                                   kwargs=kwargs)
            else:  # pragma: no cover - a task declared an unknown face
                raise ValueError(f"{gym_id}: unknown face {face!r}")


def _bind(face_cls, task_cls):
    def make(**kwargs: Any):
        return face_cls(task_cls, **kwargs)

    make.__name__ = f"{face_cls.__name__}_{task_cls.name}"
    return make


_register_gymnasium()

__all__ = ["TASKS", "TASK_MODULES", "ActionError", "ConfigError", "TaskEntry", "aec_env",
           "make_vec", "parallel_env", "task_entry", "task_module"]
