"""The task catalogue: every task by name, and the versioned module that implements it.

The versioned modules are imported on demand (``importlib``), so this module, and the
faces that build a task by name (:mod:`mrenvs.sb3`, the apps), sit above every task
without importing any of them at import time. :mod:`mrenvs` re-exports these names.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .core.registry import TaskEntry

#: Every task, by name: the versioned module of its current version (what the benchmark,
#: training and ``mrenvs.parallel_env(name)`` use).
TASK_MODULES: dict[str, str] = {
    "target_enclosing": "mrenvs.target_enclosing_v0",
    "leader_following": "mrenvs.leader_following_v0",
    "manipulator_consensus": "mrenvs.manipulator_consensus_v1",
    "delayed_sync": "mrenvs.delayed_sync_v1",
    "dislodging": "mrenvs.dislodging_v1",
}
TASKS: tuple[str, ...] = tuple(TASK_MODULES)

#: Every version of every task, oldest first: the earlier versions stay importable and
#: their Gymnasium ids registered, so that results recorded on them can be reproduced.
TASK_VERSIONS: dict[str, tuple[str, ...]] = {
    "target_enclosing": ("mrenvs.target_enclosing_v0",),
    "leader_following": ("mrenvs.leader_following_v0",),
    # v1: a failure is charged the cost of the steps it leaves (the reward of v0 paid for failing)
    "manipulator_consensus": ("mrenvs.manipulator_consensus_v0", "mrenvs.manipulator_consensus_v1"),
    "delayed_sync": ("mrenvs.delayed_sync_v0", "mrenvs.delayed_sync_v1"),
    "dislodging": ("mrenvs.dislodging_v0", "mrenvs.dislodging_v1"),
}


def task_module(name: str) -> ModuleType:
    """The versioned module of a task (``parallel_env``, ``env``, ``raw_env``, ``Task``, ``ENTRY``)."""
    if name not in TASK_MODULES:
        raise ValueError(f"unknown task {name!r}; tasks are {list(TASKS)}")
    return importlib.import_module(TASK_MODULES[name])


def task_entry(name: str) -> TaskEntry:
    """The registry entry of a task: Gymnasium ids, test and benchmark settings."""
    return task_module(name).ENTRY


def version_entries() -> list[TaskEntry]:
    """The registry entries of every version of every task (:data:`TASK_VERSIONS`)."""
    return [importlib.import_module(m).ENTRY for name in TASKS for m in TASK_VERSIONS[name]]


__all__ = ["TASKS", "TASK_MODULES", "TASK_VERSIONS", "task_entry", "task_module", "version_entries"]
