"""Output-feedback task-space synchronization of redundant 3-link arms over delayed links.

Paper: "Robust Output Feedback Synchronization of Redundant Manipulators in Task Space with Time-varying
Delays". The environment's documentation, with the equations and every departure from the paper, is
docs/tasks/delayed_sync.md (the sections named in quotes below are that page's).

``N`` planar 3R arms (horizontal plane, no gravity, viscous friction) move their
end-effectors (EE) along the same desired circle ``x_d(t)`` and synchronize them with
each other; only joint positions are measured. Plant (eq. 1; inertia (M1) and
Christoffel Coriolis (M2) through the shared :class:`mrenvs.robots.PlanarArm` with
``a = theta``, ``b12 = rho1``, ``b13 = rho2``, ``b23 = rho3``)::

    M_i(q) q'' + C_i(q, q') q' + F_di q' = tau_i,   x_i = b_i + FK_i(q_i)  ("Departures from the paper")
    x_d(t) = c + r [cos(w t), -sin(w t)],  c = (0.6, 0.9) m, r = 0.1 m, w = 1 rad/s

The bases ``b_i`` are those of "State and dynamics" (the paper's circle is out of reach from a common base).
Agents ``arm_0 ... arm_{N-1}``, counted from 0 as every task's agents are (``arm_k`` is the
paper's robot ``k + 1``).

**The environment owns sensing and network** ("State and dynamics" and "Observation, action, reward"), so
every policy gets the same signals:

* the model-free linear filter of eqs. 3-5 for every arm, driven by ``e_i = x_d - x_i`` only, realised exactly
  with zero-order hold over the control period ("State and dynamics")::

      r_f = p - (k1 + 1) e                                                    (3)
      p'  = -(k1 + 1 + alpha) p + ((k1+1)^2 + alpha (k1+1) - (k1+1) + k2) e - e_f  (4)
      e_f' = -k3 e_f + r_f                                                    (5)

  The printed (4) ends in ``-e'`` (not measurable); it is read as ``-e_f`` ("State and dynamics", the only
  reading consistent with (6), (9), (12) and (17)). ``filter_reading="literal"`` is the ablation of
  "Departures from the paper": ``p' = -(k1+1+alpha) p + ((k1+1)^2 + alpha (k1+1) + alpha + k2) e``,
  ``r_f = p - (k1 + 2) e`` (the ``-e'`` term absorbed by ``p -> p + e``). Initial state ``r_f(0) = 0``,
  ``e_f(0) = 0``.
* the directed ring: arm ``i`` receives from arm ``i+1`` (``2 -> 1, 3 -> 2, ..., 1 -> N``; ``ring="reverse"``:
  from arm ``i-1``), reconstructed from the index convention of eq. 14 ("State and dynamics"). Each arm
  broadcasts ``m_j = (e_j, r_fj)``; the receiver sees ``m_j(t - T_ij(t))`` with the paper's delays ("State and
  dynamics" and "Departures from the paper")::

      T_12 = 0.10 + 0.06 sin(t),     T_23 = 0.12 + 0.05 sin(0.5 t),
      T_31 = 0.15 + 0.14 sin(0.3 t)  (N = 3; for N = 5: T_34 takes this law and
      T_45 = 0.10 + 0.06 sin(0.7 t), T_51 = 0.13 + 0.08 sin(0.4 t))

  i.e. edge ``k`` (into arm ``k``) uses law ``k mod 5`` of the list ``[T_12, T_23, T_31, T_45, T_51]``, which
  gives the paper's ring for ``N = 3`` and the five-arm ring of "Departures from the paper" for ``N = 5``. All
  delays are multiplied by ``delay_scale``. History buffers with linear interpolation and constant pre-history
  (:class:`mrenvs.network.delays.HistoryBuffer`, "Departures from the paper"): every arm pushes its message
  for ``t_k`` before anyone reads, so no extrapolation is ever needed. Delay laws with a negative value or a
  rate ``|T'| >= 1`` are rejected (:class:`~mrenvs.network.delays.DelayError`, a
  :class:`~mrenvs.core.config.ConfigError`).

Observation of arm ``i`` (float32, 21 values; **no joint or EE velocity**, "Observation, action, reward"),
laid out by name in ``OBS_LAYOUT`` (``env.public.obs_layout``; an expert reads ``obs_layout.get(obs, "r_f")``,
never a column index):

=================  =====  =====================  ==========================================
field              width  quantity               meaning
=================  =====  =====================  ==========================================
``q``              3      ``q_i``                joint angles (rad; ``q_1`` absolute, ``q_2, q_3`` relative)
``x``              2      ``x_i``                EE position, world frame (m)
``e``              2      ``e_i = x_d - x_i``    tracking error (m)
``xd``             2      ``x_d(t)``             desired position (m)
``xd_dot``         2      ``x_d'(t)``            desired velocity (m/s) - of the reference, not the arm
``xd_ddot``        2      ``x_d''(t)``           desired acceleration (m/s^2)
``r_f``            2      ``r_fi``               own filter output (eq. 3), the surrogate velocity error
``e_f``            2      ``e_fi``               own filter state (eq. 5)
``neighbour_e``    2      ``e_j(t - T_ij(t))``   delayed tracking error of the in-neighbour ``j``
``neighbour_r_f``  2      ``r_fj(t - T_ij(t))``  delayed filter output of the in-neighbour ``j``
=================  =====  =====================  ==========================================

Bounds (values saturate there): ``|q| <= 4 pi``, positions 3 m, errors 4 m, ``x_d``
10 m, ``x_d'`` 50 m/s, ``x_d''`` 500 m/s^2, ``r_f`` 100 m/s, ``e_f`` 10 m.

**Privileged data** (not in observations): with ``privileged_info=True`` (default False),
``infos[agent]["privileged"]`` of the PettingZoo faces holds ``dq`` (joint velocities),
``dx`` (EE velocity), ``x``, ``neighbour_e``/``neighbour_r_f`` (the in-neighbour's *undelayed* message),
``neighbour_x``, ``delay`` ``T_ij(t)`` and ``theta`` (true parameters). Batched:
``task.privileged()`` (``env.unwrapped.sim.task`` on the Gymnasium faces).

Action of arm ``i``: joint torques ``tau_i`` (3), normalised to ``[-1, 1]`` and mapped linearly onto
``[-torque_limit, torque_limit]`` N m (default 25 N m, "Departures from the paper": the expert peaks at about
11 N m). Out-of-range actions are clipped. The torque is held over the env step (zero-order hold).

Timing: the control (sensing) period is the core's ``dt`` (1 ms). ``action_repeat = k``
holds each action for ``k`` control periods (one env step lasts ``k dt``); the plant (RK4,
``substeps`` steps per control period), the filter, the message histories, the reward and
the statistics still run every control period (the simulator's ``before_period`` /
``after_period`` hooks).

Reward of arm ``i`` per control period, summed over the env step ("Metrics")::

    -dt [ (|e_i| / 0.01)^2 + (|e_i - e_j^D| / 0.005)^2 + (s_i / 0.05)^2
                  + effort_weight |tau_i|^2 ],   s_i = q_i3 - q_i2 + 0.5 q_i1

Per-step metrics (flat: ``infos[agent][name]``, floats): ``tracking_error`` ``|e_i|`` (m),
``sync_error`` ``|e_i(t) - e_j(t - T_ij(t))|`` on the edge into arm ``i`` (m),
``ee_distance`` ``|x_i - x_j|`` to the in-neighbour (m, privileged physical disagreement),
``max_pair_distance`` (largest ``|x_i - x_k|`` over all pairs, m), ``subtask_error``
``s_i`` (rad), ``torque_norm`` ``|tau_i|`` (N m), ``delay`` ``T_ij(t)`` (s).

Episode summary (``infos[agent]["episode_summary"]`` at the last step; "Metrics"), RMS and max over the last
``metric_window`` seconds (10 s) of the horizon: ``rms_tracking_error`` (worst arm) and per arm,
``rms_sync_error`` (worst edge) and per edge, ``rms_subtask_error`` (worst arm) and per arm,
``rms_ee_distance`` per pair, ``max_*`` counterparts, effort (``max_torque`` per joint, ``rms_torque``,
``torque_energy`` = integral of ``|tau_i|^2``), event times ``t_meet`` (first time the max pairwise EE
distance < 0.05 m), ``t_track`` (first time the max tracking error < 0.05 m), ``meet_before_track``, and the
failure flag.

Termination: failure ("Departures from the paper") - a non-finite state, ``|q_i'| > max_joint_speed`` (50
rad/s) or ``sigma_min(J_i) < min_singular_value`` (0.02 m); the summary flags it. (A failure is a termination,
flagged in the summary, as in RL usage.) Truncation: ``episode_time`` (25 s) or ``max_cycles`` env steps.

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
``filter_reading``        "reconstructed"  or "literal" ("Departures from the
                                           paper" ablation)
``estimate``              "under"          published model ``theta_hat = (1 - eps) theta``;
                                           "over": ``(1 + eps) theta``; "exact"
``estimate_error``        None             ``eps`` per arm; None: 0.20, 0.30, 0.15 (paper),
                                           0.25, 0.10 (arms 4, 5), cycled
``k1, k2, k3, alpha``     0.5, 2, 50, 15   filter gains (Table I)
``torque_limit``          25.0             action bound (N m)
``init_noise_deg``        5.0              uniform joint noise on ``q(0)`` (deg; draws with
                                           ``sigma_min(J) < 0.1`` m are rejected), seeded;
                                           0: the paper's (evaluation) start
``privileged_info``       False            add ``infos[agent]["privileged"]`` (PettingZoo)
``center``                (0.6, 0.9)       centre of the desired circle (m)
``radius``                0.1              its radius (m)
``omega``                 1.0              its rate (rad/s, clockwise)
``dt``                    0.001            control / sensing period (s)
``action_repeat``         1                control periods per env step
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
the sub-task vector, the in-neighbour of every arm (the time steps: ``env.public``). The true
parameters are privileged.

Global state (``state()``, for centralised critics): per arm ``q, q', x, e, r_f, e_f``
(velocities included: privileged) and ``cos, sin`` of the reference phase.

Departures from the paper and project choices (docs/tasks/delayed_sync.md):

* Control period 1 ms by default (a project choice; "Departures from the paper" suggests 10 ms,
  which is ``action_repeat=10`` here and gives the same transient).
* A failure terminates the episode ("Departures from the paper": "truncate and flag"); it is flagged in the
  summary either way.
* ``delay_scale`` may be a tuple with one scale per env of a batch (variant sweeps in one
  simulator); the per-step metrics are instantaneous, the RMS values, maxima and event
  times are in the episode summary.
* The literal-filter ablation ("Departures from the paper") keeps the ``(k1 + 1)`` of the ``nu`` bracket of
  (13) as the literal reading needs (only ``zeta`` changes). Its steady-state tracking RMS is within 10 % of
  the default for the worst arm but 12-14 % lower for arms 1 and 3 (so not within 10 % for every arm); its
  meet time (1.27 s) matches.

Initial state ("State and dynamics"): at rest, ``q(0) = (20, 90, 60), (20, 70, 70), (10, 50, 70)`` deg.

More arms (project choice): arms 4 and 5 are those of "Departures from the paper" (Table I data of robots 1
and 2, ``eps`` 0.25, 0.10, bases (0.60, 1.30), (1.05, 0.95), ``q(0) = (-115, 70, 110)``, ``(-10, -95, -105)``
deg). ``N = 2`` uses arms 1 and 2. For ``N > 5``, arm ``k`` copies arm ``r = ((k
- 1) mod 5) + 1`` rotated about the circle centre by ``beta = 2 pi m / ceil(N / 5)``, ``m = (k - 1) // 5``
(base rotated, ``beta`` added to ``q_1``): the circle maps onto itself, so reach and conditioning are those of
arm ``r`` (the sub-task starts ``beta / 2`` rad further from its optimum; not a paper case). """
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.config import (
    MAX_AGENTS,
    MAX_MAGNITUDE,
    ConfigError,
    TaskConfig,
    check_choice,
    check_flag,
    check_int,
    check_nonnegative,
    check_number,
    check_positive,
    check_step_work,
    is_number,
)
from ..core.failure_cost import capped_with_failure_cost
from ..core.integrator import State
from ..core.layout import Layout
from ..core.linalg import reduce_short_axis
from ..core.stats import Count, EpisodeStats, Ever, FirstTime, Maximum, Minimum, Sum
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import check_step_size, finite_or_replaced
from ..network.delays import DelayError, HistoryBuffer, SinusoidalDelays
from .delayed_sync_compiled import kernel
from .delayed_sync_draw import EndEffectorTrail, draw_arms
from .delayed_sync_model import (
    DELAY_LAWS,
    M3_PARAMETERS,
    MEET_DISTANCE,
    PLANT_PARAMETERS,
    REGRESSOR_COLUMNS,
    SUBTASK_S,
    TABLE_I,
    TABLE_I_ROW,
    TRACK_DISTANCE,
    DelayedSyncParams,
    arm_setup,
    filter_matrices,
    make_arm,
    plant_model,
    zoh,
)
from .delayed_sync_reward import period_cost, step_cost_bound
from .delayed_sync_signals import (
    columns,
    ee_pair_sq,
    instant_signals,
    planar_norm_sq,
    sigma_min,
    subtask_error,
)
from .stress_keys import check_plant_scale

