"""The walk-through task of docs/CONTRIBUTING_TASKS.md: first-order consensus.

Its three files lie as they would in the repository, and in the repository they are all a task
needs (the catalogue, the Gymnasium ids, the benchmark, the stress suite, training and the docs
derive the rest from them):

- ``mrenvs/tasks/consensus.py``: the task (``mrenvs/tasks/<task>.py``);
- ``mrenvs/consensus_v0.py``: its versioned module (``mrenvs/<task>_v0.py``);
- ``docs/tasks/consensus.md``: its page (``docs/tasks/<task>.md``).

Beside them, the optional parts: ``consensus_expert`` (the consensus protocol as an expert,
which the versioned module names; a real task keeps it in ``baselines/<task>.py``) and
``consensus_reproduce`` (its figure, ``baselines/reproduce/<task>.py``).

Importing this package imports the two modules as ``mrenvs.tasks.consensus`` and
``mrenvs.consensus_v0`` (``consensus`` and ``consensus_v0`` here) without making the task one of
``mrenvs.TASKS``; :func:`register` does that, as a task inside the package is from the start.
tests/test_new_task.py copies the three files into a copy of the package and runs the official
checkers, the benchmark, the stress suite and the docs card on it.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

#: the folder laid out like the package (``<task>_v0.py``, ``tasks/<task>.py``)
FOLDER = Path(__file__).resolve().parent / "mrenvs"
#: the three files of the task, by their path in the repository
FILES = {"mrenvs/tasks/consensus.py": FOLDER / "tasks" / "consensus.py",
         "mrenvs/consensus_v0.py": FOLDER / "consensus_v0.py",
         "docs/tasks/consensus.md": Path(__file__).resolve().parent / "docs" / "tasks" / "consensus.md"}


def _import_modules() -> tuple[ModuleType, ModuleType]:
    """The task module and the versioned module, imported from :data:`FOLDER` into ``mrenvs``
    (the package's search path is left as it was)."""
    import mrenvs
    import mrenvs.tasks

    saved = list(mrenvs.__path__), list(mrenvs.tasks.__path__)
    mrenvs.__path__.append(str(FOLDER))
    mrenvs.tasks.__path__.append(str(FOLDER / "tasks"))
    try:
        task = importlib.import_module("mrenvs.tasks.consensus")
        return task, importlib.import_module("mrenvs.consensus_v0")
    finally:
        mrenvs.__path__[:], mrenvs.tasks.__path__[:] = saved


consensus, consensus_v0 = _import_modules()


def register() -> tuple[str, ...]:
    """Make consensus one of ``mrenvs.TASKS`` in this process (:func:`mrenvs.add_task_folder`):
    ``mrenvs.parallel_env("consensus")``, ``gymnasium.make("mrenvs/Consensus-v0")``, the
    benchmark and the stress suite then run it. Returns the tasks."""
    import mrenvs

    return mrenvs.add_task_folder(FOLDER)


__all__ = ["FILES", "FOLDER", "consensus", "consensus_v0", "register"]
