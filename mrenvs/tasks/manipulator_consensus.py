"""Prescribed-time H-infinity consensus of four two-link arms over a switching directed graph,
with hysteresis-quantized torques.

Paper: "Observer-Based Adaptive Prescribed-Time H-infinity Coordinated Control for Multiple Robot Manipulators
With Prescribed Performance and Input Quantization" The environment's documentation, with the equations and
every departure from the paper, is docs/tasks/manipulator_consensus.md (the sections named in quotes below are
that page's).

Four follower arms ``arm_0 ... arm_3`` (the agents, counted from 0; the paper's followers 1..4) must track
a leader arm ``x0(t)`` within the prescribed time ``T = 0.5 s`` and stay inside a
performance funnel, while the directed graph switches every 10 s, a disturbance acts on
every joint and every torque channel passes a hysteresis quantizer.

Follower plant (eqs. 1, 53, Table 1; :func:`mrenvs.robots.two_link_arm`, C21 with ``q1'``, "State and
dynamics")::

    M(q_i) q_i'' + C(q_i, q_i') q_i' + G(q_i) = Q(u_i) + tau_d(t)

Leader (eq. 54, "State and dynamics"): ``x0 = [sin(t/2), 2 cos(t/2)]``, ``v0 = x0'``, ``a0 = x0''`` (a
reference generator, not an agent). Disturbance (eq. 55, "State and dynamics"), the same on every follower:
``tau_d = [1 + 0.5 sin(t/2), 0.5 + 0.5 cos(t/2)]`` N m.

The environment owns the network ("Departures from the paper", "The paper's controller" and "State and
dynamics"):

* **graphs** - ``a_ij > 0``: follower ``i`` receives follower ``j``; ``b_i > 0``: follower ``i`` receives the
  leader. Default: ``G_a`` (chain ``0->1->2->3->4``) on ``[0, 10)`` s mod 20 and ``G_b``
  (``0->2, 0->3, 2->1, 1->4, 3->4``) on ``[10, 20)`` (the paper's Fig. 4 is missing; "Departures from the
  paper" [Chosen]). ``graphs`` replaces the sequence; every graph must contain a directed spanning tree rooted
  at the leader (:mod:`mrenvs.network.graphs`), otherwise the config is rejected. The graph in force at the
  start of a control period is held over it.
* **estimation layer** (``observer="prescribed_time"``) - the paper's leader differentiator (eq. 12, one
  shared copy fed by the leader angle, linear exponents, "The paper's controller") and distributed cascaded
  observer (eq. 11, "The paper's controller"): each follower's estimate ``(x_hat_i, v_hat_i, a_hat_i)`` is
  driven only by its in-neighbours' estimates under the current graph and, if pinned, by ``x0``, ``v0`` and
  ``z_a``. Its gains use the capped time-scale ratio ``r_bar`` (below) of the env's ``h``, ``r_max``,
  ``post_T``. ``observer="exact"`` gives every follower the true ``(x0, v0, a0)``.
* **quantizer** - the hysteresis quantizer of eq. 6 ("State and dynamics"; ``Delta = 0.8``, ``eps = 0.1 N m``,
  unbounded ladder) on every torque channel, held over the control period (``quantizer=False``: ``Q(u) = u``).

Time-scale ratio (eqs. 2-3, "Departures from the paper")::

    r_bar(t) = min(h / (T - t), r_max)   t < T,     0 (post_T="paper") or r_max ("hold")   t >= T

evaluated at the start of each control period. The printed ``h = 0.3`` is reconstructed as ``h = 3`` (the text
requires ``h > 2``; with 0.3 the errors at ``T`` are 2-3 orders of magnitude above Tables 2 and 4, "Departures
from the paper").

Funnel (eqs. 15-19, reconstructed three-piece C^1 form, "Departures from the paper"), per bound
``(eta_0, eta_inf)`` with ``D = eta_0 - eta_inf``::

    eta = eta_0 - Upsilon D (2 t_f/pi)(1 - cos(pi t/(2 t_f)))   t < t_f
    eta = eta(t_f) - Upsilon D (t - t_f)                         t_f <= t < t_s
    eta = eta_inf                                                t >= t_s

constraining the neighbourhood error (eqs. 13-14, "The paper's controller")
``e_x,i = sum_j a_ij (q_i - q_j) + b_i (q_i - x0)`` to ``-eta_l < e_x < eta_u``.

Initial state ("Departures from the paper", joint-major reading of the printed vector):
``q_1 = [0.13, -0.13]``, ``q_2 = [1.7, -1.7]``, ``q_3 = [0.2, -0.2]``, ``q_4 = [2, -2]`` rad, ``q' = 0``.

Observation of ``arm_i`` (float32, ``9 + 5 N + 14`` values, 43 for ``N = 4``), by the names
of ``env.public.obs_layout`` (a :class:`~mrenvs.core.layout.Layout`:
``layout.get(obs, "x_hat")``; :func:`observation_layout`):

==============  =====================  ===================================================
columns (N=4)   name                   meaning
==============  =====================  ===================================================
0:2, 2:4        ``q``, ``dq``          own joint angles (rad) and velocities (rad/s)
4:8             ``a_row``              graph row ``a_i.`` in force now (``a_ii = 0``)
8               ``b``                  pinning ``b_i`` (1: receives the leader)
9:25            ``neighbours``         ``(q_j, q_j')`` for ``j = 1..N`` in slot ``j`` (the
                                       fields of :data:`NEIGHBOUR_SLOT`); zeros unless
                                       ``a_ij > 0``
25:27, 27:29    ``x0``, ``v0``         the leader's ``x0, v0`` if ``b_i > 0``, else zeros
29:35           ``x_hat``, ``v_hat``,  own leader estimate ``(x_hat_i, v_hat_i, a_hat_i)``
                ``a_hat``              (eqs. 11-12), 2 columns each
35, 36          ``t``, ``r_bar``       time (s) and the env's ``r_bar(t)`` (1/s)
37:41           ``eta_l``, ``eta_u``,  the funnel bounds and their rates at ``t``
                ``deta_l``,            (eqs. 15-19), one column each
                ``deta_u``
41:43           ``torque``             ``Q(u_i)`` applied over the last period (N m)
==============  =====================  ===================================================

Bounds (saturated): angles 1e3 rad, velocities 1e4 rad/s, estimates 1e4, ``t`` 1e6 s.

Action of ``arm_i``: the joint torques ``u_i`` before quantization, normalised to ``[-1, 1]`` and mapped onto
``[-torque_limit, torque_limit]`` (default 2e3 N m, above the expert's 1.5e3 N m peak at ``t = 0``,
"Observation, action, reward"); out-of-range actions are clipped, and periods with a command at the bound are
counted (``clipped_fraction``).

Time (the core's, :mod:`mrenvs.core.sim`): the control period is ``dt = 1 ms``; with
``action_repeat = k`` an env step holds the action over ``k`` control periods. Each
period, :meth:`ManipulatorConsensus.before_period` samples and holds the network layer at
its start (``Q(u)``, the graph, ``r_bar``), the core integrates
:meth:`ManipulatorConsensus.derivative` (plant and estimation layer) over it in
``substeps`` RK4 steps, and :meth:`ManipulatorConsensus.after_period` measures the errors
at its end and adds the period's reward, cost and statistics (per control period, from
``t = 0``).

Reward of ``arm_i`` per env step ("Observation, action, reward"), summed over its control periods::

    -( sum_k e_x,ik^2 + velocity_weight sum_k e_v,ik^2 + effort_weight |Q(u_i)|^2
       + funnel_penalty [e_x,i outside the funnel] ) * dt

Cost (Safety-Gymnasium style): fraction of the step's control periods in which
``e_x,i`` is outside the funnel.

Per-step metrics (flat ``infos[agent][name]`` floats):
``tracking_error`` (max over joints of
``|q_i - x0|``, rad), ``velocity_error`` (``|q_i' - v0|``), ``consensus_error``
(``|e_x,i|``), ``funnel_margin`` (min over joints of ``1 - |e_x|/eta``), ``torque``
(``|Q(u_i)|``, N m), ``observer_error`` (``|x_hat_i - x0|``).

Episode summary (``infos[agent]["episode_summary"]``, "Metrics"): ``error_at_T``, ``error_at_1s``,
``error_at_5s`` (max over followers and joints of ``|q - x0|``; ``None`` if the episode is shorter) with
per-channel signed lists (``tracking_error_at_T`` ... ``[follower][joint]``), the same for velocities and
``e_x``; ``rms_error_after_T`` (RMS of ``q - x0`` over ``[T, t_end]``, max over channels) and
``rms_error_after_1s``, ``max_error_after_1s``, ``rms_velocity_error_after_1s``, ``consensus_rms_after_1s``;
``funnel_violations`` (control periods with some ``e_x`` outside the funnel, samples from ``t = 0``),
``funnel_violation_fraction``, ``min_funnel_margin``; ``control_effort`` and ``control_effort_after_1s``
(``int |Q(u_i)|^2 dt`` per follower), ``peak_torque``, ``peak_torque_after_1s``, ``peak_command`` (``|u|``
before quantization), ``clipped_fraction``; ``quantizer_switch_rate`` (changes of ``Q`` per channel per second
over ``[1, t_end]``, mean over channels) and ``dead_zone_fraction``; ``observer_error_at_T``,
``observer_acc_rms``; ``graph_switches``; ``blow_up``. They are computed from one
:class:`~mrenvs.core.stats.EpisodeStats` per batch (:func:`episode_statistics`, updated every control period),
frozen for an env whose episode blew up.

Termination: a blow-up (non-finite state or ``|q'| > 1e4`` rad/s, "Metrics"). Truncation:
``episode_time`` (30 s) or ``max_cycles`` env steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

======================  =================  ===================================================
key                     default            meaning
======================  =================  ===================================================
``observer``            "prescribed_time"  estimation layer: eqs. 11-12, or "exact" leader state
``quantizer``           True               hysteresis quantizer on every torque channel
``quantizer_delta``     0.8                ``Delta`` of eq. 6 (``0 < Delta < 1``)
``quantizer_eps``       0.1                dead zone / smallest level ``eps`` (N m)
``disturbance``         True               ``tau_d`` of eq. 55
``gravity``             True               ``G(q)`` in the plant (False: a diagnostic,
                                           "Departures from the paper")
``graphs``              None               sequence of graphs ``(A, b)`` or ``{"A":, "b":}``
                                           (``N x N``, ``N``); None: ``(G_a, G_b)`` of
                                           "Departures from the paper"
``switching_period``    10.0               seconds each graph is held
``scenario``            "random"           "paper": "Departures from the
                                           paper" (joint-major); "follower_major":
                                           the other reading (use ``eta_l0 = eta_u0 = 4.5``);
                                           "random": ``x0(0) + U(-0.6, 0.6)`` rad, seeded
``torque_limit``        2000.0             action bound (N m)
``prescribed_time``     0.5                ``T`` (s), with ``t0 = 0``
``h``                   3.0                exponent of ``mu`` (printed 0.3,
                                           "Departures from the paper")
``r_max``               100.0              cap of ``r_bar`` (1/s)
``post_T``              "paper"            ``r_bar`` after ``T``: "paper" (0) or "hold" (r_max)
``eta_l0, eta_u0``      3.0, 3.0           funnel at ``t = 0`` (lower, upper)
``eta_linf, eta_uinf``  1.5, 1.5           funnel limits
``upsilon, t_f``        0.8, 1.5           funnel shape (``0 < upsilon <= pi/(2 t_f)``)
``velocity_weight``     0.1                reward weight of ``e_v^2``
``effort_weight``       1e-4               reward weight of ``|Q(u)|^2``
``funnel_penalty``      100.0              reward penalty rate outside the funnel
``action_repeat``       1                  control periods per env step (the core's)
``dt``                  0.001              control period (s)
``substeps``            1                  RK4 steps per control period
``episode_time``        30.0               seconds
``max_cycles``          None               episode length in env steps (None: the core derives
                                           ``episode_time / (dt action_repeat)``)
======================  =================  ===================================================

Observer constants ("The paper's controller" and "The paper's case" [Chosen]): ``kx = kv = ka = 10``,
``rx = rv = ra = 2``; ``delta1..4 = 20, 2, 100, 2``, ``partial = 0.5``; states start at
``x_hat = v_hat = a_hat = 0``, ``z = (x0(0), v0(0), a0(0))``.

Measured with the PTH expert at the defaults (expert forward Euler at 1 ms, plant and estimation layer RK4 at
1 ms: the reference simulation's "env-style" case of "What the expert
achieves", reference in brackets): ``max |q - x0|`` at ``T`` 4.7e-3 rad (4.7e-3), at 1 s 0.98 (0.98), at 5 s
0.18 (0.17); RMS over ``[1, 30]`` 0.386 (0.38); peak torque 1.47e3 N m (1.5e3); min funnel margin 0.29 at ``t
= 0`` and no violation; 22 quantizer switches per channel per second (23); ``max |e|`` on ``[10, 11)`` 0.19
(0.19). Hold mode: 1.4e-3 at 1 s, 9.9e-4 at 5 s, RMS 9.1e-4 (9.1e-4), 260 switches/s (258). PD + computed
torque: 0.52 at ``T`` (0.52), RMS 0.036 (0.037). Printed ``h = 0.3``: 2.6 rad at ``T`` with funnel violations.

Notes and choices beyond the paper (docs/tasks/manipulator_consensus.md):

* The errors at ``T`` double along the chain on joint 2 and for the per-follower maximum (ratios 2.3, 2.3,
  2.6); on joint 1 follower 4 is smaller than follower 3, as in the reference simulation ("What the expert
  achieves": -7.1e-4, -4.3e-4), unlike Table 2.
* ``post_T`` of the env governs only the estimation layer's gains (the expert has its own
  ``post_T``); the hold-mode reference numbers are reproduced with the env in "paper" mode.
* ``graph_switches`` counts changes of the graph between consecutive control periods.
* The funnel is checked at every sample instant from ``t = 0`` on, with the graph in force
  at that instant (``e_x`` jumps at a switch, the expert's filter states do not).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.failure_cost import capped_with_failure_cost
from ..core.integrator import State
from ..core.layout import Layout
from ..core.linalg import reduce_short_axis
from ..core.stats import Count, EpisodeStats, Ever, Integral, Maximum, Minimum, Sum, ValueAt
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import finite_or_replaced
from ..network.graphs import DisagreementOperator
from ..network.quantizers import HysteresisQuantizer
from ..plotting import ring_bases
from ..robots import two_link_arm
from . import manipulator_consensus_reward as reward_terms
from .manipulator_consensus_config import ManipulatorConsensusConfig, ManipulatorConsensusParams, plant_arm
from .manipulator_consensus_paper import (
    DIFFERENTIATOR,
    GRAPH_A,
    GRAPH_B,
    Q0_FOLLOWER_MAJOR,
    Q0_JOINT_MAJOR,
    disturbance,
    funnel_bound,
    leader_state,
    paper_graphs,
    time_scale_ratio,
)
from .manipulator_consensus_sample import EstimationGains, PeriodInput, Sample, SampleReductions

#: saturation bounds of observations and states, and the blow-up speed that ends an episode
ANGLE_BOUND, VELOCITY_BOUND, ESTIMATE_BOUND, TIME_BOUND = reward_terms.STATE_BOUNDS
BLOW_UP_VELOCITY = reward_terms.BLOW_UP_VELOCITY
#: "at or after" a report time, robust to the rounding of ``periods * dt``
TIME_TOLERANCE = 1e-9
#: the summary's report times (docs/tasks/manipulator_consensus.md, "Metrics"): the prescribed time T, 1 s
#: and 5 s
REPORT_LABELS = ("T", "1s", "5s")
#: what a follower receives in slot ``j`` of its ``neighbours`` field
NEIGHBOUR_SLOT = Layout(("q", 2), ("dq", 2))


def observation_layout(n: int) -> Layout:
    """The named columns of one follower's observation for ``n`` followers (module table)."""
    return Layout(("q", 2), ("dq", 2), ("a_row", n), ("b", 1), ("neighbours", NEIGHBOUR_SLOT.width * n),
                  ("x0", 2), ("v0", 2), ("x_hat", 2), ("v_hat", 2), ("a_hat", 2), ("t", 1),
                  ("r_bar", 1), ("eta_l", 1), ("eta_u", 1), ("deta_l", 1), ("deta_u", 1), ("torque", 2))


