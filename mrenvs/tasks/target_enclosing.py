"""Cooperative target enclosing by unicycles in cyclic pursuit, with input disturbances.

Paper: "Cooperative Target Enclosing Control of Multiple Mobile Robots Subject to Input Disturbances". The
environment's documentation, with the equations and every departure from the paper, is
docs/tasks/target_enclosing.md (the sections named in quotes below are that page's).

``N`` unicycles must orbit a stationary target on a circle of radius ``r``,
counter-clockwise and evenly spaced, while unknown sinusoidal/constant
disturbances from known-frequency exosystems enter both inputs.

Plant (eq. 1, 2)::

    x' = (v + rho) cos(theta),  y' = (v + rho) sin(theta),  theta' = omega + varrho
    z' = S_i z,  rho = b^T z,  varrho = c^T z

Agents ``robot_0 ... robot_{N-1}`` (``robot_k`` is the paper's robot ``k+1``).

Observation of robot ``i`` (float32, 8 values; body-frame measurements only, "Observation, action, reward" and
"Metrics"), by name in ``obs_layout`` (an expert reads ``public.obs_layout.get(obs, "phi_p")``):

=============  =======  ==========================  ======================================
field          columns  quantity                    meaning
=============  =======  ==========================  ======================================
``e``          0:2      ``e_i = p_0^i - [0, r]``    target position in the robot's body
                                                    frame minus ``[0, r]`` (eq. 10); zero
                                                    on the circle, moving CCW
``phi_pp``     2        ``phi_(i++)i``              CCW separation angle to the
                                                    next-but-one robot
``phi_p``      3        ``phi_(i+)i``               CCW separation angle to the next robot
``phi_m``      4        ``phi_i(i-)``               CCW angle from the previous robot
``phi_mm``     5        ``phi_i(i--)``              CCW angle from the previous-but-one robot
``u_applied``  6:8      ``(v, omega)`` applied      the physical command applied over the
                                                    last step
=============  =======  ==========================  ======================================

The body-frame target coordinates saturate at 100 m (finite observation bounds). Angles are in ``[0, 2 pi)``
("Observation, action, reward": the ``[-pi, pi)`` range of the paper's text breaks the spacing law);
neighbours are re-sorted by polar angle about the target at every step (ties broken by distance), so
neighbours may switch.

Action of robot ``i``: ``(v, omega)`` normalised to ``[-1, 1]``, mapped linearly onto
``v in [-v_max, v_max]``, ``omega in [-omega_max, omega_max]`` (defaults 6 m/s and 10 rad/s; the expert peaks
at 4.33 and 7.60 on the paper scenario, "The paper's controller"). Out-of-range actions are clipped to the
bounds.

Reward of robot ``i`` per step::

    -(radius_error_i^2 + spacing_weight * spacing_error_i^2
      + effort_weight * (v_i^2 + omega_i^2)) * step_dt

with ``radius_error_i = | ||p_i - p_0|| - r |`` (m) and
``spacing_error_i = |phi_(i+)i - 2 pi / N|`` (rad).

Per-step metrics (flat ``infos[agent][name]`` floats): ``radius_error`` (m), ``spacing_error`` (rad),
``separation_angle`` (``phi_(i+)i``, rad), ``next_distance`` (``||p_i - p_(i+)||``, m), ``min_distance`` (to
the nearest other robot, m). At the last step ``infos[agent]["episode_summary"]`` holds the episode summary of
"Metrics" (final errors, settling times, effort, peaks, collisions, switches, orbit rate).

Termination: only a non-finite state. Truncation: ``episode_time`` (150 s, the
paper's horizon) or ``max_cycles`` steps.

The paper's figures (Figs. 2-7) are drawn by the reproduction app,
``baselines.reproduce.draw_paper_figures("target_enclosing", out_dir)``.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

===================  =========  ==========================================================
key                  default    meaning
===================  =========  ==========================================================
``n_agents``         6          number of robots, >= 2
``scenario``         "random"   "paper": Section IV exactly (poses, disturbances, gains);
                                "random": seeded random poses ("What the
                                expert achieves": uniform in
                                ``[-5, 5]^2``, >= 0.5 m apart and from the target)
``disturbance``      True       exosystem disturbances on/off
``z0_reading``       "sqrt_i"   exosystem initial state ``sqrt(i)`` (statement) or
                                ``"sqrt_2"`` (the printed formula), "The
                                paper's case"
``radius``           2.0        enclosing radius ``r`` (m)
``v0, k_v``          2, 3       gains of eq. 17
``k_omega``          10         gain of eq. 18
``observer_gain``    20         ``K_i = observer_gain * I`` (eq. 19)
``v_max``            6.0        bound of ``|v|`` (m/s)
``omega_max``        10.0       bound of ``|omega|`` (rad/s)
``spacing_weight``   1.0        reward weight of the spacing error
``effort_weight``    1e-3       reward weight of the control effort
``dt``               0.05       control period (s)
``action_repeat``    1          control periods per env step (the action is held over them)
``substeps``         1          RK4 steps per control period. The action is held and the
                                exosystem is propagated exactly, so one 0.05 s RK4 step of
                                the unicycle suffices: on the paper scenario the trajectory
                                differs from 10 sub-steps by at most 3.2e-5 m over 150 s
``episode_time``     150        seconds
``max_cycles``       None       episode length in steps (overrides ``episode_time``)
===================  =========  ==========================================================

For ``n_agents != 6`` (project choice, "The paper's case") the disturbance family ``S_i = (6 - i) S_base`` is
kept; on the paper scenario the first ``min(N, 6)`` robots start at the paper's poses and robots 7.. start on
a circle of radius 5 m (polar angle ``2 pi (k - 7) / (N - 6) + 0.3`` rad, heading tangential CCW). """
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.linalg import expm

