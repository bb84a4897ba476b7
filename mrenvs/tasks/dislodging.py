"""Dislodging: a torque-driven wheeled robot keeps an enemy inside asymmetric distance/bearing bands.

Paper: "Fixed-Time Adaptive Event-Triggered Guaranteed Performance Tracking Control of Nonholonomic Mobile
Robots under Asymmetric State Constraints". The environment's documentation, with the equations and every
departure from the paper, is docs/tasks/dislodging.md (the sections named in quotes below are that page's).
Equation numbers below are the paper's; "reconstructed" marks an equation garbled in the paper's text and
rebuilt (the table of reconstructions is in that page's "Departures from the paper").

A nonholonomic mobile robot (the ``pursuer``) with wheel-torque dynamics (eq. 3,
:class:`mrenvs.robots.DynamicUnicycle`, Table 1) must hold a moving enemy at distance ``e_v in (0.95, 1.2)`` m
and bearing ``e_w in (-0.05, 0.1)`` rad (the *hard band* ``H``, eqs. 12-13) while staying inside the shrinking
*prescribed-performance funnel* ``F(t): -B_2i(t) < z_i < B_1i(t)`` (eqs. 14-15, orientation reconstructed),
``z_v = e_v - 1``, ``z_w = e_w`` (eq. 11). Every paper initial condition starts outside ``H`` ("State and
dynamics"): ``F`` is the envelope that must never be left (terminal constraint), ``H`` must hold after a grace
period (per-step cost). Actuation is over a network: the environment counts a transmission on a torque channel
whenever the submitted value changes (the paper's event-triggered mechanism, eq. 36, lives in the expert and
in :class:`baselines.dislodging.EventTriggerWrapper`).

Agents: ``["pursuer_0"]`` with a scripted enemy (default), or ``["pursuer_0", "enemy_0"]`` with
``enemy="agent"``: the enemy is then a second, adversarial agent choosing ``(v_d, w_d)``
(eq. 4) with reward equal to minus the pursuer's. (The names carry a ``_0`` suffix because
PettingZoo's ``api_test`` warns on ``pursuer``/``enemy`` and the shared checker tests treat
warnings as failures; :data:`PURSUER` and :data:`ENEMY` hold them.)

Geometry (eqs. 5-7, 28)::

    x~ = cos(phi)(x_d - x) + sin(phi)(y_d - y),   y~ = -sin(phi)(x_d - x) + cos(phi)(y_d - y)
    e_v = ||(x, y) - (x_d, y_d)||,   e_w = atan2(y~, x~),   theta = e_w + phi - phi_d

Observation (float32, 23 values, the same vector for both agents; it carries everything the paper's controller
measures, "Observation, action, reward"), named by :data:`OBS_LAYOUT` (``env.public.obs_layout``; an expert
reads ``obs_layout.get(obs, "e_v")``, never a column index):

==================  =========  ==========================================================
field               columns    meaning
==================  =========  ==========================================================
``t``               0          episode time (s); the funnels ``l(t)``, ``B(t)`` need it
``e_v, e_omega``    1, 2       relative distance (m) and bearing (rad), eqs. 6-7
``z``               3:5        tracking errors ``(z_v, z_omega) = e - E_bar`` (eq. 11)
``sin_theta,        5, 6       auxiliary angle of eq. 28
cos_theta``
``v, omega``        7, 8       robot linear / angular velocity (m/s, rad/s)
``v_d, omega_d``    9, 10      enemy velocity command in force (m/s, rad/s)
``funnel``          11:15      current PPF envelopes ``(B_1v, B_2v, B_1w, B_2w)`` (eq. 14)
``channel_torque``  15:17      channel torques ``(u_v, u_w)`` received over the last period (N·m)
``sin_phi,          17, 18     robot heading
cos_phi``
``sin_phi_d,        19, 20     enemy heading
cos_phi_d``
``enemy_offset``    21:23      ``(x_d - x, y_d - y)``, the enemy relative to the robot, earth frame (m)
==================  =========  ==========================================================

Action of the pursuer: the channel torques ``(u_v, u_w)`` normalised to ``[-1, 1]``, mapped onto
``[-U_c, U_c]^2`` with ``U_c = channel_bound`` (default ``2 torque_limit``, "Observation, action, reward";
``1e7`` N·m without a limit). The actuator applies ``u1 = (u_v + u_w)/2``, ``u2 = (u_v - u_w)/2`` (eq. 61,
reconstructed) and clips each wheel to ``[-torque_limit, torque_limit]`` ("Departures from the paper": the
paper's gains diverge in the first sample without it). A command outside the box is clipped channel-wise
first; the expert therefore sends an out-of-box command as its wheel-clipped equivalent
``(u1c + u2c, u1c - u2c)``, which the actuator applies exactly as it would the raw command. Action of the
enemy (``enemy="agent"``): ``a in [-1, 1]^2`` mapped to ``v_d = v_min + (a_0 + 1)(v_max - v_min)/2``,
``w_d = a_1 w_max`` (defaults ``[0, 5]`` m/s, ``0.5`` rad/s). Both agents share one action box (the faces need
one ``act_low/high``); the task maps the enemy's row from the pursuer's units back to ``[-1, 1]`` and onto its
own bounds (``params.enemy_act_low/high``).

Reward of the pursuer per step ("Metrics" suggestion, not from the paper)::

    -[(z_v/0.125)^2 + (z_w/0.075)^2 + effort_weight (u1^2 + u2^2)/U^2] dt
    - comm_weight * (transmissions this step) - failure_penalty * [failure]

(``U`` = ``torque_limit`` or 1000 N·m without a limit). The enemy's reward is its negative.

Cost (``infos[agent]["cost"]``, Safety-Gymnasium style, "Observation, action, reward"): ``1[z(t_k) not in H]``
for ``t_k >= grace_time`` (2 s), else 0.

Termination (failure, "Observation, action, reward"): ``z`` leaves the PPF funnel (strict inequalities), the
enemy leaves the forward half-plane (``|e_w| >= pi/2``) or the state is non-finite. Truncation:
``episode_time`` (60 s Example 1, chosen; 50 s Example 2) or ``max_cycles``.

Per-step metrics (flat ``infos[agent][name]`` floats):
``e_v``, ``e_omega``, ``z_v``, ``z_omega``,
``funnel_margin`` / ``band_margin`` (smallest distance of ``z`` to the funnel / band
bounds, negative outside), ``band_violation`` (``max(0, -band_margin)``), ``outside_band``,
``transmit_v``, ``transmit_omega``, ``u1``, ``u2`` (applied wheel torques), ``at_limit``,
``wheel_radius`` (privileged: the plant's current radius).

Episode summary (``infos[agent]["episode_summary"]``, "Metrics"): ``failure`` (bool), ``failure_time``,
``failure_reason`` (``"funnel"``, ``"half_plane"``, ``"non_finite"``, or ``"envelope"``: a step would have
taken the robot past ``ROBOT_ENVELOPE``, and was not taken); ``safety_cost`` (cost sum),
``steps_outside_band`` (unrestricted, from t = 0),
``time_outside_band``, ``steps_outside_funnel``, ``time_outside_funnel``; ``min_e_v``, ``max_e_v``,
``max_abs_e_omega``; ``convergence_time_v`` / ``_omega`` (enter-and-stay time in ``H_i``, ``None`` when not in
``H_i`` at the end) and ``convergence_time`` (their max); ``rms_z_v``, ``rms_z_omega``, ``max_abs_z_v``,
``max_abs_z_omega`` (after the grace period); ``final_e_v``, ``mean_e_v`` (after the grace period);
``transmissions_v``, ``transmissions_omega`` (alias ``transmissions_w``), ``transmissions_tt`` (time-triggered
count per channel = steps), ``saving_v``, ``saving_omega``, ``saving`` (total fraction saved),
``max_interval_v/_omega``, ``min_interval_v/_omega`` (s); ``effort`` (integral of ``u1^2 + u2^2``),
``max_abs_torque``, ``torque_variation``, ``fraction_at_limit``; the settings ``torque_limit``, ``dt``,
``r_hold``.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

============================  =========  ======================================================
key                           default    meaning
============================  =========  ======================================================
``example``                   1          1: circle R = 20 m (eq. 90, Table 2-3); 2: two-section
                                         path (eqs. 91-92, Tables 5-6, heading reconstructed, switch at 5 pi)
``case``                      "random"   initial condition "I", "II", "III" (Tables 2, 5) or
                                         "random" ("Gymnasium defaults", seeded); a
                                         tuple of these is
                                         cycled over the envs of a batch (env i: case[i % n])
``enemy``                     "paper"    "paper" (the example's generator), off-paper "line"
                                         (v_d = 2, w_d = 0), "fast_circle" (4, 0.2), "weave"
                                         (2.5, 0.4 sin 0.5t) from the example's enemy start
                                         ("Departures from the paper"), or "agent"
                                         (second, adversarial agent)
``torque_limit``              1000.0     per-wheel limit (N·m, > 0) or ``None`` (no limit; the
                                         paper-exact gains then diverge, "Departures
                                         from the paper")
``channel_bound``             None       action box half-width (N·m per channel); None:
                                         ``2 torque_limit`` (``1e7`` without a limit)
``wheel_radius_disturbance``  False      ``r(t) ~ U[0.12, 0.18]`` redrawn every ``r_hold`` s
``r_hold``                    0.01       redraw period of the disturbed radius (s)
``include_Iw``                False      add ``I_w`` to ``m1`` (a choice)
``ppf_rate``                  None       PPF decay ``mu`` (None: 0.25 / 0.33 of Tables 3 / 6, a choice)
``grace_time``                2.0        start of the safety cost (s)
``enemy_v_min, enemy_v_max``  0, 5       bounds of the adversarial ``v_d`` (m/s)
``enemy_w_max``               0.5        bound of the adversarial ``|w_d|`` (rad/s)
``effort_weight``             0.01       reward weights (see above)
``comm_weight``               0.0
``failure_penalty``           100.0
``dt``                        0.01       control / communication sample (s), ZOH
``substeps``                  2          RK4 steps per sample (5 ms; see "Integration" below)
``episode_time``              None       seconds (None: 60 / 50 s)
``max_cycles``                None       episode length in steps (overrides ``episode_time``)
============================  =========  ======================================================

``render_mode`` ("rgb_array" / "human") is accepted by every face. The paper's Figure 3
panels and the expert runs of its tables come from the reproduction app,
:mod:`baselines.reproduce.dislodging` (``run_expert``, ``draw_paper_figures``).

Code: the scenario (the paper's numbers, :class:`DislodgingConfig`, the enemy, the initial
conditions, the funnel of eq. 14) is :mod:`mrenvs.tasks.dislodging_scenario`; the record is
:mod:`mrenvs.tasks.dislodging_record`: one per env, named by :data:`RECORD_LAYOUT`
(``task.geom.funnel_margin``), the observation and then the quantities only the task reads.
The episode statistics are one :class:`~mrenvs.core.stats.EpisodeStats` (``task.stats``),
fed after every step and frozen at an env's failure; the reset writes the first sample
(t = 0) of an episode into ``task.first_sample`` (:data:`FIRST_LAYOUT`), which the summary
joins to the extremes and counts. The time base is the simulator's: ``dt`` is the control
period, ``action_repeat`` periods make one env step (the enemy moves every period; the
transmissions, statistics and reward are per step).

Integration: the reference simulation uses 10 RK4 sub-steps of 1 ms. The plant is open-loop between samples
(torques held), and its fastest mode is slow against 5 ms: under the expert's recorded torques, 2 sub-steps
stay within 3e-5 m / 1e-5 m/s of 10 sub-steps over the whole Example 2 case III episode (1 sub-step: 5.4e-4
m), so the default is 2 (``tests/test_dislodging.py::test_default_substeps_are_accurate``). The "What the
expert achieves" bands hold at both; the event-trigger counts move by up to ~1 percentage point of saving, the
same spread the trigger shows under any perturbation of that size.

Departures from the paper: the reconstructions and choices of docs/tasks/dislodging.md; agent names
``pursuer_0``/``enemy_0`` (PettingZoo's ``<role>_<index>`` form) rather than bare ``pursuer``/``enemy``
(see above). Transmission counting: the
environment counts changes of the channel values it receives ("Metrics"). With the default box, during the
initial torque saturation an out-of-box command arrives wheel-clipped, so one expert transmission may arrive
unchanged or change both channels: the env's count then differs from the expert's own count by at most the
number of samples at the wheel limit (0-8 of 5000-6000 in the paper cases). With ``channel_bound`` wide enough
for the raw commands (e.g. ``1e6``) the two counts agree exactly. The per-wheel torque limit is an environment
addition ("Departures from the paper"), not in the paper. """

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.failure_cost import failure_cost
from ..core.integrator import State
from ..core.layout import Fields, Layout
from ..core.linalg import reduce_short_axis, stack_last
from ..core.stats import (
    Count,
    EpisodeStats,
    FirstTime,
    Integral,
    Maximum,
    NanMaximum,
    NanMinimum,
    Sum,
)
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import finite_or_replaced
from ..network.triggers import ChangeDetector
from ..robots.dynamic_unicycle import DynamicUnicycle, WheelRadiusDisturbance
from ..robots.kernels import kernel_backend
from .dislodging_action import channel_action as channel_action  # (re-exported: the experts' helper)
from .dislodging_compiled import REASON_NAMES, CompiledStep, padded_rows
from .dislodging_record import (
    ENVELOPE_FAILURE,
    OBS_DIM,
    OBS_LAYOUT,
    RECORD_LAYOUT,
    FirstSample,
    bind_rows,
    failure_code,
    observation_bounds,
    write_geometry,
)
from .dislodging_scenario import (
    BAND,
    ENEMY_START,
    EPISODE_TIME,
    INITIAL_STATES,
    PPF_B0,
    PPF_BINF,
    PPF_RATE,
    DislodgingConfig,
    DislodgingParams,
    arc_step,
    nominal_enemy_velocity,
    offpaper_velocity,
    paper_enemy,
    plant_parameters,
    random_initial_states,
)

