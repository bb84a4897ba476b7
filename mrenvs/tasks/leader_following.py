"""Leader-following of unicycles under sampled-data (zero-order-hold) state feedback.

Paper: "Sampled-Data MPC for Leader-Following of Multi-Mobile Robot System" The environment's documentation,
with the equations and every departure from the paper, is docs/tasks/leader_following.md (the sections named
in quotes below are that page's).

A scripted leader drives the reference ``(v_r, w_r(t))``; each follower ``i`` keeps the
leader at the pose ``l_i = (l_x, l_y, l_theta)`` seen from its own body frame. The
follower learns the leader's relative pose only at its own sampling instants ``t_k``
(``t_{k+1} - t_k = h_k <= h_max``) and its command is held (zero-order hold) until the
next one, whatever it sends in between.

Plant (eq. 1), followers and leader::

    x' = v cos(theta),  y' = v sin(theta),  theta' = w

Error (eqs. 2, 9; "State and dynamics" and "Departures from the paper"): the leader's pose in follower ``i``'s
frame, minus the offset, angle wrapped to ``(-pi, pi]``::

    e_i = R(theta_i)^T (p_r - p_i),  theta_e = theta_r - theta_i
    X_i = (x_e - l_x, y_e - l_y, wrap(theta_e - l_theta))

Command (eqs. 4-8, "The paper's controller"): ``v_i = v_hat_i + U_1``, ``w_i =
w_hat + U_2`` with ``U = (U_1, U_2)`` the deviation chosen by the agent, held over ``[t_k, t_{k+1})``; ``w_hat
= w_r(t_k)``, ``v_hat_i = v_r`` (paper, ``feedforward=False``) or ``v_r cos(l_theta) + w_r(t_k) l_y``
(``feedforward=True``, "Departures from the paper"; identical to the paper's
for ``l = 0``). With ``B = [[-1, 0], [0, 0], [0, -1]]`` the paper's gain is used as ``U = K X`` (no minus
sign).

Agents ``follower_0 ... follower_{n-1}`` (``follower_k`` is the paper's follower ``k+1``).

**Sampling instants and steps.** The environment steps on a grid of env steps
``dt * action_repeat`` (default 0.05 s); every follower has its own sampling clock whose
instants lie on that grid (``mrenvs.network.sampling``): ``h_k = h_max``
(``sampling="periodic"``) or ``h_k = dt * ceil(u / dt)``, ``u ~ U(0, h_max]``
(``"random"``, i.e. uniform on ``{dt, 2 dt, ..., h_max}``; ``h_max`` must be a multiple of
the env step), drawn from a generator spawned from the env's seeded generator
(``shared_clock=True``: one clock for all followers). The first sample is at ``t = 0``.
When a sample arrives at the end of a step, the observation returned by that step carries
it (``fresh = 1``) and the action of the *next* step is latched as the follower's command
``U_k``; on the steps in between the actions are ignored and ``U_k`` stays applied.

Observation of follower ``i`` (float32, 9 values), named by ``obs_layout``
(:data:`OBS_LAYOUT`; read ``public.obs_layout.get(obs, "X")``, never a column index):

=========  =====  ====================================================================
field      width  meaning
=========  =====  ====================================================================
``X``      3      ``X_i(t_k)``, the last sampled ``(x_e - l_x, y_e - l_y)`` [m] (leader
                  ahead / to the left: positive; +-100 m) and ``wrap(theta_e - l_theta)``
``v_r``    1      the leader's ``v_r(t_k)``, received with the sample [m/s]
``w_r``    1      the leader's ``w_r(t_k)``, received with the sample [rad/s]
``U``      2      the deviation ``(v - v_hat, w - w_hat)`` held now (at a fresh sample:
                  the previous one, ``U_{k-1}``)
``fresh``  1      1 if a new sample arrived at this instant, else 0
``age``    1      time since the last sample [s], in ``[0, h_max]``
=========  =====  ====================================================================

Action of follower ``i``: the deviation ``U`` in ``[-1, 1]^2``, mapped linearly onto the input box
``[-u_max, u_max]`` (default ``0.3, 0.3``: the paper's saturation, "The paper's case"); out-of-range actions
are clipped (saturation is the action space). Only the action sent at a sampling instant (``fresh = 1``) is
used.

Reward of follower ``i`` per step: minus the stage cost of eq. 14 over the step
(``Q = I_3``, ``R = I_2``), integrated with the plant by RK4 from the continuous error::

    r_i = -int_t^{t+dt} ( X_i(s)^T X_i(s) + U_i^T U_i ) ds

Per-step metrics (flat ``infos[agent][name]`` floats, "Metrics"), from the current (not sampled) state:
``formation_error`` (``||X_i(t)||``), ``position_error`` (m), ``heading_error`` (rad), ``min_distance`` (to
the nearest other robot, leader included, m), ``fresh`` (1 at a sampling instant). At the last step
``infos[agent]["episode_summary"]`` holds the episode summary: final and time-averaged errors,
``formation_error_at`` 10/50/100 s, settling times (``||X|| <= 0.01`` and ``<= 2 %`` of ``||X_i(0)||``), cost
``J`` (eq. 14), control effort, fraction of time saturated, max ``|U_j|``, steady-state error (mean
``||X_i||`` over the last 20 s), minimum distance and collisions (pairs ever closer than
``collision_distance``), ``samples`` (samples each follower received) and the interval statistics.

Termination: only a non-finite state. Truncation: ``episode_time`` (100 s, "Departures from the paper")
or ``max_cycles`` steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

======================  ============  ======================================================
key                     default       meaning
======================  ============  ======================================================
``n_agents``            1             number of followers, >= 1 (the paper has one)
``scenario``            "random"      "paper": "The paper's case" (leader at
                                      the origin, heading 0;
                                      one follower at ``(-1, -1, 0)``, so ``X(0) = (1, 1, 0)``);
                                      for ``n >= 2`` "What the expert
                                      achieves" formation starts, further
                                      followers 1 m behind their slot. "random": seeded
                                      random leader heading and follower poses around
                                      their slots
``offsets``             None          one ``(l_x, l_y, l_theta)`` per follower; None: zero
                                      for one follower, else "What the expert
                                      achieves" formation
                                      ``(0, 0.5, 0)``, ``(0, -0.5, 0)``, then followers on the
                                      leader's path 0.5 m apart (lateral ``0.5 k`` to the
                                      right for a time-varying leader)
``correct_offsets``     False         replace an inconsistent ``l_theta`` by the consistent
                                      one instead of raising ("Departures from
                                      the paper")
``feedforward``         True          ``v_hat_i = v_r cos(l_theta) + w_r l_y`` (False: the
                                      paper's ``v_hat = v_r``; equal for ``l = 0``)
``leader``              "constant"    "constant" ``w_r``, or "time_varying"
                                      ``w_r(t) = w_r + w_amplitude sin(w_frequency t)``
``v_r``, ``w_r``        0.2, 0.2      leader reference (m/s, rad/s), ``v_r > 0``
``w_amplitude``         0.03          amplitude of the time-varying ``w_r(t)`` (rad/s)
``w_frequency``         0.1           its angular frequency (rad/s); 0.2 +- 0.03 stays
                                      inside the paper's polytope
``sampling``            "periodic"    "periodic" (``h = h_max``) or "random" in (0, h_max]
``h_max``               0.8           (maximum) sampling interval [s], a multiple of the
                                      env step ``dt * action_repeat``
``shared_clock``        False         one sampling clock for all followers
``u_max``               (0.3, 0.3)    input box ``|v - v_hat| <= u_1``, ``|w - w_hat| <= u_2``
``collision_distance``  0.2           threshold of the collision count [m]
``dt``                  0.05          control period [s]
``action_repeat``       1             control periods per env step (sampling instants lie
                                      on the env steps)
``substeps``            1             RK4 steps per control period (inputs are held; on the
                                      paper scenario 1 and 10 sub-steps agree to 1e-10 in
                                      ||X(10)||)
``episode_time``        100           seconds
``max_cycles``          None          episode length in steps (overrides ``episode_time``)
======================  ============  ======================================================

**Offset consistency** ("Departures from the paper"). ``X = 0`` is an equilibrium of the exact error dynamics
(eq. 3) only if ``w_r l_x = v_r sin(l_theta)``; e.g. ``l = (0.5, 0, 0)`` behind a turning leader cannot be
held by any controller. Inconsistent offsets raise a :class:`~mrenvs.ConfigError` naming the consistent
heading ``l_theta = arcsin(w_r l_x / v_r)``, or are corrected with ``correct_offsets=True``. For a
time-varying ``w_r(t)`` the condition must hold at all times: only ``l_x = 0``, ``l_theta = 0`` (pure lateral
offsets) are consistent (:mod:`.leader_following_config`).

**Departures** (docs/tasks/leader_following.md). (1) Random intervals are ``U(0, h_max]`` rounded up to the
env-step grid (the agent can only act at step boundaries, so a sample inside a step could not be answered
before the next boundary); with ``dt = 0.05`` that is uniform on 16 values. (2) The plant is integrated by RK4
(``substeps`` steps per control period) rather than in closed form; ``X = 0`` stays an exact equilibrium of
the discretised plant. (3) ``feedforward`` defaults to True (the default for formations; for the paper's
``l = 0`` it is the paper's law). (4) With ``leader="time_varying"`` the leader's ``w_r(t)`` varies
continuously while each follower holds ``w_hat = w_r(t_k)``, so a small residual remains (random h:
``||X(50)|| ~ 4e-4``). The reference simulation (``||X(50)|| = 6.6e-7``) holds the leader's ``w_r`` piecewise
constant on the follower's sampling instants as well (its closed-form arcs need piecewise-constant inputs):
doing that here gives ``6.8e-7``.

The paper's figures (Figs. 2-4) and the recorder of expert runs are in
:mod:`baselines.reproduce.leader_following`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..core.geometry import pairwise_squared_distance_planes
from ..core.integrator import State
from ..core.layout import Layout
from ..core.linalg import reduce_short_axis
from ..core.stats import (
    ClockWindowMean,
    EpisodeStats,
    Ever,
    Integral,
    Maximum,
    Minimum,
    SettlingTime,
    Sum,
    ValueAt,
    nan_to_none,
)
from ..core.task import Task
from ..core.trig import cos_sin
from ..network.sampling import SamplingClock, ZeroOrderHold
from ..robots import Unicycle
from .leader_following_config import (  # noqa: F401  (re-exported: the task's public names)
    FORMATION_OFFSETS,
    OFFSET_TOL,
    LeaderFollowingConfig,
    consistent_heading,
    default_offsets,
    path_offset,
)
from .stress_keys import unicycle_input_gain

#: The published gain, eq. 33 (docs/tasks/leader_following.md, "Departures from the paper": ``K_13 =
#: -0.0906``).
K_PAPER = np.array([[0.6775, -0.1771, -0.0906], [-0.0880, 0.3650, 0.7873]])
#: Input matrix of the LPV model, eq. 5.
B_MATRIX = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
#: Half-width of the ``w_hat`` polytope (docs/tasks/leader_following.md, "The paper's controller").
W_TILDE = 0.03
#: docs/tasks/leader_following.md, "What the expert achieves" start poses of three followers (leader at the
#: origin), and the paper's one.
FORMATION_STARTS = ((-0.5, -1.0, 0.0), (-0.5, 1.0, 0.0), (-1.5, 0.0, 0.0))
PAPER_START = (-1.0, -1.0, 0.0)
#: Observation saturation of the position error (m) and state bound of positions (m).
OBS_DISTANCE_BOUND = 100.0
STATE_POSITION_BOUND = 1000.0
#: Times at which the summary reports ``||X_i||`` (s), and the steady-state window (s).
REPORT_TIMES = (10.0, 50.0, 100.0)
STEADY_WINDOW = 20.0
#: Settling bands: ``||X|| <= 0.01`` and ``||X|| <= 2 % ||X(0)||``.
SETTLING_BAND = 0.01
SETTLING_FRACTION = 0.02
#: ``|U_j| >= u_max_j (1 - SATURATION_TOL)`` counts as saturated.
SATURATION_TOL = 1e-9

#: The observation of a follower, by name (see the module docs).
OBS_LAYOUT = Layout(("X", 3), ("v_r", 1), ("w_r", 1), ("U", 2), ("fresh", 1), ("age", 1))
#: The operating point ``(v_hat_i, w_hat)`` latched at ``t_k`` (eqs. 4-8).
OPERATING_POINT = Layout(("v_hat", 1), ("w_hat", 1))
#: The global state: the leader's columns, then each follower's.
LEADER_STATE = Layout(("position", 2), ("cos", 1), ("sin", 1), ("w_r", 1))
FOLLOWER_STATE = Layout(("position", 2), ("cos", 1), ("sin", 1), ("U", 2), ("age", 1))


# ---- the model (eqs. 2-5, 9) --------------------------------------------------------
def reference_wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap to ``(-pi, pi]``, the textbook form of :func:`wrap_angle`."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap to ``(-pi, pi]`` (:func:`reference_wrap_angle`); angles already there are returned
    as they are (most need no wrapping, and ``np.mod`` is the expensive part)."""
    a = np.asarray(a, dtype=float)
    inside = (a > -np.pi) & (a <= np.pi)
    if inside.all():
        return a.copy()
    return np.where(inside, a, reference_wrap_angle(a))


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


