"""leader_following: the configuration and the formation offsets (docs/tasks/leader_following.md (sections
named in quotes are that page's), "Departures from the paper" and "What the expert achieves").

An offset ``l_i = (l_x, l_y, l_theta)`` is where follower ``i`` keeps the leader, seen from its own body
frame. ``X = 0`` is an equilibrium of the exact error dynamics (eq. 3) only if ``w_r l_x = v_r sin(l_theta)``
("Departures from the paper"); for a time-varying ``w_r(t)`` only lateral offsets (``l_x = 0``,
``l_theta = 0``) are. :class:`LeaderFollowingConfig` rejects inconsistent offsets, naming the consistent
heading, or corrects them (``correct_offsets=True``). The config keeps the values it was given; the normalised
forms are :meth:`LeaderFollowingConfig.resolved_offsets` and :attr:`LeaderFollowingConfig.input_box`. """

from __future__ import annotations

import dataclasses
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
from ..network.sampling import grid_steps
from .stress_keys import check_plant_scale

#: The plant parameters ``plant_scale`` may scale (the followers are unicycles driven by two
#: wheels): ``wheel_radius`` (v and w scale with it), ``axle_length`` (w scales with its inverse).
PLANT_PARAMETERS = ("wheel_radius", "axle_length")

#: docs/tasks/leader_following.md, "What the expert achieves" formation: offsets of three followers, as
#: printed (rounded). The defaults use
#: the third one unrounded (:func:`path_offset`).
FORMATION_OFFSETS = ((0.0, 0.5, 0.0), (0.0, -0.5, 0.0), (0.4794, 0.1224, 0.5))
#: Tolerance of the consistency check ``|sin(l_theta) - w_r l_x / v_r|``.
OFFSET_TOL = 1e-3

Offset = tuple[float, float, float]


def consistent_heading(l_x: float, v_r: float, w_r: float) -> float | None:
    """``l_theta = arcsin(w_r l_x / v_r)`` (docs/tasks/leader_following.md, "Departures from the paper"), or
    None when ``|w_r l_x / v_r| > 1``."""
    s = w_r * l_x / v_r
    return None if abs(s) > 1.0 else float(np.arcsin(s))


def path_offset(arc: float, v_r: float, w_r: float) -> Offset:
    """Offset of a follower on the leader's own path, ``arc`` metres behind it (consistent)."""
    if abs(w_r) < 1e-12:
        return (float(arc), 0.0, 0.0)
    radius = v_r / w_r
    phi = arc / radius
    return (float(radius * np.sin(phi)), float(radius * (1.0 - np.cos(phi))), float(phi))


def default_offsets(n: int, v_r: float, w_r: float, time_varying: bool) -> tuple[Offset, ...]:
    """Default formation: zero for one follower; for ``n >= 2`` docs/tasks/leader_following.md, "What the
    expert achieves" formation
    ``(0, 0.5, 0)``, ``(0, -0.5, 0)``, then followers on the leader's path 0.5 m apart
    (lateral, ``0.5 k`` to the right, for a time-varying leader)."""
    if n == 1:
        return ((0.0, 0.0, 0.0),)
    out = list(FORMATION_OFFSETS[:2])
    for k in range(2, n):
        if time_varying:
            out.append((0.0, 0.5 * k, 0.0))
        else:  # k = 2: the documented (0.4794, 0.1224, 0.5), unrounded, for v_r = w_r = 0.2
            out.append(path_offset(0.5 * (k - 1), v_r, w_r))
    return tuple(out[:n])