from ..core.config import (
    MAX_AGENTS,
    ConfigError,
    TaskConfig,
    check_choice,
    check_flag,
    check_int,
    check_nonnegative,
    check_positive,
    check_step_work,
)
from ..core.integrator import State
from ..core.layout import Layout
from ..core.linalg import reduce_short_axis, small_matvec
from ..core.stats import Count, EpisodeStats, Ever, Integral, Maximum, Minimum, SettlingTime
from ..core.task import Task
from ..core.validation import check_step_size
from ..robots import Unicycle
from .stress_keys import check_plant_scale, unicycle_input_gain
from .target_enclosing_geometry import (
    TWO_PI,
    EnclosingGeometry,
    SeparationAngles,
    enclosing_geometry,
    separation_angles,
)

#: Section IV of the paper (docs/tasks/target_enclosing.md, "The paper's case").
PAPER_POSITIONS = np.array([(-3, 3), (-4, 2), (-4, -4), (4, -4), (3, 3), (0, 4)], dtype=float)
PAPER_HEADINGS = np.array([np.pi / 4, -np.pi / 2, 2 * np.pi / 3, np.pi / 3, -2 * np.pi / 3, np.pi / 2])
MIN_SEPARATION = 0.5  # m, between random starts and from the target (Assumption 2)
# the densest random start accepted: disks of diameter MIN_SEPARATION covering at most this
# fraction of the start square (random sequential addition jams near 55 %; at 15 % more than
# 40 % of the square is still free for the last robot, so rejection sampling stays fast)
MAX_PACKING_DENSITY = 0.15
MAX_DRAWS_PER_ROBOT = 1000
S_BASE = np.array([[0.1, -0.5, 0.0], [0.2, -0.1, 0.0], [0.0, 0.0, 0.0]])
B_VEC = np.array([1.0, 0.0, 1.0])
C_VEC = np.array([0.0, 1.0, 1.0])
P_MAT = np.array([[2.0, -1.0, 0.0], [-1.0, 5.0, 0.0], [0.0, 0.0, 1.0]])
Z0_BASE = np.array([1 / 6, -1 / 15, 1 / 6])
_BC = np.stack([B_VEC, C_VEC], axis=1)  # z @ _BC = (rho, varrho), eq. 2
#: Two robots closer than this (m) count as a close pair in the summary (``close_pairs``).
CLOSE_DISTANCE = 0.2
#: Body-frame target coordinates are saturated at this range (m) in the observation.
OBS_DISTANCE_BOUND = 100.0