def episode_statistics(num_envs: int, n: int, dt: float, report_times: tuple[float, ...]) -> EpisodeStats:
    """The statistics behind the episode summary (docs/tasks/manipulator_consensus.md, "Metrics"), per control
    period ``dt``."""
    ch = (n, 2)  # per follower and joint
    return EpisodeStats(
        num_envs, dt,
        # at every sample instant from t = 0
        samples=Count(), funnel_violations=Count(), min_funnel_margin=Minimum(),
        observer_acc_error_sq=Sum(), blow_up=Ever(),
        error_at=ValueAt(report_times, ch), velocity_error_at=ValueAt(report_times, ch),
        neighbourhood_error_at=ValueAt(report_times, ch), observer_error_at=ValueAt(report_times, ch),
        samples_after_T=Count(), error_sq_after_T=Sum(ch),
        samples_after_1s=Count(), error_sq_after_1s=Sum(ch), velocity_error_sq_after_1s=Sum(ch),
        consensus_error_sq_after_1s=Sum(ch), max_error_after_1s=Maximum(ch, initial=0.0),
        # over the control periods (the input held over each)
        periods=Count(), clipped=Count(), graph_switches=Count(), control_effort=Integral(n),
        peak_torque=Maximum(initial=0.0), peak_command=Maximum(initial=0.0),
        periods_after_1s=Count(), control_effort_after_1s=Integral(n),
        peak_torque_after_1s=Maximum(initial=0.0), switches_after_1s=Count(ch),
        dead_zone_after_1s=Count(ch),
    )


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
        self.arm = two_link_arm(g=9.81 if config.gravity else 0.0)  # the model the expert knows
        self.plant = self.arm if config.plant_scale is None else plant_arm(config, self.arm.g)
        self.agents = [f"arm_{k}" for k in range(n)]
        self.params = ManipulatorConsensusParams.of(config, n, self.arm)
        lim = float(config.torque_limit)
        self.act_high = np.array([lim, lim])
        self.act_low = -self.act_high
        self.obs_layout = observation_layout(n)
        self._bounds(n)
        self.exact = config.observer == "exact"
        self.x = {"q": np.zeros((e, n, 2)), "dq": np.zeros((e, n, 2))}
        if not self.exact:
            for key in ("x_hat", "v_hat", "a_hat"):
                self.x[key] = np.zeros((e, n, 2))
            for key in ("z_x", "z_v", "z_a"):
                self.x[key] = np.zeros((e, 2))
        self.quant = (HysteresisQuantizer((e, n, 2), config.quantizer_delta, config.quantizer_eps,
                                          max_abs=10.0 * lim) if config.quantizer else None)
        self.command = np.zeros((e, n, 2))  # the policy's torque u before quantization
        self.u = np.zeros((e, n, 2))  # the applied torque Q(u) of the last period
        self.held: PeriodInput | None = None
        self.sample: Sample | None = None  # the errors at the last sample instant
        self._reduced: SampleReductions | None = None  # what the statistics took of it
        #: the numba kernels (MRENVS_KERNELS=numba, :mod:`.manipulator_consensus_kernels`): the
        #: RK4 period and the sample instant compiled, the same values
        self.compiled = self.plant.backend == "numba"
        self._reward = np.zeros((e, n))
        self._step_cost_bound = self.step_cost_bound()
        self._cost = np.zeros((e, n))
        # the observation is written field by field into one float32 buffer (BatchedSim copies
        # it out; the cast rounds as astype would)
        self._obs = np.zeros((e, n, self.obs_layout.width), dtype=np.float32)
        self._obs_fields = self.obs_layout.bind(self._obs)
        self._states = NEIGHBOUR_SLOT.zeros(e, n)  # (q_j, q_j') of every follower, by slot
        # per graph, which neighbour slot values and leader values a follower receives
        net = self.network
        self._neighbour_masks = np.repeat((net.A > 0).astype(float), NEIGHBOUR_SLOT.width, axis=-1)
        self._pinned = (net.b > 0).astype(float)[..., None]  # (K, N, 1)
        self._report_times = (config.prescribed_time, 1.0, 5.0)  # REPORT_LABELS
        self._report_array = np.array(self._report_times)
        self.stats = episode_statistics(e, n, self.dt, self._report_times)
        # the neighbours' states as messages of the simulator's channel (edge (i, j): follower j
        # -> follower i, its (q_j, q_j'); a receiver keeps the last states it got)
        self.message_channel((n, n), NEIGHBOUR_SLOT.width, receivers=np.repeat(np.arange(n), n))

    def _bounds(self, n: int) -> None:
        cfg = self.config
        eta_max = max(cfg.eta_l0, cfg.eta_u0)
        deta_max = cfg.upsilon * max(cfg.eta_l0 - cfg.eta_linf, cfg.eta_u0 - cfg.eta_uinf) + 1.0
        angle, velocity = (-ANGLE_BOUND, ANGLE_BOUND), (-VELOCITY_BOUND, VELOCITY_BOUND)
        slot_low, slot_high = NEIGHBOUR_SLOT.bounds(q=angle, dq=velocity)
        estimate = (-ESTIMATE_BOUND, ESTIMATE_BOUND)
        torque = 2 * float(cfg.torque_limit) + 1.0
        low, high = self.obs_layout.bounds(
            q=angle, dq=velocity, a_row=(0.0, np.max(self.network.A) + 1.0),
            b=(0.0, np.max(self.network.b) + 1.0), neighbours=(np.tile(slot_low, n), np.tile(slot_high, n)),
            x0=angle, v0=velocity, x_hat=estimate, v_hat=estimate, a_hat=estimate,
            t=(0.0, TIME_BOUND), r_bar=(0.0, cfg.r_max), eta_l=(0.0, eta_max), eta_u=(0.0, eta_max),
            deta_l=(-deta_max, 0.0), deta_u=(-deta_max, 0.0), torque=(-torque, torque))
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        state_high = np.concatenate([np.full(2 * n, ANGLE_BOUND), np.full(2 * n, VELOCITY_BOUND),
                                     [ANGLE_BOUND] * 2, [VELOCITY_BOUND] * 2, [TIME_BOUND]])
        self.state_high = state_high.astype(np.float32)
        self.state_low = -self.state_high

    # ---- reset ---------------------------------------------------------------
    def initial_angles(self, rng: np.random.Generator) -> np.ndarray:
        """``q(0)`` ``(N, 2)`` of the configured scenario (docs/tasks/manipulator_consensus.md, "Departures
        from the paper")."""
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
        self.u[env_ids] = 0.0
        self.command[env_ids] = 0.0
        self._reward[env_ids] = 0.0
        self._cost[env_ids] = 0.0
        self.stats.reset(env_ids)
        rows = np.zeros(self.num_envs, dtype=bool)
        rows[env_ids] = True
        self._measure(rows)
        self.messages.reset(env_ids, rngs, self._sent_states()[env_ids])

    # ---- one env step: action, control periods, measurement -----------------------
    def apply_action(self, action: np.ndarray) -> None:
        """Hold the policy's torques ``u`` over the env step's ``action_repeat`` periods."""
        np.copyto(self.command, action)
        self._reward[:] = 0.0
        self._cost[:] = 0.0

    def before_period(self) -> None:
        """Sample and hold at the period's start ``t_k``: ``Q(u)`` (eq. 6), the graph in force
        and ``r_bar(t_k)`` (eqs. 2-3); the statistics of the input held over the period."""
        t, command = self.t, self.command
        with np.errstate(all="ignore"):
            if self.compiled:  # the same values in one compiled pass (.manipulator_consensus_held)
                from .manipulator_consensus_held import held_input

                torque, switched, effort, peak, peak_command, clipped = held_input(self)
            else:
                torque = self.quant(command) if self.quant is not None else command
                switched = torque != self.u
                effort = reduce_short_axis(np.add, torque**2, -1)
                peak = reduce_short_axis(np.maximum, np.abs(torque), (1, 2))
                peak_command = reduce_short_axis(np.maximum, np.abs(command), (1, 2))
                at_bound = np.abs(command) >= self.act_high * (1 - 1e-12)
                clipped = reduce_short_axis(np.logical_or, at_bound, (1, 2))
            after_1s = t >= 1.0 - TIME_TOLERANCE
            np.copyto(self.u, torque)
            graph = self.network.index_at(t)
            r = self.env_ratio(t)
            self.held = PeriodInput(torque=self.u, effort=effort, r=r,
                                    laplacian=DisagreementOperator.indexed(self.network, graph), graph=graph,
                                    gains=EstimationGains.at(r))
            # a switch between the last period and this one
            switch = (graph != self.network.index_at(t - self.dt)) & (t > 0)
            stats = self.stats
            stats.update(t, periods=True, control_effort=effort, peak_torque=peak, peak_command=peak_command,
                         clipped=clipped, graph_switches=switch)
            stats.update(t, rows=after_1s, periods_after_1s=True, control_effort_after_1s=effort,
                         peak_torque_after_1s=peak, switches_after_1s=switched)
            if self.quant is not None:
                stats.update(t, rows=after_1s, dead_zone_after_1s=torque == 0)

    def derivative(self, t: np.ndarray, x: State) -> State:
        """Plant (eq. 1) and estimation layer (eqs. 11-12) with ``Q(u)``, the graph ``(A, b)``
        and ``r_bar`` held over the period (:attr:`held`)."""
        held = self.held
        q, dq = x["q"], x["dq"]
        with np.errstate(all="ignore"):
            trig = cos_sin(0.5 * t)  # eqs. 54-55 share them
            tau = held.torque + disturbance(t, trig)[:, None, :] if self.config.disturbance else held.torque
            out = {"q": dq, "dq": self.plant.forward_dynamics(q, dq, tau)}
            if self.exact:
                return out
            laplacian, gain = held.laplacian, held.gains  # (k + r_k r_bar): EstimationGains
            x0, v0, _ = leader_state(t, trig)
            e1 = x["z_x"] - x0  # eq. 12, one shared copy fed by the leader angle
            out["z_x"] = x["z_v"] - gain.z_x * e1
            out["z_v"] = x["z_a"] - gain.z_v * e1
            out["z_a"] = -DIFFERENTIATOR.partial * np.sign(e1)
            # eq. 11: innovation sum_j a_ij (y_j - y_i) + b_i (y0 - y_i) = -disagreement
            ex_hat, ev_hat, ea_hat = laplacian.apply_each((x["x_hat"], x0), (x["v_hat"], v0),
                                                          (x["a_hat"], x["z_a"]))
            out["x_hat"] = x["v_hat"] - gain.x_hat * ex_hat
            out["v_hat"] = x["a_hat"] - gain.v_hat * ev_hat
            out["a_hat"] = -gain.a_hat * ea_hat
        return out

    def integrate_period(self, x: State, substeps: int, staged: bool) -> State:
        """RK4 of :meth:`derivative` over the period; with the numba kernels
        (:mod:`mrenvs.robots.kernels`) one compiled call per RK4 stage
        (:mod:`.manipulator_consensus_kernels`, the same bits for finite states)."""
        if not self.compiled:
            return super().integrate_period(x, substeps, staged)
        from .manipulator_consensus_kernels import integrate_period  # imports numba

        return integrate_period(self, x, substeps)

    def after_period(self) -> None:
        """Measure at the period's end; add its reward and cost (docs/tasks/manipulator_consensus.md,
        "Observation, action, reward") to the env step's."""
        with np.errstate(all="ignore"):
            s = self._measure(None)
            cfg, reduced = self.config, self._reduced
            if reduced.outside_any is None:
                outside = reduce_short_axis(np.logical_or, s.outside, -1)
                ex_sq = reduce_short_axis(np.add, s.ex ** 2, -1)
                ev_sq = reduce_short_axis(np.add, s.ev ** 2, -1)
            else:  # the compiled sample kernel's, the same sums
                outside, ex_sq, ev_sq = reduced.outside_any, reduced.ex_sq_sum, reduced.ev_sq_sum
            self._reward -= (ex_sq + cfg.velocity_weight * ev_sq
                             + cfg.effort_weight * self.held.effort + cfg.funnel_penalty * outside) * self.dt
            self._cost += outside / cfg.action_repeat
            # a blown-up episode ends here: its statistics keep their values
            self.stats.freeze(self.stats["blow_up"])

    def env_ratio(self, t: np.ndarray) -> np.ndarray:
        """The env's ``r_bar(t)`` (estimation layer and observation)."""
        cfg = self.config
        return time_scale_ratio(t, cfg.prescribed_time, cfg.h, cfg.r_max, cfg.post_T == "hold")

    def estimates(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each follower's leader estimate ``(x_hat, v_hat, a_hat)``, each ``(E, N, 2)``."""
        if self.exact:
            shape = (self.num_envs, self.n_agents, 2)
            return tuple(np.broadcast_to(v[:, None], shape) for v in leader_state(t))
        return self.x["x_hat"], self.x["v_hat"], self.x["a_hat"]

    def _measure(self, rows: np.ndarray | None) -> Sample:
        """The errors at the current instant (:attr:`sample`); feed them to the statistics of
        the envs ``rows`` (all when None)."""
        if self.compiled:
            from .manipulator_consensus_kernels import measure  # imports numba

            s, self._reduced = measure(self)
            self.sample = s
            self._record(s, rows, self._reduced)
            return s
        t, cfg, net = self.t, self.config, self.network
        q, dq = self.x["q"], self.x["dq"]
        x0, v0, a0 = leader_state(t)
        graph = net.index_at(t)
        e = q - x0[:, None]
        ev = dq - v0[:, None]
        ex = DisagreementOperator.indexed(net, graph)(q, x0)  # eq. 13
        eta_l, deta_l = funnel_bound(t, cfg.eta_l0, cfg.eta_linf, cfg.upsilon, cfg.t_f)
        # the upper bound is the lower one when their parameters are (as by default)
        eta_u, deta_u = ((eta_l, deta_l) if (cfg.eta_u0, cfg.eta_uinf) == (cfg.eta_l0, cfg.eta_linf)
                         else funnel_bound(t, cfg.eta_u0, cfg.eta_uinf, cfg.upsilon, cfg.t_f))
        eta = np.where(ex > 0, eta_u[:, None, None], eta_l[:, None, None])
        margin = 1.0 - np.abs(ex) / eta
        x_hat, v_hat, a_hat = self.estimates(t)
        s = Sample(t=t, graph=graph, A=net.A[graph], b=net.b[graph], x0=x0, v0=v0, a0=a0, e=e,
                   ev=ev, ex=ex, margin=margin, outside=~(margin > 0), eta_l=eta_l, eta_u=eta_u,
                   deta_l=deta_l, deta_u=deta_u, x_hat=x_hat, v_hat=v_hat, a_hat=a_hat)
        self.sample = s
        self._reduced = self._reductions(s)
        self._record(s, rows, self._reduced)
        return s

    def _reductions(self, s: Sample) -> SampleReductions:
        """What the statistics take of the sample ``s`` (the NumPy form)."""
        q, dq = self.x["q"], self.x["dq"]
        finite = (reduce_short_axis(np.logical_and, np.isfinite(q), (1, 2))
                  & reduce_short_axis(np.logical_and, np.isfinite(dq), (1, 2)))
        too_fast = np.abs(dq) > BLOW_UP_VELOCITY  # NaN compares False; ~finite catches it
        # mean over followers and joints of (a_hat - a0)^2
        acc_sq = reduce_short_axis(np.add, (s.a_hat - s.a0[:, None]) ** 2, (1, 2)) / s.e[0].size
        return SampleReductions(
            funnel_violations=reduce_short_axis(np.logical_or, s.outside, (1, 2)),
            min_funnel_margin=reduce_short_axis(np.minimum, s.margin, (1, 2)), observer_acc_error_sq=acc_sq,
            blow_up=~finite | reduce_short_axis(np.logical_or, too_fast, (1, 2)), e_sq=s.e**2, ev_sq=s.ev**2,
            ex_sq=s.ex**2, abs_e=np.abs(s.e))

    def _record(self, s: Sample, rows: np.ndarray | None, r: SampleReductions) -> None:
        t, stats = s.t, self.stats
        stats.update(t, rows=rows, samples=True, funnel_violations=r.funnel_violations,
                     min_funnel_margin=r.min_funnel_margin, observer_acc_error_sq=r.observer_acc_error_sq,
                     blow_up=r.blow_up)
        if self._at_report_time(t):
            stats.update(t, rows=rows, error_at=s.e, velocity_error_at=s.ev, neighbourhood_error_at=s.ex,
                         observer_error_at=s.x_hat - s.x0[:, None])
        after_T = t >= self.config.prescribed_time - TIME_TOLERANCE
        stats.update(t, rows=after_T if rows is None else rows & after_T,
                     samples_after_T=True, error_sq_after_T=r.e_sq)
        after_1s = t >= 1.0 - TIME_TOLERANCE
        stats.update(t, rows=after_1s if rows is None else rows & after_1s, samples_after_1s=True,
                     error_sq_after_1s=r.e_sq, velocity_error_sq_after_1s=r.ev_sq,
                     consensus_error_sq_after_1s=r.ex_sq, max_error_after_1s=r.abs_e)

    def _at_report_time(self, t: np.ndarray) -> bool:
        """Whether some env is within half a period of a report time, where the ``ValueAt``
        statistics record (their own ``(E, K)`` test costs more than all the other statistics
        together at 1024 envs; on the other periods they would not change)."""
        return bool((np.abs(t[:, None] - self._report_array) < 0.5 * self.dt).any())

    # ---- observation, reward, metrics ----------------------------------------
    def observe(self) -> np.ndarray:
        if self.compiled:
            from .manipulator_consensus_kernels import observe  # imports numba

            return finite_or_replaced(observe(self), nan=0.0, posinf=TIME_BOUND, neginf=-TIME_BOUND)
        s = self.sample
        f = self._obs_fields
        q, dq = self.x["q"], self.x["dq"]
        f.q = q
        f.dq = dq
        f.a_row = s.A.reshape(f.a_row.shape)  # one follower: a width-1 field has no last axis
        f.b = s.b
        # zeros unless a_ij > 0; a product, so a non-finite neighbour state still reaches
        # finite_or_replaced below as a non-finite value (NaN -> 0)
        states = self._states
        states.q = q
        states.dq = dq
        held = self.messages.receive(states.array[:, None])  # (E, 1 or N, N, slot)
        np.multiply(held.reshape(len(q), held.shape[1], -1), self._neighbour_masks[s.graph], out=f.neighbours)
        pinned = self._pinned[s.graph]  # (x0, v0) only if b_i > 0
        f.x0 = s.x0[:, None]
        f.x0 *= pinned
        f.v0 = s.v0[:, None]
        f.v0 *= pinned
        f.x_hat, f.v_hat, f.a_hat = s.x_hat, s.v_hat, s.a_hat
        f.t = s.t[:, None]
        f.r_bar = self.env_ratio(s.t)[:, None]
        f.eta_l, f.eta_u = s.eta_l[:, None], s.eta_u[:, None]
        f.deta_l, f.deta_u = s.deta_l[:, None], s.deta_u[:, None]
        f.torque = self.u
        return finite_or_replaced(self._obs, nan=0.0, posinf=TIME_BOUND, neginf=-TIME_BOUND)

    def post_step(self) -> None:
        """Follower ``j``'s ``(q_j, q_j')`` reaches follower ``i`` where ``a_ij > 0`` (the channel
        decides whether and when)."""
        if self.messages.active:
            self.messages.send(self._sent_states(), self.network.A[self.sample.graph] > 0)

    def _sent_states(self) -> np.ndarray:
        states = self._states
        states.q, states.dq = self.x["q"], self.x["dq"]
        return states.array[:, None]  # (E, 1, N, slot): every receiver, each sender's slot

    def reward(self) -> np.ndarray:
        if self.config.reward_version == 0:
            return finite_or_replaced(self._reward.copy(), nan=-1e6, neginf=-1e6)
        # v1 (docs/tasks/manipulator_consensus.md, "Reward"): the step's cost capped at its
        # bound W, the blow-up step charged (H - k + 1) W (mrenvs.core.failure_cost)
        return capped_with_failure_cost(self._reward, self.stats["blow_up"], self.t, self.step_dt,
                                        self.horizon_steps, self._step_cost_bound)

    def step_cost_bound(self) -> float:
        """``W`` of the version-1 reward (:func:`.manipulator_consensus_reward.step_cost_bound`)."""
        degree = reward_terms.graph_degree(self.network.A, self.network.b)
        return reward_terms.step_cost_bound(self.config, self.step_dt, degree)

    def cost(self) -> np.ndarray:
        return self._cost.copy()

    def terminated(self) -> np.ndarray:
        return np.repeat(self.stats["blow_up"][:, None], self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        s = self.sample
        if self._reduced is not None and self._reduced.metrics is not None:  # the compiled sample's
            m = {name: v.copy() for name, v in self._reduced.metrics.items()}
            torque = np.sqrt(reduce_short_axis(np.add, self.u * self.u, -1))
            return {"tracking_error": m["tracking_error"], "velocity_error": m["velocity_error"],
                    "consensus_error": m["consensus_error"], "funnel_margin": m["funnel_margin"],
                    "torque": torque, "observer_error": m["observer_error"]}
        return {
            "tracking_error": reduce_short_axis(np.maximum, np.abs(s.e), -1),
            "velocity_error": reduce_short_axis(np.maximum, np.abs(s.ev), -1),
            "consensus_error": reduce_short_axis(np.maximum, np.abs(s.ex), -1),
            "funnel_margin": reduce_short_axis(np.minimum, s.margin, -1),
            "torque": np.sqrt(reduce_short_axis(np.add, self.u * self.u, -1)),
            "observer_error": reduce_short_axis(np.maximum, np.abs(s.x_hat - s.x0[:, None]), -1),
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        cfg, i = self.config, env_id
        stat = {name: self.stats[name][i] for name in self.stats.names}
        out: dict[str, Any] = {"time": float(self.t[i]), "prescribed_time": cfg.prescribed_time,
                               "r_max": cfg.r_max, "h": cfg.h}
        for k, label in enumerate(REPORT_LABELS):  # the last axis of the ValueAt statistics
            e, ev, ex = (stat[name][..., k] for name in
                         ("error_at", "velocity_error_at", "neighbourhood_error_at"))
            out[f"error_at_{label}"] = _largest(e)
            out[f"velocity_error_at_{label}"] = _largest(ev)
            out[f"consensus_error_at_{label}"] = _largest(ex)
            out[f"tracking_error_at_{label}"] = _table(e)
            out[f"velocity_tracking_error_at_{label}"] = _table(ev)
            out[f"neighbourhood_error_at_{label}"] = _table(ex)
        out["observer_error_at_T"] = _largest(stat["observer_error_at"][..., 0])
        after_T, after_1s = stat["samples_after_T"], stat["samples_after_1s"]
        rms_T = _rms(stat["error_sq_after_T"], after_T)
        rms_1s = _rms(stat["error_sq_after_1s"], after_1s)
        has_1s = after_1s > 0
        samples, periods = stat["samples"], stat["periods"]
        out.update({
            "rms_error_after_T": float(rms_T.max()) if after_T > 0 else None,
            "rms_error_after_1s": float(rms_1s.max()) if has_1s else None,
            "rms_error_after_1s_per_channel": rms_1s.tolist() if has_1s else None,
            "max_error_after_1s": float(stat["max_error_after_1s"].max()) if has_1s else None,
            "rms_velocity_error_after_1s":
                float(_rms(stat["velocity_error_sq_after_1s"], after_1s).max()) if has_1s else None,
            "consensus_rms_after_1s":
                float(_rms(stat["consensus_error_sq_after_1s"], after_1s).max()) if has_1s else None,
            "funnel_violations": int(stat["funnel_violations"]),
            "funnel_violation_fraction": float(stat["funnel_violations"] / max(samples, 1)),
            "min_funnel_margin": float(stat["min_funnel_margin"]),
            "control_effort": stat["control_effort"].tolist(),
            "control_effort_after_1s": stat["control_effort_after_1s"].tolist(),
            "peak_torque": float(stat["peak_torque"]),
            "peak_torque_after_1s": float(stat["peak_torque_after_1s"]),
            "peak_command": float(stat["peak_command"]),
            "clipped_fraction": float(stat["clipped"] / max(periods, 1)),
            "quantizer": self.quant is not None,
            "observer_acc_rms": float(np.sqrt(stat["observer_acc_error_sq"] / max(samples, 1))),
            "graph_switches": int(stat["graph_switches"]),
            "blow_up": bool(stat["blow_up"]),
        })
        span = stat["periods_after_1s"] * self.dt  # seconds of [1, t_end]
        quantized = self.quant is not None and span > 0
        switches = stat["switches_after_1s"]
        out["quantizer_switch_rate"] = float(switches.mean() / span) if quantized else None
        out["quantizer_switch_rate_per_channel"] = (switches / span).tolist() if quantized else None
        out["dead_zone_fraction"] = (float(stat["dead_zone_after_1s"].mean() / stat["periods_after_1s"])
                                     if quantized else None)
        return out

    def global_state(self) -> np.ndarray:
        s = self.sample
        e = self.num_envs
        state = np.concatenate([self.x["q"].reshape(e, -1), self.x["dq"].reshape(e, -1), s.x0,
                                s.v0, s.t[:, None]], axis=-1)
        return finite_or_replaced(state, nan=0.0, posinf=TIME_BOUND, neginf=-TIME_BOUND)

    # ---- drawing ---------------------------------------------------------------
    def _arm_points(self, env_id: int) -> np.ndarray:
        """Joint points of leader (row 0) and followers at their drawn bases
        (:func:`mrenvs.plotting.ring_bases`): ``(N+1, 3, 2)``."""
        x0 = leader_state(self.t[env_id:env_id + 1])[0][0]
        q = np.concatenate([x0[None], self.x["q"][env_id]], 0)
        pts = self.arm.joint_positions(np.nan_to_num(q))
        return pts + self._draw_bases()[:, None, :]

    def _draw_bases(self) -> np.ndarray:
        return ring_bases(self.n_agents + 1, float(self.arm.lengths.sum()))

    def positions(self) -> np.ndarray:
        x0 = leader_state(self.t)[0]
        q = np.concatenate([x0[:, None], self.x["q"]], 1)
        tip = self.arm.forward_kinematics(np.nan_to_num(q))
        return tip + self._draw_bases()

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from .manipulator_consensus_draw import draw_arms

        draw_arms(ax, self._arm_points(env_id), self._draw_bases(), float(self.arm.lengths.sum()), trail)
        err = float(np.nan_to_num(np.abs(self.sample.e[env_id]).max(), nan=np.inf))
        k = int(self.network.index_at(self.t[env_id]))
        ax.set_title(f"manipulator consensus  t = {self.t[env_id]:.3f} s  graph {k}  "
                     f"max|q - x0| = {err:.2e} rad", fontsize=8)


def _largest(values: np.ndarray) -> float | None:
    """``max |values|`` over followers and joints; None before the report time."""
    return None if np.isnan(values).all() else float(np.nanmax(np.abs(values)))


def _table(values: np.ndarray) -> list | None:
    """The signed values ``[follower][joint]``; None before the report time."""
    return None if np.isnan(values).all() else values.tolist()


def _rms(total: np.ndarray, count: Any) -> np.ndarray:
    """``sqrt(total / count)`` per channel (NaN without samples)."""
    return np.sqrt(total / count) if count > 0 else np.full(total.shape, np.nan)


__all__ = ["GRAPH_A", "GRAPH_B", "NEIGHBOUR_SLOT", "ManipulatorConsensus", "ManipulatorConsensusConfig",
           "ManipulatorConsensusParams", "PeriodInput", "Sample", "SampleReductions", "funnel_bound",
           "leader_state", "observation_layout", "paper_graphs", "time_scale_ratio"]