def as_offsets(value: Any) -> tuple[Offset, ...]:
    """``(l_x, l_y, l_theta)`` triples as floats, or :class:`ConfigError`."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"offsets must be a sequence of (l_x, l_y, l_theta) triples, "
                          f"got {value!r}") from None
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ConfigError(f"offsets must have shape (n_agents, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ConfigError(f"offsets must be finite, got {arr.tolist()}")
    return tuple((float(lx), float(ly), float(lth)) for lx, ly, lth in arr)


def as_input_box(value: Any) -> tuple[float, float]:
    """``u_max`` as the pair ``(u_1, u_2)`` (one number: both), or :class:`ConfigError`."""
    given = value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value)
    if not (isinstance(value, (tuple, list)) and len(value) == 2
            and all(is_number(v) and 0 < v <= MAX_MAGNITUDE for v in value)):
        raise ConfigError(f"u_max must be a number or a pair of finite numbers in (0, {MAX_MAGNITUDE:g}], "
                          f"got {given!r}")
    return float(value[0]), float(value[1])


def offset_problem(i: int, offset: Offset, v_r: float, w_r: float,
                   time_varying: bool) -> tuple[str, float | None] | None:
    """Why follower ``i``'s offset is inconsistent (docs/tasks/leader_following.md, "Departures from the
    paper") and the consistent heading
    (None: no heading makes it consistent), or None when it is consistent."""
    lx, ly, lth = offset
    name = f"follower_{i}: l = ({lx:g}, {ly:g}, {lth:g})"
    if time_varying:
        if abs(lx) <= 1e-12 and abs(np.sin(lth)) <= OFFSET_TOL:
            return None
        if abs(lx) <= 1e-12:
            return f"{name} with a time-varying w_r(t): the consistent heading is l_theta = 0", 0.0
        return (f"{name} with a time-varying w_r(t): only l_x = 0, l_theta = 0 (lateral offsets) "
                f"are consistent, no heading makes l_x = {lx:g} consistent"), None
    target = w_r * lx / v_r
    if abs(np.sin(lth) - target) <= OFFSET_TOL:
        return None
    heading = consistent_heading(lx, v_r, w_r)
    if heading is None:
        return f"{name}: |w_r l_x / v_r| = {abs(target):.4g} > 1, no consistent heading exists", None
    return (f"{name} has w_r l_x - v_r sin(l_theta) = {w_r * lx - v_r * np.sin(lth):.4g}; "
            f"the consistent heading is l_theta = arcsin(w_r l_x / v_r) = {heading:.6f}"), heading


#: the fastest accepted reference speed ``v_r`` (m/s; the task's page, "Envelope and limits"):
#: the errors, and the rewards built from them, grow with it (1e6 m/s gives rewards past 1e9)
MAX_LEADER_SPEED = 100.0

@dataclasses.dataclass(frozen=True)
class LeaderFollowingConfig(TaskConfig):
    """The keys of the task (see the table in :mod:`mrenvs.tasks.leader_following`)."""

    n_agents: int = 1
    scenario: str = "random"
    offsets: Any = None
    correct_offsets: bool = False
    feedforward: bool = True
    leader: str = "constant"
    v_r: float = 0.2
    w_r: float = 0.2
    w_amplitude: float = 0.03
    w_frequency: float = 0.1
    sampling: str = "periodic"
    h_max: float = 0.8
    shared_clock: bool = False
    u_max: Any = (0.3, 0.3)
    collision_distance: float = 0.2
    substeps: int = 1
    # beyond the paper (mrenvs.stress): plant mismatch (sensor noise and lost samples: the
    # simulator's channels, keys of every task)
    plant_scale: Any = None

    @property
    def time_varying(self) -> bool:
        return self.leader == "time_varying" and self.w_amplitude != 0 and self.w_frequency != 0

    @property
    def input_box(self) -> tuple[float, float]:
        """``(u_1, u_2)``: ``|v - v_hat| <= u_1``, ``|w - w_hat| <= u_2``."""
        return as_input_box(self.u_max)

    def given_offsets(self) -> tuple[Offset, ...]:
        """The offsets as configured (defaults filled in), before any correction."""
        if self.offsets is None:
            return default_offsets(self.n_agents, self.v_r, self.w_r, self.time_varying)
        return as_offsets(self.offsets)

    def offset_problems(self) -> list[tuple[int, str, float | None]]:
        """``(follower, message, consistent heading or None)`` for each inconsistent offset."""
        out = []
        for i, offset in enumerate(self.given_offsets()):
            problem = offset_problem(i, offset, self.v_r, self.w_r, self.time_varying)
            if problem is not None:
                out.append((i, *problem))
        return out

    def resolved_offsets(self) -> tuple[Offset, ...]:
        """The offsets in use, ``n_agents`` triples (defaults filled in; with
        ``correct_offsets``, inconsistent headings replaced by the consistent ones)."""
        offsets = self.given_offsets()
        if not self.correct_offsets:
            return offsets
        fixed = [list(row) for row in offsets]
        for i, _, heading in self.offset_problems():
            fixed[i][2] = float(heading)
        return tuple((lx, ly, lth) for lx, ly, lth in fixed)

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 1, MAX_AGENTS)
        check_step_work(self, self.n_agents)
        check_choice(self, "scenario", ("paper", "random"))
        check_choice(self, "leader", ("constant", "time_varying"))
        check_choice(self, "sampling", ("periodic", "random"))
        check_flag(self, "correct_offsets", "feedforward", "shared_clock")
        check_positive(self, "v_r", high=MAX_LEADER_SPEED)
        check_positive(self, "collision_distance")
        check_positive(self, "h_max", high=3600.0)
        check_number(self, "w_r", -MAX_MAGNITUDE)
        check_nonnegative(self, "w_amplitude", "w_frequency")
        as_input_box(self.u_max)
        try:  # sampling instants lie on the env-step grid
            grid_steps(self.h_max, self.step_dt)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        self._validate_offsets()
        check_plant_scale(self, PLANT_PARAMETERS)

    def _validate_offsets(self) -> None:
        offsets = self.given_offsets()
        if len(offsets) != self.n_agents:
            raise ConfigError(f"offsets must give one (l_x, l_y, l_theta) per follower: "
                              f"n_agents = {self.n_agents}, got {len(offsets)} offsets")
        problems = self.offset_problems()
        if problems and not self.correct_offsets:
            raise ConfigError("inconsistent formation offsets (X = 0 is an equilibrium only "
                              "if w_r l_x = v_r sin(l_theta)): " + "; ".join(p for _, p, _ in problems)
                              + ". Pass correct_offsets=True to use the consistent heading.")
        bad = [p for _, p, h in problems if h is None]
        if bad:
            raise ConfigError("formation offsets that cannot be corrected: " + "; ".join(bad))
