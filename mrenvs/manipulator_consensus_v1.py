"""``manipulator_consensus_v1``: ``manipulator_consensus_v0`` with a reward that does not pay
for failing.

The simulation, observations, metrics and summaries are those of
:mod:`mrenvs.manipulator_consensus_v0` (module docs: :mod:`mrenvs.tasks.manipulator_consensus`);
only the reward differs (``reward_version=1``, docs/tasks/manipulator_consensus.md, "Reward").
v0's reward is a sum of costs and a blow-up (``|q'| > 1e4`` rad/s, a non-finite state) ends
the episode at no cost, so a policy that blows the arms up early escapes the costs of the
rest of the horizon. v1 caps the cost of one env step at its bound ``W``
(:meth:`ManipulatorConsensus.step_cost_bound`, from the configuration) and charges the
blow-up step ``k`` of a horizon of ``H`` steps ``(H - k + 1) W``
(:mod:`mrenvs.core.failure_cost`): an episode that fails at step 1 scores at most ``-H W``,
below any policy that survives the horizon, for every configuration.
"""

from __future__ import annotations

import dataclasses

from mrenvs.faces.entry import task_entry_points
from mrenvs.manipulator_consensus_v0 import ENTRY as ENTRY_V0
from mrenvs.tasks.manipulator_consensus import ManipulatorConsensus
from mrenvs.tasks.manipulator_consensus_config import ManipulatorConsensusConfig


@dataclasses.dataclass(frozen=True)
class ManipulatorConsensusV1Config(ManipulatorConsensusConfig):
    """v0's configuration; the reward version defaults to 1 (module docs)."""

    reward_version: int = 1


class ManipulatorConsensusV1(ManipulatorConsensus):
    __doc__ = ManipulatorConsensus.__doc__
    version = 1
    Config = ManipulatorConsensusV1Config


parallel_env, env, raw_env = task_entry_points(ManipulatorConsensusV1)
Task = ManipulatorConsensusV1

#: v0's entry (test and benchmark configurations, metrics) on the v1 task and its ids
ENTRY = dataclasses.replace(
    ENTRY_V0, task=ManipulatorConsensusV1,
    gym_ids={gym_id.replace("-v0", "-v1"): face for gym_id, face in ENTRY_V0.gym_ids.items()})

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
