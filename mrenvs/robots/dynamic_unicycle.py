"""Torque-driven differential-drive wheeled robot (reduced dynamics of the dislodging paper).

State ``(x, y, phi, v, omega)``, inputs the wheel torques ``(u1, u2)`` (N·m). Reduced model (eq. 3, with
``m_w`` and ``beta_w`` reconstructed: docs/tasks/dislodging.md, "Departures from the paper")::

    x' = v cos(phi),  y' = v sin(phi),  phi' = omega
    v' = m_v (beta_v + u_v),   omega' = m_w (beta_w + u_w),   u_v = u1 + u2,  u_w = u1 - u2
    m_v = r / (2 (m1 + m2)),   m_w = r / (2 b (m1 - m2))                   (reconstructed)
    beta_v = (2 b c omega^2 - (d1 + d2) v - b (d1 - d2) omega) / r
    beta_w = (-2 c v omega - (d1 - d2) v - b (d1 + d2) omega) / r          (reconstructed)

with the lumped coefficients of eqs. 88-89::

    m_e = m_b + 2 m_w,   I = m_b a^2 + 2 m_w b^2 + I_b + 2 I_m
    m1 = r^2 (m_e b^2 + I) / (4 b^2) [+ I_w],   m2 = r^2 (m_e b^2 - I) / (4 b^2),   c = r^2 m_b a / (2 b)

Table 1 defaults give ``m_v = 1/4.8``, ``m_w = 1/3.891`` (docs/tasks/dislodging.md, "The paper's cases").
``m1, m2, c`` scale with ``r^2``, so the wheel-radius disturbance (docs/tasks/dislodging.md, "The paper's
cases") is handled by passing a per-row radius to :meth:`DynamicUnicycle.derivative`.
:class:`WheelRadiusDisturbance` is the piecewise-constant random radius of docs/tasks/dislodging.md, "The
paper's cases" (redrawn every ``r_hold`` seconds, seeded, pre-drawn at reset so that the step path has no
Python loop over envs). """

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.trig import cos_sin
from .base import RobotModel


@dataclasses.dataclass(frozen=True)
class WheeledRobotParams:
    """Table 1 of the paper (SI units)."""

    b: float = 0.75        # half track width (m)
    a: float = 0.30        # centre of mass to wheel-axis centre (m)
    r: float = 0.15        # wheel radius (m)
    m_b: float = 30.0      # body mass (kg)
    m_w: float = 1.0       # mass of one wheel with motor (kg)
    I_b: float = 15.625    # body yaw inertia (kg m^2)
    I_w: float = 0.0050    # wheel inertia about its axis (kg m^2)
    I_m: float = 0.0025    # wheel inertia about a diameter (kg m^2)
    d1: float = 5.0        # wheel damping (kg m^2 / s)
    d2: float = 5.0