#: Failure causes (docs/tasks/delayed_sync.md, "Departures from the paper"), in the order of precedence at
#: one instant.
FAILURES = ("non-finite state", "joint speed", "singularity")

#: The observation of one arm (module docs), field by field.
OBS_LAYOUT = Layout(("q", 3), ("x", 2), ("e", 2), ("xd", 2), ("xd_dot", 2), ("xd_ddot", 2),
                    ("r_f", 2), ("e_f", 2), ("neighbour_e", 2), ("neighbour_r_f", 2))
OBS_BOUND = {"q": 4 * math.pi, "x": 3.0, "e": 4.0, "xd": 10.0, "xd_dot": 50.0, "xd_ddot": 500.0,
             "r_f": 100.0, "e_f": 10.0, "neighbour_e": 4.0, "neighbour_r_f": 100.0}
#: The message every arm broadcasts (docs/tasks/delayed_sync.md, "State and dynamics"): its tracking error
#: and filter output.
MESSAGE = Layout(("e", 2), ("r_f", 2))
#: One arm's block of the global state (velocities included: privileged).
STATE_LAYOUT = Layout(("q", 3), ("dq", 3), ("x", 2), ("e", 2), ("r_f", 2), ("e_f", 2))
#: the most messages per arm the delay history may hold (its ring of ceil(T_max / dt) + 2)
MAX_HISTORY_SAMPLES = 100_000

