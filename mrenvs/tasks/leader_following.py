"""Leader-following of unicycles under sampled-data (zero-order-hold) state feedback.

Paper: "Sampled-Data MPC for Leader-Following of Multi-Mobile Robot System"
(``shared/papers/000_aed8a97ffd160acf.txt``); cleaned-up equations in
``shared/papers/leader_following.md`` (the "spec").

A scripted leader drives the reference ``(v_r, w_r(t))``; each follower ``i`` keeps the
leader at the pose ``l_i = (l_x, l_y, l_theta)`` seen from its own body frame. The
follower learns the leader's relative pose only at its own sampling instants ``t_k``
(``t_{k+1} - t_k = h_k <= h_max``) and its command is held (zero-order hold) until the
next one, whatever it sends in between.

Plant (eq. 1), followers and leader::

    x' = v cos(theta),  y' = v sin(theta),  theta' = w

Error (eqs. 2, 9; spec §2, §4): the leader's pose in follower ``i``'s frame, minus the
offset, angle wrapped to ``(-pi, pi]``::

    e_i = R(theta_i)^T (p_r - p_i),  theta_e = theta_r - theta_i
    X_i = (x_e - l_x, y_e - l_y, wrap(theta_e - l_theta))

Command (eqs. 4-8, spec §3.4): ``v_i = v_hat_i + U_1``, ``w_i = w_hat + U_2`` with
``U = (U_1, U_2)`` the deviation chosen by the agent, held over ``[t_k, t_{k+1})``;
``w_hat = w_r(t_k)``, ``v_hat_i = v_r`` (paper, ``feedforward=False``) or
``v_r cos(l_theta) + w_r(t_k) l_y`` (``feedforward=True``, spec §4; identical to the
paper's for ``l = 0``). With ``B = [[-1, 0], [0, 0], [0, -1]]`` the paper's gain is used
as ``U = K X`` (no minus sign).

Agents ``follower_0 ... follower_{n-1}`` (``follower_k`` is the paper's follower ``k+1``).

**Sampling instants and steps.** The environment steps on a base grid ``dt`` (default
0.05 s); every follower has its own sampling clock whose instants lie on that grid
(``mrenvs.network.sampling``): ``h_k = h_max`` (``sampling="periodic"``) or
``h_k = dt * ceil(u / dt)``, ``u ~ U(0, h_max]`` (``"random"``, i.e. uniform on
``{dt, 2 dt, ..., h_max}``; ``h_max`` must be a multiple of ``dt``), drawn from a
generator spawned from the env's seeded generator (``shared_clock=True``: one clock
for all followers). The first sample is at ``t = 0``. When a sample arrives at the end
of a step, the observation returned by that step carries it (``fresh = 1``) and the
action of the *next* step is latched as the follower's command ``U_k``; on the steps in
between the actions are ignored and ``U_k`` stays applied.

Observation of follower ``i`` (float32, 9 values):

=====  ==========================  ================================================
index  quantity                    meaning
=====  ==========================  ================================================
0, 1   ``X_i(t_k)`` position part  last sampled ``(x_e - l_x, y_e - l_y)`` [m]
                                   (leader ahead / to the left: positive); +-100 m
2      ``X_i(t_k)`` heading part   last sampled ``wrap(theta_e - l_theta)`` [rad]
3, 4   ``(v_r, w_r)(t_k)``         the leader's reference received with the sample
5, 6   ``U`` held                  the deviation ``(v - v_hat, w - w_hat)`` applied
                                   now (at a fresh sample: the previous one, ``U_{k-1}``)
7      ``fresh``                   1 if a new sample arrived at this instant, else 0
8      ``age``                     time since the last sample [s], in ``[0, h_max]``
=====  ==========================  ================================================

Action of follower ``i``: the deviation ``U`` in ``[-1, 1]^2``, mapped linearly onto the
input box ``[-u_max, u_max]`` (default ``0.3, 0.3``: the paper's saturation, spec §9.1);
out-of-range actions are clipped (saturation is the action space). Only the action
sent at a sampling instant (``fresh = 1``) is used.

Reward of follower ``i`` per step: minus the stage cost of eq. 14 over the step
(``Q = I_3``, ``R = I_2``), integrated with the plant by RK4 from the continuous error::

    r_i = -int_t^{t+dt} ( X_i(s)^T X_i(s) + U_i^T U_i ) ds

Per-step metrics (``infos[agent]["metrics"]``, spec §10), from the current (not
sampled) state: ``formation_error`` (``||X_i(t)||``), ``position_error`` (m),
``heading_error`` (rad), ``min_distance`` (to the nearest other robot, leader
included, m), ``fresh`` (1 at a sampling instant). At the last step
``infos[agent]["episode"]`` holds the episode summary: final and time-averaged
errors, ``formation_error_at`` 10/50/100 s, settling times (``||X|| <= 0.01`` and
``<= 2 %`` of ``||X_i(0)||``), cost ``J`` (eq. 14), control effort, fraction of time
saturated, max ``|U_j|``, steady-state error (mean ``||X_i||`` over the last 20 s),
minimum distance and collisions (pairs ever closer than ``collision_distance``),
``samples`` (samples each follower received) and the interval statistics.

Termination: only a non-finite state. Truncation: ``episode_time`` (100 s, spec §6) or
``max_cycles`` steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

======================  ============  ======================================================
key                     default       meaning
======================  ============  ======================================================
``n_agents``            1             number of followers, >= 1 (the paper has one)
``scenario``            "paper"       "paper": spec §9.1 (leader at the origin, heading 0;
                                      one follower at ``(-1, -1, 0)``, so ``X(0) = (1, 1, 0)``);
                                      for ``n >= 2`` the spec §9.3 formation starts, further
                                      followers 1 m behind their slot. "random": seeded
                                      random leader heading and follower poses around
                                      their slots
``offsets``             None          one ``(l_x, l_y, l_theta)`` per follower; None: zero
                                      for one follower, else the spec §9.3 formation
                                      ``(0, 0.5, 0)``, ``(0, -0.5, 0)``, then followers on the
                                      leader's path 0.5 m apart (lateral ``0.5 k`` to the
                                      right for a time-varying leader)
``correct_offsets``     False         replace an inconsistent ``l_theta`` by the consistent
                                      one instead of raising (spec §4)
``feedforward``         True          ``v_hat_i = v_r cos(l_theta) + w_r l_y`` (False: the
                                      paper's ``v_hat = v_r``; equal for ``l = 0``)
``leader``              "constant"    "constant" ``w_r``, or "time_varying"
                                      ``w_r(t) = w_r + w_amplitude sin(w_frequency t)``
``v_r``, ``w_r``        0.2, 0.2      leader reference (m/s, rad/s), ``v_r > 0``
``w_amplitude``         0.03          amplitude of the time-varying ``w_r(t)`` (rad/s)
``w_frequency``         0.1           its angular frequency (rad/s); 0.2 +- 0.03 stays
                                      inside the paper's polytope
``sampling``            "periodic"    "periodic" (``h = h_max``) or "random" in (0, h_max]
``h_max``               0.8           (maximum) sampling interval [s], a multiple of ``dt``
``shared_clock``        False         one sampling clock for all followers
``u_max``               (0.3, 0.3)    input box ``|v - v_hat| <= u_1``, ``|w - w_hat| <= u_2``
``collision_distance``  0.2           threshold of the collision count [m]
``dt``                  0.05          base step [s] (sampling instants lie on it)
``substeps``            1             RK4 steps per base step (inputs are held; on the paper
                                      scenario 1 and 10 sub-steps agree to 1e-10 in ||X(10)||)
``episode_time``        100           seconds
``max_cycles``          None          episode length in steps (overrides ``episode_time``)
======================  ============  ======================================================

**Offset consistency** (spec §4). ``X = 0`` is an equilibrium of the exact error
dynamics (eq. 3) only if ``w_r l_x = v_r sin(l_theta)``; e.g. ``l = (0.5, 0, 0)`` behind a
turning leader cannot be held by any controller. Inconsistent offsets raise a
:class:`~mrenvs.ConfigError` naming the consistent heading
``l_theta = arcsin(w_r l_x / v_r)``, or are corrected with ``correct_offsets=True``. For a
time-varying ``w_r(t)`` the condition must hold at all times: only ``l_x = 0``,
``l_theta = 0`` (pure lateral offsets) are consistent.

**Deviations from the spec.** (1) Random intervals are the spec's ``U(0, h_max]`` rounded
up to the base grid (the agent can only act at step boundaries, so a sample inside a
step could not be answered before the next boundary); with ``dt = 0.05`` that is
uniform on 16 values. (2) The plant is integrated by RK4 (2 sub-steps of 0.025 s) rather
than in closed form; ``X = 0`` stays an exact equilibrium of the discretised plant.
(3) ``feedforward`` defaults to True (the spec's default for formations; for the paper's
``l = 0`` it is the paper's law). (4) With ``leader="time_varying"`` the leader's ``w_r(t)``
varies continuously while each follower holds ``w_hat = w_r(t_k)``, so a small residual
remains (random h: ``||X(50)|| ~ 4e-4``). The spec's reference (``||X(50)|| = 6.6e-7``) holds
the leader's ``w_r`` piecewise constant on the follower's sampling instants as well (its
closed-form arcs need piecewise-constant inputs): doing that here gives ``6.8e-7``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..core.config import ConfigError, TaskConfig, check_choice, check_int, check_positive
from ..core.geometry import pairwise_squared_distance_planes
from ..core.integrator import State
from ..core.linalg import reduce_short_axis
from ..core.task import Task
from ..core.trig import cos_sin
from ..network.sampling import SamplingClock, ZeroOrderHold, grid_steps
from ..robots import Unicycle

#: The published gain, eq. 33 (spec §3.3: ``K_13 = -0.0906``).
K_PAPER = np.array([[0.6775, -0.1771, -0.0906], [-0.0880, 0.3650, 0.7873]])
#: Input matrix of the LPV model, eq. 5.
B_MATRIX = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
#: Half-width of the ``w_hat`` polytope (spec §3.1).
W_TILDE = 0.03
#: Spec §9.3 formation: offsets (as printed, rounded) and start poses of three followers
#: (leader at the origin). The defaults use the third offset unrounded (``path_offset``).
FORMATION_OFFSETS = ((0.0, 0.5, 0.0), (0.0, -0.5, 0.0), (0.4794, 0.1224, 0.5))
FORMATION_STARTS = ((-0.5, -1.0, 0.0), (-0.5, 1.0, 0.0), (-1.5, 0.0, 0.0))
PAPER_START = (-1.0, -1.0, 0.0)
#: Tolerance of the consistency check ``|sin(l_theta) - w_r l_x / v_r|``.
OFFSET_TOL = 1e-3
#: Observation saturation of the position error (m) and state bound of positions (m).
OBS_DISTANCE_BOUND = 100.0
STATE_POSITION_BOUND = 1000.0
#: Times at which the summary reports ``||X_i||`` (s), and the steady-state window (s).
REPORT_TIMES = (10.0, 50.0, 100.0)
STEADY_WINDOW = 20.0


# ---- the model (eqs. 2-5, 9) --------------------------------------------------------
def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap to ``(-pi, pi]`` (angles already there are returned as they are; ``np.mod``
    costs ~15 ns per element and most angles need no wrapping)."""
    a = np.asarray(a, dtype=float)
    inside = (a > -np.pi) & (a <= np.pi)
    if inside.all():
        return a.copy()
    return np.where(inside, a, np.pi - np.mod(np.pi - a, 2.0 * np.pi))


