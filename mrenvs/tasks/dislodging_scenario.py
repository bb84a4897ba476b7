"""The dislodging paper's scenario: its numbers, the configuration keys, the enemy, the starts.

Everything here is what the paper (docs/tasks/dislodging.md (sections named in quotes are that page's), "The
paper's cases") fixes before the simulation starts: the initial conditions of Tables 2 and 5 and the random
ones ("Gymnasium defaults"), the hard band of eqs. 8-13 and the PPF funnel of eq. 14 (Tables 3 and 6), the
enemy's trajectory of Example 1 (eq. 90) and Example 2 (eqs. 91-92, heading reconstructed) and the off-paper
generators of "Departures from the paper"; :class:`DislodgingConfig`, the task's keyword configuration with
its validation, and :class:`DislodgingParams`, what the paper's controller may know of them. The task itself
(:mod:`mrenvs.tasks.dislodging`) integrates the robot and keeps the record; it documents every key. """

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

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
from ..robots.dynamic_unicycle import WheeledRobotParams
from .stress_keys import check_plant_scale, plant_factor

CASES = ("I", "II", "III")
ENEMIES = ("paper", "line", "fast_circle", "weave", "agent")
#: Tables 2 and 5: robot state ``(x, y, phi, v, omega)`` at t = 0.
INITIAL_STATES = {
    1: {"I": (-0.2, 0.8, -np.pi / 4, 1.0, 0.0), "II": (-1.4, -0.6, -np.pi / 6, 3.0, 0.8),
        "III": (-1.6, 0.2, 0.0, 1.8, 2.4)},
    2: {"I": (0.2, -23.1, -np.pi / 3, 2.3, 1.0), "II": (-0.7, -23.8, -np.pi / 6, 3.0, 1.5),
        "III": (-0.4, -24.6, np.pi / 2, 3.5, 2.0)},
}
#: Enemy posture at t = 0 (docs/tasks/dislodging.md, "The paper's cases").
ENEMY_START = {1: (0.0, 0.0, 0.0), 2: (0.0, -24.0, 0.0)}
#: Example 2 switching time (docs/tasks/dislodging.md, "The paper's cases"; the heading after the
#: switch is reconstructed).
T_SWITCH = 5 * np.pi
#: Hard band of eqs. 8-13 (first line of Tables 3 and 6): E1v, E2v, E1w, E2w, E_bar_v, E_bar_w.
BAND = {"E1v": 1.2, "E2v": 0.95, "E1w": 0.1, "E2w": -0.05, "Ebar_v": 1.0, "Ebar_w": 0.0}
#: PPF (eq. 14): B_ji(0), B_ji(inf) as (B1v, B2v, B1w, B2w); decay mu (the tables' value, a choice).
PPF_B0 = np.array([1.0, 1.0, 1.0, 1.0])
PPF_BINF = np.array([0.2, 0.05, 0.1, 0.05])
PPF_RATE = {1: 0.25, 2: 0.33}
EPISODE_TIME = {1: 60.0, 2: 50.0}
#: docs/tasks/dislodging.md, "Gymnasium defaults" ranges of ``(e_v, e_w, phi, v, w)``.
RANDOM_LOW = np.array([0.7, -0.8, -np.pi, 0.0, -1.0])
RANDOM_HIGH = np.array([1.7, 0.8, np.pi, 3.0, 1.0])

#: the longest control period and RK4 step (s) the dynamics stay stable at (the task's page, "Settings")
MAX_DT_STABLE = 0.05
MAX_RK4_STEP = 0.05
STEP_SIZE_REASON = ("beyond 50 ms the rewards under random commands leave their default range (0.25 "
                    "s: 1e6, 0.5 s: 1e17) and at 10 s the episode summaries hold NaN")
#: the accepted ranges of the wheel torque limit (N m) and the weight of a transmission (the
#: task's page, "Envelope and limits"): ten times the default limit, and a weight that keeps
#: every reward within the documented bound
MAX_TORQUE_LIMIT = 1e4
MAX_COMM_WEIGHT = 100.0


@dataclasses.dataclass(frozen=True)
class DislodgingConfig(TaskConfig):
    """The keys of the configuration table in :mod:`mrenvs.tasks.dislodging`."""

    example: int = 1
    case: str | tuple[str, ...] = "random"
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
    # 0: the reward of dislodging_v0 (a failure costs failure_penalty once); 1: also charged
    # the cost of the steps it leaves (:meth:`Dislodging.step_cost_bound`)
    reward_version: int = 0
    dt: float = 0.01
    substeps: int = 2
    # beyond the paper (mrenvs.stress): plant mismatch (sensor noise and lost transmissions: the
    # simulator's channels, keys of every task)
    plant_scale: Any = None

    @property
    def cases(self) -> tuple[str, ...]:
        """The initial conditions cycled over the envs of a batch (env ``i``: ``cases[i % n]``)."""
        return self.case if isinstance(self.case, tuple) and self.case else (self.case,)

    def validate(self) -> None:
        super().validate()
        if self.example not in (1, 2) or isinstance(self.example, bool):
            raise ConfigError(f"example must be 1 or 2, got {self.example!r}")
        check_step_size(self, MAX_DT_STABLE, MAX_RK4_STEP, STEP_SIZE_REASON)
        for case in self.cases:
            if not isinstance(case, str) or case not in (*CASES, "random"):
                raise ConfigError(f"case must be one of {(*CASES, 'random')} (or a non-empty tuple "
                                  f"of them, cycled over the envs of a batch), got {self.case!r}")
        check_choice(self, "enemy", ENEMIES)
        check_number(self, "torque_limit", 0.0, MAX_TORQUE_LIMIT, low_open=True, optional=True,
                     what="a finite number > 0 (N·m per wheel; None: no limit)")
        check_flag(self, "wheel_radius_disturbance", "include_Iw")
        check_positive(self, "r_hold", "enemy_v_max", "enemy_w_max")
        check_number(self, "channel_bound", 0.0, low_open=True, optional=True)
        check_number(self, "ppf_rate", 0.0, low_open=True, optional=True)
        check_nonnegative(self, "grace_time", "enemy_v_min", "effort_weight", "failure_penalty")
        check_nonnegative(self, "comm_weight", high=MAX_COMM_WEIGHT)
        check_int(self, "reward_version", 0, 1)
        if self.enemy_v_min >= self.enemy_v_max:
            raise ConfigError("enemy_v_min must be < enemy_v_max")
        check_plant_scale(self, PLANT_PARAMETERS)