STATE_BOUND = {"q": 4 * math.pi, "dq": 100.0, "x": 3.0, "e": 4.0, "r_f": 100.0, "e_f": 10.0}

__all__ = ["DelayedSync", "DelayedSyncConfig", "DelayedSyncParams", "M3_PARAMETERS", "OBS_LAYOUT",
           "REGRESSOR_COLUMNS", "TABLE_I", "TABLE_I_ROW", "arm_setup", "filter_matrices", "make_arm", "zoh"]

#: the longest control period and RK4 step (s) the dynamics stay stable at (the task's page, "Settings")
MAX_DT_STABLE = 0.005
MAX_RK4_STEP = 0.005
STEP_SIZE_REASON = ("the control is held over dt and beyond 5 ms the rewards under random commands "
                    "grow without bound (10 ms: 18x the default's, 0.1 s: 1e6, 1 s: 1e22)")
#: the most work of one env step, ``n_agents**2 * action_repeat * substeps`` (the task's page,
#: "Envelope and limits"): every arm's delay history is read for each of its neighbours, so a
#: step's cost grows with the square of the team (100 arms: 0.15 s per step, 300: 1.8 s)
MAX_STEP_WORK = 10_000
#: the accepted ranges of the torque limit (N m; the paper's controller peaks near 11) and of
#: the effort weight: they keep every reward within the documented bound
MAX_TORQUE_LIMIT = 1000.0
MAX_EFFORT_WEIGHT = 1.0


