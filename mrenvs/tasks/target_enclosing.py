"""Cooperative target enclosing by unicycles in cyclic pursuit, with input disturbances.

Paper: "Cooperative Target Enclosing Control of Multiple Mobile Robots Subject to
Input Disturbances" (``shared/papers/002_3cd2b4b31ce6b126.txt``); cleaned-up
equations in ``shared/papers/target_enclosing.md`` (the "spec").

``N`` unicycles must orbit a stationary target on a circle of radius ``r``,
counter-clockwise and evenly spaced, while unknown sinusoidal/constant
disturbances from known-frequency exosystems enter both inputs.

Plant (eq. 1, 2)::

    x' = (v + rho) cos(theta),  y' = (v + rho) sin(theta),  theta' = omega + varrho
    z' = S_i z,  rho = b^T z,  varrho = c^T z

Agents ``robot_0 ... robot_{N-1}`` (``robot_k`` is the paper's robot ``k+1``).

Observation of robot ``i`` (float32, 8 values; body-frame measurements only, spec §2, §8):

=====  ==========================  ================================================
index  quantity                    meaning
=====  ==========================  ================================================
0, 1   ``e_i = p_0^i - [0, r]``    target position in the robot's body frame minus
                                   ``[0, r]`` (eq. 10); zero on the circle, moving CCW
2      ``phi_(i++)i``              CCW separation angle to the next-but-one robot
3      ``phi_(i+)i``               CCW separation angle to the next robot
4      ``phi_i(i-)``               CCW angle from the previous robot to robot i
5      ``phi_i(i--)``              CCW angle from the previous-but-one robot
6, 7   ``(v, omega)`` applied      the physical command applied over the last period
=====  ==========================  ================================================

The body-frame target coordinates saturate at 100 m (finite observation bounds).
Angles are in ``[0, 2 pi)`` (spec §2: the ``[-pi, pi)`` range of the paper's text
breaks the spacing law); neighbours are re-sorted by polar angle about the target at
every step (ties broken by distance), so neighbours may switch.

Action of robot ``i``: ``(v, omega)`` normalised to ``[-1, 1]``, mapped linearly
onto ``v in [-v_max, v_max]``, ``omega in [-omega_max, omega_max]`` (defaults 6 m/s
and 10 rad/s; the expert peaks at 4.33 and 7.60 on the paper scenario, spec §4.2).
Out-of-range actions are clipped to the bounds.

Reward of robot ``i`` per step::

    -(radius_error_i^2 + spacing_weight * spacing_error_i^2
      + effort_weight * (v_i^2 + omega_i^2)) * dt

with ``radius_error_i = | ||p_i - p_0|| - r |`` (m) and
``spacing_error_i = |phi_(i+)i - 2 pi / N|`` (rad).

Per-step metrics (``infos[agent]["metrics"]``): ``radius_error`` (m),
``spacing_error`` (rad), ``separation_angle`` (``phi_(i+)i``, rad),
``next_distance`` (``||p_i - p_(i+)||``, m), ``min_distance`` (to the nearest other
robot, m). At the last step ``infos[agent]["episode"]`` holds the episode summary of
spec §8 (final errors, settling times, effort, peaks, collisions, switches, orbit rate).

Termination: only a non-finite state. Truncation: ``episode_time`` (150 s, the
paper's horizon) or ``max_cycles`` steps.

Configuration (keywords of ``parallel_env``/``env``/``gymnasium.make``):

===================  =========  ==========================================================
key                  default    meaning
===================  =========  ==========================================================
``n_agents``         6          number of robots, >= 2
``scenario``         "paper"    "paper": Section IV exactly (poses, disturbances, gains);
                                "random": seeded random poses (spec §7: uniform in
                                ``[-5, 5]^2``, >= 0.5 m apart and from the target)
``disturbance``      True       exosystem disturbances on/off
``z0_reading``       "sqrt_i"   exosystem initial state ``sqrt(i)`` (statement) or
                                ``"sqrt_2"`` (the printed formula), spec §5
``radius``           2.0        enclosing radius ``r`` (m)
``v0, k_v``          2, 3       gains of eq. 17
``k_omega``          10         gain of eq. 18
``observer_gain``    20         ``K_i = observer_gain * I`` (eq. 19)
``v_max``            6.0        bound of ``|v|`` (m/s)
``omega_max``        10.0       bound of ``|omega|`` (rad/s)
``spacing_weight``   1.0        reward weight of the spacing error
``effort_weight``    1e-3       reward weight of the control effort
``dt``               0.05       control period (s), the action is held over it
``substeps``         1          RK4 steps per control period. The action is held and the
                                exosystem is propagated exactly, so one 0.05 s RK4 step of
                                the unicycle suffices: on the paper scenario the trajectory
                                differs from 10 sub-steps by at most 3.2e-5 m over 150 s
``episode_time``     150        seconds
``max_cycles``       None       episode length in steps (overrides ``episode_time``)
===================  =========  ==========================================================

For ``n_agents != 6`` (project choice, spec §5) the disturbance family
``S_i = (6 - i) S_base`` is kept; on the paper scenario the first ``min(N, 6)``
robots start at the paper's poses and robots 7.. start on a circle of radius 5 m
(polar angle ``2 pi (k - 7) / (N - 6) + 0.3`` rad, heading tangential CCW).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.linalg import expm

from ..core.config import ConfigError, TaskConfig, check_choice, check_int, check_positive
from ..core.geometry import pairwise_squared_distance_planes
from ..core.integrator import State
from ..core.linalg import reduce_short_axis, small_matvec
from ..core.metrics import SettlingTime
from ..core.task import Task
from ..core.trig import cos_sin
from ..robots import Unicycle

TWO_PI = 2.0 * np.pi

#: Section IV of the paper (spec §5).
PAPER_POSITIONS = np.array([(-3, 3), (-4, 2), (-4, -4), (4, -4), (3, 3), (0, 4)], dtype=float)
PAPER_HEADINGS = np.array([np.pi / 4, -np.pi / 2, 2 * np.pi / 3, np.pi / 3, -2 * np.pi / 3, np.pi / 2])
S_BASE = np.array([[0.1, -0.5, 0.0], [0.2, -0.1, 0.0], [0.0, 0.0, 0.0]])
B_VEC = np.array([1.0, 0.0, 1.0])
C_VEC = np.array([0.0, 1.0, 1.0])
P_MAT = np.array([[2.0, -1.0, 0.0], [-1.0, 5.0, 0.0], [0.0, 0.0, 1.0]])
Z0_BASE = np.array([1 / 6, -1 / 15, 1 / 6])
_BC = np.stack([B_VEC, C_VEC], axis=1)  # z @ _BC = (rho, varrho)
#: Two robots closer than this (m) count as a close pair in the summary (``close_pairs``).
CLOSE_DISTANCE = 0.2
#: Body-frame target coordinates are saturated at this range (m) in the observation.
OBS_DISTANCE_BOUND = 100.0


@dataclasses.dataclass(frozen=True)
class TargetEnclosingConfig(TaskConfig):
    n_agents: int = 6
    scenario: str = "paper"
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

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 2)
        check_choice(self, "scenario", ("paper", "random"))
        check_choice(self, "z0_reading", ("sqrt_i", "sqrt_2"))
        if not isinstance(self.disturbance, bool):
            raise ConfigError(f"disturbance must be True or False, got {self.disturbance!r}")
        check_positive(self, "radius", "v0", "k_v", "k_omega", "observer_gain", "v_max",
                       "omega_max")
        for name in ("spacing_weight", "effort_weight"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ConfigError(f"{name} must be a finite number >= 0")


@dataclasses.dataclass(frozen=True)
class TargetEnclosingParams:
    """Public parameters: what the paper's controller is allowed to know (spec §1, §4).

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
    """``S_i = (6 - i) S_base`` for ``i = 1..N`` (spec §5), shape ``(N, 3, 3)``."""
    i = np.arange(1, n_agents + 1)
    return (6 - i)[:, None, None] * S_BASE