def lpv_matrix(v_r: float, w_hat: float) -> np.ndarray:
    """``A(w_hat)`` of eq. 5 (linearisation of eq. 3 at ``X = 0``)."""
    return np.array([[0.0, w_hat, 0.0], [-w_hat, 0.0, v_r], [0.0, 0.0, 0.0]])


def polytope(v_r: float, w_r: float, w_tilde: float = W_TILDE) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``A_1 = A(w_r - w~)``, ``A_2 = A(w_r + w~)`` (eqs. 5, 32)."""
    return lpv_matrix(v_r, w_r - w_tilde), lpv_matrix(v_r, w_r + w_tilde)


def relative_pose(leader: np.ndarray, followers: np.ndarray,
                  trig: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``e_i`` of eq. 2: leader pose in each follower's frame, ``(E, N, 3)``, angle unwrapped.

    ``leader`` ``(E, 3)``, ``followers`` ``(E, N, 3)``; ``trig`` the followers'
    ``(cos, sin)`` of their headings, when already computed.
    """
    return np.stack(relative_pose_components(leader, followers, trig), axis=-1)


def relative_pose_components(leader: np.ndarray, followers: np.ndarray,
                             trig: tuple[np.ndarray, np.ndarray] | None = None
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three planes ``(x_e, y_e, theta_e)`` of :func:`relative_pose`, each ``(E, N)``."""
    dx = leader[:, None, 0] - followers[..., 0]
    dy = leader[:, None, 1] - followers[..., 1]
    c, s = cos_sin(followers[..., 2]) if trig is None else trig
    return c * dx + s * dy, -s * dx + c * dy, leader[:, None, 2] - followers[..., 2]


def formation_error(e: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``X_i`` of eq. 9: ``e_i - l_i`` with the heading wrapped to ``(-pi, pi]``."""
    X = e - offsets
    X[..., 2] = wrap_angle(X[..., 2])
    return X


def formation_slots(leader: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Desired follower poses ``(..., N, 3)`` for leader poses ``(..., 3)`` (the inverse of eq. 9
    at ``X = 0``): heading ``theta_r - l_theta``, position ``p_r - R(theta) (l_x, l_y)``."""
    th = leader[..., None, 2] - offsets[:, 2]
    c, s = np.cos(th), np.sin(th)
    x = leader[..., None, 0] - (c * offsets[:, 0] - s * offsets[:, 1])
    y = leader[..., None, 1] - (s * offsets[:, 0] + c * offsets[:, 1])
    return np.stack([x, y, th], axis=-1)


def steady_speed(offsets: np.ndarray, v_r: float, w_r: float | np.ndarray) -> np.ndarray:
    """``v_i* = v_r cos(l_theta) + w_r l_y`` (spec §4), the feed-forward ``v_hat_i``."""
    return v_r * np.cos(offsets[..., 2]) + w_r * offsets[..., 1]


def consistent_heading(l_x: float, v_r: float, w_r: float) -> float | None:
    """``l_theta = arcsin(w_r l_x / v_r)`` (spec §4), or None when ``|w_r l_x / v_r| > 1``."""
    s = w_r * l_x / v_r
    return None if abs(s) > 1.0 else float(np.arcsin(s))


def path_offset(arc: float, v_r: float, w_r: float) -> tuple[float, float, float]:
    """Offset of a follower on the leader's own path, ``arc`` metres behind it (consistent)."""
    if abs(w_r) < 1e-12:
        return (float(arc), 0.0, 0.0)
    radius = v_r / w_r
    phi = arc / radius
    return (float(radius * np.sin(phi)), float(radius * (1.0 - np.cos(phi))), float(phi))


def default_offsets(n: int, v_r: float, w_r: float, time_varying: bool) -> tuple:
    """Default formation: zero for one follower; spec §9.3 for ``n >= 2`` (see module docs)."""
    if n == 1:
        return ((0.0, 0.0, 0.0),)
    out = list(FORMATION_OFFSETS[:2])
    for k in range(2, n):
        if time_varying:
            out.append((0.0, 0.5 * k, 0.0))
        else:  # k = 2: the spec's (0.4794, 0.1224, 0.5), unrounded, for v_r = w_r = 0.2
            out.append(path_offset(0.5 * (k - 1), v_r, w_r))
    return tuple(out[:n])


# ---- configuration ----------------------------------------------------------------
def _as_offsets(value: Any) -> tuple:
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
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclasses.dataclass(frozen=True)
class LeaderFollowingConfig(TaskConfig):
    n_agents: int = 1
    scenario: str = "paper"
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
    dt: float = 0.05
    substeps: int = 1

    def __post_init__(self) -> None:
        if self.offsets is not None:
            object.__setattr__(self, "offsets", _as_offsets(self.offsets))
        u = self.u_max
        if isinstance(u, (int, float)) and not isinstance(u, bool):
            u = (u, u)
        try:
            u = tuple(float(v) for v in u)
        except (TypeError, ValueError):
            raise ConfigError(f"u_max must be two numbers > 0, got {self.u_max!r}") from None
        object.__setattr__(self, "u_max", u)
        super().__post_init__()
        if self.correct_offsets and self.offsets is not None:
            object.__setattr__(self, "offsets", tuple(self._corrected()))

    @property
    def time_varying(self) -> bool:
        return self.leader == "time_varying" and self.w_amplitude != 0 and self.w_frequency != 0

    def resolved_offsets(self) -> tuple:
        """The offsets in use, ``n_agents`` triples (defaults filled in)."""
        if self.offsets is None:
            return default_offsets(self.n_agents, self.v_r, self.w_r, self.time_varying)
        return self.offsets

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 1)
        check_choice(self, "scenario", ("paper", "random"))
        check_choice(self, "leader", ("constant", "time_varying"))
        check_choice(self, "sampling", ("periodic", "random"))
        for name in ("correct_offsets", "feedforward", "shared_clock"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_positive(self, "v_r", "h_max", "collision_distance")
        for name in ("w_r", "w_amplitude", "w_frequency"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        if self.w_amplitude < 0 or self.w_frequency < 0:
            raise ConfigError("w_amplitude and w_frequency must be >= 0")
        if len(self.u_max) != 2 or not all(math.isfinite(v) and v > 0 for v in self.u_max):
            raise ConfigError(f"u_max must be two finite numbers > 0, got {self.u_max!r}")
        try:
            grid_steps(self.h_max, self.dt)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        if self.offsets is not None and len(self.offsets) != self.n_agents:
            raise ConfigError(f"offsets must give one (l_x, l_y, l_theta) per follower: "
                              f"n_agents = {self.n_agents}, got {len(self.offsets)} offsets")
        problems = self._offset_problems()
        if problems and not self.correct_offsets:
            raise ConfigError("inconsistent formation offsets (spec §4: X = 0 is an equilibrium only "
                              "if w_r l_x = v_r sin(l_theta)): " + "; ".join(p for _, p, _ in problems)
                              + ". Pass correct_offsets=True to use the consistent heading.")
        bad = [p for _, p, h in problems if h is None]
        if bad:
            raise ConfigError("formation offsets that cannot be corrected: " + "; ".join(bad))

    def _offset_problems(self) -> list[tuple[int, str, float | None]]:
        """``(follower, message, consistent heading or None)`` for each inconsistent offset."""
        out = []
        for i, (lx, ly, lth) in enumerate(self.resolved_offsets()):
            if self.time_varying:
                if abs(lx) <= 1e-12 and abs(np.sin(lth)) <= OFFSET_TOL:
                    continue
                if abs(lx) <= 1e-12:
                    out.append((i, f"follower_{i}: l = ({lx:g}, {ly:g}, {lth:g}) with a time-varying "
                                   f"w_r(t): the consistent heading is l_theta = 0", 0.0))
                else:
                    out.append((i, f"follower_{i}: l = ({lx:g}, {ly:g}, {lth:g}) with a time-varying "
                                   f"w_r(t): only l_x = 0, l_theta = 0 (lateral offsets) are consistent, "
                                   f"no heading makes l_x = {lx:g} consistent", None))
                continue
            target = self.w_r * lx / self.v_r
            if abs(np.sin(lth) - target) <= OFFSET_TOL:
                continue
            heading = consistent_heading(lx, self.v_r, self.w_r)
            if heading is None:
                out.append((i, f"follower_{i}: l = ({lx:g}, {ly:g}, {lth:g}): |w_r l_x / v_r| = "
                               f"{abs(target):.4g} > 1, no consistent heading exists", None))
            else:
                out.append((i, f"follower_{i}: l = ({lx:g}, {ly:g}, {lth:g}) has "
                               f"w_r l_x - v_r sin(l_theta) = {self.w_r * lx - self.v_r * np.sin(lth):.4g}; "
                               f"the consistent heading is l_theta = arcsin(w_r l_x / v_r) = {heading:.6f}",
                            heading))
        return out

    def _corrected(self) -> list[tuple[float, float, float]]:
        offsets = [list(row) for row in self.resolved_offsets()]
        for i, _, heading in self._offset_problems():
            offsets[i][2] = float(heading)
        return [tuple(row) for row in offsets]


@dataclasses.dataclass(frozen=True)
class LeaderFollowingParams:
    """Public parameters: what the paper's controller may know (spec §3, §6, §9.1).

    ``K`` is the published gain (eq. 33), ``B`` the input matrix (eq. 5), ``w_tilde``
    the polytope half-width, ``u_max`` the input box, ``h_max`` the (maximum) sampling
    interval, ``Q``/``R`` the weights of eq. 14, ``offsets`` ``(N, 3)``.
    """

    n_agents: int
    K: np.ndarray
    B: np.ndarray
    w_tilde: float
    u_max: np.ndarray
    h_max: float
    sampling: str
    Q: np.ndarray
    R: np.ndarray
    v_r: float
    w_r: float
    offsets: np.ndarray
    feedforward: bool


# ---- the task -----------------------------------------------------------------------
class LeaderFollowing(Task):
    __doc__ = __doc__
    name = "leader_following"
    version = 0
    Config = LeaderFollowingConfig
    default_episode_time = 100.0
    render_fps = 20

    def __init__(self, config: LeaderFollowingConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        cfg = config
        n = cfg.n_agents
        self.robot = Unicycle()
        self.agents = [f"follower_{k}" for k in range(n)]
        self.offsets = np.array(cfg.resolved_offsets(), dtype=float)
        self.u_max = np.array(cfg.u_max, dtype=float)
        self.params = LeaderFollowingParams(
            n_agents=n, K=K_PAPER.copy(), B=B_MATRIX.copy(), w_tilde=W_TILDE, u_max=self.u_max.copy(),
            h_max=float(cfg.h_max), sampling=cfg.sampling, Q=np.eye(3), R=np.eye(2),
            v_r=float(cfg.v_r), w_r=float(cfg.w_r), offsets=self.offsets.copy(),
            feedforward=cfg.feedforward,
        )
        self.act_high = self.u_max.copy()
        self.act_low = -self.act_high
        b = OBS_DISTANCE_BOUND
        vb = abs(cfg.v_r) + 1.0
        wb = abs(cfg.w_r) + abs(cfg.w_amplitude) + 1.0
        self.obs_low = np.array([-b, -b, -np.pi, -vb, -wb, *self.act_low, 0.0, 0.0], np.float32)
        self.obs_high = np.array([b, b, np.pi, vb, wb, *self.act_high, 1.0, cfg.h_max], np.float32)
        p = STATE_POSITION_BOUND
        lead_hi = [p, p, 1, 1, wb]
        foll_hi = [p, p, 1, 1, *self.act_high, cfg.h_max]
        self.state_high = np.array(lead_hi + foll_hi * n, np.float32)
        self.state_low = -self.state_high
        self.state_low[5 + 6::7] = 0.0  # ages are >= 0
        e = num_envs
        self.x = {"leader": np.zeros((e, 3)), "pose": np.zeros((e, n, 3)), "cost": np.zeros((e, n))}
        self.clock = SamplingClock(e, n, cfg.dt, cfg.h_max, cfg.sampling, cfg.shared_clock)
        self.hold = ZeroOrderHold((e, n, 2))          # U, the held deviation
        self.op = np.zeros((e, n, 2))                 # (v_hat, w_hat) latched at t_k
        self.X_k = np.zeros((e, n, 3))                # X_i(t_k), the last sample
        self.ref_k = np.zeros((e, n, 2))              # (v_r, w_r)(t_k)
        self.u = np.zeros((e, n, 2))                  # physical (v, w) applied
        self.X = np.zeros((e, n, 3))                  # current error
        # episode accumulators
        self._J = np.zeros((e, n))
        self._effort = np.zeros((e, n))
        self._sat_time = np.zeros((e, n))
        self._max_u = np.zeros((e, n, 2))
        self._err_int = np.zeros((e, n))
        self._X0 = np.zeros((e, n))
        self._above_abs = np.zeros((e, n))            # last time ||X|| > 0.01
        self._above_rel = np.zeros((e, n))            # last time ||X|| > 2 % ||X(0)||
        self._now_abs = np.zeros((e, n), dtype=bool)
        self._now_rel = np.zeros((e, n), dtype=bool)
        self._at = np.full((e, n, len(REPORT_TIMES)), np.nan)
        self._window = max(1, int(round(STEADY_WINDOW / cfg.dt)))
        self._ring = np.zeros((e, self._window, n))  # per env: one row of errors per slot
        self._ring_count = np.zeros(e, dtype=np.int64)
        self._min_dist = np.full(e, np.inf)
        # pair planes and close pairs with the batch axis last (see pairwise_squared_distance_planes)
        self._close = np.zeros((n + 1, n + 1, e), dtype=bool)
        self._pair2 = np.full((n + 1, n + 1, e), np.inf)

    # ---- reset ----------------------------------------------------------
    def initial_poses(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Leader pose ``(3,)`` and follower poses ``(N, 3)`` of one env (see module docs)."""
        n = self.config.n_agents
        leader = np.zeros(3)
        if self.config.scenario == "paper":
            if n == 1:
                return leader, np.array([PAPER_START])
            slots = formation_slots(leader, self.offsets)
            poses = slots.copy()
            poses[:, 0] -= 1.0
            poses[:, 2] = 0.0
            k = min(n, 3)
            poses[:k] = FORMATION_STARTS[:k]
            return leader, poses
        leader[2] = rng.uniform(-np.pi, np.pi)
        slots = formation_slots(leader, self.offsets)
        poses = slots.copy()
        for _ in range(1000):
            poses[:, :2] = slots[:, :2] + rng.uniform(-1.5, 1.5, size=(n, 2))
            pts = np.vstack([leader[None, :2], poses[:, :2]])
            d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
            if np.min(d + 1e9 * np.eye(n + 1)) >= 0.3:
                break
        poses[:, 2] = slots[:, 2] + rng.uniform(-np.pi / 2, np.pi / 2, size=n)
        return leader, poses

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        env_ids = np.asarray(env_ids, dtype=np.int64)
        self.clock.reset(env_ids, rngs)  # spawns the sampling generators first
        drawn = [self.initial_poses(rng) for rng in rngs]
        self.x["leader"][env_ids] = np.stack([d[0] for d in drawn])
        self.x["pose"][env_ids] = np.stack([d[1] for d in drawn])
        self.x["cost"][env_ids] = 0.0
        self.hold.reset(env_ids)
        self.u[env_ids] = 0.0
        mask = np.zeros((self.num_envs, self.n_agents), dtype=bool)
        mask[env_ids] = True
        self._update_error()
        self._take_samples(mask)
        norm = np.linalg.norm(self.X[env_ids], axis=-1)
        for arr in (self._J, self._effort, self._sat_time, self._max_u, self._err_int,
                    self._above_abs, self._above_rel, self._ring):
            arr[env_ids] = 0.0
        self._X0[env_ids] = norm
        self._at[env_ids] = np.nan
        self._ring_count[env_ids] = 0
        self._min_dist[env_ids] = np.inf
        self._close[:, :, env_ids] = False
        self._accumulate(env_ids, first=True)

    # ---- the leader, the network and the dynamics -------------------------
    def w_ref(self, t: np.ndarray) -> np.ndarray:
        """``w_r(t)`` ``(E,)``: constant, or ``w_r + a sin(f t)`` (spec §5)."""
        cfg = self.config
        t = np.asarray(t, dtype=float)
        if cfg.leader == "time_varying":
            return cfg.w_r + cfg.w_amplitude * np.sin(cfg.w_frequency * t)
        return np.full(t.shape, float(cfg.w_r))

    def _take_samples(self, mask: np.ndarray) -> None:
        """Deliver ``X_i(t_k)`` and the reference where ``mask``; latch ``(v_hat, w_hat)``."""
        cfg = self.config
        w = np.broadcast_to(self.w_ref(self.t)[:, None], mask.shape)
        v = np.full(mask.shape, float(cfg.v_r))
        m = mask[..., None]
        # in place: these buffers are only read through copies (observe concatenates them)
        np.copyto(self.X_k, self.X, where=m)
        np.copyto(self.ref_k, np.stack([v, w], axis=-1), where=m)
        v_hat = steady_speed(self.offsets, cfg.v_r, w) if cfg.feedforward else v
        np.copyto(self.op, np.stack([v_hat, w], axis=-1), where=m)

    def apply_action(self, action: np.ndarray) -> None:
        """Zero-order hold: the deviation sent at a sampling instant is latched and held."""
        U = self.hold.update(action, self.clock.fresh)
        self.u = self.op + U
        self._u_cost = U[..., 0] ** 2 + U[..., 1] ** 2   # held over the step: U^T R U, R = I
        self.x["cost"] = np.zeros_like(self.x["cost"])

    def derivative(self, t: np.ndarray, x: State) -> State:
        lead = x["leader"]
        w_r = self.w_ref(t)
        th = lead[:, 2]
        v_r = self.config.v_r
        cos_l, sin_l = cos_sin(th)
        d_lead = np.empty_like(lead)
        np.multiply(v_r, cos_l, out=d_lead[:, 0])
        np.multiply(v_r, sin_l, out=d_lead[:, 1])
        d_lead[:, 2] = w_r
        trig = cos_sin(x["pose"][..., 2])  # shared by eq. 2 and the unicycle
        # X of eq. 9 plane by plane (no stacked temporaries), as formation_error computes it
        ex, ey, eth = relative_pose_components(lead, x["pose"], trig)
        l = self.offsets
        X0, X1, X2 = ex - l[:, 0], ey - l[:, 1], wrap_angle(eth - l[:, 2])
        return {
            "leader": d_lead,
            "pose": self.robot.derivative(x["pose"], self.u, trig),
            "cost": X0**2 + X1**2 + X2**2 + self._u_cost,   # eq. 14 stage cost, Q = R = I
        }

    def post_step(self) -> None:
        self._update_error()
        self._take_samples(self.clock.advance())
        self._accumulate(slice(None))

    def _update_error(self) -> None:
        X = self.X = formation_error(relative_pose(self.x["leader"], self.x["pose"]), self.offsets)
        planar = X[..., 0] ** 2 + X[..., 1] ** 2
        self._position_error = np.sqrt(planar)
        self._norm = np.sqrt(planar + X[..., 2] ** 2)
        self._pair2 = pairwise_squared_distance_planes(self.positions())  # (N + 1, N + 1, E)
        # nearest robot (leader included) of every follower; the matrix is symmetric, so
        # the smallest pair distance of an env is the smallest of these. sqrt is monotone and
        # correctly rounded: the root of the smallest square is the smallest distance, exactly
        self._nearest = np.sqrt(reduce_short_axis(np.minimum, self._pair2[1:], 1)).T

    def _accumulate(self, rows: Any, first: bool = False) -> None:
        dt = self.dt
        t = self.t[rows]
        norm = self._norm[rows]
        U = self.hold.value[rows]
        if not first:  # integrals over the step just taken (U held over it)
            self._J[rows] += self.x["cost"][rows]
            self._effort[rows] += self._u_cost[rows] * dt
            saturated = np.abs(U) >= self.u_max * (1 - 1e-9)
            self._sat_time[rows] += (saturated[..., 0] | saturated[..., 1]) * dt
            self._max_u[rows] = np.maximum(self._max_u[rows], np.abs(U))
            self._err_int[rows] += norm * dt
            slot = np.round(t / dt).astype(np.int64) % self._window
            env = np.arange(self.num_envs)[rows]
            self._ring[env, slot] = norm
            self._ring_count[rows] += 1
        tb = t[:, None]
        above_abs = norm > 0.01
        above_rel = norm > 0.02 * self._X0[rows]
        self._above_abs[rows] = np.where(above_abs, tb, self._above_abs[rows])
        self._above_rel[rows] = np.where(above_rel, tb, self._above_rel[rows])
        self._now_abs[rows] = above_abs
        self._now_rel[rows] = above_rel
        hit = np.abs(t[:, None] - np.array(REPORT_TIMES)) < 0.5 * dt
        if hit.any():  # only on the steps at the report times
            self._at[rows] = np.where(hit[:, None, :], norm[..., None], self._at[rows])
        nearest = reduce_short_axis(np.minimum, self._nearest[rows], 1)
        self._min_dist[rows] = np.minimum(self._min_dist[rows], nearest)
        self._close[:, :, rows] |= self._pair2[:, :, rows] < self.config.collision_distance**2

    # ---- observation, reward, metrics -----------------------------------
    def observe(self) -> np.ndarray:
        fresh = self.clock.fresh[..., None].astype(float)
        age = self.clock.age[..., None]
        return np.concatenate([self.X_k, self.ref_k, self.hold.value, fresh, age], axis=-1)

    def reward(self) -> np.ndarray:
        return -self.x["cost"]

    def metrics(self) -> dict[str, np.ndarray]:
        X = self.X
        return {
            "formation_error": self._norm,
            "position_error": self._position_error,
            "heading_error": np.abs(X[..., 2]),
            "min_distance": self._nearest,
            "fresh": self.clock.fresh.astype(float),
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        e = env_id
        norm = np.linalg.norm(self.X[e], axis=-1)
        t = float(self.t[e])
        filled = min(int(self._ring_count[e]), self._window)
        # the ring is zeroed on reset: its sum over the filled slots / their number
        # summed along contiguous rows, as NumPy's pairwise sum did before the ring's layout changed
        steady = np.ascontiguousarray(self._ring[e].T).sum(axis=-1) / filled if filled else norm

        def settle(last: np.ndarray, now: np.ndarray) -> list[float | None]:
            return [None if now[e, k] else float(last[e, k]) for k in range(self.n_agents)]

        def nan_none(a: np.ndarray) -> list[float | None]:
            return [None if np.isnan(v) else float(v) for v in a]

        clock = self.clock
        return {
            "time": t,
            "formation_error": norm.tolist(),
            "formation_error_max": float(norm.max()),
            "formation_error_mean": float(norm.mean()),
            "formation_error_at": {f"{tr:g}": nan_none(self._at[e, :, j])
                                   for j, tr in enumerate(REPORT_TIMES)},
            "formation_error_time_avg": (self._err_int[e] / max(t, 1e-12)).tolist(),
            "position_error": np.linalg.norm(self.X[e, :, :2], axis=-1).tolist(),
            "heading_error": np.abs(self.X[e, :, 2]).tolist(),
            "settling_time_0.01": settle(self._above_abs, self._now_abs),
            "settling_time_2pct": settle(self._above_rel, self._now_rel),
            "steady_state_error": steady.tolist(),
            "cost": self._J[e].tolist(),
            "cost_mean": float(self._J[e].mean()),
            "control_effort": self._effort[e].tolist(),
            "saturated_fraction": (self._sat_time[e] / max(t, 1e-12)).tolist(),
            "max_abs_u": self._max_u[e].tolist(),
            "min_distance": float(self._min_dist[e]),
            "collisions": int(np.triu(self._close[:, :, e], 1).sum()),
            "samples": clock.count[e].tolist(),
            "mean_interval": clock.mean_interval()[e].tolist(),
            "min_interval": (clock.min_interval[e] * self.dt).tolist(),
            "max_interval": (clock.max_interval[e] * self.dt).tolist(),
        }

    def global_state(self) -> np.ndarray:
        lead = self.x["leader"]
        pose = self.x["pose"]
        lead_s = np.stack([lead[:, 0], lead[:, 1], np.cos(lead[:, 2]), np.sin(lead[:, 2]),
                           self.w_ref(self.t)], axis=-1)
        foll = np.concatenate([pose[..., :2], np.cos(pose[..., 2:3]), np.sin(pose[..., 2:3]),
                               self.hold.value, self.clock.age[..., None]], axis=-1)
        return np.concatenate([lead_s, foll.reshape(self.num_envs, -1)], axis=-1)

    # ---- drawing --------------------------------------------------------
    def positions(self) -> np.ndarray:
        """Leader first, then the followers: ``(E, N + 1, 2)``."""
        return np.concatenate([self.x["leader"][:, None, :2], self.x["pose"][..., :2]], axis=1)

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from ..plotting import color, draw_unicycles

        lead = self.x["leader"][env_id]
        pose = self.x["pose"][env_id]
        slots = formation_slots(lead, self.offsets)
        poses = np.vstack([lead[None], pose])
        labels = ["leader"] + [f"f{k}" for k in range(self.n_agents)]
        draw_unicycles(ax, poses, trail, size=0.1, labels=labels)
        for k in range(self.n_agents):
            ax.plot(*slots[k, :2], marker="o", mfc="none", ms=9, color=color(k + 1))
            ax.plot([pose[k, 0], slots[k, 0]], [pose[k, 1], slots[k, 1]], ls=":", lw=0.8,
                    color=color(k + 1))
        pts = np.vstack([poses[:, :2], slots[:, :2]])
        centre = 0.5 * (pts.max(axis=0) + pts.min(axis=0))
        half = max(1.5, 0.5 * float(np.ptp(pts, axis=0).max()) + 0.5)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        err = np.linalg.norm(self.X[env_id], axis=-1).max()
        ax.set_title(f"leader following  t = {self.t[env_id]:.1f} s  max ||X|| = {err:.3g}")


# ---- recording and the paper's figures -----------------------------------------------
def run_expert(num_envs: int = 1, seed: int = 0, expert_options: dict | None = None,
               record: bool = True, **config: Any) -> dict[str, Any]:
    """Run the expert (``baselines``) on ``num_envs`` batched envs for one episode.

    The expert sees only observations and the public parameters; the recorder reads the
    simulator for diagnostics. Returns ``t (T+1,)``, ``X (T+1, E, N, 3)`` (current error),
    ``U (T+1, E, N, 2)`` (held deviation over ``[t_j, t_j+1)``; last row repeated),
    ``leader (T+1, E, 3)``, ``pose (T+1, E, N, 3)``, ``fresh (T+1, E, N)``, ``reward (T, E, N)``,
    ``summary`` (one dict per env) and the ``expert``. ``record=False`` keeps only the final
    instant (one row each).
    """
    from baselines import make_expert_core

    from ..core.parallel import public_info
    from ..core.sim import BatchedSim

    cfg = LeaderFollowingConfig.from_kwargs(**config)
    sim = BatchedSim(LeaderFollowing, cfg, num_envs=num_envs)
    task = sim.task
    expert = make_expert_core(public_info(task), num_envs=num_envs, **(expert_options or {}))
    obs = sim.reset(seed=seed)
    expert.reset()
    hist: dict[str, list] = {"t": [0.0], "X": [task.X.copy()], "U": [], "fresh": [task.clock.fresh.copy()],
                             "leader": [task.x["leader"].copy()], "pose": [task.x["pose"].copy()],
                             "reward": []}
    while True:
        obs, rew, term, trunc = sim.step(expert.act(obs))
        if record:
            hist["U"].append(task.hold.value.copy())
            for key, value in (("X", task.X), ("fresh", task.clock.fresh), ("leader", task.x["leader"]),
                               ("pose", task.x["pose"])):
                hist[key].append(value.copy())
            hist["t"].append(float(task.t[0]))
            hist["reward"].append(rew.copy())
        if (term | trunc).any(axis=1).all():
            break
    hist["U"].append(task.hold.value.copy())
    if not record:  # only the final instant
        hist = {"t": [float(task.t[0])], "X": [task.X.copy()], "U": [task.hold.value.copy()],
                "fresh": [task.clock.fresh.copy()], "leader": [task.x["leader"].copy()],
                "pose": [task.x["pose"].copy()], "reward": [np.zeros((num_envs, task.n_agents))]}
    out = {k: np.array(v) for k, v in hist.items()}
    out["summary"] = [task.summary(e) for e in range(num_envs)]
    out["expert"] = expert
    return out


def draw_paper_figures(out_dir: str | Path, **config: Any) -> list[Path]:
    """Run the expert on the paper scenario and write the paper's figures as PNG.

    ``leader_following_error.png`` (Fig. 2, error response, with ``||X||`` on a log
    scale), ``leader_following_inputs.png`` (Fig. 3, held inputs with their bounds),
    ``leader_following_positions.png`` (Fig. 4, positions at ``t = 0, 10, 50 s``), and
    ``leader_following_formation.png`` (off-paper: three followers, spec §9.3, with and
    without feed-forward). ``config`` overrides the paper scenario (one follower,
    periodic 0.8 s sampling, 60 s).
    """
    from ..plotting import color, draw_unicycles, figure_page

    out = Path(out_dir)
    cfg = {"scenario": "paper", "n_agents": 1, "sampling": "periodic", "episode_time": 60.0} | config
    run = run_expert(**cfg)
    t, X, U = run["t"], run["X"][:, 0], run["U"][:, 0]
    n = X.shape[1]
    u_max = np.array(LeaderFollowingConfig.from_kwargs(**cfg).u_max)
    names = ("x_e - l_x [m]", "y_e - l_y [m]", "theta_e - l_theta [rad]")

    def error_panel(j: int):
        def panel(ax):
            for k in range(n):
                ax.plot(t, X[:, k, j], color=color(k + 1), lw=1.2, label=f"follower {k + 1}")
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(names[j])
            ax.set_title(f"error {names[j].split(' [')[0]} (Fig. 2)", fontsize=9)
        return panel

    def norm_panel(ax):
        for k in range(n):
            ax.semilogy(t, np.maximum(np.linalg.norm(X[:, k], axis=-1), 1e-16), color=color(k + 1), lw=1.2)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("||X|| ")
        ax.set_title("||X_1(t)|| (log scale)", fontsize=9)

    def input_panel(j: int):
        def panel(ax):
            for k in range(n):
                ax.step(t, U[:, k, j], where="post", color=color(k + 1), lw=1.2)
            for s in (-1, 1):
                ax.axhline(s * u_max[j], color="r", ls="--", lw=0.8)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(("v - v_hat [m/s]", "w - w_hat [rad/s]")[j])
            ax.set_title(f"held input U_{j + 1} with bounds (Fig. 3)", fontsize=9)
            ax.set_ylim(-1.3 * u_max[j], 1.3 * u_max[j])
        return panel

    def zoom_panel(ax):
        sel = t <= 10.0
        for j in range(2):
            ax.step(t[sel], U[sel, 0, j], where="post", lw=1.2, label=("U_1", "U_2")[j])
        ax.axhline(u_max[0], color="r", ls="--", lw=0.8)
        ax.axhline(-u_max[0], color="r", ls="--", lw=0.8)
        ax.plot(t[sel][run["fresh"][sel, 0, 0]], np.zeros(int(run["fresh"][sel, 0, 0].sum())), "k|",
                label="sampling instants")
        ax.set_xlabel("t [s]")
        ax.set_title("first 10 s: zero-order hold", fontsize=9)
        ax.legend(fontsize=7)

    def snapshot(ts: float):
        def panel(ax):
            i = int(np.argmin(np.abs(t - ts)))
            lead, pose = run["leader"][:, 0], run["pose"][:, 0]
            ax.plot(lead[: i + 1, 0], lead[: i + 1, 1], color="k", lw=0.8)
            poses = np.vstack([lead[i][None], pose[i]])
            trail = np.concatenate([lead[: i + 1, None, :2], pose[: i + 1, :, :2]], axis=1)
            draw_unicycles(ax, poses, trail, size=0.12, labels=["r"] + [str(k + 1) for k in range(n)])
            ax.set_xlim(-1.6, 1.6)
            ax.set_ylim(-1.2, 2.2)
            ax.set_aspect("equal")
            ax.set_title(f"t = {ts:g} s (Fig. 4)", fontsize=9)
        return panel

    pages = [
        figure_page([error_panel(0), error_panel(1), error_panel(2), norm_panel],
                    out / "leader_following_error.png"),
        figure_page([input_panel(0), input_panel(1), zoom_panel], out / "leader_following_inputs.png"),
        figure_page([snapshot(0.0), snapshot(10.0), snapshot(50.0)], out / "leader_following_positions.png",
                    ncols=3, panel_size=(3.6, 3.6)),
    ]

    runs = {ff: run_expert(n_agents=3, sampling="random", feedforward=ff, episode_time=150.0)
            for ff in (True, False)}

    def formation_norm(ff: bool):
        def panel(ax):
            r = runs[ff]
            for k in range(3):
                ax.semilogy(r["t"], np.maximum(np.linalg.norm(r["X"][:, 0, k], axis=-1), 1e-16),
                            color=color(k + 1), lw=1.2, label=f"follower {k + 1}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("||X_i||")
            ax.set_title(f"three followers, random h, feedforward={ff}", fontsize=9)
            ax.legend(fontsize=7)
        return panel

    def formation_xy(ax):
        r = runs[True]
        lead, pose = r["leader"][:, 0], r["pose"][:, 0]
        trail = np.concatenate([lead[:, None, :2], pose[..., :2]], axis=1)
        draw_unicycles(ax, np.vstack([lead[-1][None], pose[-1]]), trail, size=0.12,
                       labels=["r", "1", "2", "3"])
        ax.set_aspect("equal")
        ax.set_title("trajectories, feedforward=True, t = 0..150 s", fontsize=9)

    pages.append(figure_page([formation_norm(True), formation_norm(False), formation_xy],
                             out / "leader_following_formation.png"))
    return pages
