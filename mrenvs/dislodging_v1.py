"""``dislodging_v1``: ``dislodging_v0`` with a reward that does not pay for failing.

The simulation, observations, metrics and summaries are those of :mod:`mrenvs.dislodging_v0`
(module docs: :mod:`mrenvs.tasks.dislodging`); only the reward differs (``reward_version=1``,
docs/tasks/dislodging.md, "Reward"). v0 charges a failure (``z`` leaving the PPF funnel, the
enemy leaving the forward half-plane) ``failure_penalty`` once, about 40 steps of the
tracking cost, so a pursuer that fails within a few steps scored better than the zero
action failing later or than surviving the horizon. v1 caps the pursuer's cost of one env
step at its bound ``W`` (:meth:`Dislodging.step_cost_bound`, from the configuration) and
charges the failing step ``k`` of a horizon of ``H`` steps ``(H - k + 1) W`` besides
``failure_penalty`` (:mod:`mrenvs.core.failure_cost`): an episode that fails at step 1
scores at most ``-H W - failure_penalty``, below any policy that survives the horizon, for
every configuration. The enemy's reward stays the pursuer's negative.
"""

from __future__ import annotations

import dataclasses

from mrenvs.dislodging_v0 import ENTRY as ENTRY_V0
from mrenvs.faces.entry import task_entry_points
from mrenvs.tasks.dislodging import Dislodging
from mrenvs.tasks.dislodging_scenario import DislodgingConfig


@dataclasses.dataclass(frozen=True)
class DislodgingV1Config(DislodgingConfig):
    """v0's configuration; the reward version defaults to 1 (module docs)."""

    reward_version: int = 1


class DislodgingV1(Dislodging):
    __doc__ = Dislodging.__doc__
    version = 1
    Config = DislodgingV1Config


parallel_env, env, raw_env = task_entry_points(DislodgingV1)
Task = DislodgingV1

#: v0's entry (test and benchmark configurations, metrics) on the v1 task and its ids
ENTRY = dataclasses.replace(
    ENTRY_V0, task=DislodgingV1,
    gym_ids={gym_id.replace("-v0", "-v1"): face for gym_id, face in ENTRY_V0.gym_ids.items()})

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
