"""Prescribed-time H-infinity consensus of four two-link arms over a switching directed graph,
with hysteresis-quantized torques.

Paper: "Observer-Based Adaptive Prescribed-Time H-infinity Coordinated Control for Multiple
Robot Manipulators With Prescribed Performance and Input Quantization"
(``shared/papers/001_11b9286e657e4bd8.txt``); cleaned-up equations in
``shared/papers/manipulator_consensus.md`` (the "spec", section numbers ``§``).

Four follower arms ``arm_1 ... arm_4`` (the agents; the paper's followers 1..4) must track
a leader arm ``x0(t)`` within the prescribed time ``T = 0.5 s`` and stay inside a
performance funnel, while the directed graph switches every 10 s, a disturbance acts on
every joint and every torque channel passes a hysteresis quantizer.

Follower plant (eqs. 1, 53, Table 1; :func:`mrenvs.robots.two_link_arm`, C21 with
``q1'``, spec §2)::

    M(q_i) q_i'' + C(q_i, q_i') q_i' + G(q_i) = Q(u_i) + tau_d(t)

Leader (eq. 54, spec §3): ``x0 = [sin(t/2), 2 cos(t/2)]``, ``v0 = x0'``, ``a0 = x0''``
(a reference generator, not an agent). Disturbance (eq. 55, spec §4), the same on every
follower: ``tau_d = [1 + 0.5 sin(t/2), 0.5 + 0.5 cos(t/2)]`` N m.

The environment owns the network (spec §6, §8, §12):

* **graphs** - ``a_ij > 0``: follower ``i`` receives follower ``j``; ``b_i > 0``: follower
  ``i`` receives the leader. Default: ``G_a`` (chain ``0->1->2->3->4``) on
  ``[0, 10)`` s mod 20 and ``G_b`` (``0->2, 0->3, 2->1, 1->4, 3->4``) on ``[10, 20)``
  (the paper's Fig. 4 is missing; spec §6 [Chosen]). ``graphs`` replaces the sequence;
  every graph must contain a directed spanning tree rooted at the leader
  (:mod:`mrenvs.network.graphs`), otherwise the config is rejected. The graph in force
  at the start of a control period is held over it.
* **estimation layer** (``observer="prescribed_time"``) - the paper's leader
  differentiator (eq. 12, one shared copy fed by the leader angle, linear exponents,
  spec §8.1) and distributed cascaded observer (eq. 11, spec §8.2): each follower's
  estimate ``(x_hat_i, v_hat_i, a_hat_i)`` is driven only by its in-neighbours'
  estimates under the current graph and, if pinned, by ``x0``, ``v0`` and ``z_a``. Its
  gains use the capped time-scale ratio ``r_bar`` (below) of the env's ``h``, ``r_max``,
  ``post_T``. ``observer="exact"`` gives every follower the true ``(x0, v0, a0)``.
* **quantizer** - the hysteresis quantizer of eq. 6 (spec §12; ``Delta = 0.8``,
  ``eps = 0.1 N m``, unbounded ladder) on every torque channel, held over the control
  period (``quantizer=False``: ``Q(u) = u``).

Time-scale ratio (eqs. 2-3, spec §7)::

    r_bar(t) = min(h / (T - t), r_max)   t < T,     0 (post_T="paper") or r_max ("hold")   t >= T

evaluated at the start of each control period. The printed ``h = 0.3`` is reconstructed
as ``h = 3`` (the text requires ``h > 2``; with 0.3 the errors at ``T`` are
2-3 orders of magnitude above Tables 2 and 4, spec §7).

Funnel (eqs. 15-19, reconstructed three-piece C^1 form, spec §10.1), per bound
``(eta_0, eta_inf)`` with ``D = eta_0 - eta_inf``::

    eta = eta_0 - Upsilon D (2 t_f/pi)(1 - cos(pi t/(2 t_f)))   t < t_f
    eta = eta(t_f) - Upsilon D (t - t_f)                         t_f <= t < t_s
    eta = eta_inf                                                t >= t_s

constraining the neighbourhood error (eqs. 13-14, spec §9)
``e_x,i = sum_j a_ij (q_i - q_j) + b_i (q_i - x0)`` to ``-eta_l < e_x < eta_u``.

Initial state (spec §5, joint-major reading of the printed vector): ``q_1 = [0.13, -0.13]``,
``q_2 = [1.7, -1.7]``, ``q_3 = [0.2, -0.2]``, ``q_4 = [2, -2]`` rad, ``q' = 0``.

Observation of ``arm_i`` (float32, ``9 + 5 N + 14`` values, 43 for ``N = 4``; slices in
``params.obs_layout``):

==============  =====================  ===================================================
slice (N = 4)   name                   meaning
==============  =====================  ===================================================
0:2, 2:4        ``q``, ``dq``          own joint angles (rad) and velocities (rad/s)
4:8             ``a_row``              graph row ``a_i.`` in force now (``a_ii = 0``)
8               ``b``                  pinning ``b_i`` (1: receives the leader)
9:25            ``neighbours``         ``(q_j, q_j')`` for ``j = 1..N`` in slot ``j``;
                                       zeros unless ``a_ij > 0``
25:29           ``leader``             ``(x0, v0)`` if ``b_i > 0``, else zeros
29:35           ``estimate``           own leader estimate ``(x_hat_i, v_hat_i, a_hat_i)``
35, 36          ``t``, ``r_bar``       time (s) and the env's ``r_bar(t)`` (1/s)
37:41           ``funnel``             ``eta_l, eta_u, eta_l', eta_u'`` at ``t``
41:43           ``torque``             ``Q(u_i)`` applied over the last period (N m)
==============  =====================  ===================================================

Bounds (saturated): angles 1e3 rad, velocities 1e4 rad/s, estimates 1e4, ``t`` 1e6 s.

Action of ``arm_i``: the joint torques ``u_i`` before quantization, normalised to
``[-1, 1]`` and mapped onto ``[-torque_limit, torque_limit]`` (default 2e3 N m, above the
expert's 1.5e3 N m peak at ``t = 0``, spec §19); out-of-range actions are clipped, and
periods with a command at the bound are counted (``clipped_fraction``).

Control period ``dt = 1 ms``. With ``action_repeat = k`` an env step holds the action over
``k`` control periods; the network layer (graph, quantizer, ``r_bar``) and the metrics
still run every period. The inner periods are integrated by the task itself in
:meth:`ManipulatorConsensus.apply_action` (each: quantize, hold, ``substeps`` RK4 steps of
:meth:`ManipulatorConsensus.dynamics` for plant + estimation layer); the core's RK4 call
over the env step is a no-op (``derivative`` returns ``{}``).

Reward of ``arm_i`` per env step (spec §19), summed over its control periods::

    -( sum_k e_x,ik^2 + velocity_weight sum_k e_v,ik^2 + effort_weight |Q(u_i)|^2
       + funnel_penalty [e_x,i outside the funnel] ) * dt

Cost (Safety-Gymnasium style): fraction of the step's control periods in which
``e_x,i`` is outside the funnel.

Per-step metrics (``infos[agent]["metrics"]``): ``tracking_error`` (max over joints of
``|q_i - x0|``, rad), ``velocity_error`` (``|q_i' - v0|``), ``consensus_error``
(``|e_x,i|``), ``funnel_margin`` (min over joints of ``1 - |e_x|/eta``), ``torque``
(``|Q(u_i)|``, N m), ``observer_error`` (``|x_hat_i - x0|``).

Episode summary (``infos[agent]["episode"]``, spec §17): ``error_at_T``, ``error_at_1s``,
``error_at_5s`` (max over followers and joints of ``|q - x0|``; ``None`` if the episode
is shorter) with per-channel signed lists (``tracking_error_at_T`` ... ``[follower][joint]``),
the same for velocities and ``e_x``; ``rms_error_after_T`` (RMS of ``q - x0`` over
``[T, t_end]``, max over channels) and ``rms_error_after_1s``, ``max_error_after_1s``,
``rms_velocity_error_after_1s``, ``consensus_rms_after_1s``; ``funnel_violations``
(control periods with some ``e_x`` outside the funnel, samples from ``t = 0``),
``funnel_violation_fraction``, ``min_funnel_margin``; ``control_effort`` and
``control_effort_after_1s`` (``int |Q(u_i)|^2 dt`` per follower), ``peak_torque``,
``peak_torque_after_1s``, ``peak_command`` (``|u|`` before quantization),
``clipped_fraction``; ``quantizer_switch_rate`` (changes of ``Q`` per channel per second
over ``[1, t_end]``, mean over channels) and ``dead_zone_fraction``;
``observer_error_at_T``, ``observer_acc_rms``; ``graph_switches``; ``blow_up``.

Termination: a blow-up (non-finite state or ``|q'| > 1e4`` rad/s, spec §17.8).
Truncation: ``episode_time`` (30 s) or ``max_cycles`` env steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

======================  =================  ===================================================
key                     default            meaning
======================  =================  ===================================================
``observer``            "prescribed_time"  estimation layer: eqs. 11-12, or "exact" leader state
``quantizer``           True               hysteresis quantizer on every torque channel
``quantizer_delta``     0.8                ``Delta`` of eq. 6 (``0 < Delta < 1``)
``quantizer_eps``       0.1                dead zone / smallest level ``eps`` (N m)
``disturbance``         True               ``tau_d`` of eq. 55
``gravity``             True               ``G(q)`` in the plant (False: a diagnostic, spec §7)
``graphs``              None               sequence of graphs ``(A, b)`` or ``{"A":, "b":}``
                                           (``N x N``, ``N``); None: ``(G_a, G_b)`` of spec §6
``switching_period``    10.0               seconds each graph is held
``scenario``            "paper"            "paper": spec §5 (joint-major); "follower_major":
                                           the other reading (use ``eta_l0 = eta_u0 = 4.5``);
                                           "random": ``x0(0) + U(-0.6, 0.6)`` rad, seeded
``torque_limit``        2000.0             action bound (N m)
``prescribed_time``     0.5                ``T`` (s), with ``t0 = 0``
``h``                   3.0                exponent of ``mu`` (printed 0.3, spec §7)
``r_max``               100.0              cap of ``r_bar`` (1/s)
``post_T``              "paper"            ``r_bar`` after ``T``: "paper" (0) or "hold" (r_max)
``eta_l0, eta_u0``      3.0, 3.0           funnel at ``t = 0`` (lower, upper)
``eta_linf, eta_uinf``  1.5, 1.5           funnel limits
``upsilon, t_f``        0.8, 1.5           funnel shape (``0 < upsilon <= pi/(2 t_f)``)
``velocity_weight``     0.1                reward weight of ``e_v^2``
``effort_weight``       1e-4               reward weight of ``|Q(u)|^2``
``funnel_penalty``      100.0              reward penalty rate outside the funnel
``action_repeat``       1                  control periods per env step
``dt``                  0.001              control period (s)
``substeps``            1                  RK4 steps per control period
``episode_time``        30.0               seconds
``max_cycles``          None               episode length in env steps (with
                                           ``action_repeat > 1`` and no ``max_cycles`` it is
                                           derived as ``episode_time / (dt action_repeat)``)
======================  =================  ===================================================

Observer constants (spec §8, §14 [Chosen]): ``kx = kv = ka = 10``, ``rx = rv = ra = 2``;
``delta1..4 = 20, 2, 100, 2``, ``partial = 0.5``; states start at ``x_hat = v_hat = a_hat = 0``,
``z = (x0(0), v0(0), a0(0))``.

Measured with the PTH expert at the defaults (expert forward Euler at 1 ms, plant and
estimation layer RK4 at 1 ms: the spec's "env-style" case of §16, reference in brackets):
``max |q - x0|`` at ``T`` 4.7e-3 rad (4.7e-3), at 1 s 0.98 (0.98), at 5 s 0.18 (0.17);
RMS over ``[1, 30]`` 0.386 (0.38); peak torque 1.47e3 N m (1.5e3); min funnel margin 0.29
at ``t = 0`` and no violation; 22 quantizer switches per channel per second (23);
``max |e|`` on ``[10, 11)`` 0.19 (0.19). Hold mode: 1.4e-3 at 1 s, 9.9e-4 at 5 s, RMS
9.1e-4 (9.1e-4), 260 switches/s (258). PD + computed torque: 0.52 at ``T`` (0.52),
RMS 0.036 (0.037). Printed ``h = 0.3``: 2.6 rad at ``T`` with funnel violations.

Notes and choices beyond the spec:

* The errors at ``T`` double along the chain on joint 2 and for the per-follower maximum
  (ratios 2.3, 2.3, 2.6); on joint 1 follower 4 is smaller than follower 3, as in the
  spec's own reference (§16: -7.1e-4, -4.3e-4), unlike Table 2.
* ``post_T`` of the env governs only the estimation layer's gains (the expert has its own
  ``post_T``); the hold-mode reference numbers are reproduced with the env in "paper" mode.
* ``graph_switches`` counts changes of the graph between consecutive control periods.
* The funnel is checked at every sample instant from ``t = 0`` on, with the graph in force
  at that instant (``e_x`` jumps at a switch, the expert's filter states do not).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.config import ConfigError, TaskConfig, check_choice, check_int, check_positive
from ..core.integrator import State, integrate
from ..core.linalg import reduce_short_axis
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import finite_or_replaced
from ..network.graphs import DisagreementOperator, GraphError, LeaderGraph, SwitchingGraph
from ..network.quantizers import HysteresisQuantizer
from ..robots import PlanarArm, two_link_arm

#: spec §6 [Chosen]: G_a, the chain 0 -> 1 -> 2 -> 3 -> 4.
GRAPH_A = LeaderGraph(np.eye(4, k=-1), np.array([1.0, 0, 0, 0]), name="G_a")
#: spec §6 [Chosen]: G_b, 0 -> 2, 0 -> 3, 2 -> 1, 1 -> 4, 3 -> 4.
GRAPH_B = LeaderGraph(
    np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 1, 0]], dtype=float),
    np.array([0.0, 1, 1, 0]), name="G_b",
)
#: spec §5 [Chosen]: joint-major reading of x_d1(0).
Q0_JOINT_MAJOR = np.array([[0.13, -0.13], [1.7, -1.7], [0.2, -0.2], [2.0, -2.0]])
#: spec §5, the other reading (off-paper scenario A).
Q0_FOLLOWER_MAJOR = np.array([[0.13, 1.7], [0.2, 2.0], [-0.13, -1.7], [-0.2, -2.0]])
#: observer gains (spec §8.2) and differentiator constants (spec §8.1) [Chosen].
OBSERVER_GAINS = {"kx": 10.0, "kv": 10.0, "ka": 10.0, "rx": 2.0, "rv": 2.0, "ra": 2.0}
DIFFERENTIATOR = {"delta1": 20.0, "delta2": 2.0, "delta3": 100.0, "delta4": 2.0, "partial": 0.5}
#: saturation bounds of observations and states
ANGLE_BOUND, VELOCITY_BOUND, ESTIMATE_BOUND, TIME_BOUND = 1e3, 1e4, 1e4, 1e6
#: a blow-up ends the episode (spec §17.8)
BLOW_UP_VELOCITY = 1e4
#: the arms are drawn side by side, this far apart (m)
DRAW_SPACING = 4.5


# ---- leader, disturbance, time scale, funnel ---------------------------------
def leader_state(t: np.ndarray, trig: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x0, v0, a0`` of eq. 54 at times ``t (E,)``, each ``(E, 2)``; ``trig`` is
    ``(cos, sin)`` of ``t/2`` when the caller has it."""
    c, s = cos_sin(0.5 * np.asarray(t, dtype=float)) if trig is None else trig
    return (np.stack([s, 2.0 * c], -1), np.stack([0.5 * c, -s], -1),
            np.stack([-0.25 * s, -0.5 * c], -1))


