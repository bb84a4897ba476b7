"""The paper's disturbance-rejecting cyclic-pursuit controller (eqs. 16-21, docs/tasks/target_enclosing.md,
"The paper's controller").

Each robot runs the law on its own observation only (body-frame target error
``e_i``, the four separation angles, the command applied over the last step), read by
name through ``public.obs_layout`` (fields ``e``, ``phi_pp``, ``phi_p``, ``phi_m``,
``phi_mm``, ``u_applied``), and the task's public parameters (``r``, gains, ``S_i``,
``b``, ``c``, ``P_i``).
Internal states ``e_hat``, ``z_hat``, ``u_hat`` (eq. 15) stay attached to the
robot id, so neighbour re-sorting is followed automatically: the angles in the
observation are always those of the current order.

Discretisation: the law is evaluated once per env step with the inputs held; the internal states are then
advanced over the step (``public.step_dt``) by explicit Euler sub-steps of at most ``internal_dt`` (default 5
ms) with the measurements frozen (docs/tasks/target_enclosing.md, "What the expert achieves": a single Euler
step needs ``dt <= 0.02 s`` with ``K_i = 20 I``). The observer is driven by the command the environment
actually applied (the observation's ``u_applied``), which matters only when actions were clipped.

Options: ``eq20_sign="printed"`` uses the sign of eq. 20 as printed (a guard: the closed loop then fails,
docs/tasks/target_enclosing.md, "Departures from the paper"); ``compensate=False`` is the uncompensated law
(49) with the project's ``omega`` of docs/tasks/target_enclosing.md, "The paper's controller"; ``k_omega`` and
``observer_gain`` override the gains (e.g. the off-paper tuning 2 and 2). """

from __future__ import annotations

import math

import numpy as np

from mrenvs.core.linalg import small_matvec
from mrenvs.faces.parallel import PublicInfo


