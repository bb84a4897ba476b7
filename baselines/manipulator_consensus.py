"""Experts of ``manipulator_consensus``: the paper's prescribed-time H-infinity controller (PTH) and a
distributed PD + computed-torque baseline. Their equations, and where they depart from the paper, are
explained in docs/tasks/manipulator_consensus.md ("The paper's controller", "Departures from the paper").

Both are decentralised: follower ``i`` uses only its own observation - own ``q_i, q_i'``, the
neighbours' ``q_j, q_j'`` delivered under the current graph, its graph row ``(a_i., b_i)``,
``x0, v0`` if pinned, its own leader estimate ``(x_hat_i, v_hat_i, a_hat_i)`` from the
environment's estimation layer (eqs. 11-12), ``t`` and its funnel bounds - and the public
arm model (``public.params.arm``).

PTH (per follower ``i`` and joint ``k``, elementwise)::

    e_x = sum_j a_ij (q_i - q_j) + b_i (q_i - x0),  e_v likewise            (eqs. 13-14)
    eta, eta' = (eta_u, eta_u') if e_x > 0 else (eta_l, eta_l')              (eqs. 15-21)
    s = max(eta^2 - e_x^2, floor eta^2),  Lambda = 1 + 1/s                   (BLF, eqs. 20-21)
    beta = -p0 e_x/Lambda - (kappa1 + c1 r) e_x + (eta'/eta) e_x/(s + 1)     (eq. 34)
    beta_e = beta - beta_d
    beta_d' = (kappa2 + c2 r) beta_e + theta_hat tanh(theta_hat beta_e / sigma)   (eqs. 22-23)
    theta_hat' = -(kappa3 + c3 r) theta_hat + |beta_e|                       (eq. 24)
    z = e_v - beta_d                                                         (eq. 31)
    u_i = M(q_i) (d_i + b_i)^-1 [ (d_i + b_i) a_hat_i + beta_d' - Lambda e_x
                                  - (1/(2 gamma^2) + partial2^2/2) z - (kappa4 + c4 r) z ]  (eq. 37)

with ``r = r_bar(t)`` the capped time-scale ratio (eqs. 2-3; the cap is a choice, see "Departures from the
paper"): ``min(h/(T - t), r_max)`` before ``T``; after ``T`` 0 (``post_T="paper"``, eq. 3) or ``r_max``
(``post_T="hold"``, chosen). ``beta_d(0) = beta(0)``, ``theta_hat(0) = 0``. Gains ("The paper's case"):
``kappa = (10, 3, 3, 10)``, ``c = (2, 2, 2, 2)``, ``p0 = 1``, ``partial2 = 1``, ``gamma = 1``,
``sigma = 0.1``, BLF floor ``1e-3``. Discretisation: the law is evaluated once per env step from the sampled
observation (read by the names of ``public.obs_layout``); ``beta_d`` and ``theta_hat`` advance by forward
Euler over one env step, ``public.step_dt`` (the control period ``public.dt`` at the default
``action_repeat = 1``). The sampled loop needs ``max(c) r_max step_dt <= 0.2``
(docs/tasks/manipulator_consensus.md, "Departures from the paper"); a violating setting raises ``ValueError``
unless ``check_sampling=False``.

``h``, ``r_max`` and ``post_T`` may be given per env (arrays / sequences of length
``num_envs``), so several variants run as rows of one batch.

PD + computed torque (docs/tasks/manipulator_consensus.md, "The paper's controller")::

    u_i = M(q_i) [ a_hat_i - (Kp e_x + Kd e_v)/(d_i + b_i) ] + C(q_i, q_i') q_i' + G(q_i),
    Kp = 100, Kd = 20

``make_expert(env, controller="pd_ct")`` selects it; the default is ``controller="pth"``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from mrenvs.core.layout import Layout
from mrenvs.faces.parallel import PublicInfo
from mrenvs.robots.kernels import kernel_backend
from mrenvs.tasks.manipulator_consensus import NEIGHBOUR_SLOT, time_scale_ratio

CONTROLLERS = ("pth", "pd_ct")


class _Observation:
    """The per-agent observation split into named, float64 arrays (read by the names of
    ``public.obs_layout``)."""

    def __init__(self, obs: np.ndarray, layout: Layout, n_total: int) -> None:
        obs = np.asarray(obs, dtype=np.float64)
        e, n = obs.shape[:2]
        field = functools.partial(layout.get, obs)
        self.q, self.dq = field("q"), field("dq")
        self.a = obs[..., layout.slice("a_row")]  # (E, n, N), also for N = 1
        self.b = field("b")
        slots = obs[..., layout.slice("neighbours")].reshape(e, n, n_total, NEIGHBOUR_SLOT.width)
        self.nq, self.ndq = NEIGHBOUR_SLOT.get(slots, "q"), NEIGHBOUR_SLOT.get(slots, "dq")
        self.x0, self.v0 = field("x0"), field("v0")  # zeros unless pinned
        self.x_hat, self.v_hat, self.a_hat = field("x_hat"), field("v_hat"), field("a_hat")
        self.t = field("t")
        self.eta_l, self.eta_u = field("eta_l"), field("eta_u")
        self.deta_l, self.deta_u = field("deta_l"), field("deta_u")
        self.weight = self.a.sum(-1) + self.b  # d_i + b_i
        self.finite = np.isfinite(obs).all(-1)

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """``e_x, e_v`` of eqs. 13-14 from what follower ``i`` received, ``(E, n, 2)``."""
        w = self.weight[..., None]
        ex = (w * self.q - np.einsum("enj,enjk->enk", self.a, self.nq)
              - self.b[..., None] * self.x0)
        ev = (w * self.dq - np.einsum("enj,enjk->enk", self.a, self.ndq)
              - self.b[..., None] * self.v0)
        return ex, ev


def _per_env(value: Any, num_envs: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(num_envs, float(arr))
    if arr.shape != (num_envs,) or not np.isfinite(arr).all() or (arr <= 0).any():
        raise ValueError(f"{name} must be a number > 0 or {num_envs} such numbers, got {value!r}")
    return arr


class PrescribedTimeHInfExpert:
    """Batched PTH expert: ``act(obs (E, n, obs_dim)) -> normalised torques (E, n, 2)``."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 h: float | Sequence[float] | None = None,
                 r_max: float | Sequence[float] | None = None,
                 post_T: str | Sequence[str] | None = None, prescribed_time: float | None = None,
                 kappa: Sequence[float] = (10.0, 3.0, 3.0, 10.0),
                 c: Sequence[float] = (2.0, 2.0, 2.0, 2.0), p0: float = 1.0, partial2: float = 1.0,
                 gamma: float = 1.0, sigma: float = 0.1, barrier_floor: float = 1e-3,
                 check_sampling: bool = True) -> None:
        p = public.params
        self.public = public
        self.num_envs = num_envs
        self.layout = public.obs_layout
        self.n_total = p.n_agents
        n = p.n_agents if agent_ids is None else len(np.asarray(agent_ids))
        self.arm = p.arm
        self.T = float(p.prescribed_time if prescribed_time is None else prescribed_time)
        if not self.T > 0:
            raise ValueError(f"prescribed_time must be > 0, got {prescribed_time!r}")
        self.h = _per_env(p.h if h is None else h, num_envs, "h")[:, None]
        self.r_max = _per_env(p.r_max if r_max is None else r_max, num_envs, "r_max")[:, None]
        mode = p.post_T if post_T is None else post_T
        modes = [mode] * num_envs if isinstance(mode, str) else list(mode)
        if len(modes) != num_envs or any(m not in ("paper", "hold") for m in modes):
            raise ValueError(f"post_T must be 'paper' or 'hold' (or {num_envs} of them), got {post_T!r}")
        self.hold = np.array([m == "hold" for m in modes])[:, None]
        if len(kappa) != 4 or len(c) != 4:
            raise ValueError("kappa and c need four gains each (kappa1..4, c1..4)")
        self.kappa = tuple(float(k) for k in kappa)
        self.c = tuple(float(v) for v in c)
        self.p0, self.sigma, self.floor = float(p0), float(sigma), float(barrier_floor)
        self.hinf = 1.0 / (2.0 * gamma**2) + 0.5 * partial2**2
        self.dt = float(public.step_dt)  # act() runs once per env step
        worst = max(self.c) * float(self.r_max.max()) * self.dt
        if check_sampling and worst > 0.2 + 1e-9:
            raise ValueError(
                f"sampled PTH loop unstable: max(c) r_max dt = {worst:.3g} > 0.2; lower "
                f"r_max or the env step (step_dt = {self.dt:g} s: control period {public.dt:g} s, "
                f"action_repeat = {round(self.dt / public.dt)}), or pass check_sampling=False")
        self.scale = public.act_high
        self.beta_d = np.zeros((num_envs, n, 2))
        self.theta = np.zeros((num_envs, n, 2))
        self.fresh = np.ones(num_envs, dtype=bool)
        #: ``"numba"``: :meth:`act` runs the compiled law (:mod:`baselines.manipulator_consensus_kernels`)
        self.backend = kernel_backend()

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Restart the command filter: ``beta_d(0) = beta(0)`` at the next call, ``theta_hat = 0``."""
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        self.fresh[rows] = True
        self.theta[rows] = 0.0

    def ratio(self, t: np.ndarray) -> np.ndarray:
        """``r_bar(t)`` of this expert, ``(E, n)``."""
        return time_scale_ratio(t, self.T, self.h, self.r_max, self.hold)

    def torque(self, obs: np.ndarray) -> np.ndarray:
        """Physical torques ``u`` (N m) for observations ``(E, n, obs_dim)``; advances the filter."""
        o = _Observation(obs, self.layout, self.n_total)
        k1, k2, k3, k4 = self.kappa
        c1, c2, c3, c4 = self.c
        r = self.ratio(o.t)[..., None]
        ex, ev = o.errors()
        pos = ex > 0
        eta = np.where(pos, o.eta_u[..., None], o.eta_l[..., None])
        deta = np.where(pos, o.deta_u[..., None], o.deta_l[..., None])
        s = np.maximum(eta**2 - ex**2, self.floor * eta**2)
        lam = 1.0 + 1.0 / s
        beta = -self.p0 * ex / lam - (k1 + c1 * r) * ex + (deta / eta) * ex / (s + 1.0)  # eq. 34
        fresh = self.fresh[:, None, None]
        self.beta_d = np.where(fresh, beta, self.beta_d)
        self.theta = np.where(fresh, 0.0, self.theta)
        self.fresh[:] = False
        beta_e = beta - self.beta_d
        th = self.theta
        dbeta_d = (k2 + c2 * r) * beta_e + th * np.tanh(th * beta_e / self.sigma)  # eqs. 22-23
        dtheta = -(k3 + c3 * r) * th + np.abs(beta_e)  # eq. 24
        z = ev - self.beta_d  # eq. 31 (reconstructed)
        w = o.weight[..., None]
        wsafe = np.maximum(w, 1e-12)
        bracket = w * o.a_hat + dbeta_d - lam * ex - self.hinf * z - (k4 + c4 * r) * z  # eq. 37
        m = self.arm.mass_matrix(o.q)
        u = (m @ (bracket / wsafe)[..., None])[..., 0]
        keep = o.finite[..., None]
        self.beta_d = np.where(keep, self.beta_d + self.dt * dbeta_d, self.beta_d)
        self.theta = np.where(keep, th + self.dt * dtheta, th)
        return np.where(keep, u, 0.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions for observations ``(E, n, obs_dim)``: :meth:`torque` over the
        bound, or, under the numba kernel backend (:mod:`mrenvs.robots.kernels`) and for a
        two-link arm shared by the followers, the same law compiled
        (:func:`baselines.manipulator_consensus_kernels.actions`, equal to rounding)."""
        if self.backend == "numba":
            from .manipulator_consensus_kernels import actions, compiles  # imports numba

            if compiles(self):
                return actions(self, obs)
        with np.errstate(all="ignore"):
            return self.torque(obs) / self.scale