#: The observation of one robot (see the module docs): body-frame target error ``e_i``
#: (eq. 10), the four separation angles, the command applied over the last step.
OBS_LAYOUT = Layout(("e", 2), ("phi_pp", 1), ("phi_p", 1), ("phi_m", 1), ("phi_mm", 1),
                    ("u_applied", 2))

#: The plant parameters ``plant_scale`` may scale (the robots are kinematic unicycles driven by
#: two wheels): ``wheel_radius`` (v and omega scale with it), ``axle_length`` (omega scales with
#: its inverse).
PLANT_PARAMETERS = ("wheel_radius", "axle_length")

#: Episode statistics reported under their own name in the summary.
SUMMARY_STATS = ("settle_radius_5pct", "settle_radius_1pct", "settle_spacing_1deg",
                 "control_effort", "min_distance", "neighbour_switches")

#: the longest control period and RK4 step (s) the dynamics stay stable at (the task's page, "Settings")
MAX_DT_STABLE = 0.25
MAX_RK4_STEP = 0.25
STEP_SIZE_REASON = ("measured with random commands: beyond a 0.25 s step the rewards leave their "
                    "default range by two orders (0.5 s: 150x the default step's, 5 s: 1e5)")
#: the accepted ranges of the speed limits and reward weights (the task's page, "Envelope and
#: limits"): a unicycle robot's speeds, far above the defaults (6 m/s, 10 rad/s), and weights
#: that keep every reward within REWARD_BOUND at every accepted setting
MAX_V = 100.0
MAX_OMEGA = 100.0
MAX_WEIGHT = 1000.0


@dataclasses.dataclass(frozen=True)
class TargetEnclosingConfig(TaskConfig):
    n_agents: int = 6
    scenario: str = "random"
    disturbance: bool = True
    z0_reading: str = "sqrt_i"
    radius: float = 2.0
    v0: float = 2.0
    k_v: float = 3.0
    k_omega: float = 10.0
    observer_gain: float = 20.0
    v_max: float = 6.0
    omega_max: float = 10.0
    spacing_weight: float = 1.0
    effort_weight: float = 1e-3
    dt: float = 0.05
    substeps: int = 1
    # beyond the paper (mrenvs.stress, mrenvs.tasks.stress_keys): plant mismatch, disturbance
    # amplitude, wider random starts (sensor noise: the simulator's observation channel)
    plant_scale: Any = None
    disturbance_scale: float = 1.0
    start_half_width: float = 5.0

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 2, MAX_AGENTS)
        check_step_work(self, self.n_agents)
        check_choice(self, "scenario", ("paper", "random"))
        check_step_size(self, MAX_DT_STABLE, MAX_RK4_STEP, STEP_SIZE_REASON)
        check_choice(self, "z0_reading", ("sqrt_i", "sqrt_2"))
        check_flag(self, "disturbance")
        # the circle lies well inside the observed distances (|e| <= OBS_DISTANCE_BOUND)
        check_positive(self, "radius", high=OBS_DISTANCE_BOUND / 2)
        check_positive(self, "v0", "k_v", "k_omega", "observer_gain")
        check_positive(self, "v_max", high=MAX_V)
        check_positive(self, "omega_max", high=MAX_OMEGA)
        check_nonnegative(self, "spacing_weight", "effort_weight", high=MAX_WEIGHT)
        check_plant_scale(self, PLANT_PARAMETERS)
        check_nonnegative(self, "disturbance_scale", high=100.0)
        check_positive(self, "start_half_width", high=OBS_DISTANCE_BOUND / 4)
        if self.scenario == "random":
            density = packing_density(self.n_agents, self.start_half_width)
            if density > MAX_PACKING_DENSITY:
                most = max_random_agents(self.start_half_width)
                raise ConfigError(
                    f"n_agents={self.n_agents} with start_half_width={self.start_half_width}: random starts "
                    f"{MIN_SEPARATION} m apart would fill {density:.0%} of the square (at most "
                    f"{MAX_PACKING_DENSITY:.0%}, where seeded draws stay fast); this width fits at most "
                    f"{most} robots (or widen start_half_width, or scenario='paper')")


