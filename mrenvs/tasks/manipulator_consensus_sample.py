"""The per-period records of manipulator consensus (:mod:`.manipulator_consensus`): what is
held over a control period (:class:`PeriodInput`, :class:`EstimationGains`), the errors at a
sample instant (:class:`Sample`) and what the statistics and the reward take of them
(:class:`SampleReductions`). Both the NumPy reference and the compiled kernels
(:mod:`.manipulator_consensus_kernels`) fill them."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..network.graphs import DisagreementOperator
from .manipulator_consensus_paper import DIFFERENTIATOR, OBSERVER_GAINS


@dataclasses.dataclass(slots=True)
class PeriodInput:
    """What is held over one control period (sampled at its start ``t_k``)."""

    torque: np.ndarray  # Q(u) (eq. 6), (E, N, 2)
    effort: np.ndarray  # |Q(u)|^2, (E, N)
    laplacian: DisagreementOperator  # the graph (A, b) in force at t_k
    graph: np.ndarray  # its index in the network's sequence, (E,)
    r: np.ndarray  # r_bar(t_k) of the env (eqs. 2-3), (E,)
    gains: EstimationGains  # the estimation layer's gains at r_bar(t_k)


@dataclasses.dataclass(slots=True)
class EstimationGains:
    """The gains of the estimation layer at a held ``r_bar`` (fixed over a period, so formed
    once for its RK4 stages)."""

    z_x: np.ndarray  # delta1 + delta2 r_bar (eq. 12), (E, 1)
    z_v: np.ndarray  # delta3 + delta4 r_bar (eq. 12), (E, 1)
    x_hat: np.ndarray  # kx + rx r_bar (eq. 11), (E, 1, 1)
    v_hat: np.ndarray  # kv + rv r_bar
    a_hat: np.ndarray  # ka + ra r_bar

    @classmethod
    def at(cls, r_bar: np.ndarray) -> EstimationGains:
        g, dc = OBSERVER_GAINS, DIFFERENTIATOR
        r = r_bar[:, None]
        r3 = r[..., None]
        return cls(z_x=dc.delta1 + dc.delta2 * r, z_v=dc.delta3 + dc.delta4 * r, x_hat=g.kx + g.rx * r3,
                   v_hat=g.kv + g.rv * r3, a_hat=g.ka + g.ra * r3)


@dataclasses.dataclass(slots=True)
class Sample:
    """The errors at one sample instant (a control period's end, or a reset), per env."""

    t: np.ndarray  # (E,)
    graph: np.ndarray  # index of the graph in force, (E,)
    A: np.ndarray  # (E, N, N)
    b: np.ndarray  # (E, N)
    x0: np.ndarray  # leader, eq. 54, (E, 2) each
    v0: np.ndarray
    a0: np.ndarray
    e: np.ndarray  # q - x0, (E, N, 2)
    ev: np.ndarray  # q' - v0
    ex: np.ndarray  # neighbourhood error, eq. 13
    margin: np.ndarray  # 1 - |e_x| / eta, eta the active bound
    outside: np.ndarray  # e_x outside the funnel (NaN counts as outside)
    eta_l: np.ndarray  # funnel bounds and rates, eqs. 15-19, (E,) each
    eta_u: np.ndarray
    deta_l: np.ndarray
    deta_u: np.ndarray
    x_hat: np.ndarray  # each follower's leader estimate, eqs. 11-12, (E, N, 2) each
    v_hat: np.ndarray
    a_hat: np.ndarray


@dataclasses.dataclass(slots=True)
class SampleReductions:
    """What the statistics and the reward take of a :class:`Sample` (per env ``(E,)``, per
    follower ``(E, N)`` or per channel ``(E, N, 2)``): :meth:`ManipulatorConsensus._reductions`
    in NumPy, or the compiled sample kernel (:mod:`.manipulator_consensus_kernels`), which
    also gives the per-follower sums of the reward (None: the reward forms them)."""

    funnel_violations: np.ndarray  # some e_x outside the funnel, (E,)
    min_funnel_margin: np.ndarray  # (E,)
    observer_acc_error_sq: np.ndarray  # mean over followers and joints of (a_hat - a0)^2, (E,)
    blow_up: np.ndarray  # non-finite state or |q'| beyond the blow-up speed, (E,)
    e_sq: np.ndarray  # (q - x0)^2, (E, N, 2)
    ev_sq: np.ndarray  # (q' - v0)^2
    ex_sq: np.ndarray  # e_x^2
    abs_e: np.ndarray  # |q - x0|
    outside_any: np.ndarray | None = None  # per follower, (E, N)
    ex_sq_sum: np.ndarray | None = None  # sum over joints of e_x^2, (E, N)
    ev_sq_sum: np.ndarray | None = None  # sum over joints of e_v^2, (E, N)
    metrics: dict[str, np.ndarray] | None = None  # the sample's per-step metrics, (E, N) each


__all__ = ["EstimationGains", "PeriodInput", "Sample", "SampleReductions"]
