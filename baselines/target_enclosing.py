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
from dataclasses import dataclass

import numpy as np

from mrenvs.core.linalg import small_matvec
from mrenvs.faces.parallel import PublicInfo


@dataclass(frozen=True)
class _GainPlanes:
    """The expert's gains entry by entry (see :meth:`TargetEnclosingExpert._gain_planes`)."""

    u_power: list
    u_input: list
    c: list
    K: list
    S: list
    Pinv_brc: list
    Pinv_c: list


def _scaled(coefficient, plane: np.ndarray):
    """``coefficient * plane``; None (a zero term) for a zero coefficient."""
    return None if coefficient is None else coefficient * plane


def _add(a, b):
    """``a + b`` where None is an exact zero term."""
    return b if a is None else a if b is None else a + b


def _dot(planes: list, coefficients: list) -> np.ndarray:
    """``sum_j planes[j] * coefficients[j]`` in index order, without the zero terms (an
    all-zero sum is a zero plane)."""
    acc = None
    for p, k in zip(planes, coefficients):
        if k is not None:
            acc = p * k if acc is None else acc + p * k
    return np.zeros_like(planes[0]) if acc is None else acc  # a fresh array: callers update it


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
        """Integrate eqs. 19-21 over one step with frozen measurements ``obs``.

        On scalar planes ``(E, n)`` of the batch: each component of ``e_hat``, ``z_hat``,
        ``u_hat`` and each entry of the gains is a whole plane (or one float where every
        robot has the same), so every operation runs over the batch at once, and a product
        with a gain that is zero for every robot is left out (exact for finite values).
        ``u_hat`` (eq. 21), linear and driven by the held spacing term alone, takes its
        ``n_sub`` Euler steps in one product with the step matrix's power. The same
        equations and sub-steps as :meth:`reference_advance`, equal to it to rounding."""
        field = self.obs_layout.get
        e = field(obs, "e")
        phi_pp, phi_p = field(obs, "phi_pp"), field(obs, "phi_p")
        phi_m, phi_mm = field(obs, "phi_m"), field(obs, "phi_mm")
        delta = phi_p - phi_m
        spacing = 2 * np.tanh(delta) - np.tanh(phi_pp - 2 * phi_p) - np.tanh(2 * phi_m - phi_mm)
        g = self._gain_planes(obs.shape[:-1])
        m = self.S.shape[-1]
        omega = np.ascontiguousarray(applied[..., 1])
        e_x, e_y = np.ascontiguousarray(e[..., 0]), np.ascontiguousarray(e[..., 1])
        keep = np.isfinite(obs).all(axis=-1)  # rows reset since the last call carry NaN
        eh = [np.ascontiguousarray(self.e_hat[..., i]) for i in range(2)]
        zh = [np.ascontiguousarray(self.z_hat[..., j]) for j in range(m)]
        h, k_omega, sign = self.h, self.k_omega, self.sign20
        for _ in range(self.n_sub):
            varrho_hat = _dot(zh, g.c)
            s = np.sqrt(1.0 + eh[0] ** 2)
            turn = omega + varrho_hat
            err = (e_x - eh[0], e_y - eh[1])
            innov = [_dot(err, g.K[i]) for i in range(2)]
            de0 = turn * eh[1] + innov[0]
            de0 += k_omega * err[0] / s                                       # eq. 19
            de1 = turn * -eh[0] + innov[1]
            cross = (eh[0] - e_x) * e_y - (eh[1] - e_y) * e_x                 # (e_hat - e)^T A e
            drive = sign * (2 * e_x - eh[0])
            dz = [_dot(zh, g.S[i]) for i in range(m)]
            for i in range(m):
                if g.Pinv_brc[i] is not None:
                    dz[i] -= g.Pinv_brc[i] * drive                            # eq. 20
                if g.Pinv_c[i] is not None:
                    dz[i] -= g.Pinv_c[i] * cross
                dz[i] *= h
                dz[i] += zh[i]
            de0 *= h
            de0 += eh[0]
            de1 *= h
            de1 += eh[1]
            eh, zh = [de0, de1], dz
        # eq. 21 does not see e_hat or z_hat and its input is held: its n_sub Euler steps
        # u <- (I + h S) u + h du in closed form, u_N = Phi^N u_0 + h sum_k Phi^k du
        uh_0 = [self.u_hat[..., j] for j in range(m)]
        uh = [_add(_dot(uh_0, g.u_power[i]), _scaled(g.u_input[i], spacing)) for i in range(m)]
        every_row = bool(keep.all())
        for target, planes in ((self.e_hat, eh), (self.z_hat, zh), (self.u_hat, uh)):
            new = np.stack(planes, axis=-1)
            if every_row:
                target[...] = new
            else:
                target[...] = np.where(keep[..., None], new, target)

    def _gain_planes(self, shape: tuple[int, ...]) -> _GainPlanes:
        """The gains as planes of the batch ``shape`` ``(E, n)``: per entry a float where every
        robot has the same, None where that is zero, else an ``(E, n)`` array; kept per shape."""
        cached = self.__dict__.get("_planes")
        if cached is not None and cached[0] == shape:
            return cached[1]

        def plane(values: np.ndarray) -> float | np.ndarray | None:
            values = np.asarray(values, dtype=float)
            if np.all(values == values.flat[0]):
                return None if values.flat[0] == 0.0 else float(values.flat[0])
            return np.ascontiguousarray(np.broadcast_to(values, shape))

        m = self.S.shape[-1]
        c = np.broadcast_to(self.c, (self.S.shape[0], m))
        # the held-input Euler steps of eq. 21 (see _advance): Phi = I + h S per robot
        step = np.eye(m) + self.h * self.S
        power, total = np.broadcast_to(np.eye(m), step.shape).copy(), np.zeros_like(step)
        for _ in range(self.n_sub):
            total += power
            power = step @ power
        u_input = -(self.h * total @ self.Pinv_b[..., None])[..., 0] / self.r  # du = -(P^-1 b / r) spacing
        planes = _GainPlanes(
            u_power=[[plane(power[:, i, j]) for j in range(m)] for i in range(m)],
            u_input=[plane(u_input[:, i]) for i in range(m)],
            c=[plane(c[:, j]) for j in range(m)],
            K=[[plane(self.K[:, i, j]) for j in range(2)] for i in range(2)],
            S=[[plane(self.S[:, i, j]) for j in range(m)] for i in range(m)],
            Pinv_brc=[plane(self.Pinv_brc[:, i]) for i in range(m)],
            Pinv_c=[plane(self.Pinv_c[:, i]) for i in range(m)])
        self.__dict__["_planes"] = (shape, planes)
        return planes

    def reference_advance(self, obs: np.ndarray, applied: np.ndarray) -> None:
        """Integrate eqs. 19-21 over one step with frozen measurements ``obs``: the plain form
        of :meth:`_advance` (batched matrix products; tests/test_fast_paths.py checks that
        they agree to rounding)."""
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
