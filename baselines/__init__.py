"""Expert controllers: each paper's analytic controller as a policy.

``make_expert(env, **options)`` returns the expert of the env's task for a
PettingZoo parallel env or any Gymnasium face; it reads only observations and the
task's public parameters (``env.public``).

The simulation package never imports this one: importing it registers every expert with
:func:`mrenvs.faces.policies.register_expert_factory`, and the entry points of the group
``mrenvs.experts`` (``pyproject.toml``) name the same classes, so the ego faces find their
teammates' expert either way.

A task need not be listed here: its versioned module may name its expert in its registry
entry (``TaskEntry(expert="package.module:Class")``), which the expert registry
(:func:`mrenvs.faces.policies.expert_factory`) imports when the expert is first asked for. A
task with neither has no expert: the reference policies ``zero`` and ``random`` still run on it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mrenvs.faces.parallel import PublicInfo
from mrenvs.faces.policies import NoExpertError, expert_factory, register_expert_factory

from ._adapter import ExpertPolicy
from .delayed_sync import DelayedSyncExpert
from .dislodging import DislodgingExpert
from .leader_following import LeaderFollowingExpert
from .manipulator_consensus import ManipulatorConsensusExpert
from .target_enclosing import TargetEnclosingExpert

#: task name -> batched expert class ``(public, agent_ids, num_envs, **options)``
EXPERTS: dict[str, Callable[..., Any]] = {
    "target_enclosing": TargetEnclosingExpert,
    "leader_following": LeaderFollowingExpert,
    "manipulator_consensus": ManipulatorConsensusExpert,
    "delayed_sync": DelayedSyncExpert,
    "dislodging": DislodgingExpert,
}
for _task, _expert in EXPERTS.items():
    register_expert_factory(_task, _expert)


def make_expert_core(public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                     **options: Any) -> Any:
    """The batched array expert of ``public.task`` for the agents ``agent_ids``."""
    cls = EXPERTS.get(public.task)
    if cls is None:
        try:
            cls = expert_factory(public.task)  # an expert the task's registry entry names
        except NoExpertError:
            raise ValueError(f"no expert for task {public.task!r} (experts: {sorted(EXPERTS)}, and the "
                             "tasks whose TaskEntry names one); the reference policies zero and random "
                             "run on every task") from None
    return cls(public, agent_ids=agent_ids, num_envs=num_envs, **options)


def make_expert(env: Any, **options: Any) -> ExpertPolicy:
    """The task's expert for ``env`` (parallel, team, ego or vector face)."""

    def factory(public: PublicInfo, ids: np.ndarray | None, num_envs: int) -> Any:
        return make_expert_core(public, ids, num_envs, **options)

    return ExpertPolicy(env, factory)


__all__ = ["EXPERTS", "ExpertPolicy", "make_expert", "make_expert_core"]