def _wrap_sum(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.mod(a + b, 2 pi)`` for ``a, b`` in ``[0, 2 pi]``, bit for bit (the subtraction is
    exact there, Sterbenz), without the division ``np.mod`` performs."""
    s = a + b
    return np.where(s >= TWO_PI, s - TWO_PI, s)


def separation_angles(positions: np.ndarray, target: np.ndarray,
                      prev_angle: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Cyclic-pursuit order and the four separation angles of every robot (spec §2-§4.2).

    ``positions`` ``(E, N, 2)``. Robots are sorted counter-clockwise by polar angle
    about the target (ties: nearer first); the gaps ``g`` between consecutive robots
    sum to exactly ``2 pi``. Returns ``phi_pp``, ``phi_p``, ``phi_m``, ``phi_mm``
    (robot order, ``(E, N)``), the polar ``angle``, ``dist`` to the target, the
    ``successor`` index of each robot and the sort ``order``.
    """
    rel = positions - target
    rx, ry = rel[..., 0], rel[..., 1]
    dist = np.sqrt(rx * rx + ry * ry)
    angle = np.arctan2(ry, rx)
    angle = np.where(angle < 0.0, angle + TWO_PI, angle)  # = np.mod(angle, 2 pi), bit for bit
    if prev_angle is not None:
        # the polar angle is undefined on the target itself (Assumption 2): keep the last one
        angle = np.where(dist < 1e-9, prev_angle, angle)
    e, n = positions.shape[:2]
    # counter-clockwise order: by angle, ties by distance, then by index. A stable argsort
    # of the angle is that order unless two angles are equal; lexsort only then.
    order = np.argsort(angle, axis=-1, kind="stable")
    sorted_angle = np.take_along_axis(angle, order, axis=-1)
    if n > 1 and (sorted_angle[:, 1:] == sorted_angle[:, :-1]).any():
        order = np.lexsort((dist, angle), axis=-1)
        sorted_angle = np.take_along_axis(angle, order, axis=-1)
    # gaps to the next robot counter-clockwise, in sorted order; they sum to 2 pi
    gaps = np.empty((e, n + 3))
    gaps[:, 2:n + 1] = sorted_angle[:, 1:] - sorted_angle[:, :-1]
    gaps[:, n + 1] = sorted_angle[:, 0] + TWO_PI - sorted_angle[:, -1]
    gaps[:, :2] = gaps[:, n:n + 2]       # wrap: the two gaps before the first robot's
    gaps[:, n + 2] = gaps[:, 2]          # and the one after the last robot's
    g0, g1, gm1, gm2 = gaps[:, 2:n + 2], gaps[:, 3:n + 3], gaps[:, 1:n + 1], gaps[:, :n]
    sorted_values = np.stack([_wrap_sum(g0, g1), g0, gm1, _wrap_sum(gm1, gm2),
                              np.roll(order, -1, axis=-1)], axis=-1)
    # back to robot order with one scatter: robot order[j] takes sorted slot j
    values = np.empty_like(sorted_values)
    values[np.arange(e)[:, None], order] = sorted_values
    return {
        "phi_pp": values[..., 0],
        "phi_p": values[..., 1],
        "phi_m": values[..., 2],
        "phi_mm": values[..., 3],
        "angle": angle,
        "dist": dist,
        "angles": values[..., :4],   # (phi_pp, phi_p, phi_m, phi_mm), the observation's order
        "successor": values[..., 4].astype(order.dtype),
        "order": order,
    }


class TargetEnclosing(Task):
    __doc__ = __doc__
    name = "target_enclosing"
    version = 0
    Config = TargetEnclosingConfig
    default_episode_time = 150.0
    render_fps = 20

    def __init__(self, config: TargetEnclosingConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        n = config.n_agents
        self.robot = Unicycle()
        self.agents = [f"robot_{k}" for k in range(n)]
        self.target = np.zeros(2)
        self.params = TargetEnclosingParams(
            n_agents=n, radius=config.radius, v0=config.v0, k_v=config.k_v,
            k_omega=config.k_omega, K=np.broadcast_to(config.observer_gain * np.eye(2), (n, 2, 2)),
            S=exosystem_family(n), b=B_VEC.copy(), c=C_VEC.copy(),
            P=np.broadcast_to(P_MAT, (n, 3, 3)),
        )
        self.act_high = np.array([config.v_max, config.omega_max])
        self.act_low = -self.act_high
        b = OBS_DISTANCE_BOUND
        self.obs_low = np.array([-b, -b - config.radius, 0, 0, 0, 0, *self.act_low], np.float32)
        self.obs_high = np.array([b, b - config.radius, *[TWO_PI] * 4, *self.act_high], np.float32)
        self.state_high = np.tile(np.array([b, b, 1, 1], np.float32), n)
        self.state_low = -self.state_high
        e = num_envs
        self.x = {"pose": np.zeros((e, n, 3)), "z": np.zeros((e, n, 3))}
        self.u = np.zeros((e, n, 2))
        # exact exosystem flow over the RK4 stage offsets k * h / 2 (see apply_action)
        self._half_substep = 0.5 * self.dt / config.substeps
        offsets = self._half_substep * np.arange(2 * config.substeps + 1)
        flows = np.array([[expm(s_i * tau) for s_i in self.params.S] for tau in offsets])
        maps = np.swapaxes(flows, -1, -2) @ _BC  # (K, N, 3, 2): z -> (rho, varrho) at k h / 2
        stage_maps = np.transpose(maps, (1, 2, 0, 3)).reshape(n, 3, -1)  # (N, 3, 2K)
        transition = np.swapaxes(flows[-1], -1, -2)  # expm(S_i dt)^T, (N, 3, 3)
        # both act on z at the start of the step: one product gives the stage inputs and z(t + dt)
        self._step_maps = np.ascontiguousarray(np.concatenate([stage_maps, transition], axis=-1))
        self._n_stage = stage_maps.shape[-1]
        self._angle = np.zeros((e, n))
        self._geometry: dict[str, np.ndarray] | None = None
        # episode accumulators
        r = config.radius
        self._settle5 = SettlingTime(0.05 * r, (e, n))
        self._settle1 = SettlingTime(0.01 * r, (e, n))
        self._settle_deg = SettlingTime(np.deg2rad(1.0), (e,))
        self._effort = np.zeros(e)
        self._peak = np.zeros((e, 2))
        self._min_dist = np.full(e, np.inf)
        self._close = np.zeros((n, n, e), dtype=bool)  # batch axis last, like the pair planes
        self._min_phi = np.full(e, np.inf)
        self._switches = np.zeros(e, dtype=np.int64)
        self._successor = np.zeros((e, n), dtype=np.int64)

    # ---- reset ----------------------------------------------------------
    def initial_poses(self, rng: np.random.Generator) -> np.ndarray:
        n = self.config.n_agents
        if self.config.scenario == "random":
            return random_poses(rng, n)
        poses = np.zeros((n, 3))
        k = min(n, 6)
        poses[:k, :2] = PAPER_POSITIONS[:k]
        poses[:k, 2] = PAPER_HEADINGS[:k]
        if n > 6:
            a = TWO_PI * np.arange(n - 6) / (n - 6) + 0.3
            poses[6:, 0], poses[6:, 1], poses[6:, 2] = 5 * np.cos(a), 5 * np.sin(a), a + np.pi / 2
        return poses

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        n = self.config.n_agents
        pose = np.stack([self.initial_poses(rng) for rng in rngs])
        self.x["pose"][env_ids] = pose
        if self.config.disturbance:
            scale = np.sqrt(np.arange(1, n + 1)) if self.config.z0_reading == "sqrt_i" \
                else np.full(n, np.sqrt(2.0))
            self.x["z"][env_ids] = scale[:, None] * Z0_BASE
        else:
            self.x["z"][env_ids] = 0.0
        self.u[env_ids] = 0.0
        self._angle[env_ids] = np.mod(np.arctan2(pose[..., 1], pose[..., 0]), TWO_PI)
        for acc in (self._settle5, self._settle1, self._settle_deg):
            acc.reset(env_ids)
        self._effort[env_ids] = 0.0
        self._peak[env_ids] = 0.0
        self._min_dist[env_ids] = np.inf
        self._close[:, :, env_ids] = False
        self._min_phi[env_ids] = np.inf
        self._switches[env_ids] = 0
        self._update_geometry()
        self._successor[env_ids] = self._geometry["successor"][env_ids]
        self._accumulate(env_ids)

    # ---- dynamics -------------------------------------------------------
    def disturbance(self, z: np.ndarray) -> np.ndarray:
        """``(rho, varrho) = (b^T z, c^T z)`` (eq. 2), shape ``(E, N, 2)``."""
        return z @ _BC

    def apply_action(self, action: np.ndarray) -> None:
        """Hold ``action`` and tabulate the effective inputs at every RK4 stage time.

        The exosystem (eq. 2) is linear and autonomous, so ``z`` is propagated exactly,
        ``z(t + tau) = expm(S_i tau) z(t)``; only the unicycle is integrated by RK4.
        """
        self.u = action
        mapped = small_matvec(self.x["z"], self._step_maps)  # (E, N, 2K + 3)
        d = mapped[..., :self._n_stage].reshape(mapped.shape[0], mapped.shape[1], -1, 2)
        self._stage_inputs = action[:, :, None, :] + d  # (E, N, K, 2); stage k: [:, :, k]
        self._z_next = mapped[..., self._n_stage:]

    def derivative(self, t: np.ndarray, x: State) -> State:
        offset = float(np.ravel(t - self.t)[0])  # the same for every env of the batch
        k = int(round(offset / self._half_substep))
        return {"pose": self.robot.derivative(x["pose"], self._stage_inputs[:, :, k])}

    def post_step(self) -> None:
        self.x["z"] = np.ascontiguousarray(self._z_next)
        self._effort += reduce_short_axis(np.add, self.u * self.u, (1, 2)) * self.dt
        self._peak = np.maximum(self._peak, reduce_short_axis(np.maximum, np.abs(self.u), 1))
        previous = self._successor
        self._update_geometry()
        self._switches += reduce_short_axis(np.logical_or, self._geometry["successor"] != previous, 1)
        self._successor = self._geometry["successor"]
        self._accumulate(slice(None))

    def _update_geometry(self) -> None:
        pose = self.x["pose"]
        geo = separation_angles(pose[..., :2], self.target, self._angle)
        self._angle = geo["angle"]
        pair2 = pairwise_squared_distance_planes(pose[..., :2])  # (N, N, E)
        e, n = pose.shape[:2]
        geo["pair_squared"] = pair2
        # sqrt is monotone and correctly rounded: sqrt(min) = min(sqrt), bit for bit
        geo["nearest"] = np.sqrt(reduce_short_axis(np.minimum, pair2, 1)).T
        geo["next_distance"] = np.sqrt(pair2[np.arange(n), geo["successor"], np.arange(e)[:, None]])
        geo["radius_error"] = np.abs(geo["dist"] - self.config.radius)
        geo["spacing_error"] = np.abs(geo["phi_p"] - TWO_PI / n)
        geo["cos"], geo["sin"] = cos_sin(pose[..., 2])
        self._geometry = geo

    def _accumulate(self, rows: Any) -> None:
        geo = self._geometry
        t = self.t[rows]
        self._settle5.update(geo["radius_error"][rows], t, rows)
        self._settle1.update(geo["radius_error"][rows], t, rows)
        self._settle_deg.update(reduce_short_axis(np.maximum, geo["spacing_error"][rows], 1), t, rows)
        self._min_dist[rows] = np.minimum(self._min_dist[rows],
                                          reduce_short_axis(np.minimum, geo["nearest"][rows], 1))
        self._close[:, :, rows] |= geo["pair_squared"][:, :, rows] < CLOSE_DISTANCE**2
        self._min_phi[rows] = np.minimum(self._min_phi[rows],
                                         reduce_short_axis(np.minimum, geo["phi_p"][rows], 1))

    # ---- observation, reward, metrics -----------------------------------
    def body_frame_target(self, out: np.ndarray | None = None) -> np.ndarray:
        """``p_0^i = R(theta_i)(p_0 - p_i)`` (eq. 3), shape ``(E, N, 2)``; written into ``out``
        when given (the observation's first two columns)."""
        d = self.target - self.x["pose"][..., :2]
        c, s = self._geometry["cos"], self._geometry["sin"]  # of the current headings
        out = np.empty(d.shape) if out is None else out
        out[..., 0] = c * d[..., 0] + s * d[..., 1]
        out[..., 1] = -s * d[..., 0] + c * d[..., 1]
        return out

    def observe(self) -> np.ndarray:
        geo = self._geometry
        e, n = self.u.shape[:2]
        obs = np.empty((e, n, 8))  # written in place: no per-block temporaries
        self.body_frame_target(out=obs[..., :2])
        obs[..., 1] -= self.config.radius
        obs[..., 2:6] = geo["angles"]
        obs[..., 6:] = self.u
        return obs

    def reward(self) -> np.ndarray:
        geo = self._geometry
        cfg = self.config
        effort = self.u[..., 0] ** 2 + self.u[..., 1] ** 2
        return -(geo["radius_error"] ** 2 + cfg.spacing_weight * geo["spacing_error"] ** 2
                 + cfg.effort_weight * effort) * self.dt

    def metrics(self) -> dict[str, np.ndarray]:
        geo = self._geometry
        return {
            "radius_error": geo["radius_error"],
            "spacing_error": geo["spacing_error"],
            "separation_angle": geo["phi_p"],
            "next_distance": geo["next_distance"],
            "min_distance": geo["nearest"],
        }

    def summary(self, env_id: int) -> dict[str, Any]:
        geo = self._geometry
        cfg = self.config
        rho = self.disturbance(self.x["z"][env_id])[:, 0]
        orbit = (self.u[env_id, :, 0] + rho) / np.maximum(geo["dist"][env_id], 1e-9)

        def times(acc: SettlingTime) -> list[float | None]:
            return [None if np.isnan(v) else float(v) for v in np.atleast_1d(acc.value()[env_id])]

        radius_error = geo["radius_error"][env_id]
        spacing_deg = np.rad2deg(geo["spacing_error"][env_id])
        return {
            "time": float(self.t[env_id]),
            "radius_error": radius_error.tolist(),
            "radius_error_max": float(radius_error.max()),
            "radius_error_mean": float(radius_error.mean()),
            "spacing_error_deg": spacing_deg.tolist(),
            "spacing_error_deg_max": float(spacing_deg.max()),
            "separation_angle_deg": np.rad2deg(geo["phi_p"][env_id]).tolist(),
            "settle_radius_5pct": times(self._settle5),
            "settle_radius_1pct": times(self._settle1),
            "settle_spacing_1deg": times(self._settle_deg)[0],
            "control_effort": float(self._effort[env_id]),
            "peak_v": float(self._peak[env_id, 0]),
            "peak_omega": float(self._peak[env_id, 1]),
            "min_distance": float(self._min_dist[env_id]),
            "close_pairs": int(np.triu(self._close[:, :, env_id], 1).sum()),
            "min_separation_angle_deg": float(np.rad2deg(self._min_phi[env_id])),
            "neighbour_switches": int(self._switches[env_id]),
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
        from ..plotting import draw_unicycles

        r = self.config.radius
        ax.add_patch(_circle(self.target, r))
        ax.plot(*self.target, marker="*", color="k", markersize=14)
        draw_unicycles(ax, self.x["pose"][env_id], trail)
        lim = max(6.0, float(np.abs(self.x["pose"][env_id, :, :2]).max()) + 1.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_title(f"target enclosing  t = {self.t[env_id]:.1f} s")


def _circle(center: np.ndarray, radius: float):
    from matplotlib.patches import Circle

    return Circle(tuple(center), radius, fill=False, linestyle="--", color="0.5")


def random_poses(rng: np.random.Generator, n: int, half_width: float = 5.0,
                 min_separation: float = 0.5) -> np.ndarray:
    """Uniform positions in ``[-w, w]^2``, pairwise and from the origin at least
    ``min_separation`` apart (Assumption 2), uniform headings (spec §7)."""
    poses = np.zeros((n, 3))
    placed = 0
    while placed < n:
        p = rng.uniform(-half_width, half_width, size=2)
        if np.hypot(*p) < min_separation:
            continue
        if placed and np.min(np.hypot(*(poses[:placed, :2] - p).T)) < min_separation:
            continue
        poses[placed, :2] = p
        placed += 1
    poses[:, 2] = rng.uniform(-np.pi, np.pi, size=n)
    return poses


def draw_paper_figures(out_dir: str, **config: Any) -> list:
    """Run the expert on the paper scenario and draw the paper's figures as PNG.

    Page 1: distances to the target (Fig. 2), to the next robot (Fig. 3),
    separation angles (Fig. 6), inputs ``v``, ``omega`` (Figs. 4-5).
    Page 2: positions at ``t = 0, 5, 10, 15, 30, 60, 90, 120, 150`` s (Fig. 7).
    """
    from pathlib import Path

    from baselines import make_expert

    from ..plotting import color, draw_unicycles, figure_page
    from ..recording import rollout
    from ..target_enclosing_v0 import parallel_env

    env = parallel_env(scenario="paper", **config)
    ep = rollout(env, make_expert(env), seed=0)
    t, m = ep.times, ep.metrics
    r = env.sim.task.config.radius
    dist = m["radius_error"]  # |d - r|; the figure shows d itself
    d = np.linalg.norm(ep.positions, axis=-1)
    n = dist.shape[1]

    def series(values: np.ndarray, ylabel: str, title: str, ref: float | None = None):
        def panel(ax):
            for k in range(n):
                ax.plot(t[: len(values)], values[:, k], color=color(k), lw=1, label=f"robot {k + 1}")
            if ref is not None:
                ax.axhline(ref, color="k", ls="--", lw=0.8)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabel)
            ax.set_title(title)
            ax.legend(fontsize=6, ncol=3)
        return panel

    out = Path(out_dir)
    pages = [
        figure_page(
            [
                series(d, "||p_i - p_0|| [m]", "distance to the target (Fig. 2)", r),
                series(m["next_distance"], "||p_i - p_i+|| [m]", "distance to the next robot (Fig. 3)",
                       2 * r * np.sin(np.pi / n)),
                series(np.rad2deg(m["separation_angle"]), "phi_(i+)i [deg]",
                       "separation angles (Fig. 6)", 360.0 / n),
                series(ep.actions[..., 0], "v_i [m/s]", "linear velocity input (Fig. 4)"),
                series(ep.actions[..., 1], "omega_i [rad/s]", "angular velocity input (Fig. 5)"),
            ],
            out / "target_enclosing_signals.png",
        )
    ]
    snapshots = [0, 5, 10, 15, 30, 60, 90, 120, 150]

    def snapshot(ts: float):
        def panel(ax):
            from matplotlib.patches import Circle

            i = int(np.argmin(np.abs(t - ts)))
            j = int(np.argmin(np.abs(t - max(0.0, ts - 5.0))))
            ax.add_patch(Circle((0, 0), r, fill=False, ls="--", color="0.5"))
            ax.plot(0, 0, "k*", ms=10)
            draw_unicycles(ax, ep.states["pose"][i], ep.positions[j: i + 1], size=0.35)
            ax.set_xlim(-5.5, 5.5)
            ax.set_ylim(-5.5, 5.5)
            ax.set_aspect("equal")
            ax.set_title(f"t = {ts:g} s (last 5 s of trail)", fontsize=9)
        return panel

    pages.append(figure_page([snapshot(ts) for ts in snapshots],
                             out / "target_enclosing_positions.png", ncols=3, panel_size=(3.4, 3.4)))
    return pages
