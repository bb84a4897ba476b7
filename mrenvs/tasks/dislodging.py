"""Dislodging: a torque-driven wheeled robot keeps an enemy inside asymmetric distance/bearing bands.

Paper: "Fixed-Time Adaptive Event-Triggered Guaranteed Performance Tracking Control of
Nonholonomic Mobile Robots under Asymmetric State Constraints"
(``shared/papers/004_5ed16ae6574e6cd2.txt``); cleaned-up equations in
``shared/papers/dislodging.md`` (the "spec"; equation numbers below are the paper's).

A nonholonomic mobile robot (the ``pursuer``) with wheel-torque dynamics (eq. 3,
:class:`mrenvs.robots.DynamicUnicycle`, Table 1) must hold a moving enemy at distance
``e_v in (0.95, 1.2)`` m and bearing ``e_w in (-0.05, 0.1)`` rad (the *hard band*
``H``, eqs. 12-13) while staying inside the shrinking *prescribed-performance funnel*
``F(t): -B_2i(t) < z_i < B_1i(t)`` (eqs. 14-15, spec R6), ``z_v = e_v - 1``, ``z_w = e_w``
(eq. 11). Every paper initial condition starts outside ``H`` (spec §3.1, §4.4): ``F`` is the
envelope that must never be left (terminal constraint), ``H`` must hold after a grace period
(per-step cost). Actuation is over a network: the environment counts a transmission on a
torque channel whenever the submitted value changes (the paper's event-triggered
mechanism, eq. 36, lives in the expert and in :class:`baselines.dislodging.EventTriggerWrapper`).

Agents: ``["pursuer_0"]`` with a scripted enemy (default), or ``["pursuer_0", "enemy_0"]`` with
``enemy="agent"``: the enemy is then a second, adversarial agent choosing ``(v_d, w_d)``
(eq. 4) with reward equal to minus the pursuer's. (The names carry a ``_0`` suffix because
PettingZoo's ``api_test`` warns on ``pursuer``/``enemy`` and the shared checker tests treat
warnings as failures; :data:`PURSUER` and :data:`ENEMY` hold them.)

Geometry (eqs. 5-7, 28)::

    x~ = cos(phi)(x_d - x) + sin(phi)(y_d - y),   y~ = -sin(phi)(x_d - x) + cos(phi)(y_d - y)
    e_v = ||(x, y) - (x_d, y_d)||,   e_w = atan2(y~, x~),   theta = e_w + phi - phi_d

Observation (float32, 23 values, the same vector for both agents; it carries everything the
paper's controller measures, spec §8.2):

=====  ======================  =======================================================
index  quantity                meaning
=====  ======================  =======================================================
0      ``t``                   episode time (s); the funnels ``l(t)``, ``B(t)`` need it
1, 2   ``e_v, e_w``            relative distance (m) and bearing (rad), eqs. 6-7
3, 4   ``z_v, z_w``            tracking errors ``e - E_bar`` (eq. 11)
5, 6   ``sin, cos theta``      auxiliary angle of eq. 28
7, 8   ``v, w``                robot linear / angular velocity (m/s, rad/s)
9, 10  ``v_d, w_d``            enemy velocity command in force (m/s, rad/s)
11-14  ``B_1v, B_2v, B_1w,     current PPF funnel envelopes (eq. 14)
       B_2w``
15, 16 ``u_v, u_w``            channel torques received over the last period (N·m)
17, 18 ``sin, cos phi``        robot heading
19, 20 ``sin, cos phi_d``      enemy heading
21, 22 ``x_d - x, y_d - y``    enemy position relative to the robot, earth frame (m)
=====  ======================  =======================================================

Action of the pursuer: the channel torques ``(u_v, u_w)`` normalised to ``[-1, 1]``, mapped
onto ``[-U_c, U_c]^2`` with ``U_c = channel_bound`` (default ``2 torque_limit``, spec §8.2;
``1e7`` N·m without a limit). The actuator applies ``u1 = (u_v + u_w)/2``,
``u2 = (u_v - u_w)/2`` (eq. 61, spec R10) and clips each wheel to
``[-torque_limit, torque_limit]`` (spec §9.1: the paper's gains diverge in the first sample
without it). A command outside the box is clipped channel-wise first; the expert therefore
sends an out-of-box command as its wheel-clipped equivalent ``(u1c + u2c, u1c - u2c)``, which
the actuator applies exactly as it would the raw command.
Action of the enemy (``enemy="agent"``): ``a in [-1, 1]^2`` mapped to
``v_d = v_min + (a_0 + 1)(v_max - v_min)/2``, ``w_d = a_1 w_max`` (defaults ``[0, 5]`` m/s,
``0.5`` rad/s). Both agents share one action box (the faces need one ``act_low/high``); the
task maps the enemy's row from the pursuer's units back to ``[-1, 1]`` and onto its own
bounds (``params.enemy_act_low/high``).

Reward of the pursuer per step (spec §8.6 suggestion, not from the paper)::

    -[(z_v/0.125)^2 + (z_w/0.075)^2 + effort_weight (u1^2 + u2^2)/U^2] dt
    - comm_weight * (transmissions this step) - failure_penalty * [failure]

(``U`` = ``torque_limit`` or 1000 N·m without a limit). The enemy's reward is its negative.

Cost (``infos[agent]["cost"]``, Safety-Gymnasium style, spec §8.4):
``1[z(t_k) not in H]`` for ``t_k >= grace_time`` (2 s), else 0.

Termination (failure, spec §8.4): ``z`` leaves the PPF funnel (strict inequalities), the
enemy leaves the forward half-plane (``|e_w| >= pi/2``) or the state is non-finite.
Truncation: ``episode_time`` (60 s Example 1, 50 s Example 2, spec R17) or ``max_cycles``.

Per-step metrics (``infos[agent]["metrics"]``): ``e_v``, ``e_omega``, ``z_v``, ``z_omega``,
``funnel_margin`` / ``band_margin`` (smallest distance of ``z`` to the funnel / band
bounds, negative outside), ``band_violation`` (``max(0, -band_margin)``), ``outside_band``,
``transmit_v``, ``transmit_omega``, ``u1``, ``u2`` (applied wheel torques), ``at_limit``,
``wheel_radius`` (privileged: the plant's current radius).

Episode summary (``infos[agent]["episode"]``, spec §8.6): ``failure`` (bool),
``failure_time``, ``failure_reason``; ``safety_cost`` (cost sum), ``steps_outside_band``
(unrestricted, from t = 0), ``time_outside_band``, ``steps_outside_funnel``,
``time_outside_funnel``; ``min_e_v``,
``max_e_v``, ``max_abs_e_omega``; ``convergence_time_v`` / ``_omega`` (enter-and-stay time in
``H_i``, ``None`` when not in ``H_i`` at the end) and ``convergence_time`` (their max);
``rms_z_v``, ``rms_z_omega``, ``max_abs_z_v``, ``max_abs_z_omega`` (after the grace period);
``final_e_v``, ``mean_e_v`` (after the grace period); ``transmissions_v``,
``transmissions_omega`` (alias ``transmissions_w``), ``transmissions_tt`` (time-triggered
count per channel = steps), ``saving_v``, ``saving_omega``, ``saving`` (total fraction saved),
``max_interval_v/_omega``, ``min_interval_v/_omega`` (s); ``effort`` (integral of
``u1^2 + u2^2``), ``max_abs_torque``, ``torque_variation``, ``fraction_at_limit``; the settings
``torque_limit``, ``dt``, ``r_hold``.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

============================  =========  ======================================================
key                           default    meaning
============================  =========  ======================================================
``example``                   1          1: circle R = 20 m (eq. 90, Table 2-3); 2: two-section
                                         path (eqs. 91-92, Tables 5-6, spec R14, switch at 5 pi)
``case``                      "I"        initial condition "I", "II", "III" (Tables 2, 5) or
                                         "random" (spec §8.5, seeded); a tuple of these is
                                         cycled over the envs of a batch (env i: case[i % n])
``enemy``                     "paper"    "paper" (the example's generator), off-paper "line"
                                         (v_d = 2, w_d = 0), "fast_circle" (4, 0.2), "weave"
                                         (2.5, 0.4 sin 0.5t) from the example's enemy start
                                         (spec §2.3), or "agent" (second, adversarial agent)
``torque_limit``              1000.0     per-wheel limit (N·m, > 0) or ``None`` (no limit; the
                                         paper-exact gains then diverge, spec §9.1)
``channel_bound``             None       action box half-width (N·m per channel); None:
                                         ``2 torque_limit`` (``1e7`` without a limit)
``wheel_radius_disturbance``  False      ``r(t) ~ U[0.12, 0.18]`` redrawn every ``r_hold`` s
``r_hold``                    0.01       redraw period of the disturbed radius (s)
``include_Iw``                False      add ``I_w`` to ``m1`` (spec R16)
``ppf_rate``                  None       PPF decay ``mu`` (None: 0.25 / 0.33 of Tables 3 / 6, R15)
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

``render_mode`` ("rgb_array" / "human") is accepted by every face. :func:`draw_paper_figures`
writes the paper's Figure 3 panels.

Integration: the spec simulates with 10 RK4 sub-steps of 1 ms. The plant is open-loop
between samples (torques held), and its fastest mode is slow against 5 ms: under the
expert's recorded torques, 2 sub-steps stay within 3e-5 m / 1e-5 m/s of 10 sub-steps over
the whole Example 2 case III episode (1 sub-step: 5.4e-4 m), so the default is 2
(``tests/test_dislodging.py::test_default_substeps_are_accurate``). The spec's §7.2 bands hold
at both; the event-trigger counts move by up to ~1 percentage point of saving, the same spread
the trigger shows under any perturbation of that size.

Spec deviations: none in the equations (R1-R20 as the spec states them); agent names
``pursuer_0``/``enemy_0`` instead of the issue's ``pursuer``/``enemy`` (see above).
Transmission counting: the environment counts changes of the channel values it receives
(spec §8.6). With the default box, during the initial torque saturation an out-of-box command
arrives wheel-clipped, so one expert transmission may arrive unchanged or change both channels:
the env's count then differs from the expert's own count by at most the number of samples at
the wheel limit (0-8 of 5000-6000 in the paper cases). With ``channel_bound`` wide enough for
the raw commands (e.g. ``1e6``) the two counts agree exactly. The per-wheel torque limit is an
environment addition (spec §9.1), not in the paper.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..core.config import ConfigError, TaskConfig, check_choice, check_positive
from ..core.integrator import State
from ..core.linalg import reduce_short_axis, stack_last
from ..core.task import Task
from ..core.trig import cos_sin
from ..core.validation import finite_or_replaced
from ..network.triggers import ChangeDetector
from ..robots.dynamic_unicycle import DynamicUnicycle, WheelRadiusDisturbance

HALF_PI = 0.5 * np.pi
CASES = ("I", "II", "III")
ENEMIES = ("paper", "line", "fast_circle", "weave", "agent")
#: Tables 2 and 5: robot state ``(x, y, phi, v, omega)`` at t = 0.
INITIAL_STATES = {
    1: {"I": (-0.2, 0.8, -np.pi / 4, 1.0, 0.0), "II": (-1.4, -0.6, -np.pi / 6, 3.0, 0.8),
        "III": (-1.6, 0.2, 0.0, 1.8, 2.4)},
    2: {"I": (0.2, -23.1, -np.pi / 3, 2.3, 1.0), "II": (-0.7, -23.8, -np.pi / 6, 3.0, 1.5),
        "III": (-0.4, -24.6, np.pi / 2, 3.5, 2.0)},
}
#: Enemy posture at t = 0 (spec §6.1).
ENEMY_START = {1: (0.0, 0.0, 0.0), 2: (0.0, -24.0, 0.0)}
#: Example 2 switching time (spec §2.2, R14).
T_SWITCH = 5 * np.pi
#: Hard band of eqs. 8-13 (first line of Tables 3 and 6): E1v, E2v, E1w, E2w, E_bar_v, E_bar_w.
BAND = {"E1v": 1.2, "E2v": 0.95, "E1w": 0.1, "E2w": -0.05, "Ebar_v": 1.0, "Ebar_w": 0.0}
#: PPF (eq. 14): B_ji(0), B_ji(inf) as (B1v, B2v, B1w, B2w); decay mu (R15).
PPF_B0 = np.array([1.0, 1.0, 1.0, 1.0])
PPF_BINF = np.array([0.2, 0.05, 0.1, 0.05])
PPF_RATE = {1: 0.25, 2: 0.33}
EPISODE_TIME = {1: 60.0, 2: 50.0}
#: ``failure_reason`` of the episode summary, by the code ``_failure_reason`` returns.
FAILURE_REASONS = {0: None, 1: "funnel", 2: "half_plane", 3: "non_finite"}
_REASON_NAMES = np.array([FAILURE_REASONS[k] for k in range(len(FAILURE_REASONS))], dtype=object)
#: Without a torque limit the action box is this wide (N·m per channel).
UNLIMITED_CHANNEL_BOUND = 1e7
OBS_DIM = 23
#: Rows of the per-env record ``Dislodging._plane`` (one row per quantity, one column per
#: env): the observation in its order (the table above), then what only the task uses.
PLANE = ("t", "e_v", "e_w", "z_v", "z_w", "sin_theta", "cos_theta", "v", "omega", "v_d", "w_d",
         "B1v", "B2v", "B1w", "B2w", "u_v", "u_w", "sin_phi", "cos_phi", "sin_phi_d", "cos_phi_d",
         "dx", "dy",
         "theta", "funnel_margin", "h_v", "h_w", "band_margin")
ROW = {name: k for k, name in enumerate(PLANE)}
#: Agent names. PettingZoo's ``api_test`` warns on names without a ``_<number>`` suffix and the
#: shared checker tests turn warnings into failures, hence ``pursuer_0`` / ``enemy_0``.
PURSUER = "pursuer_0"
ENEMY = "enemy_0"


@dataclasses.dataclass(frozen=True)
class DislodgingConfig(TaskConfig):
    example: int = 1
    case: str | tuple[str, ...] = "I"
    enemy: str = "paper"
    torque_limit: float | None = 1000.0
    channel_bound: float | None = None
    wheel_radius_disturbance: bool = False
    r_hold: float = 0.01
    include_Iw: bool = False
    ppf_rate: float | None = None
    grace_time: float = 2.0
    enemy_v_min: float = 0.0
    enemy_v_max: float = 5.0
    enemy_w_max: float = 0.5
    effort_weight: float = 0.01
    comm_weight: float = 0.0
    failure_penalty: float = 100.0
    dt: float = 0.01
    substeps: int = 2

    def validate(self) -> None:
        super().validate()
        if self.example not in (1, 2) or isinstance(self.example, bool):
            raise ConfigError(f"example must be 1 or 2, got {self.example!r}")
        cases = self.case if isinstance(self.case, tuple) and self.case else (self.case,)
        for case in cases:
            if not isinstance(case, str) or case not in (*CASES, "random"):
                raise ConfigError(f"case must be one of {(*CASES, 'random')} (or a non-empty tuple "
                                  f"of them, cycled over the envs of a batch), got {self.case!r}")
        check_choice(self, "enemy", ENEMIES)
        if self.torque_limit is not None:
            try:
                check_positive(self, "torque_limit")
            except ConfigError:
                raise ConfigError(
                    f"torque_limit must be a finite number > 0 (N·m per wheel) or None for no "
                    f"limit, got {self.torque_limit!r}") from None
        for name in ("wheel_radius_disturbance", "include_Iw"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_positive(self, "r_hold", "enemy_v_max", "enemy_w_max")
        if self.channel_bound is not None:
            check_positive(self, "channel_bound")
        if self.ppf_rate is not None:
            check_positive(self, "ppf_rate")
        for name in ("grace_time", "enemy_v_min", "effort_weight", "comm_weight", "failure_penalty"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or value < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.enemy_v_min >= self.enemy_v_max:
            raise ConfigError("enemy_v_min must be < enemy_v_max")


@dataclasses.dataclass(frozen=True)
class DislodgingParams:
    """Public parameters: what the paper's controller may know besides its measurements.

    Not the plant's mass/damping parameters (the paper's controller adapts to them).
    """

    example: int
    E1v: float
    E2v: float
    E1w: float
    E2w: float
    Ebar_v: float
    Ebar_w: float
    ppf_b0: np.ndarray          # (B1v, B2v, B1w, B2w) at t = 0
    ppf_binf: np.ndarray        # ... as t -> inf
    ppf_rate: float
    torque_limit: float | None
    channel_bound: float
    dt: float
    grace_time: float
    enemy: str
    enemy_act_low: np.ndarray   # (v_d, w_d) bounds of the adversarial enemy
    enemy_act_high: np.ndarray


def paper_enemy(example: int, t: np.ndarray, heading_trig: bool = False) -> tuple[np.ndarray, ...]:
    """Closed-form enemy of Example 1 (eq. 90) or 2 (eqs. 91-92, R14): ``x_d, y_d, phi_d, v_d, w_d``.

    With ``heading_trig`` also ``cos phi_d, sin phi_d`` (equal to ``np.cos(phi_d)``,
    ``np.sin(phi_d)``; Example 1's position already evaluates them).
    """
    t = np.asarray(t, dtype=float)
    if example == 1:
        phi = 0.1 * t
        cos, sin = np.cos(phi), np.sin(phi)
        out = (20 * sin, 20 * (1 - cos), phi, np.full_like(t, 2.0), np.full_like(t, 0.1))
        return out + (cos, sin) if heading_trig else out
    first = t < T_SWITCH
    x = np.where(first, 24 * np.sin(0.2 * t), 32 * np.sin(0.15 * t + np.pi / 4))
    y = np.where(first, -24 * np.cos(0.2 * t), 32 * np.cos(0.15 * t + 5 * np.pi / 4) - 8)
    phi = np.where(first, 0.2 * t, 0.15 * t + np.pi / 4)
    out = (x, y, phi, np.full_like(t, 4.8), np.where(first, 0.2, 0.15))
    return out + (np.cos(phi), np.sin(phi)) if heading_trig else out


def offpaper_velocity(kind: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(v_d, w_d)`` of the off-paper generators of spec §2.3 at times ``t``."""
    t = np.asarray(t, dtype=float)
    if kind == "line":
        return np.full_like(t, 2.0), np.zeros_like(t)
    if kind == "fast_circle":
        return np.full_like(t, 4.0), np.full_like(t, 0.2)
    if kind == "weave":
        return np.full_like(t, 2.5), 0.4 * np.sin(0.5 * t)
    raise ValueError(f"unknown off-paper enemy {kind!r}")


def nominal_enemy_velocity(example: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(v_d, w_d)`` of the example's paper generator at ``t`` (the passive enemy policy)."""
    return paper_enemy(example, t)[3:]


def arc_step(pose: np.ndarray, v: np.ndarray, w: np.ndarray, h: float) -> np.ndarray:
    """Exact unicycle step (eq. 4) with ``(v, w)`` held over ``h``; ``pose`` ``(E, 3)``."""
    x, y, phi = pose[:, 0], pose[:, 1], pose[:, 2]
    dphi = w * h
    small = np.abs(dphi) < 1e-9
    safe_w = np.where(small, 1.0, w)
    sx = np.where(small, v * h * np.cos(phi + 0.5 * dphi),
                  v / safe_w * (np.sin(phi + dphi) - np.sin(phi)))
    sy = np.where(small, v * h * np.sin(phi + 0.5 * dphi),
                  -v / safe_w * (np.cos(phi + dphi) - np.cos(phi)))
    return np.stack([x + sx, y + sy, phi + dphi], axis=-1)


def channel_action(channels: np.ndarray, scale: float, torque_limit: float | None) -> np.ndarray:
    """Channel torques ``(E, 2)`` -> the normalised pursuer action, ``(u_v, u_w) / scale``.

    A command outside the action box (``|u| > scale``) would be clipped channel-wise by the
    env; it is sent instead as its wheel-clipped equivalent ``(u1c + u2c, u1c - u2c)``
    (eq. 61, spec §9.1), which the actuator applies exactly as it would the raw command.
    In-box rows are sent unchanged (the actuator clips the wheels itself).
    """
    u_v, u_w = channels[:, 0], channels[:, 1]
    outside = reduce_short_axis(np.logical_or, np.abs(channels) > scale, -1)
    if torque_limit is not None and outside.any():
        w1, w2 = 0.5 * (u_v + u_w), 0.5 * (u_v - u_w)
        u1, u2 = np.clip(w1, -torque_limit, torque_limit), np.clip(w2, -torque_limit, torque_limit)
        sat = outside & ((u1 != w1) | (u2 != w2))
        u_v, u_w = np.where(sat, u1 + u2, u_v), np.where(sat, u1 - u2, u_w)
    return np.stack([u_v, u_w], axis=-1) / scale


def ppf_bounds(t: np.ndarray, rate: float, out: np.ndarray | None = None) -> np.ndarray:
    """``(B1v, B2v, B1w, B2w)(t)`` of eq. 14, shape ``(E, 4)``: the transpose of ``out``
    ``(4, E)`` (row-wise, contiguous), which receives the bounds when given."""
    decay = np.exp(-rate * np.asarray(t, dtype=float))
    rows = np.multiply((PPF_B0 - PPF_BINF)[:, None], decay, out=out)
    rows += PPF_BINF[:, None]
    return rows.T


#: Spec §8.5 ranges of ``(e_v, e_w, phi, v, w)``.
RANDOM_LOW = np.array([0.7, -0.8, -np.pi, 0.0, -1.0])
RANDOM_HIGH = np.array([1.7, 0.8, np.pi, 3.0, 1.0])


def random_initial_state(rng: np.random.Generator, enemy_pose: np.ndarray) -> np.ndarray:
    """Spec §8.5: ``e_v ~ U(0.7, 1.7)``, ``e_w ~ U(-0.8, 0.8)``, ``phi ~ U(-pi, pi)``,
    ``v ~ U(0, 3)``, ``w ~ U(-1, 1)``; robot at ``p_d - e_v (cos, sin)(phi + e_w)``."""
    return random_initial_states([rng], enemy_pose)[0]


def random_initial_states(rngs: list[np.random.Generator], enemy_pose: np.ndarray) -> np.ndarray:
    """:func:`random_initial_state` for several envs, one generator each, ``(len(rngs), 5)``:
    one draw of the five numbers per generator (the same stream as five scalar draws), the
    geometry for all envs at once."""
    draw = np.array([rng.uniform(RANDOM_LOW, RANDOM_HIGH) for rng in rngs]).reshape(-1, 5)
    e_v, e_w, phi, v, w = draw.T
    x = enemy_pose[0] - e_v * np.cos(phi + e_w)
    y = enemy_pose[1] - e_v * np.sin(phi + e_w)
    return np.stack([x, y, phi, v, w], axis=-1)


class Dislodging(Task):
    __doc__ = __doc__
    name = "dislodging"
    version = 0
    Config = DislodgingConfig
    default_episode_time = 60.0
    render_fps = 20

    def __init__(self, config: DislodgingConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        cfg = config
        self.example = cfg.example
        self.default_episode_time = EPISODE_TIME[cfg.example]  # instance value, read by BatchedSim
        self.robot = DynamicUnicycle(torque_limit=cfg.torque_limit, include_Iw=cfg.include_Iw)
        self.agents = [PURSUER, ENEMY] if cfg.enemy == "agent" else [PURSUER]
        self.ppf_rate = PPF_RATE[cfg.example] if cfg.ppf_rate is None else float(cfg.ppf_rate)
        self.u_ref = cfg.torque_limit if cfg.torque_limit is not None else 1000.0
        if cfg.channel_bound is not None:
            bound = float(cfg.channel_bound)
        else:
            bound = 2.0 * cfg.torque_limit if cfg.torque_limit is not None else UNLIMITED_CHANNEL_BOUND
        self.act_high = np.array([bound, bound])
        self.act_low = -self.act_high
        self.enemy_low = np.array([cfg.enemy_v_min, -cfg.enemy_w_max])
        self.enemy_high = np.array([cfg.enemy_v_max, cfg.enemy_w_max])
        self.params = DislodgingParams(
            example=cfg.example, E1v=BAND["E1v"], E2v=BAND["E2v"], E1w=BAND["E1w"], E2w=BAND["E2w"],
            Ebar_v=BAND["Ebar_v"], Ebar_w=BAND["Ebar_w"], ppf_b0=PPF_B0.copy(),
            ppf_binf=PPF_BINF.copy(), ppf_rate=self.ppf_rate, torque_limit=cfg.torque_limit,
            channel_bound=bound, dt=cfg.dt, grace_time=cfg.grace_time, enemy=cfg.enemy,
            enemy_act_low=self.enemy_low.copy(), enemy_act_high=self.enemy_high.copy(),
        )
        big = 100.0
        low = [0.0, 0.0, -np.pi, -big, -2 * np.pi, -1, -1, -big, -big, -big, -big, 0, 0, 0, 0,
               -bound, -bound, -1, -1, -1, -1, -big, -big]
        high = [1e5, big, np.pi, big, 2 * np.pi, 1, 1, big, big, big, big, 10, 10, 10, 10,
                bound, bound, 1, 1, 1, 1, big, big]
        self.obs_low = np.array(low, np.float32)
        self.obs_high = np.array(high, np.float32)
        w = 1e4
        self.state_high = np.array([1e5, w, w, 1, 1, big, big, w, w, 1, 1, big, big], np.float32)
        self.state_low = -self.state_high
        self.state_low[0] = 0.0
        # band in z coordinates: (lo_v, hi_v, lo_w, hi_w)
        self.band = np.array([BAND["E2v"] - BAND["Ebar_v"], BAND["E1v"] - BAND["Ebar_v"],
                              BAND["E2w"] - BAND["Ebar_w"], BAND["E1w"] - BAND["Ebar_w"]])
        # as (v, omega) columns for the record's row pairs
        self._ebar = np.array([[BAND["Ebar_v"]], [BAND["Ebar_w"]]])
        self._band_low, self._band_high = self.band[0::2, None], self.band[1::2, None]
        e = num_envs
        # column-major robot state: each of x, y, phi, v, omega is contiguous over the envs, so
        # the derivative and RK4's updates (which keep the layout) run on unit strides
        self.x = {"robot": np.zeros((e, 5), order="F"), "enemy": np.zeros((e, 3))}
        self.enemy_vel = np.zeros((e, 2))
        self.u_channels = np.zeros((e, 2))   # received (u_v, u_w)
        self.u = np.zeros((e, 2))            # applied wheel torques (u1, u2)
        self._u_sq = np.zeros(e)             # u1^2 + u2^2 of the last sample
        self.radius = np.full(e, self.robot.params.r)
        self._radius, self._drive = None, self.robot.drive(self.u)  # set by apply_action
        horizon = (cfg.max_cycles * cfg.dt if cfg.max_cycles is not None
                   else cfg.episode_time or self.default_episode_time)
        self.disturbance = (WheelRadiusDisturbance(e, horizon + cfg.dt, cfg.r_hold)
                            if cfg.wheel_radius_disturbance else None)
        self.link = ChangeDetector(e, 2)
        # the observed quantities and the relative geometry, one row each (PLANE); ``_geo``
        # names views of it
        self._plane = np.zeros((len(PLANE), e))
        self._outside = np.zeros((2, e), dtype=bool)  # z_v, z_w outside the hard band H
        self._enemy_trig = np.zeros((2, e))           # cos, sin phi_d
        P, R = self._plane, ROW
        self._geo: dict[str, np.ndarray] = {
            **{k: P[R[k]] for k in ("e_v", "e_w", "funnel_margin", "band_margin")},
            "z": P[R["z_v"]:R["z_w"] + 1].T, "B": P[R["B1v"]:R["B2w"] + 1].T}
        self._failed = np.zeros(e, dtype=bool)
        self._reason = np.zeros(e, dtype=np.int64)  # 0 none, 1 funnel, 2 half-plane, 3 non-finite
        self._fail_time = np.full(e, np.nan)
        self._acc: dict[str, np.ndarray] = {}
        self._init_accumulators()
        # the case of env i is cases[i % len(cases)]: its start row, or a fresh draw
        cases = cfg.case if isinstance(cfg.case, tuple) else (cfg.case,)
        case_of = [cases[i % len(cases)] for i in range(e)]
        self._drawn_start = np.array([case == "random" for case in case_of])
        self._any_drawn = bool(self._drawn_start.any())
        self._fixed_start = np.array([np.zeros(5) if case == "random" else INITIAL_STATES[cfg.example][case]
                                      for case in case_of], dtype=float).reshape(e, 5)
        # what every reset starts from: the enemy's posture and velocity command at t = 0, and
        # the whole first-sample record of the fixed starts (a drawn start computes its own)
        self._enemy_start = np.array(ENEMY_START[cfg.example])
        t0 = np.zeros(1)
        v0 = (nominal_enemy_velocity(cfg.example, t0) if cfg.enemy in ("paper", "agent")
              else offpaper_velocity(cfg.enemy, t0))
        self._enemy_vel0 = np.concatenate(v0)
        self._enemy_trig0 = np.array([[np.cos(self._enemy_start[2])], [np.sin(self._enemy_start[2])]])
        self._start_record = self._first_sample(self._fixed_start)
        if len(set(case_of)) == 1:  # one start for every env: one column, broadcast at reset
            self._start_record = {k: v[..., :1] for k, v in self._start_record.items()}

    # ---- accumulators ---------------------------------------------------------
    #: Per-env episode statistics and their values at reset: rows of one ``(K, E)`` matrix,
    #: so that resetting, freezing and summarising a set of envs is one indexing each. A pair
    #: (``(v, omega)`` channels, or the two wheels) is a ``(2, E)`` block.
    _ACC_START = {  # the first four are counted together (``sample_counts``)
        **dict.fromkeys(("cost", "steps_out_band", "steps_out_funnel", "n_after", "sum_ev_after",
                         "effort", "max_u", "variation", "steps_at_limit", "steps", "max_e_v",
                         "max_e_w"), 0.0),
        "min_e_v": np.inf,
        "sum_z2": (0.0, 0.0),           # sums of z_v^2, z_w^2 after the grace period
        "max_z": (0.0, 0.0),            # max |z_v|, |z_w| after the grace period
        "last_out": (np.nan, np.nan),   # last sample time outside H_v, H_w
        "prev_u": (np.nan, np.nan),     # wheel torques of the previous sample
    }

    def _init_accumulators(self) -> None:
        start: list[float] = []
        self._acc_slots: dict[str, slice | int] = {}
        for name, value in self._ACC_START.items():
            width = len(value) if isinstance(value, tuple) else 0
            self._acc_slots[name] = slice(len(start), len(start) + width) if width else len(start)
            start.extend(value if width else [value])
        self._acc_start = np.array(start)[:, None]
        self._acc_matrix = np.repeat(self._acc_start, self.num_envs, axis=1)
        self._out_now = np.zeros((2, self.num_envs), dtype=bool)  # z_i outside H_i now
        self._acc = self._acc_views(self._acc_matrix, self._out_now)

    def _acc_views(self, matrix: np.ndarray, out_now: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of an accumulator matrix (all envs, or a gathered set of columns)."""
        views = {name: matrix[slot] for name, slot in self._acc_slots.items()}
        views["sample_counts"] = matrix[:4]  # cost, steps_out_band, steps_out_funnel, n_after
        return views | {"out_now": out_now}

    # ---- reset ------------------------------------------------------------
    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        self.x["enemy"][env_ids] = self._enemy_start
        self.x["robot"][env_ids] = self._fixed_start[env_ids]
        # a drawn start takes the first numbers of its env's generator (then the radius sequence)
        drawn = np.flatnonzero(self._drawn_start[env_ids]) if self._any_drawn else ()
        if len(drawn):
            self.x["robot"][env_ids[drawn]] = random_initial_states([rngs[k] for k in drawn],
                                                                    self._enemy_start)
        self.enemy_vel[env_ids] = self._enemy_vel0
        self._enemy_trig[:, env_ids] = self._enemy_trig0
        self.u_channels[env_ids] = 0.0
        self.u[env_ids] = 0.0
        self._u_sq[env_ids] = 0.0
        self.radius[env_ids] = self.robot.params.r
        if self.disturbance is not None:
            self.disturbance.reset(env_ids, rngs)
        self.link.reset(env_ids)
        record = self._start_record
        if record["reason"].shape[-1] > 1:
            record = {k: v[..., env_ids] for k, v in record.items()}
        self._write_first_sample(env_ids, record)
        if len(drawn):
            rows = env_ids[drawn]
            self._write_first_sample(rows, self._first_sample(self.x["robot"][rows]))

    def _first_sample(self, robot: np.ndarray) -> dict[str, np.ndarray]:
        """The record at t = 0 of envs whose robots start at ``robot`` ``(n, 5)`` (the enemy at
        its start, nothing received yet): geometry, failure code, statistics of the sample."""
        n = len(robot)
        t0, enemy = np.zeros(n), np.broadcast_to(self._enemy_start, (n, 3))
        plane, outside = np.empty((len(PLANE), n)), np.empty((2, n), dtype=bool)
        self._write_geometry(plane, outside, robot, enemy, t0, np.broadcast_to(self._enemy_vel0, (n, 2)),
                             np.zeros((n, 2)), np.broadcast_to(self._enemy_trig0, (2, n)))
        acc, out_now = np.repeat(self._acc_start, n, axis=1), np.zeros((2, n), dtype=bool)
        self._accumulate_state(self._acc_views(acc, out_now), plane, outside, t0)
        reason = self._failure_reason(robot, enemy, plane)
        return {"plane": plane, "outside": outside, "reason": reason, "failed": reason > 0,
                "fail_time": np.where(reason > 0, 0.0, np.nan), "acc": acc, "out_now": out_now}

    def _write_first_sample(self, rows: np.ndarray, record: dict[str, np.ndarray]) -> None:
        self._plane[:, rows], self._outside[:, rows] = record["plane"], record["outside"]
        self._reason[rows], self._failed[rows] = record["reason"], record["failed"]
        self._fail_time[rows] = record["fail_time"]
        self._acc_matrix[:, rows], self._out_now[:, rows] = record["acc"], record["out_now"]

    # ---- network and dynamics ----------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        """Channel torques -> link counter -> wheels (eq. 61, R10) -> per-wheel limit (§9.1)."""
        channels = action[:, 0, :]
        self.u_channels = channels.copy()
        self.link.step(channels, self.t)
        u = self.robot.wheels_from_channels(channels[:, 0], channels[:, 1], out=self.u)
        self.robot.saturate(u, out=u)
        if self.disturbance is not None:
            self.radius = self.disturbance.value(self.t)
        # held over the period: the wheel radius and the input terms of eq. 3
        self._radius = self.radius if self.disturbance is not None else None
        self._drive = self.robot.drive(self.u, self._radius)
        if self.config.enemy == "agent":
            a = np.clip(action[:, 1, :] / self.act_high, -1.0, 1.0)
            self.enemy_vel = self.enemy_low + 0.5 * (a + 1.0) * (self.enemy_high - self.enemy_low)
        if self.config.enemy not in ("paper", "agent"):
            self._t_prev = self.t.copy()  # the off-paper enemies integrate over the period

    def derivative(self, t: np.ndarray, x: State) -> State:
        return {"robot": self.robot.derivative(x["robot"], None, self._radius, self._drive)}

    def post_step(self) -> None:
        cfg = self.config
        if cfg.enemy == "paper":
            xd, yd, phid, vd, wd, *trig = paper_enemy(cfg.example, self.t, heading_trig=True)
            self.x["enemy"] = stack_last([xd, yd, phid])
            if cfg.example == 2:  # Example 1's command (2 m/s, 0.1 rad/s) never changes
                self.enemy_vel = stack_last([vd, wd])
            self._enemy_trig[0], self._enemy_trig[1] = trig
        else:
            if cfg.enemy == "agent":
                v_mid, w_mid = self.enemy_vel[:, 0], self.enemy_vel[:, 1]
            else:
                v_mid, w_mid = offpaper_velocity(cfg.enemy, self._t_prev + 0.5 * self.dt)
            self.x["enemy"] = arc_step(self.x["enemy"], v_mid, w_mid, self.dt)
            if cfg.enemy != "agent":
                self.enemy_vel = np.stack(offpaper_velocity(cfg.enemy, self.t), axis=-1)
            phid = self.x["enemy"][:, 2]
            np.cos(phid, out=self._enemy_trig[0])
            np.sin(phid, out=self._enemy_trig[1])
        # an env that failed earlier keeps its episode statistics until its reset: update
        # every row (views, no fancy-index copies) and put the few failed rows back
        frozen = np.flatnonzero(self._failed)
        if len(frozen):
            kept, kept_out = self._acc_matrix[:, frozen], self._out_now[:, frozen]
        self._accumulate_action()
        self._write_geometry(self._plane, self._outside, self.x["robot"], self.x["enemy"], self.t,
                             self.enemy_vel, self.u_channels, self._enemy_trig)
        reason = self._failure_reason(self.x["robot"], self.x["enemy"], self._plane)
        new = ~self._failed & (reason > 0)
        np.copyto(self._reason, reason, where=new)
        np.copyto(self._fail_time, self.t, where=new)
        self._failed |= new
        self._accumulate_state(self._acc, self._plane, self._outside, self.t)
        if len(frozen):
            self._acc_matrix[:, frozen] = kept
            self._out_now[:, frozen] = kept_out

    # ---- geometry, failure, accumulators -------------------------------------
    def _write_geometry(self, P: np.ndarray, outside: np.ndarray, r: np.ndarray, d: np.ndarray,
                        t: np.ndarray, enemy_vel: np.ndarray, channels: np.ndarray,
                        enemy_trig: np.ndarray) -> None:
        """Eqs. 5-7, 11, 14, 28 and the band margins of robots ``r`` and enemies ``d`` into the
        rows of ``P`` (:data:`PLANE`) and ``outside`` (``z_i`` not in ``H_i``)."""
        R = ROW
        P[R["t"]] = t
        dx = np.subtract(d[:, 0], r[:, 0], out=P[R["dx"]])
        dy = np.subtract(d[:, 1], r[:, 1], out=P[R["dy"]])
        phi = r[:, 2]
        c, s = cos_sin(phi)
        P[R["cos_phi"]], P[R["sin_phi"]] = c, s
        xt, yt = c * dx + s * dy, c * dy - s * dx                         # eq. 5
        np.hypot(dx, dy, out=P[R["e_v"]])                                  # eq. 6
        e_w = np.arctan2(yt, xt, out=P[R["e_w"]])                          # eq. 7
        theta = np.subtract(e_w + phi, d[:, 2], out=P[R["theta"]])        # eq. 28
        P[R["cos_theta"]], P[R["sin_theta"]] = cos_sin(theta)
        # the (v, omega) pairs row by row: z, the funnel of eq. 14, the hard band H
        z = np.subtract(P[R["e_v"]:R["e_w"] + 1], self._ebar, out=P[R["z_v"]:R["z_w"] + 1])  # eq. 11
        B = P[R["B1v"]:R["B2w"] + 1]
        ppf_bounds(t, self.ppf_rate, out=B)
        funnel = np.minimum(B[0::2] - z, z + B[1::2])                     # B1 - z, z + B2
        np.minimum(funnel[0], funnel[1], out=P[R["funnel_margin"]])
        h = np.minimum(self._band_high - z, z - self._band_low, out=P[R["h_v"]:R["h_w"] + 1])
        np.minimum(h[0], h[1], out=P[R["band_margin"]])
        np.logical_not(h > 0, out=outside)
        # measured quantities observed as they are
        P[R["v"]:R["omega"] + 1] = r[:, 3:5].T
        P[R["v_d"]:R["w_d"] + 1] = enemy_vel.T
        P[R["u_v"]:R["u_w"] + 1] = channels.T
        P[R["sin_phi_d"]:R["cos_phi_d"] + 1] = enemy_trig[::-1]

    @staticmethod
    def _failure_reason(r: np.ndarray, d: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Per env: 0 admissible, 1 outside the PPF funnel, 2 enemy behind (|e_w| >= pi/2),
        3 non-finite state (spec §8.4); ``P`` is the record of these envs."""
        finite = (reduce_short_axis(np.logical_and, np.isfinite(r), -1)
                  & reduce_short_axis(np.logical_and, np.isfinite(d), -1))
        funnel = ~(P[ROW["funnel_margin"]] > 0)
        plane = ~(np.abs(P[ROW["e_w"]]) < HALF_PI)
        return np.where(~finite, 3, np.where(funnel, 1, np.where(plane, 2, 0)))

    def _accumulate_action(self) -> None:
        a = self._acc
        u1, u2 = self.u[:, 0], self.u[:, 1]
        self._u_sq = u1**2 + u2**2  # the reward's effort term too
        a["effort"] += self._u_sq * self.dt
        np.maximum(a["max_u"], np.maximum(np.abs(u1), np.abs(u2)), out=a["max_u"])
        prev = a["prev_u"]
        # the first sample has no previous torques (NaN): it adds 0 (fmax(NaN, 0) = 0)
        a["variation"] += np.fmax(np.abs(u1 - prev[0]) + np.abs(u2 - prev[1]), 0.0)
        prev[0], prev[1] = u1, u2
        if self.robot.torque_limit is not None:
            at_limit = self.robot.torque_limit * (1 - 1e-12)
            a["steps_at_limit"] += (np.abs(u1) >= at_limit) | (np.abs(u2) >= at_limit)
        a["steps"] += 1

    def _accumulate_state(self, a: dict[str, np.ndarray], P: np.ndarray, outside: np.ndarray,
                          t: np.ndarray) -> None:
        """Add the sample at times ``t`` (record ``P``, ``outside``) to the statistics ``a``."""
        out = outside[0] | outside[1]
        after = t >= self.config.grace_time - 1e-9
        # cost, steps_out_band, steps_out_funnel, n_after: one addition of the four flags
        a["sample_counts"] += np.array([out & after, out, ~(P[ROW["funnel_margin"]] > 0), after])
        np.copyto(a["last_out"], t, where=outside)
        a["out_now"][...] = outside
        # the statistics after the grace period: updated where ``after`` holds
        z = P[ROW["z_v"]:ROW["z_w"] + 1]
        np.add(a["sum_z2"], z**2, out=a["sum_z2"], where=after)
        np.fmax(a["max_z"], np.abs(z), out=a["max_z"], where=after)
        e_v = P[ROW["e_v"]]
        np.add(a["sum_ev_after"], e_v, out=a["sum_ev_after"], where=after)
        np.fmin(a["min_e_v"], e_v, out=a["min_e_v"])
        np.fmax(a["max_e_v"], e_v, out=a["max_e_v"])
        np.fmax(a["max_e_w"], np.abs(P[ROW["e_w"]]), out=a["max_e_w"])

    # ---- observation, reward, cost, metrics ------------------------------------
    def observe(self) -> np.ndarray:
        obs = finite_or_replaced(self._plane[:OBS_DIM].T, nan=0.0, posinf=1e30, neginf=-1e30)
        # every agent observes the same row (BatchedSim copies it out)
        if self.n_agents == 1:
            return obs[:, None, :]
        return np.broadcast_to(obs[:, None, :], (self.num_envs, self.n_agents, OBS_DIM))

    def reward(self) -> np.ndarray:
        cfg, P = self.config, self._plane
        track = (P[ROW["z_v"]] / 0.125) ** 2 + (P[ROW["z_w"]] / 0.075) ** 2
        r = -(track + cfg.effort_weight * (self._u_sq / self.u_ref**2)) * self.dt
        if cfg.comm_weight:  # (r - 0 * sent is r)
            r = r - cfg.comm_weight * reduce_short_axis(np.add, self.link.transmitted.astype(float), -1)
        r = r - cfg.failure_penalty * self._failed
        r = finite_or_replaced(r, nan=-cfg.failure_penalty, neginf=-1e6)
        r = np.maximum(r, -1e6)
        if self.n_agents == 2:
            return np.stack([r, -r], axis=-1)
        return r[:, None]

    def terminated_env(self) -> np.ndarray:
        """Per-env terminal failure ``(E,)`` (spec §8.4)."""
        return self._failed.copy()

    def terminated(self) -> np.ndarray:
        return np.repeat(self._failed[:, None], self.n_agents, axis=1)

    def cost(self) -> np.ndarray:
        after = self.t >= self.config.grace_time - 1e-9
        c = ((self._outside[0] | self._outside[1]) & after).astype(float)
        return np.repeat(c[:, None], self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        g = self._geo
        lim = self.robot.torque_limit
        at_limit = (reduce_short_axis(np.logical_or, np.abs(self.u) >= lim * (1 - 1e-12), -1)
                    if lim is not None else np.zeros(self.num_envs, dtype=bool))
        per_env = {  # flags as booleans: the float conversion below makes them 0.0 / 1.0
            "e_v": g["e_v"], "e_omega": g["e_w"], "z_v": g["z"][:, 0], "z_omega": g["z"][:, 1],
            "funnel_margin": g["funnel_margin"], "band_margin": g["band_margin"],
            "band_violation": np.maximum(-g["band_margin"], 0.0),
            "outside_band": self._outside[0] | self._outside[1],
            "transmit_v": self.link.transmitted[:, 0], "transmit_omega": self.link.transmitted[:, 1],
            "u1": self.u[:, 0], "u2": self.u[:, 1], "at_limit": at_limit,
            "wheel_radius": self.radius,
        }
        # one conversion, one nan_to_num and one repeat for all metrics (this runs every step)
        stacked = finite_or_replaced(np.array(list(per_env.values()), dtype=float))
        if self.n_agents > 1:
            stacked = np.repeat(stacked[:, :, None], self.n_agents, axis=2)
        else:
            stacked = stacked[:, :, None]
        return dict(zip(per_env, stacked))

    def summary(self, env_id: int) -> dict[str, Any]:
        return self.summaries(np.array([env_id]))[0]

    #: Episode-summary keys in their order, and the blocks :meth:`summaries` builds them in.
    SUMMARY_KEYS = (
        "time", "failure", "failure_time", "failure_reason", "safety_cost", "steps_outside_band",
        "time_outside_band", "steps_outside_funnel", "time_outside_funnel", "min_e_v", "max_e_v",
        "max_abs_e_omega", "convergence_time_v", "convergence_time_omega", "convergence_time",
        "rms_z_v", "rms_z_omega", "max_abs_z_v", "max_abs_z_omega", "final_e_v", "final_e_omega",
        "mean_e_v", "transmissions_v", "transmissions_omega", "transmissions_w", "transmissions_tt",
        "saving_v", "saving_omega", "saving", "max_interval_v", "max_interval_omega",
        "min_interval_v", "min_interval_omega", "effort", "max_abs_torque", "torque_variation",
        "fraction_at_limit", "torque_limit", "dt", "r_hold")
    # rounded to 1e-9, None where not finite
    _OPTIONAL = ("failure_time", "min_e_v", "max_e_v", "max_abs_e_omega", "convergence_time_v",
                 "convergence_time_omega", "convergence_time", "final_e_v", "final_e_omega",
                 "max_interval_v", "max_interval_omega", "min_interval_v", "min_interval_omega")
    # None for an episode that ended inside its grace period (no statistics after it)
    _AFTER_GRACE = ("rms_z_v", "rms_z_omega", "max_abs_z_v", "max_abs_z_omega", "mean_e_v")
    _FLOATS = ("time", "safety_cost", "time_outside_band", "time_outside_funnel", "saving_v",
               "saving_omega", "saving", "effort", "max_abs_torque", "torque_variation",
               "fraction_at_limit")
    _COUNTS = ("steps_outside_band", "steps_outside_funnel", "transmissions_v",
               "transmissions_omega", "transmissions_w", "transmissions_tt")

    def summaries(self, env_ids: np.ndarray) -> list[dict[str, Any]]:
        """Block-wise (under random actions a large batch ends ~5 % of its envs per step): the
        statistics of the envs as a few matrices, each converted to Python numbers at once."""
        ids = np.asarray(env_ids, dtype=int)
        a = self._acc_views(self._acc_matrix[:, ids], self._out_now[:, ids])
        link, steps = self.link, a["steps"]
        count = link.count[ids].T                      # transmissions per channel, (2, n)
        # convergence time: 0 if never outside H_i, None if outside at the end
        last_out = a["last_out"]
        tc = np.where(np.isnan(last_out), 0.0, np.round(last_out + self.dt, 9))
        tc = np.where(a["out_now"], np.nan, tc)
        n_after = np.maximum(a["n_after"], 1)
        rms = np.sqrt(a["sum_z2"] / n_after)
        n_tt = steps.astype(int)
        sent = np.array([count[0], count[1], 0.5 * (count[0] + count[1])])
        saving = np.where(n_tt > 0, 1 - sent / np.maximum(n_tt, 1), 0.0)  # of the time-triggered count
        e_v, e_w = self._plane[ROW["e_v"]:ROW["e_w"] + 1, ids]
        longest, shortest = link.max_interval[ids].T, link.min_interval[ids].T
        # one float matrix, rows in the order _OPTIONAL, _AFTER_GRACE, _FLOATS (np.array of 1-D
        # rows is one C-level copy; np.vstack would call atleast_2d on each)
        values = np.array([
            self._fail_time[ids], a["min_e_v"], a["max_e_v"], a["max_e_w"], tc[0], tc[1],
            np.maximum(tc[0], tc[1]),  # nan (None) as soon as one channel is still outside
            e_v, e_w, longest[0], longest[1], shortest[0], shortest[1],
            rms[0], rms[1], a["max_z"][0], a["max_z"][1], a["sum_ev_after"] / n_after,
            self.t[ids], a["cost"], a["steps_out_band"] * self.dt, a["steps_out_funnel"] * self.dt,
            saving[0], saving[1], saving[2], a["effort"], a["max_u"], a["variation"],
            np.where(steps > 0, a["steps_at_limit"] / np.maximum(steps, 1), 0.0)], dtype=float)
        n_opt, n_after_rows = len(self._OPTIONAL), len(self._AFTER_GRACE)
        optional = values[:n_opt]
        np.round(optional, 9, out=optional)
        missing = ~np.isfinite(optional)
        # every value as a Python object in one matrix, one column per env: the floats (None
        # where missing), the counts as ints, the failure flag and its reason
        n_float = len(values)
        table = np.empty((n_float + len(self._COUNTS) + 2, len(ids)), dtype=object)
        table[:n_float] = values
        table[:n_opt][missing] = None
        table[n_opt:n_opt + n_after_rows, ~(a["n_after"] > 0)] = None
        table[n_float:-2] = np.array([a["steps_out_band"], a["steps_out_funnel"], count[0], count[1],
                                      count[1], n_tt], dtype=np.int64)
        table[-2] = self._failed[ids]
        table[-1] = _REASON_NAMES[self._reason[ids]]
        keys = (*self._OPTIONAL, *self._AFTER_GRACE, *self._FLOATS, *self._COUNTS, "failure",
                "failure_reason")
        template = dict.fromkeys(self.SUMMARY_KEYS)  # fixes the order; update keeps it
        template.update(torque_limit=self.robot.torque_limit, dt=self.dt,
                        r_hold=self.config.r_hold if self.disturbance is not None else None)
        out = []
        for column in table.T.tolist():
            summary = template.copy()  # a copy of a prepared dict is cheaper than building one
            summary.update(zip(keys, column))
            out.append(summary)
        return out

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
        from matplotlib.patches import Circle, Wedge

        from ..plotting import draw_unicycles

        r, d = self.x["robot"][env_id], self.x["enemy"][env_id]
        g = self._geo
        phi = float(r[2])
        # admissible robot positions relative to the enemy: distance in (E2v, E1v), bearing in
        # (E2w, E1w) seen from the robot, i.e. the robot lies at angle phi + e_w + pi from the enemy
        a0 = np.rad2deg(phi + np.pi + BAND["E2w"])
        a1 = np.rad2deg(phi + np.pi + BAND["E1w"])
        ax.add_patch(Circle((d[0], d[1]), BAND["E1v"], fill=False, ls="--", color="0.6", lw=0.8))
        ax.add_patch(Circle((d[0], d[1]), BAND["E2v"], fill=False, ls="--", color="0.6", lw=0.8))
        ax.add_patch(Wedge((d[0], d[1]), BAND["E1v"], a0, a1, width=BAND["E1v"] - BAND["E2v"],
                           color="tab:green", alpha=0.45, label="hard band"))
        B = g["B"][env_id]
        ax.add_patch(Wedge((d[0], d[1]), BAND["Ebar_v"] + B[0],
                           np.rad2deg(phi + np.pi - B[3]), np.rad2deg(phi + np.pi + B[2]),
                           width=B[0] + B[1], color="tab:blue", alpha=0.12, label="PPF funnel"))
        poses = np.stack([r[:3], d])
        draw_unicycles(ax, poses, trail, size=0.3, labels=["pursuer", "enemy"])
        cx, cy = 0.5 * (r[0] + d[0]), 0.5 * (r[1] + d[1])
        half = 4.0
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
        ax.set_aspect("equal")
        ax.set_title(f"dislodging  t = {self.t[env_id]:.2f} s  e_v = {g['e_v'][env_id]:.3f} m  "
                     f"e_w = {g['e_w'][env_id]:.3f} rad", fontsize=8)


# ---- the paper's Figure 3 -------------------------------------------------------------
def run_expert(config: dict[str, Any] | None = None, num_envs: int = 1, seed: int = 0,
               record: bool = False, **expert_options: Any) -> dict[str, Any]:
    """Run the paper's expert (``baselines.dislodging``) on a batch; return summaries (and traces).

    With ``record=True`` the per-step traces (``t``, ``robot``, ``enemy``, ``z``, ``B``,
    ``held``, ``omega`` (the continuous law ``Omega``), ``u`` (wheel torques)) are returned too.
    """
    from baselines.dislodging import DislodgingExpert

    from ..core.parallel import public_info
    from ..core.sim import BatchedSim

    cfg = DislodgingConfig.from_kwargs(**(config or {}))
    sim = BatchedSim(Dislodging, cfg, num_envs=num_envs)
    obs = sim.reset(seed=seed)
    task = sim.task
    expert = DislodgingExpert(public_info(task), num_envs=num_envs, **expert_options)
    done = np.zeros(num_envs, dtype=bool)
    summaries: list[dict[str, Any] | None] = [None] * num_envs
    trace: dict[str, list] = {k: [] for k in ("t", "robot", "enemy", "z", "B", "held", "omega", "u")}
    while not done.all():
        act = expert.act(obs)
        if record:
            trace["t"].append(task.t.copy())
            trace["robot"].append(task.x["robot"].copy())
            trace["enemy"].append(task.x["enemy"].copy())
            trace["z"].append(task._geo["z"].copy())
            trace["B"].append(task._geo["B"].copy())
            trace["held"].append(expert.held.copy())
            trace["omega"].append(expert.omega.copy())
        obs, _, term, trunc = sim.step(act)
        if record:
            trace["u"].append(task.u.copy())
        end = (term.any(1) | trunc.any(1)) & ~done
        for i in np.flatnonzero(end):
            summaries[i] = task.summary(int(i))
            summaries[i]["expert_transmissions"] = [int(c) for c in expert.trigger.count[i]]
        done |= end
    out: dict[str, Any] = {"summaries": summaries}
    if record:
        out["trace"] = {k: np.array(v) for k, v in trace.items()}
    return out


def draw_paper_figures(out_dir: str | Path) -> list[Path]:
    """Run the expert on Example 1 Case I and write the paper's Figure 3 panels as PNG.

    Panels: (a) trajectories of robot and enemy, (b)/(c) distance and bearing errors inside
    the PPF funnel and the hard band, (d)/(e) held (event-triggered) vs continuous channel
    torques ``u_i`` / ``Omega_i`` during the transient (symlog scale) and in steady state,
    (f) inter-event intervals of both channels. Returns the four PNG paths.
    """
    from ..plotting import figure_page

    out_dir = Path(out_dir)
    res = run_expert({"example": 1, "case": "I"}, record=True)
    tr = res["trace"]
    t = tr["t"][:, 0]
    robot, enemy, z, B = tr["robot"][:, 0], tr["enemy"][:, 0], tr["z"][:, 0], tr["B"][:, 0]
    held, omega = tr["held"][:, 0], tr["omega"][:, 0]

    def traj(ax: Any) -> None:
        ax.plot(enemy[:, 0], enemy[:, 1], "r--", label="enemy")
        ax.plot(robot[:, 0], robot[:, 1], "b-", lw=1, label="robot")
        ax.plot(robot[0, 0], robot[0, 1], "bo", ms=4)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title("(a) trajectories, Example 1 Case I")
        ax.legend(fontsize=7)

    def err(k: int, name: str, lo: float, hi: float) -> Any:
        def panel(ax: Any) -> None:
            ax.plot(t, z[:, k], "b-", lw=1, label=f"z_{name}")
            ax.plot(t, B[:, 2 * k], "k--", lw=0.8, label="PPF funnel")
            ax.plot(t, -B[:, 2 * k + 1], "k--", lw=0.8)
            ax.axhline(hi, color="g", lw=0.8, label="hard band")
            ax.axhline(lo, color="g", lw=0.8)
            ax.set_xlim(0, 5)
            ax.set_xlabel("t (s)")
            ax.set_title(f"({'b' if k == 0 else 'c'}) {'distance' if k == 0 else 'bearing'} error "
                         f"z_{name} (first 5 s)")
            ax.legend(fontsize=7)
        return panel

    def torque(k: int, name: str, window: tuple[float, float], label: str) -> Any:
        def panel(ax: Any) -> None:
            sel = (t >= window[0]) & (t <= window[1])
            ax.plot(t[sel], omega[sel, k], color="0.6", lw=0.8, label=f"Omega_{name} (continuous law)")
            ax.step(t[sel], held[sel, k], "b-", where="post", lw=0.8, label=f"u_{name} (held, sent)")
            if window[0] == 0:
                ax.set_yscale("symlog", linthresh=100.0)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("N·m")
            ax.set_title(f"({label}) channel torque u_{name}, t in [{window[0]:g}, {window[1]:g}] s")
            ax.legend(fontsize=7)
        return panel

    def intervals(ax: Any) -> None:
        for k, (name, c) in enumerate((("v", "tab:blue"), ("omega", "tab:orange"))):
            changed = np.flatnonzero(np.r_[True, np.diff(held[:, k]) != 0])
            times = t[changed]
            ax.plot(times[1:], np.diff(times), ".", ms=2, color=c, label=f"u_{name}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("inter-event interval (s)")
        ax.set_title("(f) inter-event intervals")
        ax.legend(fontsize=7)

    band = np.array([BAND["E2v"] - 1, BAND["E1v"] - 1, BAND["E2w"], BAND["E1w"]])
    return [
        figure_page([traj], out_dir / "dislodging_fig3a_trajectories.png", ncols=1,
                    panel_size=(6.0, 6.0)),
        figure_page([err(0, "v", band[0], band[1]), err(1, "omega", band[2], band[3])],
                    out_dir / "dislodging_fig3bc_errors.png"),
        figure_page([torque(0, "v", (0.0, 2.0), "d1"), torque(1, "omega", (0.0, 2.0), "e1"),
                     torque(0, "v", (30.0, 32.0), "d2"), torque(1, "omega", (30.0, 32.0), "e2")],
                    out_dir / "dislodging_fig3de_torques.png"),
        figure_page([intervals], out_dir / "dislodging_fig3f_intervals.png", ncols=1,
                    panel_size=(7.0, 3.6)),
    ]
