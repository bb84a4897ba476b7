"""The manipulator-consensus PTH expert's law (eqs. 13-14, 20-24, 31, 34, 37) compiled with
numba: one loop over the followers of the batch instead of some seventy NumPy calls.

:func:`torques_kernel` evaluates, follower by follower and joint by joint, the equations of
:meth:`baselines.manipulator_consensus.PrescribedTimeHInfExpert.torque` (which names them):
the errors ``e_x, e_v`` from what the follower received, the barrier ``s`` and ``Lambda``,
``beta``, the command filter ``beta_d, theta_hat`` (reset where an episode starts, advanced
by forward Euler where the observation is finite), ``z`` and the torque ``M(q) [...] /
(d_i + b_i)`` with the two-link mass matrix (eq. 53). The neighbour sums run in index order
like ``np.einsum``'s here, but ``tanh`` and ``cos`` are libm's: the torques equal the NumPy
form to rounding (tests/test_kernels_arm_step.py). Each follower is computed on its own: a
row never depends on the batch.

numba is imported with this module; the expert imports it only under the numba kernel
backend (:mod:`mrenvs.robots.kernels`), for a two-link arm model shared by every follower.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def torques_kernel(obs: np.ndarray, cols: np.ndarray, slot: int, n_total: int, horizon: float, h: np.ndarray,
                   r_max: np.ndarray, hold: np.ndarray, gains: np.ndarray, arm: np.ndarray, scale: np.ndarray,
                   fresh: np.ndarray, beta_d: np.ndarray, theta: np.ndarray, beta_d_out: np.ndarray,
                   theta_out: np.ndarray, out: np.ndarray) -> None:
    """``out (E, n, 2)``: the normalised torques of the observations ``obs (E, n, W)``;
    ``beta_d_out, theta_out``: the filter after the step (from ``beta_d, theta``, restarted
    where ``fresh (E,)``). ``cols``: the first column of ``q, dq, a_row, b, neighbours, x0,
    v0, a_hat, t, eta_l, eta_u, deta_l, deta_u``; ``slot``: a neighbour's width and the
    offset of its ``dq``; ``h, r_max, hold (E,)``: the ratio's settings (eqs. 2-3) per env;
    ``gains = (k1..k4, c1..c4, p0, sigma, floor, hinf, dt)``; ``arm = (a1, a2, b12)``;
    ``scale (2,)``: the torque bound."""
    envs, n, width = obs.shape
    cq, cdq, ca, cb, cn, cx0, cv0 = cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], cols[6]
    cah = cols[7]
    ct, cel, ceu, cdl, cdu = cols[8], cols[9], cols[10], cols[11], cols[12]
    k1, k2, k3, k4, c1, c2, c3, c4 = (gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], gains[6],
                                      gains[7])
    p0, sigma, floor, hinf, dt = gains[8], gains[9], gains[10], gains[11], gains[12]
    bracket = np.empty(2)
    for e in range(envs):
        for i in range(n):
            o = obs[e, i]
            finite = True
            for c in range(width):
                finite = finite & np.isfinite(o[c])
            t = np.float64(o[ct])
            if t < horizon:  # time_scale_ratio: min(h / (T - t), r_max) before T
                r = min(h[e] / (horizon - t), r_max[e])  # T - t > 0, h > 0: never NaN
            else:
                r = r_max[e] if hold[e] else 0.0
            weight = 0.0
            for j in range(n_total):
                weight = o[ca + j] if j == 0 else weight + o[ca + j]
            b = np.float64(o[cb])
            weight = weight + b  # d_i + b_i
            wsafe = max(weight, 1e-12)
            for d in range(2):
                sq, sdq = 0.0, 0.0  # sum_j a_ij q_j (np.einsum, in index order)
                for j in range(n_total):
                    a = np.float64(o[ca + j])
                    nq, ndq = o[cn + slot * j + d], o[cn + slot * j + 2 + d]
                    sq = a * nq if j == 0 else sq + a * nq
                    sdq = a * ndq if j == 0 else sdq + a * ndq
                ex = (weight * o[cq + d] - sq) - b * o[cx0 + d]  # eqs. 13-14
                ev = (weight * o[cdq + d] - sdq) - b * o[cv0 + d]
                pos = ex > 0
                eta = np.float64(o[ceu] if pos else o[cel])
                deta = np.float64(o[cdu] if pos else o[cdl])
                s = eta ** 2 - ex ** 2
                low = floor * eta ** 2
                s = s if (s >= low) | (s != s) else low  # np.maximum (a NaN wins)
                s = low if low != low else s
                lam = 1.0 + 1.0 / s
                beta = -p0 * ex / lam - (k1 + c1 * r) * ex + (deta / eta) * ex / (s + 1.0)  # eq. 34
                bd, th = (beta, 0.0) if fresh[e] else (beta_d[e, i, d], theta[e, i, d])
                beta_e = beta - bd
                dbeta_d = (k2 + c2 * r) * beta_e + th * np.tanh(th * beta_e / sigma)  # eqs. 22-23
                dtheta = -(k3 + c3 * r) * th + np.abs(beta_e)  # eq. 24
                z = ev - bd  # eq. 31
                bracket[d] = ((((weight * o[cah + d] + dbeta_d) - lam * ex) - hinf * z)
                              - (k4 + c4 * r) * z) / wsafe  # eq. 37
                beta_d_out[e, i, d] = bd + dt * dbeta_d if finite else bd
                theta_out[e, i, d] = th + dt * dtheta if finite else th
            bc = arm[2] * np.cos(np.float64(o[cq + 1]))  # M(q) of eq. 53
            m12 = arm[1] + bc
            m11 = arm[0] + m12 + bc
            u0 = m11 * bracket[0] + m12 * bracket[1]
            u1 = m12 * bracket[0] + arm[1] * bracket[1]
            out[e, i, 0] = (u0 if finite else 0.0) / scale[0]
            out[e, i, 1] = (u1 if finite else 0.0) / scale[1]


#: the observation fields :func:`torques_kernel` reads, in the order of its ``cols``
FIELDS = ("q", "dq", "a_row", "b", "neighbours", "x0", "v0", "a_hat", "t", "eta_l", "eta_u", "deta_l",
          "deta_u")


def compiles(expert: Any) -> bool:
    """Whether :func:`actions` applies to ``expert``: a two-link arm model shared by every
    follower."""
    arm = expert.arm
    return arm.n == 2 and np.ndim(arm.a) == 1 and np.ndim(arm.b) == 2


def actions(expert: Any, obs: np.ndarray) -> np.ndarray:
    """``expert.act(obs)`` of a :class:`~baselines.manipulator_consensus.PrescribedTimeHInfExpert`
    (normalised torques ``(E, n, 2)``, its filter advanced) by :func:`torques_kernel`."""
    constants = expert.__dict__.get("_kernel_constants")
    if constants is None:
        from mrenvs.tasks.manipulator_consensus import NEIGHBOUR_SLOT

        layout, arm = expert.layout, expert.arm
        gains = np.array([*expert.kappa, *expert.c, expert.p0, expert.sigma, expert.floor, expert.hinf,
                          expert.dt])
        constants = (np.array([layout.slice(name).start for name in FIELDS], dtype=np.int64),
                     int(NEIGHBOUR_SLOT.width), gains,
                     np.array([arm.a[0], arm.a[1], arm.b[0, 1]], dtype=float),
                     np.ascontiguousarray(np.broadcast_to(expert.scale, (2,)), dtype=float),
                     np.ascontiguousarray(expert.h[:, 0], dtype=float),
                     np.ascontiguousarray(expert.r_max[:, 0], dtype=float),
                     np.ascontiguousarray(expert.hold[:, 0]))
        expert.__dict__["_kernel_constants"] = constants
    cols, slot, gains, arm, scale, h, r_max, hold = constants
    obs = np.asarray(obs)
    if obs.dtype not in (np.float32, np.float64):
        obs = obs.astype(np.float64)
    if obs.shape[0] != expert.num_envs:
        raise ValueError(f"observations of {obs.shape[0]} envs for an expert of {expert.num_envs}")
    out = np.empty(obs.shape[:2] + (2,))
    beta_d, theta = np.empty_like(expert.beta_d), np.empty_like(expert.theta)
    torques_kernel(obs, cols, slot, expert.n_total, expert.T, h, r_max, hold, gains, arm, scale, expert.fresh,
                   expert.beta_d, expert.theta, beta_d, theta, out)
    expert.beta_d, expert.theta = beta_d, theta
    expert.fresh[:] = False
    return out