#: Without a torque limit the action box is this wide (N·m per channel).
UNLIMITED_CHANNEL_BOUND = 1e7
#: The largest magnitude of each robot state (x, y in m, phi in rad, v in m/s, omega in
#: rad/s): far past any state inside the funnel; only a blow-up within one step reaches it.
ROBOT_ENVELOPE = 1e6
#: The reward's scales of the funnel errors ``z_v``, ``z_omega`` (module docs, "Reward").
Z_SCALE_V, Z_SCALE_OMEGA = 0.125, 0.075
#: The first sample (t = 0) of an episode, as the statistics that are extremes or counts take
#: it: its reset writes these few values (instead of updating those statistics over the whole
#: batch) and the summary joins them to the statistics, which are fed from the first step on.
FIRST_LAYOUT = Layout(("e_v", 1), ("abs_e_omega", 1), ("outside_band", 1), ("outside_funnel", 1),
                      ("in_band_since_v", 1), ("in_band_since_omega", 1))
#: Agent names. PettingZoo's ``api_test`` warns on names without a ``_<number>`` suffix and the
#: shared checker tests turn warnings into failures, hence ``pursuer_0`` / ``enemy_0``.
PURSUER = "pursuer_0"
ENEMY = "enemy_0"
#: The two channels ``i`` of the paper (distance ``v``, bearing ``omega``), as summary suffixes.
CHANNELS = ("v", "omega")