@dataclasses.dataclass(frozen=True)
class DelayedSyncConfig(TaskConfig):
    dt: float = 0.001  # the control (sensing) period
    substeps: int = 1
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
    init_noise_deg: float = 5.0
    center: tuple[float, float] = (0.6, 0.9)
    radius: float = 0.1
    omega: float = 1.0
    metric_window: float = 10.0
    effort_weight: float = 0.01
    # 0: the reward of delayed_sync_v0 (a failure ends the episode at no cost); 1: capped at
    # the per-step bound and charged the failure cost (:meth:`DelayedSync.step_cost_bound`)
    reward_version: int = 0
    max_joint_speed: float = 50.0
    min_singular_value: float = 0.02
    # opt-in: the true states in every step's infos are a lot of data and not a policy's input
    privileged_info: bool = False
    # beyond the paper (mrenvs.stress): plant mismatch (sensor noise and lost ring messages:
    # the simulator's channels)
    plant_scale: Any = None

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 2, MAX_AGENTS)
        check_step_work(self, self.n_agents, MAX_STEP_WORK, exponent=2)
        check_int(self, "reward_version", 0, 1)
        check_flag(self, "privileged_info")
        check_step_size(self, MAX_DT_STABLE, MAX_RK4_STEP, STEP_SIZE_REASON)
        check_plant_scale(self, PLANT_PARAMETERS)
        check_choice(self, "ring", ("paper", "reverse"))
        check_choice(self, "filter_reading", ("reconstructed", "literal"))
        check_choice(self, "estimate", ("under", "over", "exact"))
        check_positive(self, "k1", "k2", "k3", "alpha", "radius", "metric_window",
                       "max_joint_speed", "min_singular_value")
        check_positive(self, "torque_limit", high=MAX_TORQUE_LIMIT)
        check_nonnegative(self, "init_noise_deg")
        check_nonnegative(self, "effort_weight", high=MAX_EFFORT_WEIGHT)
        check_number(self, "omega", -MAX_MAGNITUDE)
        if not (isinstance(self.center, (tuple, list)) and len(self.center) == 2
                and all(is_number(c) and abs(c) <= MAX_MAGNITUDE for c in self.center)):
            raise ConfigError(f"center must be a pair of finite numbers in [-{MAX_MAGNITUDE:g}, "
                              f"{MAX_MAGNITUDE:g}], got {self.center!r}")
        scales = self.delay_scales()
        if not scales or not all(is_number(c) and 0 <= c <= MAX_MAGNITUDE for c in scales):
            raise ConfigError(f"delay_scale must be a finite number in [0, {MAX_MAGNITUDE:g}] or a "
                              f"non-empty tuple of them, got {self.delay_scale!r}")
        if self.estimate_error is not None:
            eps = self.estimate_error
            if not (isinstance(eps, (tuple, list)) and len(eps) == self.n_agents
                    and all(is_number(v) and 0 <= v < 1 for v in eps)):
                raise ConfigError(f"estimate_error must be a tuple of n_agents = {self.n_agents} "
                                  f"numbers in [0, 1), got {eps!r}")
        if self.delays is not None:
            laws = self.delays
            if not (isinstance(laws, (tuple, list)) and len(laws) == self.n_agents and all(
                    isinstance(d, (tuple, list)) and len(d) == 3 and all(is_number(v) for v in d)
                    for d in laws)):
                raise ConfigError(f"delays must be n_agents = {self.n_agents} triples (T0, A, w), "
                                  f"got {laws!r}")
        try:
            laws = self.delay_laws()
        except DelayError as exc:  # T < 0 or |T'| >= 1 (a ConfigError): say which keys made them
            raise DelayError(f"delays (T0, A, w) scaled by delay_scale: {exc}") from None
        # the history ring holds ceil(T_max / dt) + 2 messages per arm (mrenvs.network.delays)
        samples = laws.max_delay / self.dt
        if samples > MAX_HISTORY_SAMPLES:
            raise DelayError(f"delays (T0 + |A|) scaled by delay_scale reach {laws.max_delay:.4g} s, "
                             f"{samples:.4g} history samples of dt = {self.dt!r} s; at most "
                             f"{MAX_HISTORY_SAMPLES} (lower delay_scale or raise dt)")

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
        offset, amplitude, frequency = laws.T
        return SinusoidalDelays(offset, amplitude, frequency, scale=scale)


