"""The paper's scenario of ``manipulator_consensus``: the signals and constants of its scenario.

Leader (eq. 54, docs/tasks/manipulator_consensus.md (sections named in quotes are that page's), "State and
dynamics"), disturbance (eq. 55, "State and dynamics"), the capped time-scale ratio (eqs. 2-3, "Departures
from the paper"), the reconstructed performance funnel (eqs. 15-19, "Departures from the paper"), the
switching graphs ("Departures from the paper"), the initial angles ("Departures from the paper") and the
estimation layer's constants ("The paper's controller"). Everything here is a pure function of time or a
constant; the task (:mod:`mrenvs.tasks.manipulator_consensus`) and the experts read them. """

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.trig import cos_sin
from ..network.graphs import LeaderGraph

#: docs/tasks/manipulator_consensus.md, "Departures from the paper" [Chosen]: G_a, the chain 0 -> 1 -> 2 -> 3
#: -> 4.
GRAPH_A = LeaderGraph(np.eye(4, k=-1), np.array([1.0, 0, 0, 0]), name="G_a")
#: docs/tasks/manipulator_consensus.md, "Departures from the paper" [Chosen]: G_b, 0 -> 2, 0 -> 3, 2 -> 1, 1
#: -> 4, 3 -> 4.
GRAPH_B = LeaderGraph(
    np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 1, 0]], dtype=float),
    np.array([0.0, 1, 1, 0]), name="G_b",
)
#: docs/tasks/manipulator_consensus.md, "Departures from the paper" [Chosen]: joint-major reading of x_d1(0).
Q0_JOINT_MAJOR = np.array([[0.13, -0.13], [1.7, -1.7], [0.2, -0.2], [2.0, -2.0]])
#: docs/tasks/manipulator_consensus.md, "Departures from the paper", the other reading (off-paper scenario A).
Q0_FOLLOWER_MAJOR = np.array([[0.13, 1.7], [0.2, 2.0], [-0.13, -1.7], [-0.2, -2.0]])


@dataclasses.dataclass(frozen=True)
class ObserverGains:
    """Gains of the distributed cascaded observer, eq. 11 (docs/tasks/manipulator_consensus.md, "The paper's
    controller") [Chosen]:
    ``(k + r_k r_bar)`` on the position, velocity and acceleration innovations."""

    kx: float = 10.0
    kv: float = 10.0
    ka: float = 10.0
    rx: float = 2.0
    rv: float = 2.0
    ra: float = 2.0


@dataclasses.dataclass(frozen=True)
class DifferentiatorGains:
    """Constants of the leader differentiator, eq. 12 (docs/tasks/manipulator_consensus.md, "The paper's
    controller") [Chosen]."""

    delta1: float = 20.0
    delta2: float = 2.0
    delta3: float = 100.0
    delta4: float = 2.0
    partial: float = 0.5


OBSERVER_GAINS = ObserverGains()
DIFFERENTIATOR = DifferentiatorGains()


def leader_state(t: np.ndarray, trig: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x0, v0, a0`` of eq. 54 at times ``t (E,)``, each ``(E, 2)``; ``trig`` is
    ``(cos, sin)`` of ``t/2`` when the caller has it."""
    c, s = cos_sin(0.5 * np.asarray(t, dtype=float)) if trig is None else trig
    return (_pair(s, 2.0 * c), _pair(0.5 * c, -s), _pair(-0.25 * s, -0.5 * c))


def _pair(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``np.stack([first, second], -1)`` for two arrays of one shape, written into one
    buffer (the same values; ``np.stack`` costs several calls a pair on a single env)."""
    out = np.empty(first.shape + (2,))
    out[..., 0] = first
    out[..., 1] = second
    return out


def disturbance(t: np.ndarray, trig: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``tau_d(t)`` of eq. 55, ``(E, 2)`` (the same for every follower, docs/tasks/manipulator_consensus.md,
    "State and dynamics"); ``trig``
    as in :func:`leader_state`."""
    c, s = cos_sin(0.5 * np.asarray(t, dtype=float)) if trig is None else trig
    return _pair(1.0 + 0.5 * s, 0.5 + 0.5 * c)


def time_scale_ratio(t: np.ndarray, T: Any = 0.5, h: Any = 3.0, r_max: Any = 100.0,
                     hold: Any = False) -> np.ndarray:
    """The capped ratio ``r_bar = mu'/mu`` of eqs. 2-3 (docs/tasks/manipulator_consensus.md, "Departures from
    the paper"), batched over ``t``.

    ``min(h / (T - t), r_max)`` for ``t < T``; afterwards 0 (eq. 3) or ``r_max`` where
    ``hold``. ``h / (T - t)`` is never evaluated at or after ``T``. ``T``, ``h``,
    ``r_max``, ``hold`` broadcast against ``t``.
    """
    t = np.asarray(t, dtype=float)
    T = np.asarray(T, dtype=float)
    r_max = np.asarray(r_max, dtype=float)
    before = t < T
    gap = np.where(before, T - t, 1.0)
    r = np.minimum(np.asarray(h, dtype=float) / gap, r_max)
    return np.where(before, r, np.where(hold, r_max, 0.0))


def funnel_bound(t: np.ndarray, eta0: float, eta_inf: float, upsilon: float, t_f: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``eta(t)`` and ``eta'(t)`` of the reconstructed performance function (eqs. 15-19,
    docs/tasks/manipulator_consensus.md, "Departures from the paper"): a quarter cosine until ``t_f``, a line
    of slope ``-Upsilon D`` until
    ``t_s``, then ``eta_inf``."""
    t = np.asarray(t, dtype=float)
    d = eta0 - eta_inf
    if d == 0:
        return np.full(t.shape, float(eta0)), np.zeros(t.shape)
    slope = upsilon * d
    eta_tf = eta0 - slope * 2.0 * t_f / math.pi
    t_s = t_f + (eta_tf - eta_inf) / slope
    w = math.pi / (2.0 * t_f)
    eta = np.where(t < t_f, eta0 - slope / w * (1.0 - np.cos(w * t)),
                   np.where(t < t_s, eta_tf - slope * (t - t_f), eta_inf))
    deta = np.where(t < t_f, -slope * np.sin(w * t), np.where(t < t_s, -slope, 0.0))
    return eta, deta


def paper_graphs() -> tuple[LeaderGraph, LeaderGraph]:
    """``(G_a, G_b)`` of docs/tasks/manipulator_consensus.md, "Departures from the paper"."""
    return GRAPH_A, GRAPH_B


__all__ = ["DIFFERENTIATOR", "GRAPH_A", "GRAPH_B", "OBSERVER_GAINS", "Q0_FOLLOWER_MAJOR",
           "Q0_JOINT_MAJOR", "DifferentiatorGains", "ObserverGains", "disturbance", "funnel_bound",
           "leader_state", "paper_graphs", "time_scale_ratio"]
