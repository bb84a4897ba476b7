"""The dislodging expert's law compiled (numba; ``MRENVS_KERNELS=numba``).

:meth:`baselines.dislodging.DislodgingExpert.control` element by element, in four kernels:
the transformation and the barrier (eqs. 16, 25-27); ``Psi``, the virtual controls and the
velocity errors (eqs. 26, 28-33); the intermediate control (eqs. 59-60); the law and the
adaptive laws' Euler sub-steps (eqs. 36, 44-45); with the same operations in the same
order. The transcendental functions (``exp``, ``cos``, ``sin``, the fractional powers,
``tanh``) stay NumPy's, called on whole planes between the kernels, so that no result
depends on the C library and the values are the NumPy form's bits
(tests/test_kernels_dislodging.py). NaN and infinity travel as they do in NumPy: the maxima
keep a NaN, ``nan_to_num`` of the backward difference maps NaN to 0 and infinities to the
largest floats.

Importing this module imports numba.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from mrenvs.core._numba_float import maximum, minimum

#: the observation fields the law reads, in the order of :data:`FIELD_COLUMNS`
FIELDS = ("t", "e_v", "e_omega", "z", "sin_theta", "cos_theta", "v", "omega", "v_d")
BIG = np.finfo(np.float64).max


@numba.njit(cache=True, inline="always", error_model="numpy")
def _sign(s: float) -> float:
    """``np.sign`` of one value (``+0.0`` for either zero, NaN stays NaN)."""
    sign = (1.0 if s > 0.0 else 0.0) - (1.0 if s < 0.0 else 0.0)
    return s if s != s else sign


@numba.njit(cache=True, inline="always", error_model="numpy")
def _nan_to_num(x: float) -> float:
    """``np.nan_to_num(x, nan=0.0)`` of one value."""
    if x != x:
        return 0.0
    if x == np.inf:
        return BIG
    if x == -np.inf:
        return -BIG
    return x


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def barrier_kernel(obs: np.ndarray, cols: np.ndarray, law: np.ndarray, gains: np.ndarray,
                   decay: np.ndarray, l: np.ndarray, rho: np.ndarray, s1: np.ndarray, d: np.ndarray,
                   abs_s1: np.ndarray, clipped: np.ndarray) -> None:
    """The transformation (eq. 16) from ``decay = exp(-chi t)``, ``s_1i`` held inside its
    barrier (eqs. 25, 27), ``D_i`` and ``|s_1i|`` for NumPy's powers."""
    q_level, eps = law[1], law[4]
    c_z = cols[3]
    for r in range(obs.shape[0]):
        lr = 1.0 / ((1 - 1 / q_level) * decay[r] + 1 / q_level)
        l[r] = lr
        rho[r] = law[0] * (1 - lr / q_level)
        for i in range(2):
            s = lr * obs[r, c_z + i]                                        # eq. 25
            lam = gains[4, i] if s >= 0 else gains[5, i]                    # eq. 27
            bound = (1 - eps) * lam
            clipped[i, r] = abs(s) > bound
            s = minimum(maximum(s, -bound), bound)
            s1[i, r] = s
            d[i, r] = lam * lam - s * s
            abs_s1[i, r] = abs(s)


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def velocity_kernel(obs: np.ndarray, cols: np.ndarray, law: np.ndarray, gains: np.ndarray,
                    zero_alpha_dot: bool, l: np.ndarray, rho: np.ndarray, s1: np.ndarray,
                    d: np.ndarray, pow_s1: np.ndarray, pow_d: np.ndarray, cos_ew: np.ndarray,
                    sin_ew: np.ndarray, alpha_prev: np.ndarray, s2: np.ndarray, abs_s2: np.ndarray,
                    gamma: np.ndarray, lc: np.ndarray) -> None:
    """``Psi`` (eq. 28) from NumPy's powers ``pow_s1 = |s_1|^p``, ``pow_d = D^(1 - xi)``, the
    virtual controls (eqs. 32-33), their backward difference, the velocity errors (eq. 26),
    ``Gamma`` ``(2, 4, E)`` and ``sbar l c``; ``alpha_prev`` becomes this sample's ``alpha``."""
    eps, dt = law[4], law[5]
    c_ev, c_z, c_sth, c_cth, c_v, c_w, c_vd = cols[1], cols[3], cols[4], cols[5], cols[6], cols[7], cols[8]
    for r in range(obs.shape[0]):
        e_v, sth, cth = obs[r, c_ev], obs[r, c_sth], obs[r, c_cth]
        v, w, v_d = obs[r, c_v], obs[r, c_w], obs[r, c_vd]
        psi0 = gains[0, 0] * (s1[0, r] * s1[0, r] * s1[0, r]) / d[0, r] \
            + gains[1, 0] * (_sign(s1[0, r]) * pow_s1[0, r]) * pow_d[0, r]
        psi1 = gains[0, 1] * (s1[1, r] * s1[1, r] * s1[1, r]) / d[1, r] \
            + gains[1, 1] * (_sign(s1[1, r]) * pow_s1[1, r]) * pow_d[1, r]
        ce = maximum(cos_ew[r], eps)
        ev = maximum(e_v, eps)
        lr, rr = l[r], rho[r]
        alpha0 = (gains[2, 0] / lr * psi0 + rr * obs[r, c_z] + v_d * cth) / ce            # eq. 32
        alpha1 = (gains[2, 1] / lr * psi1 + rr * obs[r, c_z + 1]
                  + v / ev * sin_ew[r] - v_d / ev * sth)                    # eq. 33
        for i in range(2):
            alpha = alpha0 if i == 0 else alpha1
            ad = 0.0 if zero_alpha_dot else _nan_to_num((alpha - alpha_prev[i, r]) / dt)
            alpha_prev[i, r] = alpha
            z2 = (v if i == 0 else w) - alpha                               # eq. 26
            s2[i, r] = z2
            abs_s2[i, r] = abs(z2)
            gamma[i, 0, r] = w * w if i == 0 else -w * v
            gamma[i, 1, r], gamma[i, 2, r], gamma[i, 3, r] = -v, -w, -ad
            c = (s1[i, r] / d[i, r]) * lr                                   # eq. 29: sbar l
            lc[i, r] = c * cos_ew[r] if i == 0 else c


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def ubar_kernel(gains: np.ndarray, s2: np.ndarray, pow_s2: np.ndarray, gamma: np.ndarray,
                phi: np.ndarray, lc: np.ndarray, ubar: np.ndarray, tanh_args: np.ndarray) -> None:
    """``ubar`` (eqs. 59-60) from NumPy's ``pow_s2 = |s_2|^p``, and the arguments of eq. 36's
    two ``tanh`` into ``tanh_args (2, 2, E)``."""
    for i in range(2):
        eta, vt, gbar = gains[3, i], gains[6, i], gains[7, i]
        for r in range(s2.shape[1]):
            z2 = s2[i, r]
            gamma_phi = ((gamma[i, 0, r] * phi[i, 0, r] + gamma[i, 1, r] * phi[i, 1, r])
                         + gamma[i, 2, r] * phi[i, 2, r]) + gamma[i, 3, r] * phi[i, 3, r]
            u = -eta * (z2 * z2 * z2) - eta * (_sign(z2) * pow_s2[i, r]) - gamma_phi + lc[i, r]
            ubar[i, r] = u
            tanh_args[0, i, r] = z2 * u / vt
            tanh_args[1, i, r] = z2 * gbar / vt


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def law_kernel(gains: np.ndarray, hK: np.ndarray, n_sub: int, project_phi4: bool, s2: np.ndarray,
               gamma: np.ndarray, ubar: np.ndarray, tanh: np.ndarray, phi: np.ndarray,
               omega: np.ndarray) -> None:
    """``Omega (E, 2)`` (eq. 36) from NumPy's ``tanh``, then the adaptive laws' Euler
    sub-steps (eqs. 44-45) with ``Gamma`` and ``s_2`` frozen, ``phi (2, 4, E)`` in place."""
    e = s2.shape[1]
    for i in range(2):
        gbar, kap = gains[7, i], gains[9, i]
        for r in range(e):
            omega[r, i] = gains[8, i] * (ubar[i, r] * tanh[0, i, r] + gbar * tanh[1, i, r])  # eq. 36
        # each entry of Phi follows its own law: sub-step by sub-step over the whole row
        for j in range(4):
            step, row, g = hK[i, j], phi[i, j], gamma[i, j]
            for _ in range(n_sub):
                for r in range(e):
                    p = row[r]
                    a = g[r] * s2[i, r] - kap * p
                    b = p * p
                    b *= p
                    b *= kap
                    a -= b
                    a *= step
                    p += a
                    row[r] = maximum(p, 0.0) if project_phi4 and j == 3 else p