class Dislodging(Task):
    __doc__ = __doc__
    name = "dislodging"
    version = 0
    Config = DislodgingConfig
    default_episode_time = 60.0
    render_fps = 20
    #: the robot's physical envelope (m, rad, m/s, rad/s): a step that would take the state
    #: past it is not taken, and the episode fails ("envelope"; mrenvs.core.envelope)
    state_envelope = {"robot": ROBOT_ENVELOPE}
    fresh_metrics = True  # (both backends stack the metrics into a new block)

    @classmethod
    def default_episode_time_for(cls, config: DislodgingConfig) -> float:
        return EPISODE_TIME[config.example]  # 60 s Example 1, 50 s Example 2

    def __init__(self, config: DislodgingConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        cfg, e = config, num_envs
        self.example = cfg.example
        self.robot = DynamicUnicycle(None if cfg.plant_scale is None else plant_parameters(cfg),
                                     torque_limit=cfg.torque_limit, include_Iw=cfg.include_Iw)
        self.agents = [PURSUER, ENEMY] if cfg.enemy == "agent" else [PURSUER]
        self.ppf_rate = PPF_RATE[cfg.example] if cfg.ppf_rate is None else float(cfg.ppf_rate)
        self.u_ref = cfg.torque_limit if cfg.torque_limit is not None else 1000.0
        bound = (float(cfg.channel_bound) if cfg.channel_bound is not None
                 else 2.0 * cfg.torque_limit if cfg.torque_limit is not None else UNLIMITED_CHANNEL_BOUND)
        self.act_high = np.array([bound, bound])
        self.act_low = -self.act_high
        self._step_cost_bound = self.step_cost_bound()
        self.enemy_low = np.array([cfg.enemy_v_min, -cfg.enemy_w_max])
        self.enemy_high = np.array([cfg.enemy_v_max, cfg.enemy_w_max])
        self.params = DislodgingParams(
            example=cfg.example, E1v=BAND["E1v"], E2v=BAND["E2v"], E1w=BAND["E1w"], E2w=BAND["E2w"],
            Ebar_v=BAND["Ebar_v"], Ebar_w=BAND["Ebar_w"], ppf_b0=PPF_B0.copy(),
            ppf_binf=PPF_BINF.copy(), ppf_rate=self.ppf_rate, torque_limit=cfg.torque_limit,
            channel_bound=bound, grace_time=cfg.grace_time, enemy=cfg.enemy,
            enemy_act_low=self.enemy_low.copy(), enemy_act_high=self.enemy_high.copy(),
        )
        self.obs_layout = OBS_LAYOUT
        self.obs_low, self.obs_high = (b.astype(np.float32) for b in observation_bounds(bound))
        w, big = 1e4, 100.0
        self.state_high = np.array([1e5, w, w, 1, 1, big, big, w, w, 1, 1, big, big], np.float32)
        self.state_low = -self.state_high
        self.state_low[0] = 0.0
        # column-major robot state: each of x, y, phi, v, omega is contiguous over the envs, so
        # the derivative and RK4's updates (which keep the layout) run on unit strides
        self.x = {"robot": np.zeros((e, 5), order="F"), "enemy": np.zeros((e, 3))}
        self.enemy_vel = np.zeros((e, 2))
        self.u_channels = np.zeros((e, 2))   # received (u_v, u_w)
        self.u = np.zeros((e, 2))            # applied wheel torques (u1, u2)
        self._u_sq = np.zeros(e)             # u1^2 + u2^2 of the last sample
        self._u_prev = np.full((e, 2), np.nan)  # (u1, u2) of the sample before (none: NaN)
        self.radius = np.full(e, self.robot.params.r)
        self._radius, self._drive = None, self.robot.drive(self.u)  # set by before_period
        self._enemy_heading = cos_sin(self.x["enemy"][:, 2])        # set by after_period
        self.disturbance = (WheelRadiusDisturbance(e, self.horizon + cfg.dt, cfg.r_hold)
                            if cfg.wheel_radius_disturbance else None)
        self.link = ChangeDetector(e, 2)
        # the event-triggered channels (u_v, u_w) as messages of the simulator's channel (the
        # actuator keeps the last command it received; every agent reads the env's counts)
        self.message_channel((2,))
        # one row per recorded quantity, contiguous over the envs; ``geom`` names them
        #: the kernels of the step: ``"numpy"`` (the reference below) or ``"numba"``
        #: (:mod:`mrenvs.robots.kernels`: the same bits, tests/test_kernels_dislodging.py)
        self.backend = kernel_backend()
        # (rows a cache line more than a batch apart: the compiled step writes many at once)
        self._record = padded_rows(RECORD_LAYOUT.width, e)
        self.geom: Fields = bind_rows(RECORD_LAYOUT, self._record)
        self._first = np.zeros((FIRST_LAYOUT.width, e))
        self.first_sample: Fields = bind_rows(FIRST_LAYOUT, self._first)
        self._outside = np.zeros((3, e), dtype=bool)
        self.outside = self._outside[:2]        # rows: z_i outside H_i, i = v, omega
        self.outside_band = self._outside[2]    # z outside H
        # a wheel torque at its limit (docs/tasks/dislodging.md, "Departures from the paper")
        self.at_limit = np.zeros(e, dtype=bool)
        self.failed = np.zeros(e, dtype=bool)
        self.failure_code = np.zeros(e, dtype=np.int64)  # index into dislodging_record.FAILURE_REASONS
        self.stats = self._episode_statistics()
        self._settings = {"torque_limit": self.robot.torque_limit, "dt": self.dt,  # of every summary
                          "r_hold": cfg.r_hold if self.disturbance is not None else None}
        self._prepare_starts()
        #: the compiled step (:mod:`mrenvs.tasks.dislodging_compiled`), or None: NumPy
        # (not the disturbed wheel radius: per-env gains)
        self._compiled = CompiledStep(self) if self.backend == "numba" and self.disturbance is None else None

    def integrate_period(self, x: State, substeps: int, staged: bool) -> State:
        """The period by RK4 of :meth:`derivative`, or in place by the numba kernels
        (``backend="numba"``, :meth:`CompiledStep.period
        <mrenvs.tasks.dislodging_compiled.CompiledStep.period>`, the envelope kept)."""
        if self._compiled is None:
            return super().integrate_period(x, substeps, staged)
        return self._compiled.period(self, x, substeps)

    def _episode_statistics(self) -> EpisodeStats:
        """The statistics of the episode summary (docs/tasks/dislodging.md, "Metrics"), by name (the first
        sample of an
        episode, t = 0, joins them in the summary: :data:`FIRST_LAYOUT`)."""
        return EpisodeStats(
            self.num_envs, self.step_dt,
            # every sample z(t_k)
            steps_outside_band=Count(), steps_outside_funnel=Count(), min_e_v=NanMinimum(),
            max_e_v=NanMaximum(initial=0.0), max_abs_e_omega=NanMaximum(initial=0.0),
            failure_time=FirstTime(),
            # per channel i (one statistic each: an (E, 2) state would loop over the pairs) the
            # time after the last sample outside H_i, t_k + dt (0: never outside): z_i in H_i since
            **{f"in_band_since_{i}": Maximum(initial=0.0) for i in CHANNELS},
            # the samples after the grace period
            safety_cost=Sum(), samples_after_grace=Count(), sum_e_v=Sum(),
            **{f"sum_sq_z_{i}": Sum() for i in CHANNELS},
            **{f"max_abs_z_{i}": NanMaximum(initial=0.0) for i in CHANNELS},
            # the wheel torques applied at every step
            effort=Integral(), max_abs_torque=Maximum(initial=0.0),
            torque_variation=Sum(), samples_at_limit=Sum(),
        )

    def _prepare_starts(self) -> None:
        """The start of every env (the case of env ``i`` is ``cases[i % len(cases)]``: its row
        of Tables 2 / 5 or a fresh draw), and the record at t = 0 of the fixed starts."""
        cfg, e = self.config, self.num_envs
        case_of = [cfg.cases[i % len(cfg.cases)] for i in range(e)]
        self._drawn_start = np.array([case == "random" for case in case_of])
        self._any_drawn = bool(self._drawn_start.any())
        self._fixed_start = np.array([np.zeros(5) if case == "random" else INITIAL_STATES[cfg.example][case]
                                      for case in case_of], dtype=float).reshape(e, 5)
        # the enemy's posture and velocity command at t = 0
        self._enemy_start = np.array(ENEMY_START[cfg.example])
        t0 = np.zeros(1)
        v0 = (nominal_enemy_velocity(cfg.example, t0) if cfg.enemy in ("paper", "agent")
              else offpaper_velocity(cfg.enemy, t0))
        self._enemy_vel0 = np.concatenate(v0)
        # a start's enemy posture, its velocity command and nothing received, for up to every env
        self._at_start = (np.broadcast_to(self._enemy_start, (e, 3)),
                          np.broadcast_to(self._enemy_vel0, (e, 2)), np.zeros((e, 2)))
        self._start = self._first_sample(self._fixed_start)
        if len(set(case_of)) == 1:  # one start for every env: one column, broadcast at reset
            self._start = self._start.columns(slice(0, 1))

    # ---- reset ------------------------------------------------------------
    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        x = self.x
        if self._compiled is not None and self._compiled.reset(self, env_ids, rngs):
            return self._first_statistics(env_ids)  # (every start drawn, in a few kernel calls)
        if self._compiled is not None:  # (the assignments below but the starts, in one kernel call)
            self._compiled.restart(self, env_ids)
        else:
            self._restart(env_ids)
        # a drawn start takes the first numbers of its env's generator (then the radius sequence);
        # the fixed starts are written to the other rows only (every row, when none is drawn)
        drawn_mask = self._drawn_start[env_ids] if self._any_drawn else None
        drawn = np.flatnonzero(drawn_mask) if drawn_mask is not None else ()
        fixed = env_ids if drawn_mask is None else env_ids[~drawn_mask]
        if len(fixed):
            x["robot"][fixed] = self._fixed_start[fixed]
        if len(drawn):
            rows, drawn_rngs = env_ids[drawn], [rngs[k] for k in drawn]
            if self._compiled is None or not self._compiled.drawn_starts(self, rows, drawn_rngs):
                x["robot"][rows] = random_initial_states(drawn_rngs, self._enemy_start)
        if self.disturbance is not None:
            self.disturbance.reset(env_ids, rngs)
        if self._compiled is None:  # (the compiled restart resets the link's rows too)
            self.link.reset(env_ids)
        self.messages.reset(env_ids, rngs, 0.0)
        if len(fixed):
            self._write_first_sample(fixed, self._start if len(self._start.code) == 1
                                     else self._start.columns(fixed))
        if len(drawn):
            rows = env_ids[drawn]
            if self._compiled is not None:
                self._compiled.first_sample(self, rows)
            else:
                self._write_first_sample(rows, self._first_sample(x["robot"][rows]))
        self._first_statistics(env_ids)

    def _first_statistics(self, env_ids: np.ndarray) -> None:
        """The end of a reset of the rows ``env_ids``, their first samples written."""
        # the statistics of the first sample: in ``first_sample``, but for the time of a failure (an
        # env may start outside its funnel) and the statistics after a grace period of 0
        if self.failed[env_ids].any() or self.config.grace_time <= 1e-9:
            rows = np.zeros(self.num_envs, dtype=bool)
            rows[env_ids] = True
            self.stats.update(self.t, rows=rows, failure_time=self.failed)
            if self.config.grace_time <= 1e-9:
                self._record_after_grace(rows)
        self.stats.freeze(self.failed)

    def _restart(self, env_ids: np.ndarray) -> None:
        """The rows ``env_ids`` of the enemy, its command, the torques, the wheel radius and the
        episode statistics at their start."""
        self.x["enemy"][env_ids] = self._enemy_start
        self.enemy_vel[env_ids] = self._enemy_vel0
        self.u_channels[env_ids] = 0.0
        self.u[env_ids] = 0.0
        self._u_sq[env_ids] = 0.0
        self._u_prev[env_ids] = np.nan
        self.radius[env_ids] = self.robot.params.r
        self.at_limit[env_ids] = False
        self.stats.reset(env_ids)

    def _first_sample(self, robot: np.ndarray) -> FirstSample:
        """The first sample (t = 0) of robots starting at ``robot`` ``(n, 5)``: the enemy at its
        start, nothing received yet."""
        n, (enemy, enemy_vel, zeros) = len(robot), self._at_start
        first = bind_rows(RECORD_LAYOUT, np.empty((RECORD_LAYOUT.width, n)))
        phi_d = self._enemy_start[2]
        write_geometry(first, robot, enemy[:n], zeros[:n, 0], enemy_vel[:n], zeros[:n],
                       (np.cos(phi_d), np.sin(phi_d)), self.ppf_rate)
        out_i = ~(first.band_gap > 0).T  # z_i outside H_i, i = v, omega
        outside = np.concatenate([out_i, out_i.any(0, keepdims=True)])
        since = np.where(out_i, self.step_dt, 0.0)  # t_0 + dt where outside H_i
        joined = {"e_v": first.e_v, "abs_e_omega": np.abs(first.e_omega), "outside_band": outside[2],
                  "outside_funnel": ~(first.funnel_margin > 0), "in_band_since_v": since[0],
                  "in_band_since_omega": since[1]}
        code = failure_code(robot, enemy[:n], first)
        return FirstSample(first.array.T, outside, code, code > 0,
                            np.array([joined[name] for name in FIRST_LAYOUT.names], dtype=float))

    def _write_first_sample(self, rows: np.ndarray, first: FirstSample) -> None:
        self._record[:, rows] = first.record
        self._outside[:, rows] = first.outside
        self.failure_code[rows] = first.code
        self.failed[rows] = first.failed
        self._first[:, rows] = first.joined

    # ---- network and dynamics ----------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        """Channel torques -> link counter -> wheels (eq. 61, reconstructed) -> per-wheel limit
        (docs/tasks/dislodging.md, "Departures from the paper")."""
        if self._compiled is not None and self._compiled.apply_action(self, action):
            return
        channels = action[:, 0, :]
        fire = self.link.step(channels, self.t)
        channels = self.messages.send(channels, fire)  # the transmissions that arrive
        self.u_channels = channels.copy()
        u = self.robot.wheels_from_channels(channels[:, 0], channels[:, 1], out=self.u)
        self.robot.saturate(u, out=u)
        if self.config.enemy == "agent":
            a = np.clip(action[:, 1, :] / self.act_high, -1.0, 1.0)
            self.enemy_vel = self.enemy_low + 0.5 * (a + 1.0) * (self.enemy_high - self.enemy_low)

    def before_period(self) -> None:
        """Held over the period: the wheel radius (docs/tasks/dislodging.md, "The paper's cases") and the
        input terms of eq. 3."""
        if self.disturbance is not None:
            self.radius = self._radius = self.disturbance.value(self.t)
        if self._compiled is None:  # (the compiled period takes the torques as they are)
            self._drive = self.robot.drive(self.u, self._radius)
        if self.config.enemy not in ("paper", "agent"):  # the off-paper enemy's velocity mid-period
            self._period_start = self.t.copy()

    def derivative(self, t: np.ndarray, x: State) -> State:
        return {"robot": self.robot.derivative(x["robot"], None, self._radius, self._drive)}

    def after_period(self) -> None:
        """The enemy at the end of the period (eq. 4): in closed form on the paper's paths
        (eqs. 90-92), else an exact arc under the velocity held over the period."""
        cfg = self.config
        if self._compiled is not None and self._compiled.paper_enemy(self):
            return
        if cfg.enemy == "paper":
            xd, yd, phid, vd, wd, cos_d, sin_d = paper_enemy(cfg.example, self.t, heading_trig=True)
            self.x["enemy"] = stack_last([xd, yd, phid])
            if cfg.example == 2:  # Example 1's command (2 m/s, 0.1 rad/s) never changes
                self.enemy_vel = stack_last([vd, wd])
            self._enemy_heading = (cos_d, sin_d)
            return
        if cfg.enemy == "agent":
            v_mid, w_mid = self.enemy_vel[:, 0], self.enemy_vel[:, 1]
        else:
            v_mid, w_mid = offpaper_velocity(cfg.enemy, self._period_start + 0.5 * self.dt)
        self.x["enemy"] = arc_step(self.x["enemy"], v_mid, w_mid, self.dt)
        if cfg.enemy != "agent":
            self.enemy_vel = np.stack(offpaper_velocity(cfg.enemy, self.t), axis=-1)
        phid = self.x["enemy"][:, 2]
        self._enemy_heading = (np.cos(phid), np.sin(phid))

    def post_step(self) -> None:
        """The record of the new sample, the failures (docs/tasks/dislodging.md, "Observation, action,
        reward") and the statistics."""
        if self._compiled is not None:
            return self._compiled.post_step(self)
        x, u = self.x, self.u
        g = self.geom
        write_geometry(g, x["robot"], x["enemy"], self.t, self.enemy_vel, self.u_channels,
                       self._enemy_heading, self.ppf_rate)
        np.logical_not(g.band_gap.T > 0, out=self.outside)
        np.logical_or(self.outside[0], self.outside[1], out=self.outside_band)
        code = failure_code(x["robot"], x["enemy"], g)
        if self.left_envelope.any():  # the step was not taken: the state is the last inside
            code[self.left_envelope & (code == 0)] = ENVELOPE_FAILURE
        new = ~self.failed & (code > 0)
        np.copyto(self.failure_code, code, where=new)
        self.failed |= new
        u1, u2 = u[:, 0], u[:, 1]
        self._u_sq = u1**2 + u2**2  # the reward's effort term too
        change = np.abs(u - self._u_prev)
        self._u_prev[...] = u
        abs_u = np.abs(u)
        t_next, e_v = self.t + self.step_dt, g.e_v
        values: dict[str, Any] = {
            "steps_outside_band": self.outside_band, "min_e_v": e_v, "max_e_v": e_v,
            "max_abs_e_omega": np.abs(g.e_omega),
            **{f"in_band_since_{i}": np.where(out, t_next, 0.0) for i, out in zip(CHANNELS, self.outside)},
            "effort": self._u_sq, "max_abs_torque": reduce_short_axis(np.maximum, abs_u, -1),
            # the first sample has no previous torques (NaN): it adds 0 (fmax(NaN, 0) = 0)
            "torque_variation": np.fmax(change[:, 0] + change[:, 1], 0.0)}
        lim = self.robot.torque_limit
        if lim is not None:
            self.at_limit = reduce_short_axis(np.logical_or, abs_u >= lim * (1 - 1e-12), -1)
            values["samples_at_limit"] = self.at_limit
        # (Count and FirstTime change nothing where their condition is false: fed when it holds)
        out_funnel = ~(g.funnel_margin > 0)
        if out_funnel.any():
            values["steps_outside_funnel"] = out_funnel
        if new.any():
            values["failure_time"] = new
        self.stats.update(self.t, **values)
        after = self.t >= self.config.grace_time - 1e-9
        if after.any():  # (none in the first 2 s of every episode)
            self._record_after_grace(after)
        self.stats.freeze(new)  # a failed env keeps its statistics until its reset

    # ---- record, failure, statistics -----------------------------------------
    def _record_after_grace(self, rows: np.ndarray) -> None:
        """Add the sample at ``self.t`` to the statistics after the grace period (envs ``rows``)."""
        g = self.geom
        z_v, z_w = g.z[:, 0], g.z[:, 1]
        self.stats.update(self.t, rows=rows, safety_cost=self.outside_band, samples_after_grace=1,
                          sum_e_v=g.e_v, sum_sq_z_v=z_v**2, sum_sq_z_omega=z_w**2, max_abs_z_v=np.abs(z_v),
                          max_abs_z_omega=np.abs(z_w))

    # ---- observation, reward, cost, metrics ------------------------------------
    def observe(self) -> np.ndarray:
        obs = finite_or_replaced(self.geom.array[:, :OBS_DIM], nan=0.0, posinf=1e30, neginf=-1e30)
        # every agent observes the same row (BatchedSim copies it out)
        return obs[:, None, :] if self.n_agents == 1 else \
            np.broadcast_to(obs[:, None, :], (self.num_envs, self.n_agents, OBS_DIM))

    def saturated_observation(self, low: np.ndarray, high: np.ndarray) -> np.ndarray | None:
        # the compiled step forms it in one pass (Task.saturated_observation)
        return None if self._compiled is None else self._compiled.saturated_observation(self, low, high)

    def reward(self) -> np.ndarray:
        cfg, z = self.config, self.geom.z
        if self._compiled is not None:
            return self._compiled.reward(self, (Z_SCALE_V, Z_SCALE_OMEGA))
        track = (z[:, 0] / Z_SCALE_V) ** 2 + (z[:, 1] / Z_SCALE_OMEGA) ** 2
        r = -(track + cfg.effort_weight * (self._u_sq / self.u_ref**2)) * self.step_dt
        if cfg.comm_weight:  # (r - 0 * sent is r)
            r = r - cfg.comm_weight * reduce_short_axis(np.add, self.link.transmitted.astype(float), -1)
        if cfg.reward_version == 0:
            r = r - cfg.failure_penalty * self.failed
            r = finite_or_replaced(r, nan=-cfg.failure_penalty, neginf=-1e6)
            r = np.maximum(r, -1e6)
        else:  # v1 (docs/tasks/dislodging.md, "Reward"): capped at W, the failing step charged
            bound = self._step_cost_bound  # (H - k + 1) W besides failure_penalty
            r = np.maximum(finite_or_replaced(r, nan=-bound, neginf=-bound), -bound)
            r = r - cfg.failure_penalty * self.failed - failure_cost(
                self.failed, self.t, self.step_dt, self.horizon_steps, bound)
        return np.stack([r, -r], axis=-1) if self.n_agents == 2 else r[:, None]

    def step_cost_bound(self) -> float:
        """``W``, the largest cost of one env step that does not fail: ``z`` is inside the
        funnel, whose envelopes start at ``B(0) = 1`` and shrink (eq. 14), so
        ``|z_v|, |z_omega| < 1``; each wheel's torque is at most ``torque_limit`` (the channel
        bound without a limit); at most one transmission per channel and step::

            W = step_dt [ (1 / 0.125)^2 + (1 / 0.075)^2 + effort_weight 2 u_max^2 / U^2 ]
                + 2 comm_weight

        A step whose cost exceeds ``W`` (the failing one) is capped there."""
        cfg = self.config
        b_v, b_w = float(PPF_B0[:2].max()), float(PPF_B0[2:].max())
        u_max = cfg.torque_limit if cfg.torque_limit is not None else float(self.act_high[0])
        rate = (b_v / Z_SCALE_V) ** 2 + (b_w / Z_SCALE_OMEGA) ** 2 \
            + cfg.effort_weight * 2 * (u_max / self.u_ref) ** 2
        return self.step_dt * rate + 2 * cfg.comm_weight

    def terminated_env(self) -> np.ndarray:
        """Per-env terminal failure ``(E,)`` (docs/tasks/dislodging.md, "Observation, action, reward")."""
        return self.failed.copy()

    def terminated(self) -> np.ndarray:
        return np.repeat(self.failed[:, None], self.n_agents, axis=1)

    def cost(self) -> np.ndarray:
        if self._compiled is not None:
            return self._compiled.cost(self)
        after = self.t >= self.config.grace_time - 1e-9
        c = (self.outside_band & after).astype(float)
        return np.repeat(c[:, None], self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        if self._compiled is not None:
            return self._compiled.metrics(self)
        g, link = self.geom, self.link
        z, band_margin = g.z, g.band_margin
        per_env = {  # flags as booleans: the float conversion below makes them 0.0 / 1.0
            "e_v": g.e_v, "e_omega": g.e_omega, "z_v": z[:, 0], "z_omega": z[:, 1],
            "funnel_margin": g.funnel_margin, "band_margin": band_margin,
            "band_violation": np.maximum(-band_margin, 0.0),
            "outside_band": self.outside_band,
            "transmit_v": link.transmitted[:, 0], "transmit_omega": link.transmitted[:, 1],
            "u1": self.u[:, 0], "u2": self.u[:, 1], "at_limit": self.at_limit,
            "wheel_radius": self.radius,
        }
        # one conversion, one nan_to_num and one repeat for all metrics (this runs every step)
        stacked = finite_or_replaced(np.array(list(per_env.values()), dtype=float))[:, :, None]
        if self.n_agents > 1:
            stacked = np.repeat(stacked, self.n_agents, axis=2)
        return dict(zip(per_env, stacked))

    # ---- episode summary --------------------------------------------------------
    def summary_columns(self, env_ids: np.ndarray) -> dict[str, Any]:
        """The episode summaries (docs/tasks/dislodging.md, "Metrics") of ``env_ids`` as columns by name
        (:mod:`mrenvs.core.columns`; NaN reads None): the statistics (joined with the first
        sample), link counts and the record's last sample. Columns, because under random
        actions ~5 % of a large batch ends on every step."""
        ids = np.asarray(env_ids, dtype=int)
        if self._compiled is not None:
            return self._compiled.summary_columns(self, ids)
        st, link, g, first, dt = self.stats, self.link, self.geom, self.first_sample, self.step_dt
        failed = self.failed[ids]
        end = np.where(failed, st["failure_time"][ids], self.t[ids])  # the time of the last sample
        samples = np.rint(end / dt).astype(np.int64)  # the steps (time-triggered transmissions)
        per_sample = np.maximum(samples, 1)
        n_after = st["samples_after_grace"][ids]
        per_after = np.maximum(n_after, 1)
        outside = {k: st[f"steps_outside_{k}"][ids] + first[f"outside_{k}"][ids].astype(np.int64)
                   for k in ("band", "funnel")}
        sent, longest, shortest = link.count[ids].T, link.max_interval[ids].T, link.min_interval[ids].T
        # enter-and-stay time of H_i: 0 if never outside it, NaN (None) if outside at the last sample
        since = (np.maximum(st[f"in_band_since_{i}"][ids], first[f"in_band_since_{i}"][ids])
                 for i in CHANNELS)
        end_next = end + dt
        tc_v, tc_w = (np.where(s == end_next, np.nan, s) for s in since)

        # the fraction of the time-triggered count saved, per channel and of the two together
        saving = np.where(samples > 0, 1 - np.array([sent[0], sent[1], 0.5 * (sent[0] + sent[1])])
                          / per_sample, 0.0)
        e_v0 = first.e_v[ids]
        rounded = {  # to 1e-9, None where not finite
            "failure_time": st["failure_time"][ids], "min_e_v": np.fmin(st["min_e_v"][ids], e_v0),
            "max_e_v": np.fmax(st["max_e_v"][ids], e_v0),
            "max_abs_e_omega": np.fmax(st["max_abs_e_omega"][ids], first.abs_e_omega[ids]),
            "convergence_time_v": tc_v, "convergence_time_omega": tc_w,
            "convergence_time": np.maximum(tc_v, tc_w),  # None while one channel is outside
            "final_e_v": g.e_v[ids], "final_e_omega": g.e_omega[ids],
            **{f"max_interval_{i}": longest[k] for k, i in enumerate(CHANNELS)},
            **{f"min_interval_{i}": shortest[k] for k, i in enumerate(CHANNELS)}}
        after_grace = {  # None where no sample is after the grace period
            **{f"rms_z_{i}": np.sqrt(st[f"sum_sq_z_{i}"][ids] / per_after) for i in CHANNELS},
            **{f"max_abs_z_{i}": st[f"max_abs_z_{i}"][ids] for i in CHANNELS},
            "mean_e_v": st["sum_e_v"][ids] / per_after}
        plain = {
            "time": self.t[ids], **{k: st[k][ids] for k in ("safety_cost", "effort", "max_abs_torque",
                                                              "torque_variation")},
            "time_outside_band": outside["band"] * dt, "time_outside_funnel": outside["funnel"] * dt,
            "saving_v": saving[0], "saving_omega": saving[1], "saving": saving[2],
            "fraction_at_limit": np.where(samples > 0, st["samples_at_limit"][ids] / per_sample, 0.0)}
        counts = {
            "steps_outside_band": outside["band"], "steps_outside_funnel": outside["funnel"],
            "transmissions_v": sent[0], "transmissions_omega": sent[1], "transmissions_w": sent[1],
            "transmissions_tt": samples}
        objects = {"failure": failed, "failure_reason": REASON_NAMES[self.failure_code[ids]]}
        # each group converted as one block (these run for every env that ends)
        r = np.round(np.array(list(rounded.values()), dtype=float), 9)
        np.copyto(r, np.nan, where=~np.isfinite(r))
        a = np.array(list(after_grace.values()), dtype=float)
        np.copyto(a, np.nan, where=n_after == 0)  # (a mask over the envs, broadcast over the rows)
        p = np.array(list(plain.values()), dtype=float)
        return {**self._settings, **dict(zip(rounded, r)), **dict(zip(after_grace, a)),
                **dict(zip(plain, p)), **counts, **objects}

    def global_state(self) -> np.ndarray:
        r, d = self.x["robot"], self.x["enemy"]
        s = np.stack([self.t, r[:, 0], r[:, 1], np.cos(r[:, 2]), np.sin(r[:, 2]), r[:, 3], r[:, 4],
                      d[:, 0], d[:, 1], np.cos(d[:, 2]), np.sin(d[:, 2]), self.enemy_vel[:, 0],
                      self.enemy_vel[:, 1]], axis=-1)
        return np.nan_to_num(s, nan=0.0)

    # ---- drawing ------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return np.stack([self.x["robot"][:, :2], self.x["enemy"][:, :2]], axis=1)

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from .dislodging_draw import draw_scene

        g, x = self.geom, self.x
        draw_scene(ax, x["robot"][env_id], x["enemy"][env_id], g.funnel[env_id], float(self.t[env_id]),
                   float(g.e_v[env_id]), float(g.e_omega[env_id]), trail)