class DelayedSync(Task):
    __doc__ = __doc__
    name = "delayed_sync"
    version = 0
    Config = DelayedSyncConfig
    default_episode_time = 25.0
    render_fps = 25
    fresh_metrics = True  # metrics() makes new arrays on every call

    def __init__(self, config: DelayedSyncConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        n, e = config.n_agents, num_envs
        setup = arm_setup(n)
        self.theta = setup["parameters"]  # true, in the order of eq. M3 (privileged)
        self.lengths = setup["link_lengths"]
        self.bases = setup["bases"]
        self.q0 = setup["q0"]
        eps = setup["eps"] if config.estimate_error is None else np.asarray(config.estimate_error, float)
        factor = {"under": 1 - eps, "over": 1 + eps, "exact": np.ones(n)}[config.estimate]
        self.arm = make_arm(*plant_model(config, self.theta, self.lengths), self.bases)  # the plant
        self.agents = [f"arm_{k}" for k in range(n)]
        # the ring's messages (edge i: in_neighbour[i] -> arm i), through the simulator's channel
        self.message_channel((n,), MESSAGE.width, receivers=np.arange(n))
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
        )
        self.act_high = np.full(3, float(config.torque_limit))
        self.act_low = -self.act_high
        self.obs_layout = OBS_LAYOUT
        low, high = OBS_LAYOUT.bounds(**{k: (-b, b) for k, b in OBS_BOUND.items()})
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        per = STATE_LAYOUT.bounds(**{k: (-b, b) for k, b in STATE_BOUND.items()})[1]
        self.state_high = np.concatenate([np.tile(per, n), [1.0, 1.0]]).astype(np.float32)
        self.state_low = -self.state_high
        # network (docs/tasks/delayed_sync.md, "State and dynamics") and the filter of eqs. 4-5 discretized
        # over one control period
        self.delays = config.delay_laws(num_envs)
        self.history = HistoryBuffer(e, n, MESSAGE.width, self.dt, self.delays.max_delay)
        af, bf, self.c_rf = filter_matrices(config.k1, config.k2, config.k3, config.alpha,
                                            config.filter_reading)
        self.Ad, self.Bd = zoh(af, bf, self.dt)
        # the plant state x = {"s": [q, q']} (RK4 by the simulator), the filter state (p, e_f)
        self.x: State = {"s": np.zeros((e, n, self.arm.state_dim))}
        #: the numba kernels (MRENVS_KERNELS=numba): the RK4 period, the end of the period,
        #: the observation and the reward compiled (:mod:`.delayed_sync_kernels`,
        #: :mod:`.delayed_sync_period`), the same values
        self.compiled = self.arm.backend == "numba"
        self.p = np.zeros((e, n, 2))
        self.ef = np.zeros((e, n, 2))
        self.u = np.zeros((e, n, 3))
        self.step_reward = np.zeros((e, n))
        self.window_start = max(0.0, self.horizon - config.metric_window) - 1e-9
        self.stats = self._declare_stats()
        self.trail = EndEffectorTrail(e, n, self.dt, self.horizon)
        # assembled in place, in float32 (BatchedSim copies it out; the cast rounds as astype)
        self._obs = OBS_LAYOUT.zeros(e, n, dtype=np.float32)

    def _declare_stats(self) -> EpisodeStats:
        """The episode statistics of the summary (docs/tasks/delayed_sync.md, "Metrics"), per control
        period."""
        n = self.n_agents
        return EpisodeStats(
            self.num_envs, dt=self.dt,
            # over the metric window: sums and peaks of the squared errors, and the samples
            tracking_sq=Sum(n), sync_sq=Sum(n), subtask_sq=Sum(n), ee_distance_sq=Sum((n, n)),
            peak_tracking_sq=Maximum(n, initial=0.0), peak_sync_sq=Maximum(n, initial=0.0),
            peak_subtask_sq=Maximum(n, initial=0.0), window_samples=Count(),
            # over the episode
            t_meet=FirstTime(), t_track=FirstTime(),
            peak_torque=Maximum((n, 3), initial=0.0), torque_sq=Sum(n), control_periods=Count(),
            peak_joint_speed_sq=Maximum(initial=0.0), sigma_min=Minimum(),
            failed=Ever(), failure_time=FirstTime(len(FAILURES)),
        )

    @property
    def q(self) -> np.ndarray:
        """Joint angles ``(E, N, 3)`` (a view of the plant state)."""
        return self.x["s"][..., :3]

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities ``(E, N, 3)`` (privileged; a view of the plant state)."""
        return self.x["s"][..., 3:]

    # ---- reset -------------------------------------------------------------
    def initial_q(self, rng: np.random.Generator) -> np.ndarray:
        """``q(0)`` (docs/tasks/delayed_sync.md, "State and dynamics"), with optional uniform noise (reject
        ``sigma_min(J) < 0.1``)."""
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
        self.x["s"][env_ids] = 0.0  # at rest
        self.q[env_ids] = q
        self.u[env_ids] = 0.0
        self.step_reward[env_ids] = 0.0
        x = self.arm.forward_kinematics(q)
        e0 = self.desired(np.zeros(len(env_ids)))[0][:, None, :] - x
        self.p[env_ids] = self.c_rf * e0  # r_f(0) = 0
        self.ef[env_ids] = 0.0
        m0 = MESSAGE.zeros(len(env_ids), self.n_agents)
        m0.e = e0  # the pre-history m_j(0) = (e_j(0), r_fj(0) = 0)
        self.history.reset(env_ids, m0.array)
        self.stats.reset(env_ids)
        self._measure()
        self._receive(env_ids, rngs)
        rows = np.zeros(self.num_envs, dtype=bool)
        rows[env_ids] = True
        self._update_stats(rows)
        self.trail.reset(env_ids, self.x_ee)

    # ---- reference and sensing --------------------------------------------
    def desired(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x_d, x_d', x_d''`` at times ``t`` ``(E,)``, each ``(E, 2)`` (docs/tasks/delayed_sync.md, "The
        paper's case")."""
        cfg = self.config
        w, r = cfg.omega, cfg.radius
        c, s = cos_sin(w * t)
        xd = self.center + r * columns(c, -s)
        return xd, r * w * columns(-s, -c), r * w * w * columns(-c, s)

    def _measure(self) -> None:
        """Measure at ``self.t``: EE position, errors, filter output (eq. 3), Jacobian."""
        if self.compiled:
            return kernel("measure")(self)
        self.xd, self.xd_dot, self.xd_ddot = self.desired(self.t)
        self.jac = jac = self.arm.jacobian(self.q)
        # FK from the Jacobian's first column: x - b = (J[1, 0], -J[0, 0]) (docs/tasks/delayed_sync.md,
        # "Departures from the paper")
        self.x_ee = self.bases + columns(jac[..., 1, 0], -jac[..., 0, 0])
        self.e = self.xd[:, None, :] - self.x_ee
        self.rf = self.p - self.c_rf * self.e                                  # eq. 3

    def _receive(self, env_ids: np.ndarray | None = None, rngs: list | None = None) -> None:
        """Read the in-neighbours' messages ``(e_j, r_fj)(t - T_ij(t))`` (docs/tasks/delayed_sync.md,
        "Departures from the paper")."""
        self.delay_now = self.delays(self.t)                                   # (E, N)
        msg = (kernel("read_history")(self.history, self.in_neighbour, self.delay_now) if self.compiled
               else self.history.read(self.in_neighbour, self.delay_now))
        if env_ids is not None:  # a reset: every message of the instant arrives
            self.messages.reset(env_ids, rngs, msg[env_ids])
            msg = self.messages.receive(msg)
        else:
            msg = self.messages.send(msg)
        msg = MESSAGE.bind(msg)
        self.nbr_e, self.nbr_rf = msg.e, msg.r_f

    # ---- the simulator's hooks -------------------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        """Hold the torques over the env step; its reward sums over its control periods."""
        self.u = action
        self.step_reward[:] = 0.0

    def before_period(self) -> None:
        """Sample the filter input ``e(t_k)``, held over the period (zero-order hold)."""
        self.e_held = self.e

    def derivative(self, t: np.ndarray, x: State) -> State:
        """The arms under the held torque, ``M q'' + C q' + F_d q' = tau`` (eq. 1)."""
        return {"s": self.arm.derivative(x["s"], self.u)}

    def integrate_period(self, x: State, substeps: int, staged: bool) -> State:
        """RK4 of :meth:`derivative` over the period; with the numba kernels
        (:mod:`mrenvs.robots.kernels`) one compiled call per RK4 stage
        (:meth:`~mrenvs.robots.arm.PlanarArm.integrate_held`, the same bits)."""
        if not self.compiled:
            return super().integrate_period(x, substeps, staged)
        return {"s": self.arm.integrate_held(x["s"], self.u, self.dt, substeps)}

    def after_period(self) -> None:
        """At ``t_(k+1)``: the filter's exact step, then measure, push every arm's message,
        and only then receive (docs/tasks/delayed_sync.md, "Departures from the paper"); the reward and the
        statistics of the instant (with the numba kernels and an ideal ring, one compiled call:
        :func:`.delayed_sync_kernels.period`, the same values)."""
        if self.compiled and kernel("period")(self):
            return
        p, ef, e_held = self.p, self.ef, self.e_held
        ad, bd = self.Ad, self.Bd
        self.p = ad[0, 0] * p + ad[0, 1] * ef + bd[0] * e_held                # ZOH of eqs. 4-5
        self.ef = ad[1, 0] * p + ad[1, 1] * ef + bd[1] * e_held
        self._measure()
        self.history.push((self.e, self.rf))  # the parts of MESSAGE, in its order
        self._receive()
        track_sq, sync_sq, sub_sq = self._update_stats(None)
        tau = self.u
        tau_sq = reduce_short_axis(np.add, tau * tau, -1)
        self.stats.update(self.t, peak_torque=np.abs(tau), torque_sq=tau_sq, control_periods=True)
        cfg = self.config
        self.step_reward -= period_cost(cfg.dt, track_sq, sync_sq, sub_sq, cfg.effort_weight, tau_sq)
        self.trail.tick(self.x_ee)

    def _update_stats(self, rows: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Feed the statistics of the current instant (the envs ``rows``, None: all) and flag
        failures (docs/tasks/delayed_sync.md, "Departures from the paper"); returns the squared tracking, sync
        and sub-task errors."""
        cfg, t, stats = self.config, self.t, self.stats
        track_sq, sync_sq, sub_sq, pair_sq, speed_sq, smin = self._signals()
        in_window = t > self.window_start
        if rows is not None:
            in_window &= rows
        stats.update(t, rows=in_window, tracking_sq=track_sq, sync_sq=sync_sq, subtask_sq=sub_sq,
                     ee_distance_sq=pair_sq, peak_tracking_sq=track_sq, peak_sync_sq=sync_sq,
                     peak_subtask_sq=sub_sq, window_samples=True)
        stats.update(t, rows=rows,
                     t_meet=reduce_short_axis(np.maximum, pair_sq, (1, 2)) < MEET_DISTANCE**2,
                     t_track=reduce_short_axis(np.maximum, track_sq, 1) < TRACK_DISTANCE**2,
                     peak_joint_speed_sq=speed_sq, sigma_min=smin)
        non_finite = ~np.isfinite(speed_sq)
        too_fast = speed_sq > cfg.max_joint_speed**2
        singular = smin < cfg.min_singular_value
        bad = non_finite | too_fast | singular
        if bad.any():  # rare: the first time of each cause, the first one names the failure
            too_fast &= ~non_finite
            causes = np.stack([non_finite, too_fast, singular & ~too_fast & ~non_finite], axis=-1)
            stats.update(t, rows=rows, failed=bad, failure_time=causes)
        return track_sq, sync_sq, sub_sq

    def _signals(self) -> tuple[np.ndarray, ...]:
        """The error signals of the instant: per arm the squared tracking, sync and sub-task
        errors ``(E, N)``, the squared end-effector distances ``(E, N, N)``, per env the
        largest squared joint speed and the smallest ``sigma_min(J)`` over the arms."""
        if self.compiled:
            return kernel("signals")(self)
        return instant_signals(self.e, self.nbr_e, self.q, self.dq, self.x_ee, self.jac)

    # ---- observation, reward, metrics ------------------------------------------
    def observe(self) -> np.ndarray:
        if self.compiled:  # the same float32 values (.delayed_sync_kernels.observe)
            return finite_or_replaced(kernel("observe")(self), nan=0.0)
        obs = self._obs
        obs.q, obs.x, obs.e = self.q, self.x_ee, self.e
        obs.xd, obs.xd_dot, obs.xd_ddot = self.xd[:, None], self.xd_dot[:, None], self.xd_ddot[:, None]
        obs.r_f, obs.e_f = self.rf, self.ef
        obs.neighbour_e, obs.neighbour_r_f = self.nbr_e, self.nbr_rf
        return finite_or_replaced(obs.array, nan=0.0)

    def saturated_observation(self, low: np.ndarray, high: np.ndarray) -> np.ndarray | None:
        return kernel("saturated_observation")(self, low, high) if self.compiled else None

    def reward(self) -> np.ndarray:
        if self.config.reward_version == 0:
            return self.step_reward.copy()
        if self.compiled:  # the same values (.delayed_sync_period.reward_v1)
            return kernel("reward_v1")(self)
        # v1 (docs/tasks/delayed_sync.md, "Reward"): the step's cost capped at its bound W, the
        # failing step charged (H - k + 1) W (mrenvs.core.failure_cost)
        return capped_with_failure_cost(self.step_reward, self.stats["failed"], self.t, self.step_dt,
                                        self.horizon_steps, self.step_cost_bound())

    def step_cost_bound(self) -> float:
        """``W`` of the version-1 reward (:func:`.delayed_sync_reward.step_cost_bound`) in the
        observation's range."""
        cfg = self.config
        return step_cost_bound(self.step_dt, cfg.effort_weight, cfg.torque_limit,
                               e_max=OBS_BOUND["e"], q_max=OBS_BOUND["q"])

    def terminated(self) -> np.ndarray:
        return np.repeat(self.stats["failed"][:, None], self.n_agents, axis=1)

    def errors(self) -> dict[str, np.ndarray]:
        """Current error signals (docs/tasks/delayed_sync.md, "Metrics"): norms ``(E, N)``, pair distances
        ``(E, N, N)``."""
        d = self.e - self.nbr_e
        return {"track": np.sqrt(planar_norm_sq(self.e)), "sync": np.sqrt(planar_norm_sq(d)),
                "pair": np.sqrt(ee_pair_sq(self.x_ee)), "s": subtask_error(self.q)}

    def metrics(self) -> dict[str, np.ndarray]:
        if self.compiled:  # from the signals of the instant, kept (the same values)
            return kernel("metrics")(self)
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
        """What the observation leaves out (docs/tasks/delayed_sync.md, "Observation, action, reward"),
        batched ``(E, N, ...)``."""
        dq = self.dq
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
        i, st = env_id, self.stats
        samples = st["window_samples"][i]
        count = max(samples, 1)
        # an episode that ended before the metric window has no window statistics: nan -> None
        empty = np.nan if samples == 0 else 1.0

        def rms(name: str) -> np.ndarray:
            return np.sqrt(st[name][i] / count) * empty

        def peak(name: str) -> float | None:
            return _opt((np.sqrt(st[name][i]) * empty).max())

        track, sync, sub = rms("tracking_sq"), rms("sync_sq"), rms("subtask_sq")
        periods = max(st["control_periods"][i], 1)
        t_meet, t_track, failure_time = st["t_meet"][i], st["t_track"][i], st["failure_time"][i]
        return {
            "time": float(self.t[i]),
            "window": [float(max(0.0, self.window_start)), float(self.horizon)],
            "rms_tracking_error": _opt(track.max()),
            "rms_tracking_error_per_arm": [_opt(v) for v in track],
            "max_tracking_error": peak("peak_tracking_sq"),
            "rms_sync_error": _opt(sync.max()),
            "rms_sync_error_per_edge": [_opt(v) for v in sync],
            "edges": [f"{self.agents[j]}->{self.agents[k]}" for k, j in enumerate(self.in_neighbour)],
            "max_sync_error": peak("peak_sync_sq"),
            "rms_subtask_error": _opt(sub.max()),
            "rms_subtask_error_per_arm": [_opt(v) for v in sub],
            "max_subtask_error": peak("peak_subtask_sq"),
            "rms_ee_distance_per_pair": [_opt(v) for v in rms("ee_distance_sq")[np.triu_indices(
                self.n_agents, 1)]],
            "max_torque": st["peak_torque"][i].tolist(),
            "rms_torque": np.sqrt(st["torque_sq"][i] / periods).tolist(),
            "torque_energy": (st["torque_sq"][i] * self.dt).tolist(),
            "t_meet": _opt(t_meet), "t_track": _opt(t_track),
            "meet_before_track": bool(not np.isnan(t_meet) and (np.isnan(t_track) or t_meet < t_track)),
            "max_joint_speed": float(np.sqrt(st["peak_joint_speed_sq"][i])),
            "min_sigma_j": float(st["sigma_min"][i]), "failed": bool(st["failed"][i]),
            "failure": None if np.isnan(failure_time).all() else FAILURES[int(np.nanargmin(failure_time))],
        }

    def global_state(self) -> np.ndarray:
        per = np.concatenate([self.x["s"], self.x_ee, self.e, self.rf, self.ef], axis=-1)  # STATE_LAYOUT
        t = self.t * self.config.omega
        return finite_or_replaced(np.concatenate(
            [per.reshape(self.num_envs, -1), np.cos(t)[:, None], np.sin(t)[:, None]], axis=-1))

    # ---- drawing ----------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.x_ee

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        draw_arms(ax, self, env_id)


def _opt(v: float) -> float | None:
    return None if np.isnan(v) else float(v)