def disturbance(t: np.ndarray, trig: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``tau_d(t)`` of eq. 55, ``(E, 2)`` (the same for every follower, spec §4); ``trig``
    as in :func:`leader_state`."""
    c, s = cos_sin(0.5 * np.asarray(t, dtype=float)) if trig is None else trig
    return np.stack([1.0 + 0.5 * s, 0.5 + 0.5 * c], -1)


def time_scale_ratio(t: np.ndarray, T: Any = 0.5, h: Any = 3.0, r_max: Any = 100.0,
                     hold: Any = False) -> np.ndarray:
    """The capped ratio ``r_bar = mu'/mu`` of eqs. 2-3 (spec §7), batched over ``t``.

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
    """``eta(t)`` and ``eta'(t)`` of the reconstructed performance function (spec §10.1)."""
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


def observation_layout(n: int) -> dict[str, slice]:
    """Slices of the per-agent observation for ``n`` followers (see the module table)."""
    sizes = [("q", 2), ("dq", 2), ("a_row", n), ("b", 1), ("neighbours", 4 * n), ("leader", 4),
             ("estimate", 6), ("t", 1), ("r_bar", 1), ("funnel", 4), ("torque", 2)]
    out, k = {}, 0
    for name, size in sizes:
        out[name] = slice(k, k + size)
        k += size
    return out


def paper_graphs() -> tuple[LeaderGraph, LeaderGraph]:
    """``(G_a, G_b)`` of spec §6."""
    return GRAPH_A, GRAPH_B


# ---- configuration -------------------------------------------------------------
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
    scenario: str = "paper"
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
    action_repeat: int = 1
    dt: float = 1e-3
    substeps: int = 1
    episode_time: float | None = 30.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.action_repeat > 1 and self.max_cycles is None:
            # the core counts the horizon in config.dt; one env step is action_repeat periods
            episode = self.episode_time or ManipulatorConsensus.default_episode_time
            object.__setattr__(self, "max_cycles",
                               max(1, int(round(episode / (self.dt * self.action_repeat)))))

    def validate(self) -> None:
        super().validate()
        check_choice(self, "observer", ("prescribed_time", "exact"))
        check_choice(self, "scenario", ("paper", "follower_major", "random"))
        check_choice(self, "post_T", ("paper", "hold"))
        for name in ("quantizer", "disturbance", "gravity"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_int(self, "action_repeat", 1)
        check_positive(self, "quantizer_eps", "switching_period", "torque_limit", "prescribed_time",
                       "h", "r_max", "eta_l0", "eta_u0", "eta_linf", "eta_uinf", "upsilon", "t_f")
        if not 0.0 < self.quantizer_delta < 1.0:
            raise ConfigError(f"quantizer_delta must lie in (0, 1), got {self.quantizer_delta!r}")
        for lo, hi in (("eta_linf", "eta_l0"), ("eta_uinf", "eta_u0")):
            if getattr(self, lo) > getattr(self, hi):
                raise ConfigError(f"{lo} must be <= {hi} (the funnel shrinks), got "
                                  f"{getattr(self, lo)!r} > {getattr(self, hi)!r}")
        if self.upsilon > math.pi / (2.0 * self.t_f):
            raise ConfigError(f"upsilon must be <= pi / (2 t_f) = {math.pi / (2 * self.t_f):.4g} "
                              f"(spec §10.1), got {self.upsilon!r}")
        for name in ("velocity_weight", "effort_weight", "funnel_penalty"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
        network = self.network()
        if self.scenario != "random" and network.n != 4:
            raise ConfigError(f"scenario {self.scenario!r} has initial angles for 4 followers; "
                              f"the graphs have {network.n} (use scenario='random')")

    def network(self) -> SwitchingGraph:
        """The validated switching graph of this config."""
        graphs = paper_graphs() if self.graphs is None else self.graphs
        try:
            if isinstance(graphs, (str, bytes)) or not hasattr(graphs, "__iter__"):
                raise GraphError(f"expected a sequence of graphs, got {type(graphs).__name__}")
            if isinstance(graphs, (LeaderGraph, dict)):
                graphs = [graphs]
            return SwitchingGraph(list(graphs), self.switching_period)
        except GraphError as exc:
            raise ConfigError(f"graphs: {exc}") from exc


@dataclasses.dataclass(frozen=True)
class ManipulatorConsensusParams:
    """Public parameters: what the paper's controller may know (spec §11, §14).

    ``arm`` is the follower model (the PTH expert uses only ``M(q)``, the PD +
    computed-torque baseline also ``C`` and ``G``); ``obs_layout`` the observation slices;
    ``control_dt`` the control period and ``action_repeat`` the periods per env step; the
    prescribed-time and funnel constants are the env's (an expert may override its own).
    """

    n_agents: int
    arm: PlanarArm
    obs_layout: dict[str, slice]
    control_dt: float
    action_repeat: int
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


# ---- the task --------------------------------------------------------------
class ManipulatorConsensus(Task):
    __doc__ = __doc__
    name = "manipulator_consensus"
    version = 0
    Config = ManipulatorConsensusConfig
    default_episode_time = 30.0
    render_fps = 20

    def __init__(self, config: ManipulatorConsensusConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        self.network = config.network()
        n = self.network.n
        e = num_envs
        self.arm = two_link_arm(g=9.81 if config.gravity else 0.0)
        self.agents = [f"arm_{k + 1}" for k in range(n)]
        self.control_dt = float(config.dt)
        self.repeat = int(config.action_repeat)
        self.dt = self.control_dt * self.repeat
        self.layout = observation_layout(n)
        self.params = ManipulatorConsensusParams(
            n_agents=n, arm=self.arm, obs_layout=self.layout, control_dt=self.control_dt,
            action_repeat=self.repeat, torque_limit=float(config.torque_limit),
            prescribed_time=float(config.prescribed_time), h=float(config.h),
            r_max=float(config.r_max), post_T=config.post_T, eta_l0=float(config.eta_l0),
            eta_u0=float(config.eta_u0), eta_linf=float(config.eta_linf),
            eta_uinf=float(config.eta_uinf), upsilon=float(config.upsilon), t_f=float(config.t_f),
            observer=config.observer,
        )
        lim = float(config.torque_limit)
        self.act_high = np.array([lim, lim])
        self.act_low = -self.act_high
        self._obs_bounds(n)
        self.exact = config.observer == "exact"
        self.x = {"q": np.zeros((e, n, 2)), "dq": np.zeros((e, n, 2))}
        if not self.exact:
            for key in ("x_hat", "v_hat", "a_hat"):
                self.x[key] = np.zeros((e, n, 2))
            for key in ("z_x", "z_v", "z_a"):
                self.x[key] = np.zeros((e, 2))
        self.quant = (HysteresisQuantizer((e, n, 2), config.quantizer_delta, config.quantizer_eps,
                                          max_abs=10.0 * lim) if config.quantizer else None)
        self.steps_done = np.zeros(e, dtype=np.int64)  # control periods since reset
        self.u = np.zeros((e, n, 2))  # applied (quantized) torque of the last period
        self.command = np.zeros((e, n, 2))  # the command before quantization
        self._hold: dict[str, np.ndarray] = {}
        self._reward = np.zeros((e, n))
        self._cost = np.zeros((e, n))
        self._sample: dict[str, np.ndarray] = {}
        # the observation is assembled slot by slot in one float32 buffer (BatchedSim copies
        # it out; the cast rounds as astype would)
        self._obs = np.zeros((e, n, self.layout["torque"].stop), dtype=np.float32)
        self._obs_views = {name: self._obs[..., sl] for name, sl in self.layout.items()}
        # per graph, which neighbour slot values (q_j, q_j') and leader values a follower gets
        net = self.network
        self._neighbour_masks = np.repeat((net.A > 0).astype(float), 4, axis=-1)  # (K, N, 4N)
        self._leader_masks = np.repeat((net.b > 0).astype(float)[..., None], 4, axis=-1)
        self._snap_steps = {name: int(round(t / self.control_dt)) for name, t in
                            (("T", config.prescribed_time), ("1s", 1.0), ("5s", 5.0))}
        self._init_accumulators()

    def _obs_bounds(self, n: int) -> None:
        cfg = self.config
        lim = float(cfg.torque_limit)
        eta_max = max(cfg.eta_l0, cfg.eta_u0)
        deta_max = cfg.upsilon * max(cfg.eta_l0 - cfg.eta_linf, cfg.eta_u0 - cfg.eta_uinf) + 1.0
        own = [ANGLE_BOUND] * 2 + [VELOCITY_BOUND] * 2
        high = np.concatenate([
            own, np.full(n, np.max(self.network.A) + 1.0), [np.max(self.network.b) + 1.0],
            np.tile(own, n), own, [ESTIMATE_BOUND] * 6, [TIME_BOUND, cfg.r_max],
            [eta_max, eta_max, 0.0, 0.0], [2 * lim + 1.0] * 2,
        ])
        low = -high
        lay = self.layout
        low[lay["a_row"]] = 0.0
        low[lay["b"]] = 0.0
        low[lay["t"]] = 0.0
        low[lay["r_bar"]] = 0.0
        low[lay["funnel"]] = [0.0, 0.0, -deta_max, -deta_max]
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        state_high = np.concatenate([np.full(2 * n, ANGLE_BOUND), np.full(2 * n, VELOCITY_BOUND),
                                     [ANGLE_BOUND] * 2, [VELOCITY_BOUND] * 2, [TIME_BOUND]])
        self.state_high = state_high.astype(np.float32)
        self.state_low = -self.state_high

    def _init_accumulators(self) -> None:
        e, n = self.num_envs, self.n_agents
        z = np.zeros
        self.acc: dict[str, np.ndarray] = {
            "n_after_T": z(e), "sum_e2_after_T": z((e, n, 2)),
            "n_after_1": z(e), "sum_e2_after_1": z((e, n, 2)), "sum_ev2_after_1": z((e, n, 2)),
            "sum_ex2_after_1": z((e, n, 2)), "max_e_after_1": z((e, n, 2)),
            "samples": z(e), "violations": z(e), "min_margin": np.full(e, np.inf),
            "effort": z((e, n)), "effort_after_1": z((e, n)), "peak_torque": z(e),
            "peak_torque_after_1": z(e), "peak_command": z(e), "clipped": z(e),
            "periods": z(e), "periods_after_1": z(e), "switches_after_1": z((e, n, 2)),
            "dead_zone_after_1": z((e, n, 2)), "sum_acc_err2": z(e), "graph_switches": z(e),
            "blow_up": np.zeros(e, dtype=bool),
        }
        self.snaps: dict[str, dict[str, np.ndarray]] = {
            name: {k: np.full((e, n, 2), np.nan) for k in ("e", "ev", "ex", "obs")}
            for name in self._snap_steps
        }

    # ---- reset ---------------------------------------------------------------
    def initial_angles(self, rng: np.random.Generator) -> np.ndarray:
        """``q(0)`` ``(N, 2)`` of the configured scenario (spec §5)."""
        scenario = self.config.scenario
        if scenario == "paper":
            return Q0_JOINT_MAJOR.copy()
        if scenario == "follower_major":
            return Q0_FOLLOWER_MAJOR.copy()
        x0 = leader_state(np.zeros(1))[0][0]
        return x0 + rng.uniform(-0.6, 0.6, size=(self.n_agents, 2))

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        self.x["q"][env_ids] = np.stack([self.initial_angles(rng) for rng in rngs])
        self.x["dq"][env_ids] = 0.0
        if not self.exact:
            x0, v0, a0 = leader_state(np.zeros(len(env_ids)))
            for key in ("x_hat", "v_hat", "a_hat"):
                self.x[key][env_ids] = 0.0
            self.x["z_x"][env_ids], self.x["z_v"][env_ids], self.x["z_a"][env_ids] = x0, v0, a0
        if self.quant is not None:
            self.quant.reset(env_ids)
        self.steps_done[env_ids] = 0
        self.u[env_ids] = 0.0
        self.command[env_ids] = 0.0
        self._reward[env_ids] = 0.0
        self._cost[env_ids] = 0.0
        for name, value in self.acc.items():
            value[env_ids] = np.inf if name == "min_margin" else 0
        for snap in self.snaps.values():
            for value in snap.values():
                value[env_ids] = np.nan
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[env_ids] = True
        self._measure(mask)

    # ---- dynamics --------------------------------------------------------------
    def derivative(self, t: np.ndarray, x: State) -> State:
        """The core's RK4 hook: a no-op (``{}``), because :meth:`apply_action` already
        integrated the env step period by period (see :meth:`dynamics`)."""
        return {}

    def dynamics(self, t: np.ndarray, x: State) -> State:
        """Right-hand side of plant (eq. 1) and estimation layer (eqs. 11-12) over one control
        period, with ``Q(u)``, the graph ``(A, b)`` and ``r_bar`` held (``self._hold``)."""
        hold = self.hold
        q, dq = x["q"], x["dq"]
        tau = hold["torque"]
        trig = cos_sin(0.5 * t)  # eqs. 54-55 share them
        if self.config.disturbance:
            tau = tau + disturbance(t, trig)[:, None, :]
        out = {"q": dq, "dq": self.arm.forward_dynamics(q, dq, tau)}
        if self.exact:
            return out
        laplacian, r = hold["laplacian"], hold["r"][:, None]
        x0, v0, _ = leader_state(t, trig)
        g, dc = OBSERVER_GAINS, DIFFERENTIATOR
        e1 = x["z_x"] - x0  # eq. 12, one shared copy fed by the leader angle
        out["z_x"] = x["z_v"] - (dc["delta1"] + dc["delta2"] * r) * e1
        out["z_v"] = x["z_a"] - (dc["delta3"] + dc["delta4"] * r) * e1
        out["z_a"] = -dc["partial"] * np.sign(e1)
        r3 = r[..., None]
        # eq. 11: innovation sum_j a_ij (y_j - y_i) + b_i (y0 - y_i) = -disagreement
        out["x_hat"] = x["v_hat"] - (g["kx"] + g["rx"] * r3) * laplacian(x["x_hat"], x0)
        out["v_hat"] = x["a_hat"] - (g["kv"] + g["rv"] * r3) * laplacian(x["v_hat"], v0)
        out["a_hat"] = -(g["ka"] + g["ra"] * r3) * laplacian(x["a_hat"], x["z_a"])
        return out

    @property
    def hold(self) -> dict[str, np.ndarray]:
        return self._hold

    def env_ratio(self, t: np.ndarray) -> np.ndarray:
        """The env's ``r_bar(t)`` (estimation layer and observation)."""
        cfg = self.config
        return time_scale_ratio(t, cfg.prescribed_time, cfg.h, cfg.r_max, cfg.post_T == "hold")

    def apply_action(self, action: np.ndarray) -> None:
        """Run the env step's ``action_repeat`` control periods: per period the graph and
        ``r_bar`` at its start, ``Q(u)`` (eq. 6), ``substeps`` RK4 steps of
        :meth:`dynamics`, then the metrics at its end."""
        self._reward[:] = 0.0
        self._cost[:] = 0.0
        with np.errstate(all="ignore"):
            for _ in range(self.repeat):
                self._control_period(action)

    def _control_period(self, command: np.ndarray) -> None:
        dt = self.control_dt
        acc = self.acc
        t = self.steps_done * dt
        torque = self.quant(command) if self.quant is not None else command
        after1 = t >= 1.0 - 1e-9
        changed = torque != self.u
        acc["switches_after_1"] += changed & after1[:, None, None]
        self.u = torque
        self.command = command
        self._hold = {"torque": torque, "laplacian": self.network.disagreement_at(t),
                      "r": self.env_ratio(t)}
        self.x = integrate(self.dynamics, t, self.x, dt, self.config.substeps)
        self.steps_done += 1
        # effort over the period just held
        sq = reduce_short_axis(np.add, torque**2, -1)
        acc["effort"] += sq * dt
        acc["effort_after_1"] += sq * dt * after1[:, None]
        peak = reduce_short_axis(np.maximum, np.abs(torque), (1, 2))
        acc["peak_torque"] = np.maximum(acc["peak_torque"], peak)
        acc["peak_torque_after_1"] = np.maximum(acc["peak_torque_after_1"], np.where(after1, peak, 0))
        acc["peak_command"] = np.maximum(acc["peak_command"],
                                         reduce_short_axis(np.maximum, np.abs(command), (1, 2)))
        at_bound = np.abs(command) >= self.act_high * (1 - 1e-12)
        acc["clipped"] += reduce_short_axis(np.logical_or, at_bound, (1, 2))
        acc["periods"] += 1
        prev = self.network.index_at(t - dt)  # a switch between the last period and this one
        acc["graph_switches"] += (self.network.index_at(t) != prev) & (t > 0)
        acc["periods_after_1"] += after1
        if self.quant is not None:
            acc["dead_zone_after_1"] += (torque == 0) & after1[:, None, None]
        self._measure(None)
        cfg = self.config
        s = self._sample
        outside = reduce_short_axis(np.logical_or, s["outside"], -1)
        self._reward -= (reduce_short_axis(np.add, s["ex"] ** 2, -1)
                         + cfg.velocity_weight * reduce_short_axis(np.add, s["ev"] ** 2, -1)
                         + cfg.effort_weight * sq + cfg.funnel_penalty * outside) * dt
        self._cost += outside / self.repeat

    def _measure(self, mask: np.ndarray | None) -> None:
        """Errors at the current sample instant; update the accumulators (rows ``mask``,
        all when None)."""
        t = self.steps_done * self.control_dt
        cfg = self.config
        q, dq = self.x["q"], self.x["dq"]
        x0, v0, a0 = leader_state(t)
        graph = self.network.index_at(t)
        a, b = self.network.A[graph], self.network.b[graph]
        e = q - x0[:, None]
        ev = dq - v0[:, None]
        laplacian = DisagreementOperator.indexed(self.network, graph)
        ex = laplacian(q, x0)
        evx = laplacian(dq, v0)
        eta_l, deta_l = funnel_bound(t, cfg.eta_l0, cfg.eta_linf, cfg.upsilon, cfg.t_f)
        eta_u, deta_u = funnel_bound(t, cfg.eta_u0, cfg.eta_uinf, cfg.upsilon, cfg.t_f)
        eta = np.where(ex > 0, eta_u[:, None, None], eta_l[:, None, None])
        margin = 1.0 - np.abs(ex) / eta
        outside = ~(margin > 0)  # NaN counts as outside
        est = self.estimates(t)
        finite = (reduce_short_axis(np.logical_and, np.isfinite(q), (1, 2))
                  & reduce_short_axis(np.logical_and, np.isfinite(dq), (1, 2)))
        too_fast = np.abs(dq) > BLOW_UP_VELOCITY  # NaN compares False; ~finite catches it
        blown = ~finite | reduce_short_axis(np.logical_or, too_fast, (1, 2))
        self._sample = {"t": t, "graph": graph, "A": a, "b": b, "x0": x0, "v0": v0, "a0": a0,
                        "e": e, "ev": ev, "ex": ex, "evx": evx, "margin": margin, "outside": outside,
                        "funnel": np.stack([eta_l, eta_u, deta_l, deta_u], -1), "est": est}
        rows = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        acc = self.acc
        after_T = rows & (t >= cfg.prescribed_time - 1e-9)
        after_1 = rows & (t >= 1.0 - 1e-9)
        e2 = e**2
        acc["n_after_T"] += after_T
        acc["sum_e2_after_T"] += e2 * after_T[:, None, None]
        acc["n_after_1"] += after_1
        w1 = after_1[:, None, None]
        acc["sum_e2_after_1"] += e2 * w1
        acc["sum_ev2_after_1"] += ev**2 * w1
        acc["sum_ex2_after_1"] += ex**2 * w1
        acc["max_e_after_1"] = np.where(w1, np.maximum(acc["max_e_after_1"], np.abs(e)),
                                        acc["max_e_after_1"])
        acc["samples"] += rows
        acc["violations"] += rows & reduce_short_axis(np.logical_or, outside, (1, 2))
        least = reduce_short_axis(np.minimum, margin, (1, 2))
        acc["min_margin"] = np.where(rows, np.minimum(acc["min_margin"], least), acc["min_margin"])
        acc_err2 = reduce_short_axis(np.add, (est[2] - a0[:, None]) ** 2, (1, 2)) / np.prod(e.shape[1:])
        acc["sum_acc_err2"] += np.where(rows, acc_err2, 0.0)
        acc["blow_up"] |= rows & blown
        for name, step in self._snap_steps.items():
            hit = (rows & (self.steps_done == step))[:, None, None]
            if hit.any():
                snap = self.snaps[name]
                for key, value in (("e", e), ("ev", ev), ("ex", ex), ("obs", est[0] - x0[:, None])):
                    snap[key] = np.where(hit, value, snap[key])

    def estimates(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each follower's leader estimate ``(x_hat, v_hat, a_hat)``, each ``(E, N, 2)``."""
        if self.exact:
            shape = (self.num_envs, self.n_agents, 2)
            return tuple(np.broadcast_to(v[:, None], shape) for v in leader_state(t))
        return self.x["x_hat"], self.x["v_hat"], self.x["a_hat"]

    # ---- observation, reward, metrics ----------------------------------------
    def observe(self) -> np.ndarray:
        s = self._sample
        v = self._obs_views
        q, dq = self.x["q"], self.x["dq"]
        v["q"][...] = q
        v["dq"][...] = dq
        a, b = s["A"], s["b"]
        v["a_row"][...] = a
        v["b"][..., 0] = b
        # zeros unless a_ij > 0; a product, so a non-finite neighbour state still reaches
        # finite_or_replaced below as a non-finite value (NaN -> 0)
        graph = s["graph"]
        np.multiply(np.concatenate([q, dq], -1).reshape(len(q), 1, -1),
                    self._neighbour_masks[graph], out=v["neighbours"])
        leader = v["leader"]
        leader[..., :2] = s["x0"][:, None]
        leader[..., 2:] = s["v0"][:, None]
        leader *= self._leader_masks[graph]
        estimate = v["estimate"]
        for k, part in enumerate(s["est"]):
            estimate[..., 2 * k:2 * k + 2] = part
        t = s["t"]
        v["t"][...] = t[:, None, None]
        v["r_bar"][...] = self.env_ratio(t)[:, None, None]
        v["funnel"][...] = s["funnel"][:, None]
        v["torque"][...] = self.u
        return finite_or_replaced(self._obs, nan=0.0, posinf=TIME_BOUND, neginf=-TIME_BOUND)

    def reward(self) -> np.ndarray:
        return finite_or_replaced(self._reward.copy(), nan=-1e6, neginf=-1e6)

    def cost(self) -> np.ndarray:
        return self._cost.copy()

    def terminated(self) -> np.ndarray:
        return np.repeat(self.acc["blow_up"][:, None], self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        s = self._sample
        return {
            "tracking_error": reduce_short_axis(np.maximum, np.abs(s["e"]), -1),
            "velocity_error": reduce_short_axis(np.maximum, np.abs(s["ev"]), -1),
            "consensus_error": reduce_short_axis(np.maximum, np.abs(s["ex"]), -1),
            "funnel_margin": reduce_short_axis(np.minimum, s["margin"], -1),
            "torque": np.sqrt(reduce_short_axis(np.add, self.u * self.u, -1)),
            "observer_error": reduce_short_axis(np.maximum, np.abs(s["est"][0] - s["x0"][:, None]), -1),
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        acc = {k: v[env_id] for k, v in self.acc.items()}
        i = env_id

        def scalar_max(a: np.ndarray) -> float | None:
            return None if np.isnan(a).all() else float(np.nanmax(np.abs(a)))

        def table(a: np.ndarray) -> list | None:
            return None if np.isnan(a).all() else a.tolist()

        def rms(total: np.ndarray, count: float) -> np.ndarray:
            return np.sqrt(total / count) if count > 0 else np.full(total.shape, np.nan)

        out: dict[str, Any] = {
            "time": float(self.t[i]),
            "prescribed_time": self.config.prescribed_time,
            "r_max": self.config.r_max,
            "h": self.config.h,
        }
        for name, label in (("T", "T"), ("1s", "1s"), ("5s", "5s")):
            snap = self.snaps[name]
            out[f"error_at_{label}"] = scalar_max(snap["e"][i])
            out[f"velocity_error_at_{label}"] = scalar_max(snap["ev"][i])
            out[f"consensus_error_at_{label}"] = scalar_max(snap["ex"][i])
            out[f"tracking_error_at_{label}"] = table(snap["e"][i])
            out[f"velocity_tracking_error_at_{label}"] = table(snap["ev"][i])
            out[f"neighbourhood_error_at_{label}"] = table(snap["ex"][i])
        out["observer_error_at_T"] = scalar_max(self.snaps["T"]["obs"][i])
        rms_T = rms(acc["sum_e2_after_T"], acc["n_after_T"])
        rms_1 = rms(acc["sum_e2_after_1"], acc["n_after_1"])
        rms_v1 = rms(acc["sum_ev2_after_1"], acc["n_after_1"])
        rms_x1 = rms(acc["sum_ex2_after_1"], acc["n_after_1"])
        has_1 = acc["n_after_1"] > 0
        out.update({
            "rms_error_after_T": float(rms_T.max()) if acc["n_after_T"] > 0 else None,
            "rms_error_after_1s": float(rms_1.max()) if has_1 else None,
            "rms_error_after_1s_per_channel": rms_1.tolist() if has_1 else None,
            "max_error_after_1s": float(acc["max_e_after_1"].max()) if has_1 else None,
            "rms_velocity_error_after_1s": float(rms_v1.max()) if has_1 else None,
            "consensus_rms_after_1s": float(rms_x1.max()) if has_1 else None,
            "funnel_violations": int(acc["violations"]),
            "funnel_violation_fraction": float(acc["violations"] / max(acc["samples"], 1)),
            "min_funnel_margin": float(acc["min_margin"]),
            "control_effort": acc["effort"].tolist(),
            "control_effort_after_1s": acc["effort_after_1"].tolist(),
            "peak_torque": float(acc["peak_torque"]),
            "peak_torque_after_1s": float(acc["peak_torque_after_1"]),
            "peak_command": float(acc["peak_command"]),
            "clipped_fraction": float(acc["clipped"] / max(acc["periods"], 1)),
            "quantizer": self.quant is not None,
            "observer_acc_rms": float(np.sqrt(acc["sum_acc_err2"] / max(acc["samples"], 1))),
            "graph_switches": int(acc["graph_switches"]),
            "blow_up": bool(acc["blow_up"]),
        })
        span = acc["periods_after_1"] * self.control_dt
        if self.quant is not None and span > 0:
            out["quantizer_switch_rate"] = float(acc["switches_after_1"].mean() / span)
            out["quantizer_switch_rate_per_channel"] = (acc["switches_after_1"] / span).tolist()
            out["dead_zone_fraction"] = float(acc["dead_zone_after_1"].mean() / acc["periods_after_1"])
        else:
            out["quantizer_switch_rate"] = None
            out["quantizer_switch_rate_per_channel"] = None
            out["dead_zone_fraction"] = None
        return out

    def global_state(self) -> np.ndarray:
        s = self._sample
        e = self.num_envs
        state = np.concatenate([self.x["q"].reshape(e, -1), self.x["dq"].reshape(e, -1), s["x0"],
                                s["v0"], s["t"][:, None]], axis=-1)
        return finite_or_replaced(state, nan=0.0, posinf=TIME_BOUND, neginf=-TIME_BOUND)

    # ---- drawing ---------------------------------------------------------------
    def _arm_points(self, env_id: int) -> np.ndarray:
        """Joint points of leader (row 0) and followers, side by side: ``(N+1, 3, 2)``."""
        x0 = leader_state(self.t[env_id:env_id + 1])[0][0]
        q = np.concatenate([x0[None], self.x["q"][env_id]], 0)
        pts = self.arm.joint_positions(np.nan_to_num(q))
        pts[..., 0] += DRAW_SPACING * np.arange(q.shape[0])[:, None]
        return pts

    def positions(self) -> np.ndarray:
        x0 = leader_state(self.t)[0]
        q = np.concatenate([x0[:, None], self.x["q"]], 1)
        tip = self.arm.forward_kinematics(np.nan_to_num(q))
        tip[..., 0] += DRAW_SPACING * np.arange(q.shape[1])
        return tip

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from ..plotting import color

        pts = self._arm_points(env_id)
        leader = pts[0]
        reach = float(self.arm.lengths.sum())
        for k, arm in enumerate(pts):
            base = DRAW_SPACING * k
            ghost = leader + np.array([base, 0.0])
            if k > 0:
                ax.plot(ghost[:, 0], ghost[:, 1], color="0.6", ls="--", lw=1.5)
            c = "k" if k == 0 else color(k - 1)
            ax.plot(arm[:, 0], arm[:, 1], "-o", color=c, lw=3, ms=4)
            ax.plot(base, 0.0, "s", color="0.3", ms=7)
            label = "leader" if k == 0 else self.agents[k - 1]
            ax.text(base, -reach - 0.35, label, ha="center", fontsize=7)
            if trail is not None and len(trail) > 1:
                ax.plot(trail[:, k, 0], trail[:, k, 1], color=c, lw=0.8, alpha=0.5)
        span = DRAW_SPACING * (len(pts) - 1)
        ax.set_xlim(-reach - 0.3, span + reach + 0.3)
        ax.set_ylim(-reach - 0.7, reach + 0.3)
        ax.set_aspect("equal")
        err = float(np.nan_to_num(np.abs(self._sample["e"][env_id]).max(), nan=np.inf))
        k = int(self.network.index_at(self.t[env_id]))
        ax.set_title(f"manipulator consensus  t = {self.t[env_id]:.3f} s  graph {k}  "
                     f"max|q - x0| = {err:.2e} rad", fontsize=8)


def draw_paper_figures(out_dir: str, episode_time: float = 30.0, controller: str = "pth",
                       **config: Any) -> list:
    """Run the expert (``controller``) on the paper scenario and draw the paper's figures.

    Page 1: joint angles and velocities against the leader (Figs. 3, 5-8 of the paper);
    page 2: neighbourhood errors ``e_x`` inside the funnel (Figs. 6-7, 15) and the tracking
    errors ``|q - x0|`` on a log scale; page 3: quantized torques ``Q(u)`` with a zoom
    (Fig. 11). Returns the PNG paths.
    """
    from pathlib import Path

    from baselines import make_expert_core

    from ..core.parallel import public_info
    from ..core.sim import BatchedSim
    from ..plotting import color, figure_page

    cfg = ManipulatorConsensusConfig.from_kwargs(episode_time=episode_time, **config)
    sim = BatchedSim(ManipulatorConsensus, cfg, num_envs=1)
    task = sim.task
    expert = make_expert_core(public_info(task), num_envs=1, controller=controller)
    obs = sim.reset(seed=0)
    expert.reset()
    rec: dict[str, list] = {k: [] for k in ("t", "q", "dq", "x0", "v0", "ex", "funnel", "u")}

    def record() -> None:
        s = task._sample
        rec["t"].append(float(task.t[0]))
        rec["q"].append(task.x["q"][0].copy())
        rec["dq"].append(task.x["dq"][0].copy())
        rec["x0"].append(s["x0"][0])
        rec["v0"].append(s["v0"][0])
        rec["ex"].append(s["ex"][0].copy())
        rec["funnel"].append(s["funnel"][0])
        rec["u"].append(task.u[0].copy())

    record()
    done = False
    while not done:
        obs, _, term, trunc = sim.step(expert.act(obs))
        record()
        done = bool(term.any() or trunc.any())
    r = {k: np.array(v) for k, v in rec.items()}
    t = r["t"]
    n = task.n_agents

    def joints(values: np.ndarray, ref: np.ndarray | None, k: int, ylabel: str, title: str,
               t_max: float | None = None):
        def panel(ax):
            sel = slice(None) if t_max is None else t <= t_max
            for i in range(n):
                ax.plot(t[sel], values[sel, i, k], color=color(i), lw=1, label=f"follower {i + 1}")
            if ref is not None:
                ax.plot(t[sel], ref[sel, k], "k--", lw=1, label="leader")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=6, ncol=3)
        return panel

    def funnel_panel(k: int, t_max: float):
        def panel(ax):
            sel = t <= t_max
            for i in range(n):
                ax.plot(t[sel], r["ex"][sel, i, k], color=color(i), lw=1, label=f"e_x,{i + 1}")
            ax.plot(t[sel], r["funnel"][sel, 1], "k-", lw=1, label="eta_u")
            ax.plot(t[sel], -r["funnel"][sel, 0], "k-", lw=1, label="-eta_l")
            ax.axvline(cfg.prescribed_time, color="0.5", ls=":", lw=1)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"e_x joint {k + 1} [rad]")
            ax.set_title(f"neighbourhood errors inside the funnel, joint {k + 1}", fontsize=9)
            ax.legend(fontsize=6, ncol=3)
        return panel

    def log_error(k: int):
        def panel(ax):
            err = np.abs(r["q"][:, :, k] - r["x0"][:, None, k])
            for i in range(n):
                ax.semilogy(t[1:], np.maximum(err[1:, i], 1e-9), color=color(i), lw=1,
                            label=f"follower {i + 1}")
            ax.axvline(cfg.prescribed_time, color="0.5", ls=":", lw=1)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"|q_i{k + 1} - x0{k + 1}| [rad]")
            ax.set_title(f"tracking error, joint {k + 1} (T = {cfg.prescribed_time} s dotted)",
                         fontsize=9)
            ax.legend(fontsize=6, ncol=2)
        return panel

    def torque(k: int, t_lo: float, t_hi: float):
        def panel(ax):
            sel = (t >= t_lo) & (t <= t_hi)
            for i in range(n):
                ax.step(t[sel], r["u"][sel, i, k], where="pre", color=color(i), lw=0.8,
                        label=f"follower {i + 1}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"Q(u_i{k + 1}) [N m]")
            ax.set_title(f"quantized torque, joint {k + 1}, t in [{t_lo:g}, {t_hi:g}] s", fontsize=9)
            ax.legend(fontsize=6, ncol=2)
        return panel

    out = Path(out_dir)
    tag = "manipulator_consensus" + ("" if controller == "pth" else f"_{controller}")
    end = float(t[-1])
    z0 = min(max(end - 0.5, 0.0), 5.0)
    pages = [
        figure_page([joints(r["q"], r["x0"], 0, "q_i1 [rad]", "joint 1 angles"),
                     joints(r["q"], r["x0"], 1, "q_i2 [rad]", "joint 2 angles"),
                     joints(r["dq"], r["v0"], 0, "dq_i1 [rad/s]", "joint 1 velocities", min(end, 3.0)),
                     joints(r["dq"], r["v0"], 1, "dq_i2 [rad/s]", "joint 2 velocities", min(end, 3.0))],
                    out / f"{tag}_angles_velocities.png"),
        figure_page([funnel_panel(0, min(end, 3.0)), funnel_panel(1, min(end, 3.0)),
                     log_error(0), log_error(1)], out / f"{tag}_errors_funnel.png"),
        figure_page([torque(0, 0.0, end), torque(1, 0.0, end),
                     torque(0, z0, min(z0 + 0.5, end)), torque(1, z0, min(z0 + 0.5, end))],
                    out / f"{tag}_quantized_torques.png"),
    ]
    return pages