def stage_cost(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``X^T Q X + U^T R U`` of eq. 14 with ``Q = I_3``, ``R = I_2``, ``(E, N)`` (the
    textbook form of the plane-by-plane sum in :meth:`LeaderFollowing.derivative`)."""
    return np.einsum("...i,...i->...", X, X) + np.einsum("...i,...i->...", U, U)


def formation_slots(leader: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Desired follower poses ``(..., N, 3)`` for leader poses ``(..., 3)`` (the inverse of eq. 9
    at ``X = 0``): heading ``theta_r - l_theta``, position ``p_r - R(theta) (l_x, l_y)``."""
    th = leader[..., None, 2] - offsets[:, 2]
    c, s = np.cos(th), np.sin(th)
    x = leader[..., None, 0] - (c * offsets[:, 0] - s * offsets[:, 1])
    y = leader[..., None, 1] - (s * offsets[:, 0] + c * offsets[:, 1])
    return np.stack([x, y, th], axis=-1)


def steady_speed(offsets: np.ndarray, v_r: float, w_r: float | np.ndarray) -> np.ndarray:
    """``v_i* = v_r cos(l_theta) + w_r l_y`` (docs/tasks/leader_following.md, "Departures from the paper"),
    the feed-forward ``v_hat_i``."""
    return v_r * np.cos(offsets[..., 2]) + w_r * offsets[..., 1]


@dataclasses.dataclass(frozen=True)
class LeaderFollowingParams:
    """Public parameters: what the paper's controller may know (docs/tasks/leader_following.md, "The paper's
    controller", "Departures from the paper" and "The paper's case").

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
        cfg, e, n = config, num_envs, config.n_agents
        self.robot = Unicycle()
        self.agents = [f"follower_{k}" for k in range(n)]
        self.offsets = np.array(cfg.resolved_offsets(), dtype=float)
        self.u_max = np.array(cfg.input_box, dtype=float)
        self.params = LeaderFollowingParams(
            n_agents=n, K=K_PAPER.copy(), B=B_MATRIX.copy(), w_tilde=W_TILDE, u_max=self.u_max.copy(),
            h_max=float(cfg.h_max), sampling=cfg.sampling, Q=np.eye(3), R=np.eye(2),
            v_r=float(cfg.v_r), w_r=float(cfg.w_r), offsets=self.offsets.copy(),
            feedforward=cfg.feedforward,
        )
        self.act_high = self.u_max.copy()
        self.act_low = -self.act_high
        self.obs_layout = OBS_LAYOUT
        self._set_bounds(cfg)
        self.x = {"leader": np.zeros((e, 3)), "pose": np.zeros((e, n, 3)), "cost": np.zeros((e, n))}
        self.clock = SamplingClock(e, n, self.step_dt, cfg.h_max, cfg.sampling, cfg.shared_clock)
        self.hold = ZeroOrderHold((e, n, 2))              # U, the held deviation
        self._stress_setup(cfg, e, n)
        # the observation buffer: X_i(t_k) and (v_r, w_r)(t_k) latched at the samples,
        # the held U, fresh and age written after every step
        self.obs = OBS_LAYOUT.zeros(e, n)
        self.operating_point = OPERATING_POINT.zeros(e, n)  # (v_hat, w_hat) latched at t_k
        self.u = np.zeros((e, n, 2))                      # physical (v, w) applied
        self.X = np.zeros((e, n, 3))                      # current error, eq. 9
        self._u_cost = np.zeros((e, n))                   # U^T R U, held over the step
        self._settling_margin = np.zeros((e, n))          # 2 % of ||X_i(0)||
        self._pair2 = np.full((n + 1, n + 1, e), np.inf)  # squared distances, batch axis last
        self.stats = EpisodeStats(
            e, self.step_dt,
            cost=Sum((n,)),                               # J_i of eq. 14 (the reward's RK4 integrals)
            control_effort=Integral((n,)),                # int U^T U dt
            saturated_time=Integral((n,)),
            max_abs_u=Maximum((n, 2), initial=0.0),
            error_integral=Integral((n,)),                # int ||X_i|| dt
            settling_abs=SettlingTime(SETTLING_BAND, (n,), strict=True),
            settling_rel=SettlingTime(0.0, (n,), strict=True),  # fed ||X|| - 2 % ||X(0)||
            formation_error_at=ValueAt(REPORT_TIMES, (n,)),
            steady_state_error=ClockWindowMean(max(1, round(STEADY_WINDOW / self.step_dt)), (n,)),
            min_distance=Minimum(),
            collisions=Ever((n + 1, n + 1)),          # pairs ever closer than collision_distance
        )

    def _stress_setup(self, cfg: LeaderFollowingConfig, e: int, n: int) -> None:
        """Beyond the paper: the plant's input gain (``plant_scale``, :mod:`.stress_keys`) and the
        leader -> follower samples as messages of the simulator's channel (edge k: follower k;
        the channel decides which arrive, the task holds what they carry)."""
        self._input_gain = unicycle_input_gain(cfg)
        self.message_channel((n,), receivers=np.arange(n), values=False)
        self._since_delivery = np.zeros((e, n), dtype=np.int64)  # steps since a sample arrived

    def _set_bounds(self, cfg: LeaderFollowingConfig) -> None:
        """``obs_low/high`` and ``state_low/high`` by field (positions, headings, inputs, ages)."""
        b, p, n = OBS_DISTANCE_BOUND, STATE_POSITION_BOUND, cfg.n_agents
        vb = abs(cfg.v_r) + 1.0
        wb = abs(cfg.w_r) + abs(cfg.w_amplitude) + 1.0
        box = (self.act_low, self.act_high)
        low, high = OBS_LAYOUT.bounds(X=((-b, -b, -np.pi), (b, b, np.pi)), v_r=(-vb, vb), w_r=(-wb, wb),
                                      U=box, fresh=(0.0, 1.0), age=(0.0, cfg.h_max))
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        unit = (-1.0, 1.0)
        lead = LEADER_STATE.bounds(position=(-p, p), cos=unit, sin=unit, w_r=(-wb, wb))
        foll = FOLLOWER_STATE.bounds(position=(-p, p), cos=unit, sin=unit, U=box, age=(0.0, cfg.h_max))
        self.state_low, self.state_high = (np.concatenate([lo, np.tile(fo, n)]).astype(np.float32)
                                           for lo, fo in zip(lead, foll))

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
            if n > 64:  # a k-d tree's nearest neighbours: the full distance matrix of a large
                # team, a thousand times over, takes minutes (same test, same draws)
                if cKDTree(pts).query(pts, k=2)[0][:, 1].min() >= 0.3:
                    break
                continue
            d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
            if np.min(d + 1e9 * np.eye(n + 1)) >= 0.3:
                break
        poses[:, 2] = slots[:, 2] + rng.uniform(-np.pi / 2, np.pi / 2, size=n)
        return leader, poses

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        env_ids = np.asarray(env_ids, dtype=np.int64)
        self.clock.reset(env_ids, rngs)  # spawns the sampling generators first
        self.messages.reset(env_ids, rngs)  # then the channel's (the sample at t = 0 always arrives)
        self._since_delivery[env_ids] = 0
        drawn = [self.initial_poses(rng) for rng in rngs]
        self.x["leader"][env_ids] = np.stack([d[0] for d in drawn])
        self.x["pose"][env_ids] = np.stack([d[1] for d in drawn])
        self.x["cost"][env_ids] = 0.0
        self.hold.reset(env_ids)
        self.u[env_ids] = 0.0
        rows = np.zeros(self.num_envs, dtype=bool)
        rows[env_ids] = True
        self._update_error()
        self._take_samples(np.repeat(rows[:, None], self.n_agents, axis=1))
        self._observe_network()
        initial = np.linalg.norm(self.X[env_ids], axis=-1)  # ||X_i(0)||
        self._settling_margin[env_ids] = SETTLING_FRACTION * initial
        self.stats.reset(env_ids)
        self._update_stats(rows)

    # ---- the leader, the network and the dynamics -------------------------
    def w_ref(self, t: np.ndarray) -> np.ndarray:
        """``w_r(t)`` ``(E,)``: constant, or ``w_r + a sin(f t)`` (docs/tasks/leader_following.md, "Departures
        from the paper")."""
        cfg = self.config
        t = np.asarray(t, dtype=float)
        if cfg.leader == "time_varying":
            return cfg.w_r + cfg.w_amplitude * np.sin(cfg.w_frequency * t)
        return np.full(t.shape, float(cfg.w_r))

    def _take_samples(self, mask: np.ndarray) -> None:
        """Deliver ``X_i(t_k)`` and the reference where ``mask``; latch ``(v_hat, w_hat)``."""
        cfg = self.config
        w = np.broadcast_to(self.w_ref(self.t)[:, None], mask.shape)
        obs, op = self.obs, self.operating_point
        np.copyto(obs.X, self.X, where=mask[..., None])
        np.copyto(obs.v_r, cfg.v_r, where=mask)
        np.copyto(obs.w_r, w, where=mask)
        np.copyto(op.v_hat, steady_speed(self.offsets, cfg.v_r, w) if cfg.feedforward else cfg.v_r,
                  where=mask)
        np.copyto(op.w_hat, w, where=mask)

    def _observe_network(self) -> None:
        """The observation's network fields: the held ``U``, ``fresh`` and the sample's age."""
        self.obs.U = self.hold.value
        self.obs.fresh = self.clock.fresh
        # with message loss, the age of the last sample that arrived (the clock's counts from
        # the last sampling instant, whether its sample arrived or not)
        self.obs.age = self._since_delivery * self.step_dt if self.messages.active else self.clock.age

    def apply_action(self, action: np.ndarray) -> None:
        """Zero-order hold: the deviation sent at a sampling instant is latched and held."""
        U = self.hold.update(action, self.clock.fresh)
        self.u = self.operating_point.array + U           # v = v_hat + U_1, w = w_hat + U_2 (eq. 4)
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
            "pose": self.robot.derivative(x["pose"], self.u if self._input_gain is None
                                          else self.u * self._input_gain, trig),
            "cost": X0**2 + X1**2 + X2**2 + self._u_cost,   # eq. 14 stage cost (stage_cost)
        }

    def post_step(self) -> None:
        self._update_error()
        fresh = self.clock.advance()
        if self.messages.active:  # a lost sample is no sample: X, the operating point and U stay held
            fresh = self.clock.fresh = self.messages.deliver(fresh)
            self._since_delivery = np.where(fresh, 0, self._since_delivery + 1)
        self._take_samples(fresh)
        self._observe_network()
        self._update_stats()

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

    def _update_stats(self, reset_rows: np.ndarray | None = None) -> None:
        """Feed the episode statistics: after a step, or at ``t = 0`` for ``reset_rows``
        (then only the instantaneous ones: nothing has been integrated yet)."""
        norm = self._norm
        values: dict[str, np.ndarray] = {
            "settling_abs": norm,
            "settling_rel": norm - self._settling_margin,   # > 0 iff ||X|| > 2 % ||X(0)||
            "formation_error_at": norm,
            "min_distance": reduce_short_axis(np.minimum, self._nearest, 1),
            "collisions": self._pair2.transpose(2, 0, 1) < self.config.collision_distance ** 2,
        }
        if reset_rows is None:  # the step just taken, U held over it
            abs_u = np.abs(self.hold.value)
            saturated = abs_u >= self.u_max * (1 - SATURATION_TOL)
            values.update(cost=self.x["cost"], control_effort=self._u_cost,
                          saturated_time=saturated[..., 0] | saturated[..., 1], max_abs_u=abs_u,
                          error_integral=norm, steady_state_error=norm)
        self.stats.update(self.t, rows=reset_rows, **values)

    # ---- observation, reward, metrics -----------------------------------
    def observe(self) -> np.ndarray:
        """The observation buffer, laid out by :data:`OBS_LAYOUT` (a view: copy it to keep it)."""
        return self.obs.array

    def reward(self) -> np.ndarray:
        return -self.x["cost"]

    def metrics(self) -> dict[str, np.ndarray]:
        return {
            "formation_error": self._norm,
            "position_error": self._position_error,
            "heading_error": np.abs(self.X[..., 2]),
            "min_distance": self._nearest,
            "fresh": self.clock.fresh.astype(float),
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        return self.summaries(np.array([env_id]))[0]

    def summaries(self, env_ids: np.ndarray) -> list[dict[str, Any]]:
        """The episode summaries of ``env_ids``, every statistic evaluated once for the batch."""
        st = {name: self.stats[name] for name in self.stats.names}
        clock = self.clock
        mean_interval = clock.mean_interval()
        window = self.stats.stats["steady_state_error"]
        out = []
        for e in np.asarray(env_ids, dtype=np.int64).tolist():
            X = self.X[e]
            norm = np.linalg.norm(X, axis=-1)
            t = float(self.t[e])
            steady = st["steady_state_error"][e] if window.count[e] else norm  # no step yet: ||X||
            out.append({
                "time": t,
                "formation_error": norm.tolist(),
                "formation_error_max": float(norm.max()),
                "formation_error_mean": float(norm.mean()),
                "formation_error_at": {f"{tr:g}": nan_to_none(st["formation_error_at"][e, :, j])
                                       for j, tr in enumerate(REPORT_TIMES)},
                "formation_error_time_avg": (st["error_integral"][e] / max(t, 1e-12)).tolist(),
                "position_error": np.linalg.norm(X[:, :2], axis=-1).tolist(),
                "heading_error": np.abs(X[:, 2]).tolist(),
                "settling_time_0.01": nan_to_none(st["settling_abs"][e]),
                "settling_time_2pct": nan_to_none(st["settling_rel"][e]),
                "steady_state_error": steady.tolist(),
                "cost": st["cost"][e].tolist(),
                "cost_mean": float(st["cost"][e].mean()),
                "control_effort": st["control_effort"][e].tolist(),
                "saturated_fraction": (st["saturated_time"][e] / max(t, 1e-12)).tolist(),
                "max_abs_u": st["max_abs_u"][e].tolist(),
                "min_distance": float(st["min_distance"][e]),
                "collisions": int(np.triu(st["collisions"][e], 1).sum()),
                "samples": clock.count[e].tolist(),
                "mean_interval": mean_interval[e].tolist(),
                "min_interval": (clock.min_interval[e] * self.step_dt).tolist(),
                "max_interval": (clock.max_interval[e] * self.step_dt).tolist(),
            })
        return out

    def global_state(self) -> np.ndarray:
        """The leader's ``LEADER_STATE`` columns, then every follower's ``FOLLOWER_STATE``."""
        lead, pose, e, n = self.x["leader"], self.x["pose"], self.num_envs, self.n_agents
        state = np.empty((e, LEADER_STATE.width + n * FOLLOWER_STATE.width))
        leader = LEADER_STATE.bind(state[:, :LEADER_STATE.width])
        followers = FOLLOWER_STATE.bind(state[:, LEADER_STATE.width:].reshape(e, n, FOLLOWER_STATE.width))
        leader.position = lead[:, :2]
        leader.cos, leader.sin = np.cos(lead[:, 2]), np.sin(lead[:, 2])
        leader.w_r = self.w_ref(self.t)
        followers.position = pose[..., :2]
        followers.cos, followers.sin = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        followers.U = self.hold.value
        followers.age = self.clock.age
        return state

    # ---- drawing --------------------------------------------------------
    def positions(self) -> np.ndarray:
        """Leader first, then the followers: ``(E, N + 1, 2)``."""
        return np.concatenate([self.x["leader"][:, None, :2], self.x["pose"][..., :2]], axis=1)

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from ..plotting import color, draw_unicycles, robot_label, set_scene

        lead = self.x["leader"][env_id]
        pose = self.x["pose"][env_id]
        slots = formation_slots(lead, self.offsets)
        poses = np.vstack([lead[None], pose])
        labels = ["leader"] + [robot_label(k) for k in range(self.n_agents)]
        # follower k in color(k), as in every picture; the scripted leader in black
        colors = ["k"] + [color(k) for k in range(self.n_agents)]
        draw_unicycles(ax, poses, trail, size=0.1, labels=labels, colors=colors)
        for k in range(self.n_agents):
            ax.plot(*slots[k, :2], marker="o", mfc="none", ms=9, color=color(k))
            ax.plot([pose[k, 0], slots[k, 0]], [pose[k, 1], slots[k, 1]], ls=":", lw=0.8,
                    color=color(k))
        pts = np.vstack([poses[:, :2], slots[:, :2]])
        set_scene(ax, pts, margin=0.4, min_half=1.0)
        err = np.linalg.norm(self.X[env_id], axis=-1).max()
        ax.set_title(f"leader following  t = {self.t[env_id]:.1f} s  max ||X|| = {err:.3g}")
