"""Where the faces find a task's expert without importing the expert package.

The simulation core never imports :mod:`baselines`: an expert package makes its
controllers known, and a face that needs one (the ego faces' teammates, the SB3 face's
ego and residual modes) asks for it by task name. Two ways to make an expert known:

* in-process: ``register_expert_factory("target_enclosing", factory)`` (:mod:`baselines`
  registers its experts this way when it is imported);
* installed: an entry point in the group ``mrenvs.experts`` named after the task, e.g. in
  ``pyproject.toml``::

      [project.entry-points."mrenvs.experts"]
      target_enclosing = "baselines:TargetEnclosingExpert"

  loaded the first time the task's expert is asked for (so ``import mrenvs`` imports no
  expert code).

An expert factory is called as ``factory(public, agent_ids=None, num_envs=1, **options)``
(``public``: :class:`mrenvs.faces.parallel.PublicInfo`; ``agent_ids``: the agents it
commands, ``None`` for all) and returns a batched policy with ``reset(env_ids=None)``
and ``act(obs)``: observations ``(num_envs, n, obs_dim)`` to normalised actions
``(num_envs, n, act_dim)``; every expert class of :mod:`baselines` is one.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import metadata
from typing import Any

import numpy as np

#: the entry-point group an installed expert package declares its factories in
ENTRY_POINT_GROUP = "mrenvs.experts"

ExpertFactory = Callable[..., Any]

_FACTORIES: dict[str, ExpertFactory] = {}


class NoExpertError(LookupError):
    """No expert factory is registered or installed for a task."""


def register_expert_factory(task: str, factory: ExpertFactory) -> None:
    """Make ``factory`` the expert of ``task`` in this process (replaces an earlier one)."""
    if not callable(factory):
        raise TypeError(f"the expert factory of {task!r} must be callable, got {factory!r}")
    _FACTORIES[task] = factory


def registered_tasks() -> list[str]:
    """Tasks with an expert factory: registered in-process or declared as entry points."""
    names = set(_FACTORIES) | {ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    return sorted(names)


def expert_factory(task: str) -> ExpertFactory:
    """The expert factory of ``task``: the in-process registry first, then the entry points.

    Raises :class:`NoExpertError` naming the task if neither has one.
    """
    factory = _FACTORIES.get(task)
    if factory is not None:
        return factory
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP, name=task):
        factory = ep.load()  # importing the package may register it (and its siblings) too
        register_expert_factory(task, factory)
        return factory
    raise NoExpertError(
        f"no expert for task {task!r}: register one with "
        f"mrenvs.faces.policies.register_expert_factory({task!r}, factory), declare an "
        f"entry point {task} in the group {ENTRY_POINT_GROUP!r} (installed with the "
        "expert package, e.g. pip install -e .), or pass your own teammates= policy")


def make_expert(public: Any, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                **options: Any) -> Any:
    """The batched expert of ``public.task`` for the agents ``agent_ids`` (see the module docs)."""
    return expert_factory(public.task)(public, agent_ids=agent_ids, num_envs=num_envs, **options)


def make_teammates(teammates: Any, public: Any, agent_ids: np.ndarray, num_envs: int) -> Any:
    """The teammates' batched policy from a face's ``teammates=`` argument.

    ``"expert"``: the task's expert (:func:`expert_factory`); an object with ``act``: that
    policy itself; any other callable: a factory called as
    ``teammates(public, agent_ids=agent_ids, num_envs=num_envs)``.
    """
    if isinstance(teammates, str):
        if teammates != "expert":
            raise ValueError(f"teammates must be 'expert', a policy or a factory, got {teammates!r}")
        return make_expert(public, agent_ids=agent_ids, num_envs=num_envs)
    if hasattr(teammates, "act"):
        return teammates
    if callable(teammates):
        return teammates(public, agent_ids=agent_ids, num_envs=num_envs)
    raise TypeError(f"teammates must be 'expert', a policy with act() or a factory, got {teammates!r}")


__all__ = ["ENTRY_POINT_GROUP", "ExpertFactory", "NoExpertError", "expert_factory", "make_expert",
           "make_teammates", "register_expert_factory", "registered_tasks"]
