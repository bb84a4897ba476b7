"""The error signals of delayed_sync (docs/tasks/delayed_sync.md, "The paper's case", "Departures from the
paper" and "Metrics"), hand-tuned, with their plain forms.

Every control period the task evaluates these over the whole batch ``(E, N, ...)``.
NumPy runs a reduction over a short last axis (2 coordinates, 3 joints, N arms) one row
at a time, so the kernels write them as a few elementwise calls over the batch, in a fixed
summation order (each row's result does not depend on the batch size). Beside each
kernel, ``reference_*`` is its textbook form; ``tests/test_delayed_sync.py`` checks that
they agree.
"""

from __future__ import annotations

import numpy as np

from ..core.linalg import reduce_short_axis
from .delayed_sync_model import SUBTASK_S


def columns(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``np.stack([first, second], -1)`` for two arrays of one shape, written into one
    buffer (the same values, fewer calls on a single env)."""
    out = np.empty(first.shape + (2,), dtype=np.result_type(first, second))
    out[..., 0] = first
    out[..., 1] = second
    return out


def planar_norm_sq(v: np.ndarray) -> np.ndarray:
    """``|v|^2`` of planar vectors ``(..., 2)``."""
    return v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1]


def ee_pair_sq(x: np.ndarray) -> np.ndarray:
    """Squared distances between the end-effectors ``(E, N, 2) -> (E, N, N)`` (0 on the
    diagonal), pair by pair on scalar planes (a broadcast over two short axes runs row by
    row); ``(x_j - x_i)^2 = (x_i - x_j)^2`` exactly, so each pair is computed once."""
    e, n = x.shape[:2]
    out = np.zeros((e, n, n))
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[:, i, 0] - x[:, j, 0]
            dy = x[:, i, 1] - x[:, j, 1]
            d2 = dx * dx
            d2 += dy * dy
            out[:, i, j] = d2
            out[:, j, i] = d2
    return out


def subtask_error(q: np.ndarray) -> np.ndarray:
    """``s_i = S^T q_i`` (the sub-task of docs/tasks/delayed_sync.md, "The paper's case", ``S = (0.5, -1,
    1)``), ``(..., 3) -> (...)``."""
    return SUBTASK_S[0] * q[..., 0] + SUBTASK_S[1] * q[..., 1] + SUBTASK_S[2] * q[..., 2]


def joint_speed_sq(dq: np.ndarray) -> np.ndarray:
    """``|q'|^2`` per arm, ``(..., n) -> (...)``, summed joint by joint on scalar planes."""
    out = dq[..., 0] * dq[..., 0]
    for k in range(1, dq.shape[-1]):
        out += dq[..., k] * dq[..., k]
    return out


def sigma_min(jac: np.ndarray) -> np.ndarray:
    """Smallest singular value of ``2 x n`` Jacobians ``(..., 2, n)`` (closed form from the
    eigenvalues of ``J J^T``, its entries summed column by column)."""
    r0, r1 = jac[..., 0, :], jac[..., 1, :]
    a00, a11, a01 = r0[..., 0] * r0[..., 0], r1[..., 0] * r1[..., 0], r0[..., 0] * r1[..., 0]
    for k in range(1, jac.shape[-1]):
        x, y = r0[..., k], r1[..., k]
        a00 += x * x
        a11 += y * y
        a01 += x * y
    tr = a00 + a11
    det = a00 * a11 - a01 * a01
    disc = np.maximum(tr * tr - 4 * det, 0.0)
    lam = np.maximum(0.5 * (tr - np.sqrt(disc)), 0.0)
    return np.sqrt(lam, out=lam)


def instant_signals(e: np.ndarray, nbr_e: np.ndarray, q: np.ndarray, dq: np.ndarray, x_ee: np.ndarray,
                    jac: np.ndarray) -> tuple[np.ndarray, ...]:
    """The error signals of one instant: per arm the squared tracking, sync and sub-task
    errors ``(E, N)``, the squared end-effector distances ``(E, N, N)``, per env the largest
    squared joint speed and the smallest ``sigma_min(J)`` over the arms."""
    sub = subtask_error(q)
    return (planar_norm_sq(e), planar_norm_sq(e - nbr_e), sub * sub, ee_pair_sq(x_ee),
            reduce_short_axis(np.maximum, joint_speed_sq(dq), 1),
            reduce_short_axis(np.minimum, sigma_min(jac), 1))


# ---- the plain forms ---------------------------------------------------------------------
def reference_ee_pair_sq(x: np.ndarray) -> np.ndarray:
    """:func:`ee_pair_sq` as a broadcast, ``|x_i - x_j|^2``."""
    d = x[:, :, None, :] - x[:, None, :, :]
    return (d**2).sum(axis=-1)


def reference_subtask_error(q: np.ndarray) -> np.ndarray:
    """:func:`subtask_error` as the product ``S^T q``."""
    return q @ SUBTASK_S


def reference_joint_speed_sq(dq: np.ndarray) -> np.ndarray:
    """:func:`joint_speed_sq` as ``sum_k q_k'^2``."""
    return (dq**2).sum(axis=-1)


def reference_sigma_min(jac: np.ndarray) -> np.ndarray:
    """:func:`sigma_min` by a singular value decomposition."""
    return np.linalg.svd(jac, compute_uv=False)[..., -1]
