"""The delayed-sync expert's torques (eqs. 8, 12-14) compiled with numba: one loop over the
arms of the batch instead of a few hundred NumPy calls over its planes.

:func:`torques` evaluates, arm by arm, the equations of
:meth:`baselines.delayed_sync.DelayedSyncExpert.torques` (which names them): the Jacobian
``J`` and ``A = J J^T`` of the arm's kinematics, ``J+ v = J^T (A^-1 v)``, ``z`` of eq. 8,
``J'(q, z)``, ``zeta`` of eq. 12 as products with vectors, the regressor ``Y(q, z, zeta)``
of eq. M3 (:meth:`mrenvs.robots.PlanarArm.regressor`'s entries, the columns of
:data:`mrenvs.tasks.delayed_sync.REGRESSOR_COLUMNS`), the robust gain and eq. 13. The
products are summed in the same index order as there, but the cosines and sines are libm's,
so the torques equal the NumPy forms to rounding (tests/test_kernels_arm_period.py), not bit
for bit. Every arm is computed on its own: a row never depends on the batch.

numba is imported with this module; :class:`~baselines.delayed_sync.DelayedSyncExpert`
imports it only under the numba kernel backend (:mod:`mrenvs.robots.kernels`).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def torques_kernel(obs: np.ndarray, cols: np.ndarray, lengths: np.ndarray, theta: np.ndarray,
                   subtask: np.ndarray, pairs_k: np.ndarray, pairs_l: np.ndarray, columns: np.ndarray,
                   gravity: float, sync: np.ndarray, sub: np.ndarray, gains: np.ndarray, literal: bool,
                   scale: np.ndarray, out: np.ndarray) -> None:
    """``out (E, N, n)``: the torques of the observations ``obs (E or 1, N, width)`` over
    ``scale (N, n)``. ``cols``: the first column of ``q, e, xd_dot, xd_ddot, r_f, e_f,
    neighbour_e, neighbour_r_f``; ``lengths (N, n)``, ``theta (N, 9)`` (eq. M3's order),
    ``subtask (n,)`` the sub-task vector ``S``; ``pairs_k, pairs_l`` the coupling pairs and
    ``columns`` the regressor's columns of eq. M3; ``sync, sub (E or 1,)`` per env;
    ``gains = (k1, k2, alpha, k4, k5, gamma, Gamma)``."""
    envs, agents, n = out.shape
    k1, k2, alpha, k4, k5, gamma, big_gamma = (gains[0], gains[1], gains[2], gains[3], gains[4],
                                               gains[5], gains[6])
    cq, ce, cxd, cxdd, crf, cef, cenb, crfnb = (cols[0], cols[1], cols[2], cols[3], cols[4], cols[5],
                                                cols[6], cols[7])
    pairs = pairs_k.shape[0]
    width = 2 * n + pairs + n
    phi, cos_phi, sin_phi = np.empty(n), np.empty(n), np.empty(n)
    jac, jd = np.empty((2, n)), np.empty((2, n))
    z, zeta, g, gdot = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    dphi, ddphi, row = np.empty(n), np.empty(n), np.empty(width)
    u, e, rf, w, v2, force = (np.empty(2), np.empty(2), np.empty(2), np.empty(2), np.empty(2),
                              np.empty(2))
    tmp3, jdt_w = np.empty(n), np.empty(n)
    cos_rel, sin_rel = np.empty(pairs), np.empty(pairs)
    for env in range(envs):
        oe = env if obs.shape[0] > 1 else 0
        se = env if sync.shape[0] > 1 else 0
        for i in range(agents):
            o = obs[oe, i]
            acc = 0.0
            for m in range(n):
                acc = o[cq + m] if m == 0 else acc + o[cq + m]
                phi[m] = acc
                cos_phi[m], sin_phi[m] = np.cos(acc), np.sin(acc)
            # J: column j sums links j..n (d x / d q_j = sum_{k >= j} d x / d phi_k)
            for m in range(n - 1, -1, -1):
                jx, jy = -lengths[i, m] * sin_phi[m], lengths[i, m] * cos_phi[m]
                if m < n - 1:
                    jx, jy = jx + jac[0, m + 1], jy + jac[1, m + 1]
                jac[0, m], jac[1, m] = jx, jy
            a00, a01, a10, a11 = 0.0, 0.0, 0.0, 0.0
            for m in range(n):
                a00 = a00 + jac[0, m] * jac[0, m] if m else jac[0, m] * jac[0, m]
                a01 = a01 + jac[0, m] * jac[1, m] if m else jac[0, m] * jac[1, m]
                a10 = a10 + jac[1, m] * jac[0, m] if m else jac[1, m] * jac[0, m]
                a11 = a11 + jac[1, m] * jac[1, m] if m else jac[1, m] * jac[1, m]
            det = a00 * a11 - a01 * a10
            i00, i01, i10, i11 = a11 / det, -a01 / det, -a10 / det, a00 / det
            for d in range(2):
                e[d], rf[d] = o[ce + d], o[crf + d]
                u[d] = rf[d] + e[d] + o[cxd + d]
            s_q = 0.0
            for m in range(n):
                s_q = o[cq + m] * subtask[m] if m == 0 else s_q + o[cq + m] * subtask[m]
            for m in range(n):
                g[m] = (-2.0 * s_q) * 1.0 * sub[se]  # g(q), 0 without the sub-task
            # z = J+ u + g - J+ (J g)   (eq. 8)
            jg0, jg1 = _mv2(jac, g, n)
            w0, w1 = u[0] - jg0, u[1] - jg1
            for m in range(n):  # J+ (u - J g) = J^T A^-1 (u - J g)
                z[m] = (jac[0, m] * (i00 * w0 + i01 * w1) + jac[1, m] * (i10 * w0 + i11 * w1)) + g[m]
            # J'(q, z)
            acc = 0.0
            for m in range(n):
                acc = z[m] if m == 0 else acc + z[m]
                dphi[m] = acc
            for m in range(n - 1, -1, -1):
                jx, jy = -lengths[i, m] * cos_phi[m] * dphi[m], -lengths[i, m] * sin_phi[m] * dphi[m]
                if m < n - 1:
                    jx, jy = jx + jd[0, m + 1], jy + jd[1, m + 1]
                jd[0, m], jd[1, m] = jx, jy
            s_z = 0.0
            for m in range(n):
                s_z = z[m] * subtask[m] if m == 0 else s_z + z[m] * subtask[m]
            for m in range(n):
                gdot[m] = (-2.0 * s_z) * 1.0 * sub[se]
            for d in range(2):
                xdd = o[cxdd + d]
                if literal:  # docs/tasks/delayed_sync.md, "Departures from the paper"
                    v2[d] = xdd - alpha * rf[d] + k2 * e[d]
                else:
                    v2[d] = xdd - (alpha + 1.0) * rf[d] + (k2 - 1.0) * e[d] - o[cef + d]
            # eq. 12: zeta = J+' (u - J g) + J+ (bracket - J' g - J g') + g', with
            # J+' v = J'^T A^-1 v - J+ (J' J^T + J J'^T) A^-1 v
            w[0], w[1] = i00 * w0 + i01 * w1, i10 * w0 + i11 * w1
            for m in range(n):
                jdt_w[m] = jd[0, m] * w[0] + jd[1, m] * w[1]
                tmp3[m] = jac[0, m] * w[0] + jac[1, m] * w[1]
            p0, p1 = _mv2(jd, tmp3, n)
            q0, q1 = _mv2(jac, jdt_w, n)
            p0, p1 = p0 + q0, p1 + q1
            r0, r1 = _mv2(jd, g, n)
            s0, s1 = _mv2(jac, gdot, n)
            r0, r1 = (v2[0] - r0) - s0, (v2[1] - r1) - s1
            for m in range(n):
                jpd = jdt_w[m] - (jac[0, m] * (i00 * p0 + i01 * p1) + jac[1, m] * (i10 * p0 + i11 * p1))
                rest = jac[0, m] * (i00 * r0 + i01 * r1) + jac[1, m] * (i10 * r0 + i11 * r1)
                zeta[m] = (jpd + rest) + gdot[m]
            # Y(q, z, zeta) (PlanarArm.regressor, eq. M3's columns); Y theta_hat and |Y|_F^2
            acc, acc2 = 0.0, 0.0
            for m in range(n):
                acc = z[m] if m == 0 else acc + z[m]
                acc2 = zeta[m] if m == 0 else acc2 + zeta[m]
                dphi[m], ddphi[m] = acc, acc2
            for c in range(pairs):
                rel = phi[pairs_l[c]] - phi[pairs_k[c]]
                cos_rel[c], sin_rel[c] = np.cos(rel), np.sin(rel)
            y_sq = 0.0
            for j in range(n):
                for a in range(n):  # col_a[k, j] = S[k, j] ddphi_k  (S lower triangular ones)
                    row[a] = ddphi[a] if j <= a else 0.0
                for c in range(pairs):
                    kc, lc = pairs_k[c], pairs_l[c]
                    sk, sl = 1.0 if j <= kc else 0.0, 1.0 if j <= lc else 0.0
                    row[n + c] = (cos_rel[c] * (sk * ddphi[lc] + sl * ddphi[kc])
                                  + sin_rel[c] * (sl * dphi[kc] ** 2 - sk * dphi[lc] ** 2))
                for f in range(n):  # col_f[i, j] = dq_i eye[i, j]
                    row[n + pairs + f] = z[f] if f == j else 0.0
                for m in range(n):  # col_c[k, j] = (g cos phi_k) S[k, j]
                    row[2 * n + pairs + m] = gravity * cos_phi[m] if j <= m else 0.0
                ff = 0.0
                for c in range(columns.shape[0]):
                    entry = row[columns[c]]
                    ff = entry * theta[i, c] if c == 0 else ff + entry * theta[i, c]
                    y_sq = y_sq + entry * entry
                tmp3[j] = ff
            nu = gamma + big_gamma * y_sq  # robust gain
            for d in range(2):
                tau_syn = k4 * (e[d] - o[cenb + d]) - (k1 + 1.0) * k5 * (rf[d] - o[crfnb + d])  # eq. 14
                force[d] = nu * (k2 * e[d] - (k1 + 1.0) * rf[d]) + sync[se] * tau_syn
            for m in range(n):  # eq. 13: Y theta_hat + J^T force
                out[env, i, m] = (tmp3[m] + (jac[0, m] * force[0] + jac[1, m] * force[1])) / scale[i, m]


@numba.njit(cache=True, inline="always")
def _mv2(mat: np.ndarray, vec: np.ndarray, n: int) -> tuple[float, float]:
    """``mat (2, n) @ vec (n)``, summed in index order."""
    a, b = mat[0, 0] * vec[0], mat[1, 0] * vec[0]
    for m in range(1, n):
        a, b = a + mat[0, m] * vec[m], b + mat[1, m] * vec[m]
    return a, b


#: the observation fields :func:`torques_kernel` reads, in the order of its ``cols``
FIELDS = ("q", "e", "xd_dot", "xd_ddot", "r_f", "e_f", "neighbour_e", "neighbour_r_f")


def actions(expert: Any, obs: np.ndarray) -> np.ndarray:
    """``expert.act(obs)``, the normalised torques ``(E, N, n)`` of a
    :class:`~baselines.delayed_sync.DelayedSyncExpert`, by :func:`torques_kernel`."""
    constants = expert.__dict__.get("_kernel_constants")
    if constants is None:
        from mrenvs.tasks.delayed_sync import REGRESSOR_COLUMNS

        layout, arm = expert.obs_layout, expert.arm
        pairs_k, pairs_l = arm.parameter_pairs()
        n = arm.n
        agents = expert.theta_hat.shape[0]
        constants = (
            np.array([layout.slice(name).start for name in FIELDS], dtype=np.int64),
            np.ascontiguousarray(np.broadcast_to(arm.lengths, (agents, n)), dtype=float),
            np.ascontiguousarray(expert.theta_hat, dtype=float),
            np.ascontiguousarray(expert.S, dtype=float),
            pairs_k.astype(np.int64), pairs_l.astype(np.int64), REGRESSOR_COLUMNS.astype(np.int64),
            float(arm.g),
            np.ascontiguousarray(expert.sync[:, 0, 0]), np.ascontiguousarray(expert.sub[:, 0, 0]),
            np.array([expert.k1, expert.k2, expert.alpha, expert.k4, expert.k5, expert.gamma, expert.Gamma],
                     dtype=float),
            np.ascontiguousarray(np.broadcast_to(expert.scale, (agents, n)), dtype=float),
        )
        expert.__dict__["_kernel_constants"] = constants
    cols, lengths, theta, subtask, pairs_k, pairs_l, columns, gravity, sync, sub, gains, scale = constants
    obs = np.asarray(obs)
    if obs.dtype not in (np.float32, np.float64):
        obs = obs.astype(np.float64)
    envs = max(obs.shape[0], sync.shape[0])
    out = np.empty((envs, obs.shape[1], lengths.shape[1]))
    torques_kernel(obs, cols, lengths, theta, subtask, pairs_k, pairs_l, columns, gravity, sync, sub, gains,
                   expert.literal, scale, out)
    return out
