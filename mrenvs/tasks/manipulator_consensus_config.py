"""Configuration and public parameters of ``manipulator_consensus`` (keys in the task's docs).

Time is the core's (:class:`mrenvs.core.config.TaskConfig`): ``dt`` is the control period
(1 ms here), ``action_repeat`` the control periods per env step, ``substeps`` the RK4
steps per period; the horizon is ``episode_time / (dt action_repeat)`` env steps unless
``max_cycles`` is given.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..core.config import (
    ConfigError,
    TaskConfig,
    check_choice,
    check_flag,
    check_int,
    check_nonnegative,
    check_number,
    check_positive,
)
from ..core.validation import check_step_size
from ..network.graphs import GraphError, LeaderGraph, SwitchingGraph
from ..robots import PlanarArm
from ..robots.arm import two_link_arm
from .manipulator_consensus_paper import paper_graphs
from .stress_keys import check_plant_scale, plant_factor

#: The plant parameters ``plant_scale`` may scale (eq. 53, Table 1): the link ``mass`` es
#: ``m1, m2``, the link ``inertia`` s ``J1, J2``, the link ``length`` s ``l1, l2``.
PLANT_PARAMETERS = ("mass", "inertia", "length")

#: the longest control period and RK4 step (s) the dynamics stay stable at (the task's page, "Settings")
MAX_DT_STABLE = 0.002
MAX_RK4_STEP = 0.002
STEP_SIZE_REASON = ("the control is held over dt and the sampled loop diverges beyond 2 ms: with "
                    "random commands the rewards reach 150x the default's at 5 ms whatever the "
                    "substeps, 1e6 at 10 ms, 1e35 at 20 ms")
#: the accepted ranges of the torque limit (N m) and the effort weight (the task's page,
#: "Envelope and limits"): five times the default limit, and a weight that keeps the effort
#: term of every reward within the documented bound at every accepted limit
MAX_TORQUE_LIMIT = 1e4
MAX_EFFORT_WEIGHT = 1.0


def plant_arm(config: Any, g: float) -> PlanarArm:
    """The simulated follower arm: :func:`~mrenvs.robots.arm.two_link_arm` with Table 1's
    values scaled by ``config.plant_scale`` (the expert's model, ``public.params.arm``, keeps
    them)."""
    m, j, length = (plant_factor(config, k) for k in PLANT_PARAMETERS)
    return two_link_arm(m1=0.96 * m, m2=1.15 * m, l1=1.0 * length, l2=0.95 * length, J1=0.21 * j,
                        J2=0.4 * j, g=g)


@dataclasses.dataclass(frozen=True)
class ManipulatorConsensusConfig(TaskConfig):
    observer: str = "prescribed_time"
    quantizer: bool = True
    quantizer_delta: float = 0.8
    quantizer_eps: float = 0.1
    disturbance: bool = True
    gravity: bool = True
    graphs: Any = None
    switching_period: float = 10.0
    scenario: str = "random"
    torque_limit: float = 2000.0
    prescribed_time: float = 0.5
    h: float = 3.0
    r_max: float = 100.0
    post_T: str = "paper"
    eta_l0: float = 3.0
    eta_u0: float = 3.0
    eta_linf: float = 1.5
    eta_uinf: float = 1.5
    upsilon: float = 0.8
    t_f: float = 1.5
    velocity_weight: float = 0.1
    effort_weight: float = 1e-4
    funnel_penalty: float = 100.0
    # 0: the reward of manipulator_consensus_v0 (a blow-up ends the episode at no cost); 1:
    # capped at the per-step bound and charged the failure cost
    # (:meth:`ManipulatorConsensus.step_cost_bound`)
    reward_version: int = 0
    dt: float = 1e-3
    substeps: int = 1
    episode_time: float | None = 30.0
    # beyond the paper (mrenvs.stress): plant mismatch, graph sequences without the paper's
    # connectivity (sensor noise and lost neighbour messages: the simulator's channels, keys of
    # every task)
    plant_scale: Any = None
    require_spanning_tree: bool = True

    def validate(self) -> None:
        super().validate()
        check_choice(self, "observer", ("prescribed_time", "exact"))
        check_step_size(self, MAX_DT_STABLE, MAX_RK4_STEP, STEP_SIZE_REASON)
        check_choice(self, "scenario", ("paper", "follower_major", "random"))
        check_choice(self, "post_T", ("paper", "hold"))
        check_flag(self, "quantizer", "disturbance", "gravity", "require_spanning_tree")
        check_plant_scale(self, PLANT_PARAMETERS)
        check_positive(self, "torque_limit", high=MAX_TORQUE_LIMIT)
        check_positive(self, "switching_period", "prescribed_time",
                       "h", "r_max", "eta_l0", "eta_u0", "eta_linf", "eta_uinf", "upsilon", "t_f")
        # the quantizer's ladder of levels from eps up to 10 torque_limit (eq. 6): a Delta near 0
        # or 1, or an eps far below the limit, would tabulate overflowing or millions of levels
        check_number(self, "quantizer_delta", 0.01, 0.99)
        check_number(self, "quantizer_eps", 1e-6, self.torque_limit,
                     what="a finite number (N m, at most torque_limit)")
        for lo, hi in (("eta_linf", "eta_l0"), ("eta_uinf", "eta_u0")):
            if getattr(self, lo) > getattr(self, hi):
                raise ConfigError(f"{lo} must be <= {hi} (the funnel shrinks), got "
                                  f"{getattr(self, lo)!r} > {getattr(self, hi)!r}")
        if self.upsilon > math.pi / (2.0 * self.t_f):
            raise ConfigError(f"upsilon must be <= pi / (2 t_f) = {math.pi / (2 * self.t_f):.4g} "
                              f", got {self.upsilon!r}")
        check_nonnegative(self, "velocity_weight", "funnel_penalty")
        check_nonnegative(self, "effort_weight", high=MAX_EFFORT_WEIGHT)
        check_int(self, "reward_version", 0, 1)
        network = self.network()
        if self.scenario != "random" and network.n != 4:
            raise ConfigError(f"scenario {self.scenario!r} has initial angles for 4 followers; "
                              f"the graphs have {network.n} (use scenario='random')")

    def network(self) -> SwitchingGraph:
        """The validated switching graph of this config (docs/tasks/manipulator_consensus.md, "Departures from
        the paper")."""
        graphs = paper_graphs() if self.graphs is None else self.graphs
        try:
            if isinstance(graphs, (str, bytes)) or not hasattr(graphs, "__iter__"):
                raise GraphError(f"expected a sequence of graphs, got {type(graphs).__name__}")
            if isinstance(graphs, (LeaderGraph, dict)):
                graphs = [graphs]
            return SwitchingGraph(list(graphs), self.switching_period, self.require_spanning_tree)
        except GraphError as exc:
            raise ConfigError(f"graphs: {exc}") from exc


@dataclasses.dataclass(frozen=True)
class ManipulatorConsensusParams:
    """Public parameters: what the paper's controller may know (docs/tasks/manipulator_consensus.md, "The
    paper's controller" and "The paper's case").

    ``arm`` is the follower model (the PTH expert uses only ``M(q)``, the PD +
    computed-torque baseline also ``C`` and ``G``); the prescribed-time and funnel
    constants are the env's (an expert may override its own). The observation's named
    columns are ``public.obs_layout``, the control period ``public.dt`` and one env step
    ``public.step_dt`` (:class:`mrenvs.faces.parallel.PublicInfo`).
    """

    n_agents: int
    arm: PlanarArm
    torque_limit: float
    prescribed_time: float
    h: float
    r_max: float
    post_T: str
    eta_l0: float
    eta_u0: float
    eta_linf: float
    eta_uinf: float
    upsilon: float
    t_f: float
    observer: str

    @classmethod
    def of(cls, config: ManipulatorConsensusConfig, n_agents: int, arm: PlanarArm
           ) -> ManipulatorConsensusParams:
        """The public parameters of ``config``."""
        names = ("torque_limit", "prescribed_time", "h", "r_max", "eta_l0", "eta_u0", "eta_linf",
                 "eta_uinf", "upsilon", "t_f")
        return cls(n_agents=n_agents, arm=arm, post_T=config.post_T, observer=config.observer,
                   **{name: float(getattr(config, name)) for name in names})


__all__ = ["ManipulatorConsensusConfig", "ManipulatorConsensusParams"]
