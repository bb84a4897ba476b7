"""The task catalogue: every task by name, and the versioned modules that implement it.

The catalogue is derived, not written: every module ``mrenvs/<task>_v<N>.py`` (a name of
lowercase words and a version suffix, next to this file) is one version of ``<task>``, and the
highest ``N`` is the task's current version (what the benchmark, training and
``mrenvs.parallel_env(name)`` use). Adding a task is adding its versioned module (and its task
module under ``mrenvs/tasks/``); nothing here is edited. The versioned modules are imported on
demand (``importlib``), so this module, and the faces that build a task by name
(:mod:`mrenvs.sb3`, the apps), sit above every task without importing any of them at import time.
:mod:`mrenvs` re-exports these names.

Order: the tasks of the first release keep their order (:data:`FIRST_TASKS`: the tables, the
docs and the stress suite list them so); any other task follows, by name.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys
from collections.abc import Iterable
from types import ModuleType

from .core.registry import TaskEntry

#: a versioned module's name: ``<task>_v<N>``
VERSIONED = re.compile(r"^(?P<task>[a-z][a-z0-9]*(?:_[a-z0-9]+)*)_v(?P<version>\d+)$")

#: the tasks of the first release, in the order every table lists them; later tasks follow by name
FIRST_TASKS = ("target_enclosing", "leader_following", "manipulator_consensus", "delayed_sync", "dislodging")


def discover(paths: Iterable[str] | None = None) -> dict[str, tuple[str, ...]]:
    """``{task: versioned modules, oldest first}`` of the ``<task>_v<N>`` modules found on
    ``paths`` (default: the package's folders, ``mrenvs.__path__``), in catalogue order."""
    if paths is None:
        paths = sys.modules[__package__].__path__
    found: dict[str, dict[int, str]] = {}
    for info in pkgutil.iter_modules(list(paths)):
        match = VERSIONED.match(info.name)
        if match and not info.ispkg:
            found.setdefault(match["task"], {})[int(match["version"])] = f"mrenvs.{info.name}"
    order = [t for t in FIRST_TASKS if t in found] + sorted(set(found) - set(FIRST_TASKS))
    return {t: tuple(found[t][v] for v in sorted(found[t])) for t in order}


#: Every version of every task, oldest first: the earlier versions stay importable and
#: their Gymnasium ids registered, so that results recorded on them can be reproduced
#: (a v1 of the first tasks charges a failure the cost of the steps it leaves: the reward
#: of v0 paid for failing).
TASK_VERSIONS: dict[str, tuple[str, ...]] = discover()
#: Every task, by name: the versioned module of its current version (its highest ``N``).
TASK_MODULES: dict[str, str] = {task: modules[-1] for task, modules in TASK_VERSIONS.items()}
TASKS: tuple[str, ...] = tuple(TASK_MODULES)


def refresh() -> tuple[str, ...]:
    """Derive the catalogue again from the package's folders (after one was added to
    ``mrenvs.__path__``: :func:`mrenvs.add_task_folder`); returns :data:`TASKS`. The two dicts
    are updated in place, :data:`TASKS` rebound."""
    global TASKS
    TASK_VERSIONS.clear()
    TASK_VERSIONS.update(discover())
    TASK_MODULES.clear()
    TASK_MODULES.update({task: modules[-1] for task, modules in TASK_VERSIONS.items()})
    TASKS = tuple(TASK_MODULES)
    return TASKS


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


__all__ = ["FIRST_TASKS", "TASKS", "TASK_MODULES", "TASK_VERSIONS", "discover", "refresh", "task_entry",
           "task_module", "version_entries"]
