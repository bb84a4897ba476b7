"""Output-feedback task-space synchronization of redundant 3-link arms over delayed links.

Paper: "Robust Output Feedback Synchronization of Redundant Manipulators in Task Space
with Time-varying Delays" (``shared/papers/003_7836d67a2f5d24a8.txt``); cleaned-up and
reconstructed equations in ``shared/papers/delayed_sync.md`` (the "spec").

``N`` planar 3R arms (horizontal plane, no gravity, viscous friction) move their
end-effectors (EE) along the same desired circle ``x_d(t)`` and synchronize them with
each other; only joint positions are measured. Plant (eq. 1; inertia (M1) and
Christoffel Coriolis (M2) through the shared :class:`mrenvs.robots.PlanarArm` with
``a = theta``, ``b12 = rho1``, ``b13 = rho2``, ``b23 = rho3``)::

    M_i(q) q'' + C_i(q, q') q' + F_di q' = tau_i,   x_i = b_i + FK_i(q_i)  (spec §3)
    x_d(t) = c + r [cos(w t), -sin(w t)],  c = (0.6, 0.9) m, r = 0.1 m, w = 1 rad/s

The bases ``b_i`` are those of spec §3.1 (the paper's circle is out of reach from a
common base). Agents ``arm_1 ... arm_N`` (``arm_i`` is the paper's robot ``i``).

**The environment owns sensing and network** (spec §5, §6, §14), so every policy gets
the same signals:

* the model-free linear filter of eqs. 3-5 for every arm, driven by ``e_i = x_d - x_i``
  only, realised exactly with zero-order hold over the control period (spec §6.2)::

      r_f = p - (k1 + 1) e                                                    (3)
      p'  = -(k1 + 1 + alpha) p + ((k1+1)^2 + alpha (k1+1) - (k1+1) + k2) e - e_f  (4)
      e_f' = -k3 e_f + r_f                                                    (5)

  The printed (4) ends in ``-e'`` (not measurable); it is read as ``-e_f`` (spec §6.1,
  the only reading consistent with (6), (9), (12) and (17)). ``filter_reading="literal"``
  is the ablation of spec §6.3: ``p' = -(k1+1+alpha) p + ((k1+1)^2 + alpha (k1+1) + alpha
  + k2) e``, ``r_f = p - (k1 + 2) e`` (the ``-e'`` term absorbed by ``p -> p + e``).
  Initial state ``r_f(0) = 0``, ``e_f(0) = 0``.
* the directed ring: arm ``i`` receives from arm ``i+1`` (``2 -> 1, 3 -> 2, ..., 1 -> N``;
  ``ring="reverse"``: from arm ``i-1``), reconstructed from the index convention of
  eq. 14 (spec §5.1). Each arm broadcasts ``m_j = (e_j, r_fj)``; the receiver sees
  ``m_j(t - T_ij(t))`` with the paper's delays (spec §5.2, §15)::

      T_12 = 0.10 + 0.06 sin(t),     T_23 = 0.12 + 0.05 sin(0.5 t),
      T_31 = 0.15 + 0.14 sin(0.3 t)  (N = 3; for N = 5: T_34 takes this law and
      T_45 = 0.10 + 0.06 sin(0.7 t), T_51 = 0.13 + 0.08 sin(0.4 t))

  i.e. edge ``k`` (into arm ``k``) uses law ``k mod 5`` of the list
  ``[T_12, T_23, T_31, T_45, T_51]``, which gives the paper's ring for ``N = 3`` and the
  five-arm ring of spec §15 for ``N = 5``. All delays are multiplied by ``delay_scale``.
  History buffers with linear interpolation and constant pre-history
  (:class:`mrenvs.network.delays.HistoryBuffer`, spec §5.3): every arm pushes its message
  for ``t_k`` before anyone reads, so no extrapolation is ever needed. Delay laws with a
  negative value or a rate ``|T'| >= 1`` are rejected (:class:`~mrenvs.network.delays.DelayError`,
  a :class:`~mrenvs.core.config.ConfigError`).

Observation of arm ``i`` (float32, 21 values; **no joint or EE velocity**, spec §14):

=======  =====================  =====================================================
index    quantity               meaning
=======  =====================  =====================================================
0-2      ``q_i``                joint angles (rad; ``q_1`` absolute, ``q_2, q_3`` relative)
3-4      ``x_i``                EE position, world frame (m)
5-6      ``e_i = x_d - x_i``    tracking error (m)
7-8      ``x_d(t)``             desired position (m)
9-10     ``x_d'(t)``            desired velocity (m/s) - of the reference, not the arm
11-12    ``x_d''(t)``           desired acceleration (m/s^2)
13-14    ``r_fi``               own filter output (eq. 3), the surrogate velocity error
15-16    ``e_fi``               own filter state (eq. 5)
17-18    ``e_j(t - T_ij(t))``   delayed tracking error of the in-neighbour ``j``
19-20    ``r_fj(t - T_ij(t))``  delayed filter output of the in-neighbour ``j``
=======  =====================  =====================================================

Bounds (values saturate there): ``|q| <= 4 pi``, positions 3 m, errors 4 m, ``x_d``
10 m, ``x_d'`` 50 m/s, ``x_d''`` 500 m/s^2, ``r_f`` 100 m/s, ``e_f`` 10 m.
``env.public.params.obs_index`` names these slices.

**Privileged data** (not in observations): ``infos[agent]["privileged"]`` of the
PettingZoo faces holds ``dq`` (joint velocities), ``dx`` (EE velocity), ``x``,
``neighbour_e``/``neighbour_r_f`` (the in-neighbour's *undelayed* message),
``neighbour_x``, ``delay`` ``T_ij(t)`` and ``theta`` (true parameters). Batched:
``task.privileged()`` (``env.unwrapped.sim.task`` on the Gymnasium faces).

Action of arm ``i``: joint torques ``tau_i`` (3), normalised to ``[-1, 1]`` and mapped
linearly onto ``[-torque_limit, torque_limit]`` N m (default 25 N m, spec §11: the expert
peaks at about 11 N m). Out-of-range actions are clipped. The torque is held over the
env step (zero-order hold).

Timing: the control (sensing) period is ``control_dt`` (1 ms). ``action_repeat = k`` holds
each action for ``k`` control periods: one env step is ``dt = k control_dt``, and the plant
(RK4, ``substeps`` steps per control period), the filter, the message histories and
the metrics still run every control period. The plant is integrated by the task itself
(inside ``post_step``, with :func:`mrenvs.core.integrator.integrate`), so that sensing runs
between the repeats; ``dt`` is derived (leave it unset, or equal to
``control_dt * action_repeat``).

Reward of arm ``i`` per control period, summed over the env step (spec §13)::

    -control_dt [ (|e_i| / 0.01)^2 + (|e_i - e_j^D| / 0.005)^2 + (s_i / 0.05)^2
                  + effort_weight |tau_i|^2 ],   s_i = q_i3 - q_i2 + 0.5 q_i1

Per-step metrics (``infos[agent]["metrics"]``): ``tracking_error`` ``|e_i|`` (m),
``sync_error`` ``|e_i(t) - e_j(t - T_ij(t))|`` on the edge into arm ``i`` (m),
``ee_distance`` ``|x_i - x_j|`` to the in-neighbour (m, privileged physical disagreement),
``max_pair_distance`` (largest ``|x_i - x_k|`` over all pairs, m), ``subtask_error``
``s_i`` (rad), ``torque_norm`` ``|tau_i|`` (N m), ``delay`` ``T_ij(t)`` (s).

Episode summary (``infos[agent]["episode"]`` at the last step; spec §13), RMS and max over
the last ``metric_window`` seconds (10 s) of the horizon: ``rms_tracking_error`` (worst
arm) and per arm, ``rms_sync_error`` (worst edge) and per edge, ``rms_subtask_error``
(worst arm) and per arm, ``rms_ee_distance`` per pair, ``max_*`` counterparts, effort
(``max_torque`` per joint, ``rms_torque``, ``torque_energy`` = integral of ``|tau_i|^2``),
event times ``t_meet`` (first time the max pairwise EE distance < 0.05 m), ``t_track``
(first time the max tracking error < 0.05 m), ``meet_before_track``, and the failure flag.

Termination: failure (spec §11) - a non-finite state, ``|q_i'| > max_joint_speed``
(50 rad/s) or ``sigma_min(J_i) < min_singular_value`` (0.02 m); the summary flags it.
(The spec says "truncate and flag"; a failure is a termination here, as in RL usage.)
Truncation: ``episode_time`` (25 s) or ``max_cycles`` env steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

========================  ===============  ================================================
key                       default          meaning
========================  ===============  ================================================
``n_agents``              3                number of arms, >= 2 (see "More arms")
``ring``                  "paper"          "paper": ``i+1 -> i``; "reverse": ``i-1 -> i``
``delay_scale``           1.0              ``T_ij -> c T_ij``; a tuple gives one scale per
                                           env of a batched simulator (variant sweeps)
``delays``                None             ``((T0, A, w), ...)`` per edge, ``T = T0 + A sin(w t)``;
                                           None: the paper's laws (above)
``filter_reading``        "reconstructed"  or "literal" (spec §6.3 ablation)
``estimate``              "under"          published model ``theta_hat = (1 - eps) theta``;
                                           "over": ``(1 + eps) theta``; "exact"
``estimate_error``        None             ``eps`` per arm; None: 0.20, 0.30, 0.15 (paper),
                                           0.25, 0.10 (arms 4, 5), cycled
``k1, k2, k3, alpha``     0.5, 2, 50, 15   filter gains (Table I)
``torque_limit``          25.0             action bound (N m)
``init_noise_deg``        0.0              uniform joint noise on ``q(0)`` (deg; draws with
                                           ``sigma_min(J) < 0.1`` m are rejected), 0: the
                                           spec's evaluation configuration
``center``                (0.6, 0.9)       centre of the desired circle (m)
``radius``                0.1              its radius (m)
``omega``                 1.0              its rate (rad/s, clockwise)
``control_dt``            0.001            control / sensing period (s)
``action_repeat``         1                control periods per env step
``dt``                    derived          env step, ``control_dt * action_repeat``
``substeps``              1                RK4 steps per control period
``metric_window``         10.0             RMS window at the end of the horizon (s)
``effort_weight``         0.01             reward weight of ``|tau|^2``
``max_joint_speed``       50.0             failure threshold (rad/s)
``min_singular_value``    0.02             failure threshold (m)
``episode_time``          25.0             seconds
``max_cycles``            None             episode length in env steps (overrides it)
========================  ===============  ================================================

Public parameters (``env.public.params``, :class:`DelayedSyncParams`): link lengths,
bases, the published (wrong) parameter estimates ``theta_hat`` in the order
``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]`` (eq. M3), the filter gains,
the sub-task vector, the in-neighbour of every arm, the observation layout. The true
parameters are privileged.

Global state (``state()``, for centralised critics): per arm ``q, q', x, e, r_f, e_f``
(velocities included: privileged) and ``cos, sin`` of the reference phase.

Deviations from the spec and project choices:

* Control period 1 ms by default (the issue; spec §11 suggests 10 ms, which is
  ``action_repeat=10`` here and gives the same transient).
* A failure terminates the episode (spec §11: "truncate and flag"); it is flagged in the
  summary either way.
* ``delay_scale`` may be a tuple with one scale per env of a batch (variant sweeps in one
  simulator); the per-step metrics are instantaneous, the RMS values, maxima and event
  times are in the episode summary.
* The literal-filter ablation (spec §6.3) keeps the ``(k1 + 1)`` of the ``nu`` bracket of
  (13) as the spec prescribes (only ``zeta`` changes). Its steady-state tracking RMS is
  within 10 % of the default for the worst arm but 12-14 % lower for arms 1 and 3 (the
  spec says "within 10 %"); its meet time (1.27 s) matches.

Initial state (spec §10): at rest, ``q(0) = (20, 90, 60), (20, 70, 70), (10, 50, 70)`` deg.

More arms (project choice): arms 4 and 5 are those of spec §15 (Table I data of robots 1
and 2, ``eps`` 0.25, 0.10, bases (0.60, 1.30), (1.05, 0.95), ``q(0) = (-115, 70, 110)``,
``(-10, -95, -105)`` deg). ``N = 2`` uses arms 1 and 2. For ``N > 5``, arm ``k`` copies arm
``r = ((k - 1) mod 5) + 1`` rotated about the circle centre by
``beta = 2 pi m / ceil(N / 5)``, ``m = (k - 1) // 5`` (base rotated, ``beta`` added to
``q_1``): the circle maps onto itself, so reach and conditioning are those of arm ``r``
(the sub-task starts ``beta / 2`` rad further from its optimum; not a paper case).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core.config import ConfigError, TaskConfig, check_choice, check_int, check_positive
from ..core.integrator import State, integrate
from ..core.linalg import reduce_short_axis
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import finite_or_replaced
from ..network.delays import HistoryBuffer, SinusoidalDelays
from ..robots.arm import PlanarArm

# ---- spec §9, §3.1, §10, §15 -----------------------------------------------------------
#: Table I per robot: rho1..3, theta1..3 (kg m^2), Jd1..3 (N m s), l1..3 (m).
TABLE_I = np.array([
    [0.4752, 0.12, 0.108, 1.2684, 0.3884, 0.045, 5.3, 2.4, 1.1, 0.2, 0.25, 0.25],
    [0.32, 0.0819, 0.0725, 0.8528, 0.2587, 0.0304, 4.6, 1.9, 0.8, 0.3, 0.3, 0.3],
    [0.5666, 0.1594, 0.1442, 1.4993, 0.485, 0.0626, 4.8, 1.6, 1.2, 0.25, 0.35, 0.25],
])
#: Robots 1-5 (4 and 5 of spec §15 reuse the data of robots 1 and 2).
ROBOT_DATA = TABLE_I[[0, 1, 2, 0, 1]]
BASES = np.array([(0.60, 0.50), (0.95, 0.55), (0.25, 0.55), (0.60, 1.30), (1.05, 0.95)])
Q0_DEG = np.array([(20, 90, 60), (20, 70, 70), (10, 50, 70), (-115, 70, 110), (-10, -95, -105)],
                  dtype=float)
ESTIMATE_ERROR = np.array([0.20, 0.30, 0.15, 0.25, 0.10])
#: Delay laws (T0, A, w) of the edges into arms 1..5 (spec §5.2, §15).
DELAY_LAWS = np.array([(0.10, 0.06, 1.0), (0.12, 0.05, 0.5), (0.15, 0.14, 0.3),
                       (0.10, 0.06, 0.7), (0.13, 0.08, 0.4)])
#: Sub-task ``g(q) = -2 s(q) 1``, ``s = S^T q`` (spec §4).
SUBTASK_S = np.array([0.5, -1.0, 1.0])
#: Event thresholds (spec §13) and reward normalizers (the expert's steady-state levels).
MEET_DISTANCE = 0.05
TRACK_DISTANCE = 0.05
REWARD_SCALES = (0.01, 0.005, 0.05)

OBS_FIELDS: tuple[tuple[str, int, float], ...] = (
    ("q", 3, 4 * math.pi), ("x", 2, 3.0), ("e", 2, 4.0), ("xd", 2, 10.0), ("xd_dot", 2, 50.0),
    ("xd_ddot", 2, 500.0), ("r_f", 2, 100.0), ("e_f", 2, 10.0), ("neighbour_e", 2, 4.0),
    ("neighbour_r_f", 2, 100.0),
)


def _obs_index() -> dict[str, slice]:
    index, start = {}, 0
    for name, size, _ in OBS_FIELDS:
        index[name] = slice(start, start + size)
        start += size
    return index


OBS_INDEX = _obs_index()
OBS_DIM = sum(size for _, size, _ in OBS_FIELDS)


@dataclasses.dataclass(frozen=True)
class DelayedSyncConfig(TaskConfig):
    n_agents: int = 3
    ring: str = "paper"
    delay_scale: float | tuple[float, ...] = 1.0
    delays: tuple[tuple[float, float, float], ...] | None = None
    filter_reading: str = "reconstructed"
    estimate: str = "under"
    estimate_error: tuple[float, ...] | None = None
    k1: float = 0.5
    k2: float = 2.0
    k3: float = 50.0
    alpha: float = 15.0
    torque_limit: float = 25.0
    init_noise_deg: float = 0.0
    center: tuple[float, float] = (0.6, 0.9)
    radius: float = 0.1
    omega: float = 1.0
    control_dt: float = 0.001
    action_repeat: int = 1
    dt: float | None = None  # type: ignore[assignment]  # derived: control_dt * action_repeat
    substeps: int = 1
    metric_window: float = 10.0
    effort_weight: float = 0.01
    max_joint_speed: float = 50.0
    min_singular_value: float = 0.02

    def __post_init__(self) -> None:
        check_positive(self, "control_dt")
        check_int(self, "action_repeat", 1)
        if self.dt is None:
            object.__setattr__(self, "dt", self.control_dt * self.action_repeat)
        super().__post_init__()

    def validate(self) -> None:
        super().validate()
        if abs(self.dt - self.control_dt * self.action_repeat) > 1e-12 * max(1.0, self.dt):
            raise ConfigError(
                f"dt ({self.dt!r}) is the env step control_dt * action_repeat "
                f"({self.control_dt!r} * {self.action_repeat!r}); leave dt unset and choose "
                f"action_repeat")
        check_int(self, "n_agents", 2)
        check_choice(self, "ring", ("paper", "reverse"))
        check_choice(self, "filter_reading", ("reconstructed", "literal"))
        check_choice(self, "estimate", ("under", "over", "exact"))
        check_positive(self, "k1", "k2", "k3", "alpha", "torque_limit", "radius", "metric_window",
                       "max_joint_speed", "min_singular_value")
        for name in ("init_noise_deg", "effort_weight"):
            v = getattr(self, name)
            if not _is_number(v) or v < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, got {v!r}")
        if not _is_number(self.omega):
            raise ConfigError(f"omega must be a finite number, got {self.omega!r}")
        if not (isinstance(self.center, (tuple, list)) and len(self.center) == 2
                and all(_is_number(c) for c in self.center)):
            raise ConfigError(f"center must be a pair of finite numbers, got {self.center!r}")
        scales = self.delay_scales()
        if not scales or not all(_is_number(c) and c >= 0 for c in scales):
            raise ConfigError(f"delay_scale must be a finite number >= 0 or a non-empty tuple of "
                              f"them, got {self.delay_scale!r}")
        if self.estimate_error is not None:
            eps = self.estimate_error
            if not (isinstance(eps, (tuple, list)) and len(eps) == self.n_agents
                    and all(_is_number(v) and 0 <= v < 1 for v in eps)):
                raise ConfigError(f"estimate_error must be a tuple of n_agents = {self.n_agents} "
                                  f"numbers in [0, 1), got {eps!r}")
        if self.delays is not None:
            laws = self.delays
            if not (isinstance(laws, (tuple, list)) and len(laws) == self.n_agents and all(
                    isinstance(d, (tuple, list)) and len(d) == 3 and all(_is_number(v) for v in d)
                    for d in laws)):
                raise ConfigError(f"delays must be n_agents = {self.n_agents} triples (T0, A, w), "
                                  f"got {laws!r}")
        self.delay_laws()  # raises DelayError (a ConfigError) on T < 0 or |T'| >= 1

    def delay_scales(self) -> tuple[float, ...]:
        c = self.delay_scale
        return tuple(c) if isinstance(c, (tuple, list)) else (c,)

    def delay_laws(self, num_envs: int | None = None) -> SinusoidalDelays:
        """The edge delays (validated); ``num_envs`` checks a per-env ``delay_scale``."""
        laws = np.asarray(self.delays, dtype=float) if self.delays is not None else \
            DELAY_LAWS[np.arange(self.n_agents) % len(DELAY_LAWS)]
        scale = np.asarray(self.delay_scales(), dtype=float)
        if num_envs is not None:
            if isinstance(self.delay_scale, (tuple, list)):
                if len(scale) != num_envs:
                    raise ConfigError(f"delay_scale has {len(scale)} entries but the simulator "
                                      f"has num_envs = {num_envs}")
            else:
                scale = np.full(num_envs, scale[0])
        return SinusoidalDelays(laws[:, 0], laws[:, 1], laws[:, 2], scale=scale)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclasses.dataclass(frozen=True)
class DelayedSyncParams:
    """Public parameters: what the paper's controller may know (spec §9, §14).

    ``theta_hat`` ``(N, 9)`` is the published (wrong) model in the order of eq. M3,
    ``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]``; link lengths and
    bases are exact. ``in_neighbour[i]`` is the arm whose delayed message arm ``i``
    receives (observation entries 17-20). ``filter_reading`` tells which filter the
    environment computes.
    """

    n_agents: int
    link_lengths: np.ndarray
    bases: np.ndarray
    theta_hat: np.ndarray
    estimate: str
    estimate_error: np.ndarray
    k1: float
    k2: float
    k3: float
    alpha: float
    subtask_vector: np.ndarray
    in_neighbour: np.ndarray
    filter_reading: str
    torque_limit: float
    center: np.ndarray
    radius: float
    omega: float
    control_dt: float
    action_repeat: int
    obs_index: dict[str, slice]


def arm_setup(n_agents: int) -> dict[str, np.ndarray]:
    """Per-arm data ``(N, ...)``: Table I rows, bases, ``q(0)`` (rad), ``eps`` (see module docs)."""
    k = np.arange(n_agents)
    r = k % 5
    m = k // 5
    beta = 2 * np.pi * m / math.ceil(n_agents / 5)
    rel = BASES[r] - np.array([0.6, 0.9])
    c, s = np.cos(beta), np.sin(beta)
    bases = np.array([0.6, 0.9]) + np.stack([c * rel[:, 0] - s * rel[:, 1],
                                             s * rel[:, 0] + c * rel[:, 1]], -1)
    q0 = np.deg2rad(Q0_DEG[r])
    q0[:, 0] += beta
    return {"data": ROBOT_DATA[r], "bases": bases, "q0": q0, "eps": ESTIMATE_ERROR[r]}


#: Columns of :meth:`PlanarArm.regressor` (order ``[a, b12, b13, b23, fd, c]``) that give
#: eq. M3's ``Y`` in the order ``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]``.
REGRESSOR_COLUMNS = np.array([3, 4, 5, 0, 1, 2, 6, 7, 8])


def make_arm(theta: np.ndarray, lengths: np.ndarray, bases: np.ndarray | None = None) -> PlanarArm:
    """A batched :class:`PlanarArm` from parameter rows ``(..., 9)`` in the order of eq. M3
    (``a = theta``, ``b12 = rho1``, ``b13 = rho2``, ``b23 = rho3``; spec §2.3)."""
    theta = np.asarray(theta, dtype=float)
    coupling = np.zeros(theta.shape[:-1] + (3, 3))
    coupling[..., 0, 1], coupling[..., 0, 2], coupling[..., 1, 2] = \
        theta[..., 0], theta[..., 1], theta[..., 2]
    return PlanarArm(inertia=theta[..., 3:6], coupling=coupling, link_lengths=lengths,
                     friction=theta[..., 6:9], base=bases)


def filter_matrices(k1: float, k2: float, k3: float, alpha: float,
                    reading: str = "reconstructed") -> tuple[np.ndarray, np.ndarray, float]:
    """Continuous filter per task coordinate: ``w' = A_f w + B_f e``, ``r_f = w_0 - c e``
    with ``w = [p, e_f]`` (spec §6.2; ``reading="literal"``: spec §6.3). Returns
    ``(A_f, B_f, c)``."""
    a1 = k1 + 1.0
    if reading == "reconstructed":
        c = a1
        c1 = a1**2 + alpha * a1 - a1 + k2                        # eq. 4
        af = np.array([[-(a1 + alpha), -1.0], [1.0, -k3]])       # eqs. 4, 5
    else:
        c = k1 + 2.0
        c1 = a1**2 + alpha * a1 + alpha + k2                      # spec §6.3
        af = np.array([[-(a1 + alpha), 0.0], [1.0, -k3]])
    bf = np.array([c1, -c])                                       # e_f' = -k3 e_f + p - c e
    return af, bf, c


def zoh(af: np.ndarray, bf: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization ``A_d = e^(A_f h)``, ``B_d = A_f^-1 (A_d - I) B_f``."""
    from scipy.linalg import expm

    ad = expm(af * h)
    bd = np.linalg.solve(af, (ad - np.eye(2)) @ bf)
    return ad, bd