class PDComputedTorqueExpert:
    """Distributed PD + computed torque (docs/tasks/manipulator_consensus.md, "The paper's controller"),
    stateless."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 kp: float = 100.0, kd: float = 20.0) -> None:
        p = public.params
        if not (np.isfinite(kp) and np.isfinite(kd) and kp > 0 and kd > 0):
            raise ValueError(f"kp and kd must be finite numbers > 0, got {kp!r}, {kd!r}")
        self.public = public
        self.layout = public.obs_layout
        self.n_total = p.n_agents
        self.arm = p.arm
        self.kp, self.kd = float(kp), float(kd)
        self.scale = public.act_high

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Nothing to reset (the law has no internal state)."""

    def torque(self, obs: np.ndarray) -> np.ndarray:
        o = _Observation(obs, self.layout, self.n_total)
        ex, ev = o.errors()
        w = np.maximum(o.weight, 1e-12)[..., None]
        acc = o.a_hat - (self.kp * ex + self.kd * ev) / w
        return self.arm.inverse_dynamics(o.q, o.dq, acc)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            u = self.torque(obs) / self.scale
        return np.nan_to_num(u)


def ManipulatorConsensusExpert(public: PublicInfo, agent_ids: np.ndarray | None = None,
                               num_envs: int = 1, controller: str = "pth", **options: Any) -> Any:
    """The expert selected by ``controller``: ``"pth"`` (the paper's) or ``"pd_ct"``
    (docs/tasks/manipulator_consensus.md, "The paper's controller")."""
    if controller == "pth":
        return PrescribedTimeHInfExpert(public, agent_ids, num_envs, **options)
    if controller == "pd_ct":
        return PDComputedTorqueExpert(public, agent_ids, num_envs, **options)
    raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")


__all__ = ["CONTROLLERS", "ManipulatorConsensusExpert", "PDComputedTorqueExpert",
           "PrescribedTimeHInfExpert"]