#: The plant parameters ``plant_scale`` may scale (Table 1): ``mass`` (body and wheels),
#: ``inertia`` (every inertia), ``wheel_radius`` (the nominal radius), ``damping`` (d1, d2).
PLANT_PARAMETERS = ("mass", "inertia", "wheel_radius", "damping")


def plant_parameters(config: DislodgingConfig) -> WheeledRobotParams:
    """Table 1 scaled by ``config.plant_scale`` (the adaptive expert knows none of them)."""
    p = WheeledRobotParams()
    m, j, r, d = (plant_factor(config, k) for k in PLANT_PARAMETERS)
    return dataclasses.replace(p, m_b=p.m_b * m, m_w=p.m_w * m, I_b=p.I_b * j, I_w=p.I_w * j,
                               I_m=p.I_m * j, r=p.r * r, d1=p.d1 * d, d2=p.d2 * d)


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
    grace_time: float
    enemy: str
    enemy_act_low: np.ndarray   # (v_d, w_d) bounds of the adversarial enemy
    enemy_act_high: np.ndarray


# ---- the enemy ---------------------------------------------------------------------------
def paper_enemy(example: int, t: np.ndarray, heading_trig: bool = False) -> tuple[np.ndarray, ...]:
    """Closed-form enemy of Example 1 (eq. 90) or 2 (eqs. 91-92, heading reconstructed):
    ``x_d, y_d, phi_d, v_d, w_d``.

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
    """``(v_d, w_d)`` of the off-paper generators of docs/tasks/dislodging.md, "Departures from the paper" at
    times ``t``."""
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


# ---- the envelopes and the starts --------------------------------------------------------
def ppf_bounds(t: np.ndarray, rate: float, out: np.ndarray | None = None) -> np.ndarray:
    """``(B1v, B2v, B1w, B2w)(t) = (B(0) - B(inf)) e^{-mu t} + B(inf)`` of eq. 14 (orientation reconstructed),
    ``(E, 4)``; written into ``out`` when given."""
    decay = np.exp(-rate * np.asarray(t, dtype=float))
    # bound by bound, each a row over the envs (one long inner loop, not four-element ones)
    rows = np.multiply((PPF_B0 - PPF_BINF)[:, None], decay, out=None if out is None else out.T)
    rows += PPF_BINF[:, None]
    return rows.T


def random_initial_state(rng: np.random.Generator, enemy_pose: np.ndarray) -> np.ndarray:
    """docs/tasks/dislodging.md, "Gymnasium defaults": ``e_v ~ U(0.7, 1.7)``, ``e_w ~ U(-0.8, 0.8)``, ``phi ~
    U(-pi, pi)``,
    ``v ~ U(0, 3)``, ``w ~ U(-1, 1)``; robot at ``p_d - e_v (cos, sin)(phi + e_w)``."""
    return random_initial_states([rng], enemy_pose)[0]


def random_initial_states(rngs: list[np.random.Generator], enemy_pose: np.ndarray) -> np.ndarray:
    """:func:`random_initial_state` for several envs, one generator each, ``(len(rngs), 5)``:
    one draw of the five numbers per generator (the same stream as five scalar draws), the
    geometry for all envs at once.

    Each generator gives only its five unit draws (``rng.random(5)``); the affine map onto
    the ranges is one batched operation. ``Generator.uniform(low, high)`` computes
    ``low + (high - low) * u`` from the same unit draws, so the result equals
    :func:`random_initial_states_reference` bit for bit, at about a seventh of the cost
    (its broadcasting machinery runs once per call, not once per env). Each generator fills
    its row of one buffer (``random(out=row)``: the same fill as ``random(5)``, without an
    array per env)."""
    unit = np.empty((len(rngs), 5))
    for rng, row in zip(rngs, unit):
        rng.random(out=row)
    draw = RANDOM_LOW + (RANDOM_HIGH - RANDOM_LOW) * unit
    return _robot_behind_enemy(draw, enemy_pose)


def random_initial_states_reference(rngs: list[np.random.Generator], enemy_pose: np.ndarray) -> np.ndarray:
    """The plain form of :func:`random_initial_states`: ``rng.uniform(low, high)`` per env."""
    draw = np.array([rng.uniform(RANDOM_LOW, RANDOM_HIGH) for rng in rngs]).reshape(-1, 5)
    return _robot_behind_enemy(draw, enemy_pose)


def _robot_behind_enemy(draw: np.ndarray, enemy_pose: np.ndarray) -> np.ndarray:
    """Robot states ``(x, y, phi, v, w)`` from draws ``(e_v, e_w, phi, v, w)`` ``(n, 5)``."""
    e_v, e_w, phi, v, w = draw.T
    x = enemy_pose[0] - e_v * np.cos(phi + e_w)
    y = enemy_pose[1] - e_v * np.sin(phi + e_w)
    return np.stack([x, y, phi, v, w], axis=-1)