class DelayedSync(Task):
    __doc__ = __doc__
    name = "delayed_sync"
    version = 0
    Config = DelayedSyncConfig
    default_episode_time = 25.0
    render_fps = 25

    def __init__(self, config: DelayedSyncConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        n, e = config.n_agents, num_envs
        setup = arm_setup(n)
        data = setup["data"]
        self.theta = data[:, :9].copy()
        self.lengths = data[:, 9:12].copy()
        self.bases = setup["bases"]
        self.q0 = setup["q0"]
        eps = setup["eps"] if config.estimate_error is None else np.asarray(config.estimate_error, float)
        factor = {"under": 1 - eps, "over": 1 + eps, "exact": np.ones(n)}[config.estimate]
        self.arm = make_arm(self.theta, self.lengths, self.bases)
        self.agents = [f"arm_{k + 1}" for k in range(n)]
        shift = 1 if config.ring == "paper" else -1
        self.in_neighbour = (np.arange(n) + shift) % n
        self.center = np.asarray(config.center, dtype=float)
        self.params = DelayedSyncParams(
            n_agents=n, link_lengths=self.lengths.copy(), bases=self.bases.copy(),
            theta_hat=self.theta * factor[:, None], estimate=config.estimate,
            estimate_error=np.asarray(eps, dtype=float), k1=config.k1, k2=config.k2, k3=config.k3,
            alpha=config.alpha, subtask_vector=SUBTASK_S.copy(), in_neighbour=self.in_neighbour.copy(),
            filter_reading=config.filter_reading, torque_limit=config.torque_limit,
            center=self.center.copy(), radius=config.radius, omega=config.omega,
            control_dt=config.control_dt, action_repeat=config.action_repeat, obs_index=dict(OBS_INDEX),
        )
        self.act_high = np.full(3, float(config.torque_limit))
        self.act_low = -self.act_high
        bound = np.concatenate([np.full(size, b) for _, size, b in OBS_FIELDS]).astype(np.float32)
        self.obs_high, self.obs_low = bound, -bound
        per = np.array([4 * math.pi] * 3 + [100.0] * 3 + [3.0] * 2 + [4.0] * 2 + [100.0] * 2
                       + [10.0] * 2, np.float32)
        self.state_high = np.concatenate([np.tile(per, n), [1.0, 1.0]]).astype(np.float32)
        self.state_low = -self.state_high
        # network
        self.delays = config.delay_laws(num_envs)
        self.history = HistoryBuffer(e, n, 4, config.control_dt, self.delays.max_delay)
        af, bf, self.c_rf = filter_matrices(config.k1, config.k2, config.k3, config.alpha,
                                            config.filter_reading)
        self.Ad, self.Bd = zoh(af, bf, config.control_dt)
        # state: the task integrates its plant itself (see module docs), the sim sees none
        self.x: State = {}
        self.s = np.zeros((e, n, 6))
        self.p = np.zeros((e, n, 2))
        self.ef = np.zeros((e, n, 2))
        self.u = np.zeros((e, n, 3))
        self._clock = np.zeros(e)  # time of the current sensing instant
        self._period = np.zeros(e, dtype=np.int64)  # control periods since reset
        self._reward = np.zeros((e, n))
        horizon = config.max_cycles if config.max_cycles is not None else \
            max(1, int(round((config.episode_time or self.default_episode_time) / config.dt)))
        self.horizon = horizon * config.dt
        self.window_start = max(0.0, self.horizon - config.metric_window) - 1e-9
        # drawing: EE paths every 10 ms, in float32 (a picture needs no more; at 8192 envs
        # and 20 s the float64 paths alone took 790 MiB)
        self._path_every = max(1, int(round(0.01 / config.control_dt)))
        self._path_len = int(math.ceil(self.horizon / (self._path_every * config.control_dt))) + 2
        self._paths = np.zeros((e, self._path_len, n, 2), dtype=np.float32)
        self._path_count = np.zeros(e, dtype=np.int64)
        self._ticks = np.zeros(e, dtype=np.int64)
        # assembled in place, in float32 (BatchedSim copies it out; the cast rounds as astype)
        self._obs = np.zeros((e, n, OBS_DIM), dtype=np.float32)
        self._init_accumulators()

    # ---- reset -------------------------------------------------------------
    def initial_q(self, rng: np.random.Generator) -> np.ndarray:
        """``q(0)`` (spec §10), with optional uniform noise (reject ``sigma_min(J) < 0.1``)."""
        noise = self.config.init_noise_deg
        if noise == 0:
            return self.q0.copy()
        for _ in range(1000):
            q = self.q0 + np.deg2rad(rng.uniform(-noise, noise, size=self.q0.shape))
            if sigma_min(self.arm.jacobian(q)).min() >= 0.1:
                return q
        raise RuntimeError("could not draw an initial configuration with sigma_min(J) >= 0.1 m")

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        q = np.stack([self.initial_q(rng) for rng in rngs])
        self.s[env_ids] = 0.0
        self.s[env_ids, :, :3] = q
        self.u[env_ids] = 0.0
        self._clock[env_ids] = 0.0
        self._period[env_ids] = 0
        self._reward[env_ids] = 0.0
        x = self.arm.forward_kinematics(q)
        e0 = self.desired(np.zeros(len(env_ids)))[0][:, None, :] - x
        self.p[env_ids] = self.c_rf * e0  # r_f(0) = 0
        self.ef[env_ids] = 0.0
        self.history.reset(env_ids, np.concatenate([e0, np.zeros_like(e0)], axis=-1))  # m_j(0)
        self._ticks[env_ids] = 0
        self._path_count[env_ids] = 0
        self._reset_accumulators(env_ids)
        self._measure()
        self._receive()
        self._accumulate(env_ids)

    # ---- reference and sensing --------------------------------------------
    def desired(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x_d, x_d', x_d''`` at times ``t`` ``(E,)``, each ``(E, 2)`` (spec §4)."""
        cfg = self.config
        w, r = cfg.omega, cfg.radius
        c, s = cos_sin(w * t)
        xd = self.center + r * np.stack([c, -s], -1)
        return xd, r * w * np.stack([-s, -c], -1), r * w * w * np.stack([-c, s], -1)

    def _measure(self) -> None:
        """Measure at ``self._clock``: EE position, errors, filter output (eq. 3), Jacobian."""
        q = self.s[..., :3]
        self.xd, self.xd_dot, self.xd_ddot = self.desired(self._clock)
        self.jac = jac = self.arm.jacobian(q)
        # FK from the Jacobian's first column: x - b = (J[1, 0], -J[0, 0]) (spec §3.2)
        self.x_ee = self.bases + np.stack([jac[..., 1, 0], -jac[..., 0, 0]], axis=-1)
        self.e = self.xd[:, None, :] - self.x_ee
        self.rf = self.p - self.c_rf * self.e                                  # eq. 3

    def _receive(self) -> None:
        """Read the in-neighbours' messages ``(e_j, r_fj)(t - T_ij(t))`` (spec §5.3)."""
        self.delay_now = self.delays(self._clock)                              # (E, N)
        msg = self.history.read(self.in_neighbour, self.delay_now)
        self.nbr_e, self.nbr_rf = msg[..., :2], msg[..., 2:]

    def _control_period(self) -> None:
        """One control period under the held torque: plant, filter, then at the new
        instant measure, push every arm's message, and only then receive."""
        cfg = self.config
        h = cfg.control_dt
        e_held = self.e
        self.s = integrate(self._rhs, self._clock, {"s": self.s}, h, cfg.substeps)["s"]
        p, ef = self.p, self.ef
        ad, bd = self.Ad, self.Bd
        self.p = ad[0, 0] * p + ad[0, 1] * ef + bd[0] * e_held                # ZOH of eqs. 4-5
        self.ef = ad[1, 0] * p + ad[1, 1] * ef + bd[1] * e_held
        self._period += 1
        self._clock = self._period * h  # no drift from repeated addition
        self._measure()
        self.history.push((self.e, self.rf))
        self._receive()

    def _rhs(self, t: np.ndarray, x: State) -> State:
        return {"s": self.arm.derivative(x["s"], self.u)}                         # eq. 1

    # ---- hooks ---------------------------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        self.u = action

    def derivative(self, t: np.ndarray, x: State) -> State:
        """The simulator integrates nothing (``x`` is empty): the plant is advanced per
        control period in :meth:`post_step`, with the sensing in between (module docs)."""
        if "s" in x:
            return self._rhs(t, x)
        return {}

    def post_step(self) -> None:
        self._reward[:] = 0.0
        for _ in range(self.config.action_repeat):
            self._control_period()
            self._accumulate(slice(None))

    # ---- accumulators -----------------------------------------------------------
    def _init_accumulators(self) -> None:
        e, n = self.num_envs, self.n_agents
        # channels: 0 tracking |e_i|^2, 1 delayed sync |e_i - e_j^D|^2, 2 sub-task s_i^2
        self._sq = np.zeros((e, n, 3))       # windowed sums
        self._max_sq = np.zeros((e, n, 3))   # windowed maxima
        self._sq_pair = np.zeros((e, n, n))
        self._count = np.zeros(e)
        self._t_meet = np.full(e, np.nan)
        self._t_track = np.full(e, np.nan)
        self._tau_max = np.zeros((e, n, 3))
        self._tau_sq = np.zeros((e, n))
        self._steps = np.zeros(e)
        self._dq_max_sq = np.zeros(e)
        self._sigma_min = np.full(e, np.inf)
        self._failed = np.zeros(e, dtype=bool)
        self._fail_reason = np.zeros(e, dtype=np.int64)

    def _reset_accumulators(self, env_ids: np.ndarray) -> None:
        for arr in (self._sq, self._max_sq, self._sq_pair, self._count, self._tau_max, self._tau_sq,
                    self._steps, self._dq_max_sq):
            arr[env_ids] = 0.0
        self._t_meet[env_ids] = np.nan
        self._t_track[env_ids] = np.nan
        self._sigma_min[env_ids] = np.inf
        self._failed[env_ids] = False
        self._fail_reason[env_ids] = 0

    def errors(self) -> dict[str, np.ndarray]:
        """Current error signals (spec §13): norms ``(E, N)``, pair distances ``(E, N, N)``."""
        d = self.e - self.nbr_e
        return {"track": np.sqrt(planar_norm_sq(self.e)), "sync": np.sqrt(planar_norm_sq(d)),
                "pair": np.sqrt(ee_pair_sq(self.x_ee)), "s": subtask_error(self.s)}

    def _accumulate(self, rows: Any) -> None:
        """Update the episode statistics at the current instant for the envs ``rows``."""
        cfg = self.config
        t = self._clock[rows]
        e, d = self.e[rows], self.e[rows] - self.nbr_e[rows]
        state = self.s[rows]
        sub = subtask_error(state)
        sq = np.empty(sub.shape + (3,))                                             # (R, N, 3)
        sq[..., 0] = planar_norm_sq(e)
        sq[..., 1] = planar_norm_sq(d)
        np.multiply(sub, sub, out=sq[..., 2])
        w = (t > self.window_start).astype(float)
        self._sq[rows] += w[:, None, None] * sq
        self._max_sq[rows] = np.maximum(self._max_sq[rows], w[:, None, None] * sq)
        pair_sq = ee_pair_sq(self.x_ee[rows])
        self._sq_pair[rows] += w[:, None, None] * pair_sq
        self._count[rows] += w
        met = reduce_short_axis(np.maximum, pair_sq, (1, 2)) < MEET_DISTANCE**2
        self._t_meet[rows] = np.where(np.isnan(self._t_meet[rows]) & met, t, self._t_meet[rows])
        tracked = reduce_short_axis(np.maximum, sq[..., 0], 1) < TRACK_DISTANCE**2
        self._t_track[rows] = np.where(np.isnan(self._t_track[rows]) & tracked, t, self._t_track[rows])
        dq = state[..., 3:]
        speed_sq = reduce_short_axis(np.maximum, joint_speed_sq(dq), 1)
        self._dq_max_sq[rows] = np.maximum(self._dq_max_sq[rows], speed_sq)
        smin = reduce_short_axis(np.minimum, sigma_min(self.jac[rows]), 1)
        self._sigma_min[rows] = np.minimum(self._sigma_min[rows], smin)
        finite = np.isfinite(speed_sq)
        bad = ~finite | (speed_sq > cfg.max_joint_speed**2) | (smin < cfg.min_singular_value)
        if bad.any():  # rare: record the first reason (1 non-finite, 2 speed, 3 singularity)
            reason = np.where(~finite, 1, np.where(speed_sq > cfg.max_joint_speed**2, 2,
                                                   np.where(bad, 3, 0)))
            new = bad & ~self._failed[rows]
            self._fail_reason[rows] = np.where(new, reason, self._fail_reason[rows])
            self._failed[rows] |= bad
        if isinstance(rows, slice):  # a control period under the held torque
            tau = self.u
            self._tau_max = np.maximum(self._tau_max, np.abs(tau))
            tau_sq = reduce_short_axis(np.add, tau * tau, -1)
            self._tau_sq += tau_sq
            self._steps += 1.0
            a, b, c = REWARD_SCALES
            self._reward -= cfg.control_dt * (sq[..., 0] / a**2 + sq[..., 1] / b**2 + sq[..., 2] / c**2
                                              + cfg.effort_weight * tau_sq)
            self._ticks += 1
            rec = (self._ticks % self._path_every) == 0
            if rec.any():
                idx = np.flatnonzero(rec)
                slot = np.minimum(self._path_count[idx], self._path_len - 1)
                self._paths[idx, slot] = self.x_ee[idx]
                self._path_count[idx] += 1
        else:
            idx = np.arange(self.num_envs)[rows]
            self._paths[idx, 0] = self.x_ee[idx]
            self._path_count[idx] = 1

    # ---- observation, reward, metrics ------------------------------------------
    def observe(self) -> np.ndarray:
        obs, at = self._obs, OBS_INDEX
        for name, value in (("q", self.s[..., :3]), ("x", self.x_ee), ("e", self.e), ("r_f", self.rf),
                            ("e_f", self.ef), ("neighbour_e", self.nbr_e),
                            ("neighbour_r_f", self.nbr_rf)):
            obs[..., at[name]] = value
        for name, value in (("xd", self.xd), ("xd_dot", self.xd_dot), ("xd_ddot", self.xd_ddot)):
            obs[..., at[name]] = value[:, None]
        return finite_or_replaced(obs, nan=0.0)

    def reward(self) -> np.ndarray:
        return self._reward.copy()

    def terminated(self) -> np.ndarray:
        return np.repeat(self._failed[:, None], self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        err = self.errors()
        pair = err["pair"]
        nbr = self.in_neighbour
        return {
            "tracking_error": err["track"],
            "sync_error": err["sync"],
            "ee_distance": pair[:, np.arange(self.n_agents), nbr],
            "max_pair_distance": np.repeat(reduce_short_axis(np.maximum, pair, (1, 2))[:, None],
                                           self.n_agents, axis=1),
            "subtask_error": err["s"],
            "torque_norm": np.sqrt(reduce_short_axis(np.add, self.u * self.u, -1)),
            "delay": self.delay_now.copy(),
        }

    def privileged(self) -> dict[str, np.ndarray]:
        """What the observation leaves out (spec §14), batched ``(E, N, ...)``."""
        dq = self.s[..., 3:]
        nbr = self.in_neighbour
        return {
            "dq": dq.copy(),
            "dx": (self.jac @ dq[..., None])[..., 0],
            "x": self.x_ee.copy(),
            "neighbour_e": self.e[:, nbr].copy(),
            "neighbour_r_f": self.rf[:, nbr].copy(),
            "neighbour_x": self.x_ee[:, nbr].copy(),
            "delay": self.delay_now.copy(),
            "theta": np.broadcast_to(self.theta, (self.num_envs,) + self.theta.shape).copy(),
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        i = env_id
        n = self.n_agents
        count = max(self._count[i], 1.0)
        # an episode that ended before the metric window has no window statistics: nan -> None
        empty = np.nan if self._count[i] == 0 else 1.0
        rms = np.sqrt(self._sq[i] / count) * empty     # (N, 3): tracking, sync, sub-task
        peak = np.sqrt(self._max_sq[i]) * empty
        pair_rms = np.sqrt(self._sq_pair[i] / count) * empty
        iu = np.triu_indices(n, 1)
        steps = max(self._steps[i], 1.0)
        t_meet, t_track = self._t_meet[i], self._t_track[i]
        edges = [f"{self.agents[j]}->{self.agents[k]}" for k, j in enumerate(self.in_neighbour)]
        reasons = {0: None, 1: "non-finite state", 2: "joint speed", 3: "singularity"}

        def opt(v: float) -> float | None:
            return None if np.isnan(v) else float(v)

        return {
            "time": float(self._clock[i]),
            "window": [float(max(0.0, self.window_start)), float(self.horizon)],
            "rms_tracking_error": opt(rms[:, 0].max()),
            "rms_tracking_error_per_arm": [opt(v) for v in rms[:, 0]],
            "max_tracking_error": opt(peak[:, 0].max()),
            "rms_sync_error": opt(rms[:, 1].max()),
            "rms_sync_error_per_edge": [opt(v) for v in rms[:, 1]],
            "edges": edges,
            "max_sync_error": opt(peak[:, 1].max()),
            "rms_subtask_error": opt(rms[:, 2].max()),
            "rms_subtask_error_per_arm": [opt(v) for v in rms[:, 2]],
            "max_subtask_error": opt(peak[:, 2].max()),
            "rms_ee_distance_per_pair": [opt(v) for v in pair_rms[iu]],
            "max_torque": self._tau_max[i].tolist(),
            "rms_torque": np.sqrt(self._tau_sq[i] / steps).tolist(),
            "torque_energy": (self._tau_sq[i] * self.config.control_dt).tolist(),
            "t_meet": opt(t_meet),
            "t_track": opt(t_track),
            "meet_before_track": bool(not np.isnan(t_meet) and (np.isnan(t_track) or t_meet < t_track)),
            "max_joint_speed": float(np.sqrt(self._dq_max_sq[i])),
            "min_sigma_j": float(self._sigma_min[i]),
            "failed": bool(self._failed[i]),
            "failure": reasons[int(self._fail_reason[i])],
        }

    def global_state(self) -> np.ndarray:
        per = np.concatenate([self.s, self.x_ee, self.e, self.rf, self.ef], axis=-1)
        t = self._clock * self.config.omega
        return finite_or_replaced(np.concatenate(
            [per.reshape(self.num_envs, -1), np.cos(t)[:, None], np.sin(t)[:, None]], axis=-1))

    # ---- drawing ----------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.x_ee

    def joint_points(self, q: np.ndarray) -> np.ndarray:
        """Base, joints and EE of every arm, ``(..., N, 4, 2)``."""
        phi = np.cumsum(q, axis=-1)
        seg = self.lengths[..., None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        pts = np.cumsum(seg, axis=-2) + self.bases[:, None, :]
        base = np.broadcast_to(self.bases[:, None, :], pts[..., :1, :].shape)
        return np.concatenate([base, pts], axis=-2)

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from ..plotting import color

        draw_circle(ax, self.center, self.config.radius)
        count = int(min(self._path_count[env_id], self._path_len))
        path = self._paths[env_id, :count]
        pts = self.joint_points(self.s[env_id, :, :3])
        for k in range(self.n_agents):
            col = color(k)
            if count > 1:
                ax.plot(path[:, k, 0], path[:, k, 1], color=col, lw=1, alpha=0.7)
            ax.plot(pts[k, :, 0], pts[k, :, 1], "-o", color=col, lw=3, ms=3)
            ax.plot(*self.bases[k], marker="s", color="k", ms=6)
        xd = self.xd[env_id]
        ax.plot(*xd, marker="*", color="k", ms=10)
        r = self.config.radius
        lo = np.minimum(self.bases.min(axis=0), self.center - r) - 0.3
        hi = np.maximum(self.bases.max(axis=0), self.center + r) + 0.3
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"delayed sync  t = {self._clock[env_id]:.2f} s")


def planar_norm_sq(v: np.ndarray) -> np.ndarray:
    """``|v|^2`` of planar vectors ``(..., 2)``."""
    return v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1]


def ee_pair_sq(x: np.ndarray) -> np.ndarray:
    """Squared distances between the end-effectors ``(E, N, 2) -> (E, N, N)`` (0 on the
    diagonal), pair by pair on scalar planes (a broadcast over two short axes runs row by
    row); ``(x_j - x_i)^2 = (x_i - x_j)^2`` exactly, so each pair is computed once."""
    e, n = x.shape[:2]
    out = np.zeros((e, n, n))
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[:, i, 0] - x[:, j, 0]
            dy = x[:, i, 1] - x[:, j, 1]
            d2 = dx * dx
            d2 += dy * dy
            out[:, i, j] = d2
            out[:, j, i] = d2
    return out


def subtask_error(state: np.ndarray) -> np.ndarray:
    """``s_i = S^T q_i`` (the sub-task of spec §4, ``S = (0.5, -1, 1)``), ``(E, N)``."""
    q = state[..., :3]
    return SUBTASK_S[0] * q[..., 0] + SUBTASK_S[1] * q[..., 1] + SUBTASK_S[2] * q[..., 2]


def joint_speed_sq(dq: np.ndarray) -> np.ndarray:
    """``|q'|^2`` per arm, ``(..., n) -> (...)``, summed joint by joint on scalar planes."""
    out = dq[..., 0] * dq[..., 0]
    for k in range(1, dq.shape[-1]):
        out += dq[..., k] * dq[..., k]
    return out


def sigma_min(jac: np.ndarray) -> np.ndarray:
    """Smallest singular value of ``2 x n`` Jacobians ``(..., 2, n)`` (closed form from the
    eigenvalues of ``J J^T``, its entries summed column by column)."""
    r0, r1 = jac[..., 0, :], jac[..., 1, :]
    a00, a11, a01 = r0[..., 0] * r0[..., 0], r1[..., 0] * r1[..., 0], r0[..., 0] * r1[..., 0]
    for k in range(1, jac.shape[-1]):
        x, y = r0[..., k], r1[..., k]
        a00 += x * x
        a11 += y * y
        a01 += x * y
    tr = a00 + a11
    det = a00 * a11 - a01 * a01
    disc = np.maximum(tr * tr - 4 * det, 0.0)
    lam = np.maximum(0.5 * (tr - np.sqrt(disc)), 0.0)
    return np.sqrt(lam, out=lam)


def draw_circle(ax: Any, center: np.ndarray, radius: float) -> None:
    from matplotlib.patches import Circle

    ax.add_patch(Circle(tuple(center), radius, fill=False, linestyle="--", color="0.4"))


# ---- running the expert and the paper's figures ------------------------------------------
def run_expert(variants: Sequence[dict[str, Any]], episode_time: float = 25.0, seed: int = 0,
               record_every: int = 10, **config: Any) -> dict[str, Any]:
    """Run the paper's controller on ``len(variants)`` envs of one batched simulator.

    Each variant is a dict of expert options (``synchronization``, ``subtask``, ...,
    the same for every variant unless given per env) and may hold ``delay_scale``
    (then all variants get one, defaulting to 1). ``config`` goes to the task.
    Returns ``summaries`` (one per env) and records every ``record_every`` env steps:
    ``t`` ``(T,)``, ``x``, ``e`` ``(E, T, N, 2)``, ``q`` ``(E, T, N, 3)``, ``sync``,
    ``tracking``, ``subtask`` ``(E, T, N)``, ``max_pair`` ``(E, T)``; plus ``obs`` (the last
    observation) and ``sim``.
    """
    from baselines import make_expert_core

    from ..core.parallel import public_info
    from ..core.sim import BatchedSim

    num_envs = len(variants)
    if any("delay_scale" in v for v in variants):
        config["delay_scale"] = tuple(float(v.get("delay_scale", 1.0)) for v in variants)
    cfg = DelayedSyncConfig.from_kwargs(episode_time=episode_time, **config)
    sim = BatchedSim(DelayedSync, cfg, num_envs=num_envs)
    task = sim.task
    options: dict[str, Any] = {}
    keys = sorted({k for v in variants for k in v} - {"delay_scale"})
    for key in keys:
        values = [v.get(key, _EXPERT_DEFAULTS.get(key)) for v in variants]
        options[key] = values if key in ("synchronization", "subtask") else values[0]
    expert = make_expert_core(public_info(task), num_envs=num_envs, **options)
    obs = sim.reset(seed=seed)
    expert.reset()
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "x", "e", "q", "sync", "tracking",
                                                        "subtask", "max_pair")}

    def record() -> None:
        err = task.errors()
        rec["t"].append(task._clock[0].copy())
        rec["x"].append(task.x_ee.copy())
        rec["e"].append(task.e.copy())
        rec["q"].append(task.s[..., :3].copy())
        rec["sync"].append(err["sync"])
        rec["tracking"].append(err["track"])
        rec["subtask"].append(err["s"])
        rec["max_pair"].append(err["pair"].max(axis=(1, 2)))

    record()
    for k in range(sim.max_cycles):
        obs, _, term, _ = sim.step(expert.act(obs))
        if (k + 1) % record_every == 0:
            record()
        if term.any():
            break
    out: dict[str, Any] = {"t": np.array(rec["t"])}
    for key, val in rec.items():
        if key != "t":
            out[key] = np.stack(val, axis=1)
    out["summaries"] = [task.summary(i) for i in range(num_envs)]
    out["obs"] = obs
    out["sim"] = sim
    return out


_EXPERT_DEFAULTS: dict[str, Any] = {"synchronization": True, "subtask": True}


def draw_paper_figures(out_dir: str | Path, episode_time: float = 25.0) -> list[Path]:
    """Run the expert and draw the paper's Figures 2-4 as PNG pages in ``out_dir``.

    Fig. 2: EE paths without / with synchronization; Fig. 3: tracking errors and delayed
    synchronization errors (with; dashed: without); Fig. 4: joint angles without / with
    the sub-task and the sub-task error ``s_i``.
    """
    from ..plotting import color, figure_page

    out = Path(out_dir)
    res = run_expert([{"synchronization": True}, {"synchronization": False},
                      {"synchronization": True, "subtask": False}], episode_time=episode_time)
    task = res["sim"].task
    t, n = res["t"], task.n_agents
    names = [f"robot {k + 1}" for k in range(n)]

    def paths(env: int, title: str):
        def panel(ax):
            draw_circle(ax, task.center, task.config.radius)
            for k in range(n):
                ax.plot(res["x"][env, :, k, 0], res["x"][env, :, k, 1], color=color(k), label=names[k])
                ax.plot(*res["x"][env, 0, k], "o", color=color(k))
                ax.plot(*task.bases[k], "s", color="k")
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.set_title(title)
            ax.legend(fontsize=7)
        return panel

    def errors(key: str, title: str, ylabel: str, labels: list[str]):
        def panel(ax):
            for k in range(n):
                ax.plot(t, res[key][0, :, k], color=color(k), label=labels[k])
                ax.plot(t, res[key][1, :, k], color=color(k), ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabel)
            ax.set_title(title)
            ax.legend(fontsize=7)
        return panel

    def joints(env: int, title: str):
        def panel(ax):
            for k in range(n):
                for j, ls in enumerate(("-", "--", ":")):
                    label = f"{names[k]}: q1 (-), q2 (--), q3 (:)" if j == 0 else None
                    ax.plot(t, res["q"][env, :, k, j], color=color(k), ls=ls, label=label)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("q [rad]")
            ax.set_title(title)
            ax.legend(fontsize=6, ncol=2)
        return panel

    def subtask(ax):
        for k in range(n):
            ax.plot(t, res["subtask"][0, :, k], color=color(k), label=f"{names[k]} with sub-task")
            ax.plot(t, res["subtask"][2, :, k], color=color(k), ls="--", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("s = q3 - q2 + 0.5 q1 [rad]")
        ax.set_title("sub-task error (dashed: without sub-task)")
        ax.legend(fontsize=7)

    edges = res["summaries"][0]["edges"]
    return [
        figure_page([paths(1, "Fig. 2(a) EE paths without synchronization"),
                     paths(0, "Fig. 2(b) EE paths with synchronization")], out / "fig2_paths.png",
                    panel_size=(5.0, 4.6)),
        figure_page([errors("tracking", "Fig. 3(a) tracking errors |e_i| (dashed: no sync)",
                            "|e_i| [m]", names),
                     errors("sync", "Fig. 3(b) delayed sync errors (dashed: no sync)",
                            "|e_i(t) - e_j(t - T_ij)| [m]", edges)], out / "fig3_errors.png"),
        figure_page([joints(2, "Fig. 4(a) joint angles without sub-task"),
                     joints(0, "Fig. 4(b) joint angles with sub-task"), subtask],
                    out / "fig4_joints.png"),
    ]