class DynamicUnicycle(RobotModel):
    """Reduced wheel-torque dynamics of a nonholonomic mobile robot (eq. 3, docs/tasks/dislodging.md, "State
    and dynamics").

    ``torque_limit`` (N·m, default 1000, ``None`` = unlimited) is the per-wheel actuator limit
    applied by :meth:`saturate` (docs/tasks/dislodging.md, "Departures from the paper": without it the paper's
    gains diverge in the first
    sample). ``include_Iw`` adds ``I_w`` to ``m1`` (a choice; default: eq. 88 as printed).
    """

    state_dim = 5
    input_dim = 2
    state_names = ("x", "y", "phi", "v", "omega")
    input_names = ("u1", "u2")

    def __init__(self, params: WheeledRobotParams | None = None, torque_limit: float | None = 1000.0,
                 include_Iw: bool = False) -> None:
        self.params = params or WheeledRobotParams()
        if torque_limit is not None and not (math.isfinite(torque_limit) and torque_limit > 0):
            raise ValueError(f"torque_limit must be a finite number > 0 or None, got {torque_limit!r}")
        self.torque_limit = torque_limit
        self.include_Iw = bool(include_Iw)
        p = self.params
        self.m_e = p.m_b + 2 * p.m_w
        self.inertia = p.m_b * p.a**2 + 2 * p.m_w * p.b**2 + p.I_b + 2 * p.I_m
        c = self.coefficients(p.r)
        self.m1, self.m2, self.c = c["m1"], c["m2"], c["c"]
        self.m_v, self.m_omega = c["m_v"], c["m_omega"]
        self._gains = tuple(float(g) for g in self._velocity_gains(p.r))
        self._pair_cache: dict[int, tuple[np.ndarray, ...]] = {}

    def coefficients(self, r: float | np.ndarray) -> dict[str, np.ndarray]:
        """``m1, m2, c, m_v, m_omega`` (eqs. 3, 88-89) for wheel radius ``r`` (scalar or array)."""
        p = self.params
        r = np.asarray(r, dtype=float)
        k = r**2 / (4 * p.b**2)
        m1 = k * (self.m_e * p.b**2 + self.inertia) + (p.I_w if self.include_Iw else 0.0)
        m2 = k * (self.m_e * p.b**2 - self.inertia)
        c = r**2 * p.m_b * p.a / (2 * p.b)
        return {"m1": m1, "m2": m2, "c": c, "m_v": r / (2 * (m1 + m2)),
                "m_omega": r / (2 * p.b * (m1 - m2))}

    def true_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """``Phi_v, Phi_omega`` of eqs. 40-41 at the nominal radius (diagnostics only)."""
        p = self.params
        r = p.r
        phi_v = np.array([2 * p.b * self.c / r, (p.d1 + p.d2) / r, p.b * (p.d1 - p.d2) / r,
                          2 * (self.m1 + self.m2) / r])
        phi_w = np.array([2 * self.c / r, (p.d1 - p.d2) / r, p.b * (p.d1 + p.d2) / r,
                          2 * p.b * (self.m1 - self.m2) / r])
        return phi_v, phi_w

    def saturate(self, inputs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Clip each wheel torque to ``[-torque_limit, torque_limit]`` (no-op when unlimited)."""
        if self.torque_limit is not None:  # maximum/minimum: np.clip's wrapper costs more
            out = np.maximum(inputs, -self.torque_limit, out=out)
            return np.minimum(out, self.torque_limit, out=out)
        if out is not None and out is not inputs:
            out[...] = inputs
            return out
        return inputs

    @staticmethod
    def wheels_from_channels(u_v: np.ndarray, u_omega: np.ndarray,
                             out: np.ndarray | None = None) -> np.ndarray:
        """``u1 = (u_v + u_w) / 2``, ``u2 = (u_v - u_w) / 2`` (eq. 61, reconstructed), ``(..., 2)``
        (written into ``out`` when given)."""
        if out is None:
            out = np.empty(np.broadcast(u_v, u_omega).shape + (2,))
        np.multiply(u_v + u_omega, 0.5, out=out[..., 0])
        np.multiply(u_v - u_omega, 0.5, out=out[..., 1])
        return out

    def drive(self, inputs: np.ndarray, radius: np.ndarray | None = None) -> np.ndarray:
        """The input terms ``(m_v u_v, m_w u_w)`` of eq. 3 for wheel torques ``inputs``, stacked
        ``(2, ...)``: held over a control period, so an integrator can form them once
        (``derivative(drive=)``)."""
        u1, u2 = inputs[..., 0], inputs[..., 1]
        g = self._gains if radius is None else self._velocity_gains(radius)
        out = np.empty((2,) + np.broadcast(u1, g[3]).shape)
        np.multiply(g[3], u1 + u2, out=out[0, ...])
        np.multiply(g[7], u1 - u2, out=out[1, ...])
        return out

    def derivative(self, state: np.ndarray, inputs: np.ndarray | None,
                   radius: np.ndarray | None = None, drive: np.ndarray | None = None) -> np.ndarray:
        """``X'`` of eq. 3 under wheel torques ``inputs`` (used as given, not saturated).

        ``radius`` (broadcastable to ``state[..., 0]``) overrides the nominal wheel radius
        (the disturbance of docs/tasks/dislodging.md, "The paper's cases"); ``None`` uses the nominal
        coefficients. ``drive``
        (from :meth:`drive`, same ``radius``) replaces ``inputs``. The plain form of eq. 3 is
        :meth:`reference_derivative`; this one evaluates ``v'`` and ``omega'`` as one pair of rows
        (half the ufunc calls) with the coefficients folded into gains once per radius.
        """
        phi, v, w = state[..., 2], state[..., 3], state[..., 4]
        out = np.empty_like(state)
        cos, sin = cos_sin(phi)
        np.multiply(v, cos, out=out[..., 0])
        np.multiply(v, sin, out=out[..., 1])
        out[..., 2] = w
        # v' and omega' (eq. 3, beta expanded into gains) as one pair of rows:
        # ((a w + b) m - c n) + drive with (m, n) = (w, v) for v' and (v, w) for omega'
        lead = (state.ndim - 1,) + tuple(range(state.ndim - 1))
        vw = state[..., 3:5].transpose(lead)                       # rows v, omega
        a, b, c = self._pair_gains(radius, state.ndim)
        rates = a * w
        rates += b
        rates *= vw[::-1]
        rates -= c * vw
        np.add(rates, self.drive(inputs, radius) if drive is None else drive,
               out=out[..., 3:5].transpose(lead))
        return out

    def reference_derivative(self, state: np.ndarray, inputs: np.ndarray,
                             radius: np.ndarray | None = None) -> np.ndarray:
        """The plain form of :meth:`derivative`, eq. 3 with the reconstructed ``m_w``, ``beta_w`` as
        printed in the module docs: ``beta_v``, ``beta_w`` and ``m_v``, ``m_w`` from :meth:`coefficients`, the
        kinematics from ``np.cos``/``np.sin``. Equal to :meth:`derivative` to rounding (that
        one folds ``m / r`` into per-term gains and evaluates the rate pair as one array)."""
        p = self.params
        r = p.r if radius is None else np.asarray(radius, dtype=float)
        co = self.coefficients(r)
        c, m_v, m_w = co["c"], co["m_v"], co["m_omega"]
        phi, v, w = state[..., 2], state[..., 3], state[..., 4]
        u_v, u_w = inputs[..., 0] + inputs[..., 1], inputs[..., 0] - inputs[..., 1]
        beta_v = (2 * p.b * c * w**2 - (p.d1 + p.d2) * v - p.b * (p.d1 - p.d2) * w) / r   # reconstructed
        beta_w = (-2 * c * v * w - (p.d1 - p.d2) * v - p.b * (p.d1 + p.d2) * w) / r
        return np.stack([v * np.cos(phi), v * np.sin(phi), w,
                         m_v * (beta_v + u_v), m_w * (beta_w + u_w)], axis=-1)             # eq. 3

    def _pair_gains(self, radius: np.ndarray | None, ndim: int) -> tuple[np.ndarray, ...]:
        """``(a, b, c)`` of the rate pair in :meth:`derivative`, rows ``(v', omega')``:
        ``v' = (g0 w - g1) w - g2 v``; ``omega' = -(g4 w + g5) v - g6 w``, the same floats as
        ``((-g4) w + (-g5)) v - g6 w`` (negation is exact)."""
        if radius is None:
            key = ndim
            if key not in self._pair_cache:
                g, shape = self._gains, (2,) + (1,) * (ndim - 1)
                self._pair_cache[key] = tuple(np.reshape(x, shape) for x in (
                    [g[0], -g[4]], [-g[1], -g[5]], [g[2], g[6]]))
            return self._pair_cache[key]
        g = self._velocity_gains(radius)
        return (np.array([g[0], -g[4]]), np.array([-g[1], -g[5]]), np.array([g[2], g[6]]))

    def _velocity_gains(self, r: float | np.ndarray) -> tuple:
        """The coefficients of ``v'``, ``omega'`` in eq. 3 for wheel radius ``r``:
        ``v' = m_v [(2 b c w^2 - (d1 + d2) v - b (d1 - d2) w) / r + u_v]``,
        ``w' = m_w [(-2 c v w - (d1 - d2) v - b (d1 + d2) w) / r + u_w]``."""
        p = self.params
        co = self.coefficients(r)
        c, kv, kw = co["c"], co["m_v"] / r, co["m_omega"] / r
        return (kv * 2 * p.b * c, kv * p.b * (p.d1 - p.d2), kv * (p.d1 + p.d2), co["m_v"],
                kw * 2 * c, kw * (p.d1 - p.d2), kw * p.b * (p.d1 + p.d2), co["m_omega"])

    def wheel_speeds(self, state: np.ndarray) -> np.ndarray:
        """``omega_{1,2} = (v +- b omega) / r`` (eq. 2)."""
        p = self.params
        v, w = state[..., 3], state[..., 4]
        return np.stack([(v + p.b * w) / p.r, (v - p.b * w) / p.r], axis=-1)


class WheelRadiusDisturbance:
    """Piecewise-constant random wheel radius ``r(t) ~ U[low, high]`` (docs/tasks/dislodging.md, "The paper's
    cases").

    Redrawn every ``r_hold`` seconds from a per-env generator; the sequence of an env is drawn
    at its reset (``horizon`` seconds long; beyond it the last value is held), so :meth:`value`
    is a pure array lookup.
    """

    def __init__(self, num_envs: int, horizon: float, r_hold: float = 0.01,
                 low: float = 0.12, high: float = 0.18) -> None:
        if not (r_hold > 0 and math.isfinite(r_hold)):
            raise ValueError(f"r_hold must be a finite number > 0, got {r_hold!r}")
        if not 0 < low <= high:
            raise ValueError(f"need 0 < low <= high, got {low!r}, {high!r}")
        self.r_hold, self.low, self.high = float(r_hold), float(low), float(high)
        self.n = int(math.ceil(horizon / r_hold)) + 2
        self.table = np.full((num_envs, self.n), 0.5 * (low + high))

    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        for k, i in enumerate(np.asarray(env_ids)):
            self.table[i] = rngs[k].uniform(self.low, self.high, size=self.n)

    def value(self, t: np.ndarray) -> np.ndarray:
        """The radius in force at times ``t`` (per env), shape ``(E,)``."""
        idx = np.minimum(np.floor(np.asarray(t) / self.r_hold + 1e-9).astype(np.int64), self.n - 1)
        return self.table[np.arange(self.table.shape[0]), idx]
