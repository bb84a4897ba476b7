"""``delayed_sync_v1``: ``delayed_sync_v0`` with a reward that does not pay for failing.

The simulation, observations, metrics and summaries are those of :mod:`mrenvs.delayed_sync_v0`
(module docs: :mod:`mrenvs.tasks.delayed_sync`); only the reward differs
(``reward_version=1``, docs/tasks/delayed_sync.md, "Reward"). v0's reward is a sum of costs
and a failure (a joint faster than ``max_joint_speed``, a singular arm) ends the episode at
no cost, so failing early scored better than surviving: constant full torque fails within a
few hundred steps at a fraction of the cost zero torque collects over the horizon. v1 caps
the cost of one env step at its bound ``W`` (:meth:`DelayedSync.step_cost_bound`, from the
configuration) and charges the failing step ``k`` of a horizon of ``H`` steps
``(H - k + 1) W`` (:mod:`mrenvs.core.failure_cost`): an episode that fails at step 1 scores
at most ``-H W``, below any policy that survives the horizon, for every configuration.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from mrenvs.delayed_sync_v0 import ENTRY as ENTRY_V0
from mrenvs.delayed_sync_v0 import DelayedSyncParallelEnv as _ParallelEnvV0
from mrenvs.faces.parallel import make_aec
from mrenvs.tasks.delayed_sync import DelayedSync, DelayedSyncConfig


@dataclasses.dataclass(frozen=True)
class DelayedSyncV1Config(DelayedSyncConfig):
    """v0's configuration; the reward version defaults to 1 (module docs)."""

    reward_version: int = 1


class DelayedSyncV1(DelayedSync):
    __doc__ = DelayedSync.__doc__
    version = 1
    Config = DelayedSyncV1Config


Task = DelayedSyncV1

#: v0's entry (test and benchmark configurations, metrics) on the v1 task and its ids
ENTRY = dataclasses.replace(
    ENTRY_V0, task=DelayedSyncV1,
    gym_ids={gym_id.replace("-v0", "-v1"): face for gym_id, face in ENTRY_V0.gym_ids.items()})


class DelayedSyncV1ParallelEnv(_ParallelEnvV0):
    __doc__ = DelayedSync.__doc__
    task_cls = DelayedSyncV1
    metadata = {**_ParallelEnvV0.metadata, "name": "delayed_sync_v1"}


def parallel_env(**kwargs: Any) -> DelayedSyncV1ParallelEnv:
    """The parallel delayed_sync_v1 environment (see module docs)."""
    return DelayedSyncV1ParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC delayed_sync_v1 environment (see module docs)."""
    return make_aec(DelayedSyncV1ParallelEnv(**kwargs))


def raw_env(**kwargs: Any):
    """The unwrapped AEC delayed_sync_v1 environment (see module docs)."""
    return make_aec(DelayedSyncV1ParallelEnv(**kwargs), ordered=False)


__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