class TargetEnclosingExpert:
    """Batched expert: ``act(obs (E, n, 8)) -> normalised actions (E, n, 2)``."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 eq20_sign: str = "reconstructed", compensate: bool = True,
                 internal_dt: float = 0.005, k_omega: float | None = None,
                 observer_gain: float | None = None) -> None:
        if eq20_sign not in ("reconstructed", "printed"):
            raise ValueError(f"eq20_sign must be 'reconstructed' or 'printed', got {eq20_sign!r}")
        if not internal_dt > 0:
            raise ValueError(f"internal_dt must be > 0, got {internal_dt!r}")
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        self.public = public
        self.obs_layout = public.obs_layout
        self.num_envs = num_envs
        self.r, self.v0, self.k_v = p.radius, p.v0, p.k_v
        self.k_omega = p.k_omega if k_omega is None else float(k_omega)
        self.K = p.K[ids] if observer_gain is None else np.broadcast_to(
            observer_gain * np.eye(2), (len(ids), 2, 2))
        self.S = p.S[ids]
        self.S_T = np.ascontiguousarray(np.swapaxes(self.S, 1, 2))  # v @ S^T = (S v)^T
        self.K_T = np.ascontiguousarray(np.swapaxes(self.K, 1, 2))
        self.b, self.c = p.b, p.c
        p_inv = np.linalg.inv(p.P[ids])
        self.Pinv_b = p_inv @ self.b  # (n, m)
        # eq. 20: -P^-1 [ (b - r c)(2 e_x - e_hat_x) + c (e_hat - e)^T A e ]
        self.Pinv_brc = p_inv @ (self.b - self.r * self.c)
        self.Pinv_c = p_inv @ self.c
        self.sign20 = 1.0 if eq20_sign == "reconstructed" else -1.0
        self.compensate = compensate
        self.n_sub = max(1, math.ceil(public.step_dt / internal_dt - 1e-9))
        self.h = public.step_dt / self.n_sub  # the Euler step: a share of the step between observations
        self.scale = public.act_high
        n, m = len(ids), self.S.shape[-1]
        self.e_hat = np.zeros((num_envs, n, 2))
        self.z_hat = np.zeros((num_envs, n, m))
        self.u_hat = np.zeros((num_envs, n, m))
        self._pending: np.ndarray | None = None

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Zero the internal states (all envs, or the rows ``env_ids``), as in the paper."""
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        for arr in (self.e_hat, self.z_hat, self.u_hat):
            arr[rows] = 0.0
        if env_ids is None:
            self._pending = None
        elif self._pending is not None:
            self._pending[rows] = np.nan  # no update carried over a reset

    # ---- the law -----------------------------------------------------------
    def _command(self, obs: np.ndarray) -> np.ndarray:
        field = self.obs_layout.get
        e_hat_x = self.e_hat[..., 0]
        delta = field(obs, "phi_p") - field(obs, "phi_m")                    # Delta_i
        # eq. 49 and the project's omega (docs/tasks/target_enclosing.md, "The paper's controller")
        if not self.compensate:
            e_x = field(obs, "e")[..., 0]
            v = self.v0 + self.k_v * np.tanh(delta)
            w = v / self.r - self.k_omega * e_x / (self.r * np.sqrt(1 + e_x**2))
            return np.stack([v, w], axis=-1)
        rho_hat = self.z_hat @ self.b
        varrho_hat = self.z_hat @ self.c
        sigma_hat = self.u_hat @ self.b
        v_bar = self.v0 - sigma_hat + self.k_v * np.tanh(delta)             # eq. 16
        s = np.sqrt(1.0 + e_hat_x**2)
        v = v_bar - rho_hat                                                   # eq. 17
        w = v_bar / self.r - varrho_hat - self.k_omega * e_hat_x / (self.r * s)  # eq. 18
        return np.stack([v, w], axis=-1)

    def _advance(self, obs: np.ndarray, applied: np.ndarray) -> None:
        """Integrate eqs. 19-21 over one step with frozen measurements ``obs``."""
        field = self.obs_layout.get
        e = field(obs, "e")
        phi_pp, phi_p = field(obs, "phi_pp"), field(obs, "phi_p")
        phi_m, phi_mm = field(obs, "phi_m"), field(obs, "phi_mm")
        delta = phi_p - phi_m
        spacing = 2 * np.tanh(delta) - np.tanh(phi_pp - 2 * phi_p) - np.tanh(2 * phi_m - phi_mm)
        du = -(self.Pinv_b / self.r) * spacing[..., None]                    # eq. 21 input
        omega = applied[..., 1]
        e_x, e_y = e[..., 0], e[..., 1]
        keep = np.isfinite(obs).all(axis=-1)  # rows reset since the last call carry NaN
        every_row = bool(keep.all())
        for _ in range(self.n_sub):
            eh, zh, uh = self.e_hat, self.z_hat, self.u_hat
            varrho_hat = zh @ self.c
            s = np.sqrt(1.0 + eh[..., 0] ** 2)
            rot = (omega + varrho_hat)[..., None] * np.stack([eh[..., 1], -eh[..., 0]], -1)
            innov = small_matvec(e - eh, self.K_T)
            de = rot + innov
            de[..., 0] += self.k_omega * (e_x - eh[..., 0]) / s                # eq. 19
            cross = (eh[..., 0] - e_x) * e_y - (eh[..., 1] - e_y) * e_x      # (e_hat - e)^T A e
            dz = (small_matvec(zh, self.S_T)
                  - self.Pinv_brc * (self.sign20 * (2 * e_x - eh[..., 0]))[..., None]
                  - self.Pinv_c * cross[..., None])                           # eq. 20
            dz_u = small_matvec(uh, self.S_T) + du                            # eq. 21
            if every_row:  # the usual step: no row reset since the last call
                self.e_hat, self.z_hat, self.u_hat = eh + self.h * de, zh + self.h * dz, uh + self.h * dz_u
                continue
            self.e_hat = np.where(keep[..., None], eh + self.h * de, eh)
            self.z_hat = np.where(keep[..., None], zh + self.h * dz, zh)
            self.u_hat = np.where(keep[..., None], uh + self.h * dz_u, uh)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions for observations ``(E, n, 8)``."""
        obs = np.asarray(obs, dtype=np.float64)
        if self._pending is not None and self.compensate:
            # advance over the step just elapsed, driven by the command actually applied
            self._advance(self._pending, self.obs_layout.get(obs, "u_applied"))
        self._pending = obs.copy()
        return self._command(obs) / self.scale