@dataclasses.dataclass(frozen=True)
class TargetEnclosingParams:
    """Public parameters: what the paper's controller is allowed to know (docs/tasks/target_enclosing.md,
    "State and dynamics" and "The paper's controller").

    ``S``, ``P`` are per robot ``(N, m, m)``; ``b``, ``c`` the output vectors of the
    exosystems (the frequencies are known, the amplitudes and phases are not).
    """

    n_agents: int
    radius: float
    v0: float
    k_v: float
    k_omega: float
    K: np.ndarray
    S: np.ndarray
    b: np.ndarray
    c: np.ndarray
    P: np.ndarray


def exosystem_family(n_agents: int) -> np.ndarray:
    """``S_i = (6 - i) S_base`` for ``i = 1..N`` (docs/tasks/target_enclosing.md, "The paper's case"), shape
    ``(N, 3, 3)``."""
    i = np.arange(1, n_agents + 1)
    return (6 - i)[:, None, None] * S_BASE


def exosystem_period_maps(S: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """The maps that give, from ``z`` at the start of a control period, the disturbances at
    every RK4 stage and ``z`` at its end: ``z @ maps[i]`` per robot, ``(N, 3, 2 K + 3)``.

    The exosystem (eq. 2) is linear and autonomous, so ``z(t + tau) = expm(S_i tau) z(t)``
    exactly and ``(rho, varrho)(t + tau) = z(t)^T expm(S_i tau)^T [b c]``. Columns
    ``2k, 2k + 1`` are stage ``k`` (``tau = k h / 2``, ``k = 0 .. K - 1``, ``K = 2 substeps
    + 1``, ``h = dt / substeps``), the last three ``expm(S_i dt)^T``.
    """
    n = S.shape[0]
    offsets = 0.5 * dt / substeps * np.arange(2 * substeps + 1)
    flows = np.array([[expm(s_i * tau) for s_i in S] for tau in offsets])  # (K, N, 3, 3)
    maps = np.swapaxes(flows, -1, -2) @ _BC  # (K, N, 3, 2): z -> (rho, varrho) at k h / 2
    stage_maps = np.transpose(maps, (1, 2, 0, 3)).reshape(n, 3, -1)  # (N, 3, 2K)
    transition = np.swapaxes(flows[-1], -1, -2)  # expm(S_i dt)^T, (N, 3, 3)
    return np.ascontiguousarray(np.concatenate([stage_maps, transition], axis=-1))


class TargetEnclosing(Task):
    __doc__ = __doc__
    name = "target_enclosing"
    version = 0
    Config = TargetEnclosingConfig
    default_episode_time = 150.0
    render_fps = 20
    staged = True  # the disturbances are tabulated on the RK4 half-step grid

    def __init__(self, config: TargetEnclosingConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        n, e, r = config.n_agents, num_envs, config.radius
        self.robot = Unicycle()
        self.agents = [f"robot_{k}" for k in range(n)]
        self.target = np.zeros(2)
        self.params = TargetEnclosingParams(
            n_agents=n, radius=r, v0=config.v0, k_v=config.k_v,
            k_omega=config.k_omega, K=np.broadcast_to(config.observer_gain * np.eye(2), (n, 2, 2)),
            S=exosystem_family(n), b=B_VEC.copy(), c=C_VEC.copy(),
            P=np.broadcast_to(P_MAT, (n, 3, 3)),
        )
        self.act_high = np.array([config.v_max, config.omega_max])
        self.act_low = -self.act_high
        b = OBS_DISTANCE_BOUND
        self.obs_layout = OBS_LAYOUT
        low, high = OBS_LAYOUT.bounds(
            e=((-b, -b - r), (b, b - r)), phi_pp=(0, TWO_PI), phi_p=(0, TWO_PI),
            phi_m=(0, TWO_PI), phi_mm=(0, TWO_PI), u_applied=(self.act_low, self.act_high))
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        self.state_high = np.tile(np.array([b, b, 1, 1], np.float32), n)
        self.state_low = -self.state_high
        self.x = {"pose": np.zeros((e, n, 3)), "z": np.zeros((e, n, 3))}
        self.u = np.zeros((e, n, 2))
        self._obs = OBS_LAYOUT.zeros(e, n)  # rewritten by every observe, copied out by the simulator
        self._period_maps = exosystem_period_maps(self.params.S, self.dt, config.substeps)
        self._n_stage_columns = 2 * (2 * config.substeps + 1)
        self._polar_angle = np.zeros((e, n))  # kept for a robot on the target
        self._successor = np.zeros((e, n), dtype=np.int64)  # at the last step, for switches
        self._pairs = np.triu_indices(n, 1)  # the robot pairs (i, j), i < j
        self.stats = EpisodeStats(
            e, self.step_dt,
            settle_radius_5pct=SettlingTime(0.05 * r, n),
            settle_radius_1pct=SettlingTime(0.01 * r, n),
            settle_spacing_1deg=SettlingTime(np.deg2rad(1.0)),  # of the worst robot
            control_effort=Integral(),                           # sum_i int (v_i^2 + omega_i^2) dt
            peak_input=Maximum(2, initial=0.0),                  # max |v|, max |omega|
            min_distance=Minimum(),
            close=Ever(len(self._pairs[0])),                     # pairs ever < CLOSE_DISTANCE
            min_separation_angle=Minimum(),
            neighbour_switches=Count(),                          # steps the order changed at
        )
        self.geo: EnclosingGeometry = enclosing_geometry(self.x["pose"], self.target, r)
        self._input_gain = unicycle_input_gain(config)  # plant_scale: the wheels' radius, axle

    # ---- reset ----------------------------------------------------------
    def initial_poses(self, rng: np.random.Generator) -> np.ndarray:
        """Poses ``(N, 3)`` of one env: the paper's (docs/tasks/target_enclosing.md, "The paper's case") or
        seeded random ones (docs/tasks/target_enclosing.md, "What the expert achieves")."""
        n = self.config.n_agents
        if self.config.scenario == "random":
            return random_poses(rng, n, self.config.start_half_width)
        poses = np.zeros((n, 3))
        k = min(n, 6)
        poses[:k, :2] = PAPER_POSITIONS[:k]
        poses[:k, 2] = PAPER_HEADINGS[:k]
        if n > 6:
            a = TWO_PI * np.arange(n - 6) / (n - 6) + 0.3
            poses[6:, 0], poses[6:, 1], poses[6:, 2] = 5 * np.cos(a), 5 * np.sin(a), a + np.pi / 2
        return poses

    def initial_exosystem_state(self) -> np.ndarray:
        """``z_i(0) = sqrt(i) z_0`` (or ``sqrt(2) z_0``, docs/tasks/target_enclosing.md, "The paper's case"),
        ``(N, 3)``; zero without
        disturbances."""
        n = self.config.n_agents
        if not self.config.disturbance:
            return np.zeros((n, 3))
        scale = np.sqrt(np.arange(1, n + 1)) if self.config.z0_reading == "sqrt_i" \
            else np.full(n, np.sqrt(2.0))
        return scale[:, None] * Z0_BASE * self.config.disturbance_scale

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        pose = np.stack([self.initial_poses(rng) for rng in rngs])
        self.x["pose"][env_ids] = pose
        self.x["z"][env_ids] = self.initial_exosystem_state()
        self.u[env_ids] = 0.0
        self._polar_angle[env_ids] = np.mod(np.arctan2(pose[..., 1], pose[..., 0]), TWO_PI)
        self._update_geometry()
        self._successor[env_ids] = self.geo.successor[env_ids]
        rows = np.zeros(self.num_envs, dtype=bool)
        rows[env_ids] = True
        self.stats.reset(env_ids)
        self.stats.update(self.t, rows=rows, **self._instant_statistics())

    # ---- dynamics -------------------------------------------------------
    def disturbance(self, z: np.ndarray) -> np.ndarray:
        """``(rho, varrho) = (b^T z, c^T z)`` (eq. 2), shape ``(E, N, 2)``."""
        return z @ _BC

    def before_period(self) -> None:
        """Tabulate the effective inputs ``u + (rho, varrho)`` (eq. 1) at every RK4 stage.

        The exosystem (eq. 2) is propagated exactly (:func:`exosystem_period_maps`); only
        the unicycle is integrated by RK4. One product gives the stage inputs and ``z(t + dt)``.
        """
        mapped = small_matvec(self.x["z"], self._period_maps)  # (E, N, 2K + 3)
        e, n = mapped.shape[:2]
        d = mapped[..., :self._n_stage_columns].reshape(e, n, -1, 2)
        u = self.u if self._input_gain is None else self.u * self._input_gain  # plant_scale
        self._stage_inputs = u[:, :, None, :] + d  # (E, N, K, 2); stage k: [:, :, k]
        self._z_next = mapped[..., self._n_stage_columns:]

    def derivative(self, t: np.ndarray, x: State, *, stage: int) -> State:
        """The unicycles (eq. 1) under the input of RK4 stage ``stage`` (the half-step grid
        index the simulator passes, ``staged = True``)."""
        return {"pose": self.robot.derivative(x["pose"], self._stage_inputs[:, :, stage])}

    def after_period(self) -> None:
        self.x["z"] = np.ascontiguousarray(self._z_next)

    def post_step(self) -> None:
        previous = self._successor
        self._update_geometry()
        self._successor = self.geo.successor
        u = self.u
        self.stats.update(
            self.t,
            control_effort=reduce_short_axis(np.add, u * u, (1, 2)),
            peak_input=reduce_short_axis(np.maximum, np.abs(u), 1),
            neighbour_switches=reduce_short_axis(np.logical_or, self.geo.successor != previous, 1),
            **self._instant_statistics(),
        )

    def _update_geometry(self) -> None:
        self.geo = enclosing_geometry(self.x["pose"], self.target, self.config.radius,
                                      self._polar_angle)
        self._polar_angle = self.geo.angle

    def _instant_statistics(self) -> dict[str, np.ndarray]:
        """The statistics fed at every instant, the reset included (``(E, ...)``)."""
        geo = self.geo
        values = {
            "settle_radius_5pct": geo.radius_error,
            "settle_radius_1pct": geo.radius_error,
            "settle_spacing_1deg": reduce_short_axis(np.maximum, geo.spacing_error, 1),
            "min_distance": reduce_short_axis(np.minimum, geo.nearest, 1),
            "min_separation_angle": reduce_short_axis(np.minimum, geo.phi_p, 1),
        }
        close = geo.pair_squared[self._pairs] < CLOSE_DISTANCE**2  # (pairs, E)
        if close.any():  # "ever" changes only then: skip the (masked, transposed) update otherwise
            values["close"] = close.T
        return values

    # ---- observation, reward, metrics -----------------------------------
    def body_frame_target(self, out: np.ndarray | None = None) -> np.ndarray:
        """``p_0^i = R(theta_i)(p_0 - p_i)`` (eq. 3), shape ``(E, N, 2)``; written into ``out``
        when given."""
        d = self.target - self.x["pose"][..., :2]
        c, s = self.geo.cos, self.geo.sin  # of the current headings
        out = np.empty(d.shape) if out is None else out
        out[..., 0] = c * d[..., 0] + s * d[..., 1]
        out[..., 1] = -s * d[..., 0] + c * d[..., 1]
        return out

    def observe(self) -> np.ndarray:
        """The observation (module docs), field by field into one buffer; the buffer is the
        task's own and is overwritten by the next call (the simulator copies it out)."""
        geo, obs = self.geo, self._obs
        self.body_frame_target(out=obs.e)
        obs.e[..., 1] -= self.config.radius  # e_i = p_0^i - [0, r] (eq. 10)
        obs.phi_pp, obs.phi_p, obs.phi_m, obs.phi_mm = geo.phi_pp, geo.phi_p, geo.phi_m, geo.phi_mm
        obs.u_applied = self.u
        return obs.array

    def reward(self) -> np.ndarray:
        geo = self.geo
        cfg = self.config
        effort = self.u[..., 0] ** 2 + self.u[..., 1] ** 2
        return -(geo.radius_error ** 2 + cfg.spacing_weight * geo.spacing_error ** 2
                 + cfg.effort_weight * effort) * self.step_dt

    def metrics(self) -> dict[str, np.ndarray]:
        geo = self.geo
        return {
            "radius_error": geo.radius_error,
            "spacing_error": geo.spacing_error,
            "separation_angle": geo.phi_p,
            "next_distance": geo.next_distance,
            "min_distance": geo.nearest,
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        geo = self.geo
        cfg = self.config
        rho = self.disturbance(self.x["z"][env_id])[:, 0]
        orbit = (self.u[env_id, :, 0] + rho) / np.maximum(geo.dist[env_id], 1e-9)
        stats = self.stats.summary(env_id, SUMMARY_STATS)
        peak_v, peak_omega = self.stats["peak_input"][env_id].tolist()
        radius_error = geo.radius_error[env_id]
        spacing_deg = np.rad2deg(geo.spacing_error[env_id])
        return {
            "time": float(self.t[env_id]),
            "radius_error": radius_error.tolist(),
            "radius_error_max": float(radius_error.max()),
            "radius_error_mean": float(radius_error.mean()),
            "spacing_error_deg": spacing_deg.tolist(),
            "spacing_error_deg_max": float(spacing_deg.max()),
            "separation_angle_deg": np.rad2deg(geo.phi_p[env_id]).tolist(),
            **stats,
            "peak_v": peak_v,
            "peak_omega": peak_omega,
            "close_pairs": int(self.stats["close"][env_id].sum()),
            "min_separation_angle_deg": float(np.rad2deg(self.stats["min_separation_angle"][env_id])),
            "orbit_rate_mean": float(orbit.mean()),
            "orbit_rate_target": cfg.v0 / cfg.radius,
        }

    def global_state(self) -> np.ndarray:
        pose = self.x["pose"]
        return np.concatenate(
            [pose[..., :2], np.cos(pose[..., 2:3]), np.sin(pose[..., 2:3])], axis=-1
        ).reshape(self.num_envs, -1)

    perturbations = ("push", "disturbance")

    def perturb(self, kind: str, env_id: int, rng: np.random.Generator) -> str:
        """``push``: move a random robot 1 m in a random direction; ``disturbance``: add
        0.5 to the constant mode of a random robot's exosystem (a step in both inputs)."""
        k = int(rng.integers(self.n_agents))
        if kind == "push":
            a = rng.uniform(0, TWO_PI)
            self.x["pose"][env_id, k, :2] += (np.cos(a), np.sin(a))
            self._update_geometry()
            return f"pushed robot_{k} by 1 m"
        if kind == "disturbance":
            self.x["z"][env_id, k, 2] += 0.5
            return f"step disturbance of 0.5 on both inputs of robot_{k}"
        return super().perturb(kind, env_id, rng)

    # ---- drawing --------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.x["pose"][..., :2]

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        from ..plotting import draw_unicycles, robot_label, set_scene

        r = self.config.radius
        ax.add_patch(target_circle(self.target, r))
        ax.plot(*self.target, marker="*", color="k", markersize=14)
        ax.annotate("target", tuple(self.target), fontsize=7, xytext=(6, -10), textcoords="offset points")
        pose = self.x["pose"][env_id]
        draw_unicycles(ax, pose, trail, labels=[robot_label(k) for k in range(len(pose))])
        # the scene: the circle, the robots and their trails (the target is the circle's centre)
        scene = [self.target + r * np.array([[-1.0, -1.0], [1.0, 1.0]]), pose[:, :2]]
        if trail is not None:
            scene.append(trail)
        set_scene(ax, np.concatenate([np.reshape(a, (-1, 2)) for a in scene]), margin=0.8, step=0.5)
        ax.set_title(f"target enclosing  t = {self.t[env_id]:.1f} s")


def target_circle(center: np.ndarray, radius: float) -> Any:
    """The enclosing circle as a dashed matplotlib patch."""
    from matplotlib.patches import Circle

    return Circle(tuple(center), radius, fill=False, linestyle="--", color="0.5")


def packing_density(n: int, half_width: float, min_separation: float = MIN_SEPARATION) -> float:
    """The area fraction that ``n`` robots and the target, as disks of diameter ``min_separation``,
    cover of the square ``[-w - s/2, w + s/2]^2`` their centres lie in."""
    return (n + 1) * np.pi * (min_separation / 2) ** 2 / (2 * half_width + min_separation) ** 2


def max_random_agents(half_width: float, min_separation: float = MIN_SEPARATION) -> int:
    """The most robots :func:`random_poses` accepts in ``[-w, w]^2`` (:data:`MAX_PACKING_DENSITY`)."""
    disk = np.pi * (min_separation / 2) ** 2
    return max(int(MAX_PACKING_DENSITY * (2 * half_width + min_separation) ** 2 / disk) - 1, 0)


def random_poses(rng: np.random.Generator, n: int, half_width: float = 5.0,
                 min_separation: float = MIN_SEPARATION) -> np.ndarray:
    """Uniform positions in ``[-w, w]^2``, pairwise and from the origin at least
    ``min_separation`` apart (Assumption 2), uniform headings (docs/tasks/target_enclosing.md, "What the
    expert achieves").

    Rejection sampling with a bound on its draws: at the packing density the configuration
    allows (:data:`MAX_PACKING_DENSITY`) a draw is accepted with probability above one half, so
    :data:`MAX_DRAWS_PER_ROBOT` per robot is never reached in practice; a denser request (only
    possible by calling this directly) raises ``ValueError`` instead of running forever.
    """
    poses = np.zeros((n, 3))
    placed = 0
    budget = MAX_DRAWS_PER_ROBOT * max(n, 1)
    while placed < n:
        budget -= 1
        if budget < 0:
            raise ValueError(f"random_poses: could not place {n} robots {min_separation} m apart in "
                             f"[-{half_width}, {half_width}]^2 within {MAX_DRAWS_PER_ROBOT * n} draws "
                             f"(packing density {packing_density(n, half_width, min_separation):.0%})")
        p = rng.uniform(-half_width, half_width, size=2)
        if np.hypot(*p) < min_separation:
            continue
        if placed and np.min(np.hypot(*(poses[:placed, :2] - p).T)) < min_separation:
            continue
        poses[placed, :2] = p
        placed += 1
    poses[:, 2] = rng.uniform(-np.pi, np.pi, size=n)
    return poses


__all__ = ["TWO_PI", "EnclosingGeometry", "SeparationAngles", "TargetEnclosing",
           "TargetEnclosingConfig", "TargetEnclosingParams", "OBS_LAYOUT", "enclosing_geometry",
           "exosystem_family", "exosystem_period_maps", "random_poses", "separation_angles"]