def control(expert: Any, obs: np.ndarray) -> np.ndarray:
    """``expert.control(obs)`` (``(E, 2)``, its state advanced): the four kernels, with
    NumPy's ``exp``, ``cos``, ``sin``, ``power`` and ``tanh`` between them on whole planes,
    as :meth:`~baselines.dislodging.DislodgingExpert.control` calls them."""
    constants = expert.__dict__.get("_kernel_constants")
    if constants is None:
        layout, c, G = expert.obs_layout, expert._columns, expert.G
        cols = np.array([layout.slice(name).start for name in FIELDS], dtype=np.int64)
        law = np.array([G.chi, G.Q, G.xi, expert.p_exp, expert.eps, expert.dt], dtype=float)
        gains = np.array([c[k][:, 0] for k in ("k1", "k2", "f", "eta", "lam_up", "lam_lo", "vartheta",
                                                "gbar", "neg_sigma1")] + [expert.kappa], dtype=float)
        hK = np.ascontiguousarray(c["hK"][:, :, 0], dtype=float)
        constants = expert.__dict__["_kernel_constants"] = (cols, law, gains, hK)
    cols, law, gains, hK = constants
    G = expert.G
    obs = np.ascontiguousarray(obs, dtype=np.float64)
    e = obs.shape[0]
    planes = np.empty((14, 2, e))  # s1, d, |s1|, |s1|^p, D^(1-xi), s2, |s2|, |s2|^p, lc, ubar, tanh (2)
    s1, d, abs_s1, pow_s1, pow_d, s2, abs_s2, pow_s2, lc, ubar = planes[:10]
    tanh = planes[10:12]
    rows = planes[12:14].reshape(4, e)  # l, rho, cos e_w, sin e_w
    l, rho, cos_ew, sin_ew = rows
    gamma = np.empty((2, 4, e))
    clipped = np.empty((2, e), dtype=np.bool_)
    omega = np.empty((e, 2))
    t, e_w = obs[:, cols[0]], obs[:, cols[2]]
    with np.errstate(over="ignore", invalid="ignore"):  # divergence shows up as non-finite
        decay = np.exp(-G.chi * t)                                          # eq. 16
        barrier_kernel(obs, cols, law, gains, decay, l, rho, s1, d, abs_s1, clipped)
        np.power(abs_s1, expert.p_exp, out=pow_s1)
        np.power(d, 1 - G.xi, out=pow_d)
        np.cos(e_w, out=cos_ew)
        np.sin(e_w, out=sin_ew)
        velocity_kernel(obs, cols, law, gains, expert.alpha_dot == "zero", l, rho, s1, d, pow_s1, pow_d,
                        cos_ew, sin_ew, expert._alpha_prev, s2, abs_s2, gamma, lc)
        np.power(abs_s2, expert.p_exp, out=pow_s2)
        ubar_kernel(gains, s2, pow_s2, gamma, expert._Phi, lc, ubar, tanh)
        np.tanh(tanh, out=tanh)
        law_kernel(gains, hK, expert.n_sub, expert.project_phi4, s2, gamma, ubar, tanh, expert._Phi, omega)
    expert._barrier_clipped = clipped
    return omega


__all__ = ["FIELDS", "barrier_kernel", "control", "law_kernel", "ubar_kernel", "velocity_kernel"]
