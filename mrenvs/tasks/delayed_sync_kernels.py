"""The compiled sample instant of delayed_sync (numba; ``MRENVS_KERNELS=numba``).

At the end of every control period :class:`~mrenvs.tasks.delayed_sync.DelayedSync` measures
the end-effectors (the Jacobian's first column, eq. 3's filter output) and feeds its
statistics and reward with the error signals of :mod:`.delayed_sync_signals`: some forty
NumPy calls over ``(E, N, ...)`` planes. :func:`measure_kernel` and :func:`signals_kernel`
do the same operations in the same order, element by element (the ``cos``/``sin`` of the
absolute link angles from NumPy's ``tan``, :func:`mrenvs.core.trig.cos_sin`'s identities;
sums in index order; maxima and minima that keep a NaN), so the values are the NumPy
form's bits (tests/test_kernels_arm_period.py). The delay buffers and the statistics stay
in NumPy.

Importing this module imports numba.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..robots._numba_arm import _cos_sin


@numba.njit(cache=True, inline="always", error_model="numpy")
def _max(a: float, b: float) -> float:
    """``np.maximum`` of two floats (a NaN wins)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@numba.njit(cache=True, inline="always", error_model="numpy")
def _min(a: float, b: float) -> float:
    """``np.minimum`` of two floats (a NaN wins)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a <= b else b


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def measure_kernel(half_tan: np.ndarray, lengths: np.ndarray, bases: np.ndarray, xd: np.ndarray,
                   p: np.ndarray, c_rf: float, jac: np.ndarray, x_ee: np.ndarray, e: np.ndarray,
                   rf: np.ndarray) -> None:
    """``DelayedSync._measure`` after the reference signal: the Jacobian ``(E, N, 2, n)`` of
    :meth:`~mrenvs.robots.arm.PlanarArm.jacobian` (``half_tan``: ``tan(phi / 2)`` of the
    absolute angles ``(E, N, n)``; ``lengths (N, n)``), the end-effector ``x = b + (J[1, 0],
    -J[0, 0])``, ``e = x_d - x`` and ``r_f = p - c e`` (eq. 3)."""
    envs, agents, n = half_tan.shape
    for env in range(envs):
        for i in range(agents):
            for k in range(n):
                cos, sin = _cos_sin(half_tan[env, i, k])
                jac[env, i, 0, k] = sin * -lengths[i, k]
                jac[env, i, 1, k] = cos * lengths[i, k]
            for k in range(n - 2, -1, -1):  # suffix sums, last link first
                jac[env, i, 0, k] = jac[env, i, 0, k] + jac[env, i, 0, k + 1]
                jac[env, i, 1, k] = jac[env, i, 1, k] + jac[env, i, 1, k + 1]
            x_ee[env, i, 0] = bases[i, 0] + jac[env, i, 1, 0]
            x_ee[env, i, 1] = bases[i, 1] + -jac[env, i, 0, 0]
            for d in range(2):
                e[env, i, d] = xd[env, d] - x_ee[env, i, d]
                rf[env, i, d] = p[env, i, d] - c_rf * e[env, i, d]


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def signals_kernel(e: np.ndarray, nbr_e: np.ndarray, s: np.ndarray, jac: np.ndarray, x_ee: np.ndarray,
                   subtask: np.ndarray, track_sq: np.ndarray, sync_sq: np.ndarray, sub_sq: np.ndarray,
                   pair_sq: np.ndarray, speed_sq: np.ndarray, smin: np.ndarray) -> None:
    """The error signals of ``DelayedSync._update_stats``: per arm ``|e|^2``,
    ``|e - e_j|^2``, ``(S^T q)^2`` (``s (E, N, 2n)`` the plant state ``[q, q']``); the pair
    distances ``(E, N, N)``; per env the largest ``|q'|^2`` and the smallest ``sigma_min(J)``
    over the arms (:func:`~mrenvs.tasks.delayed_sync_signals.sigma_min`'s closed form)."""
    envs, agents = e.shape[0], e.shape[1]
    n = jac.shape[3]
    for env in range(envs):
        fastest, weakest = 0.0, 0.0
        for i in range(agents):
            e0, e1 = e[env, i, 0], e[env, i, 1]
            track_sq[env, i] = e0 * e0 + e1 * e1
            d0, d1 = e0 - nbr_e[env, i, 0], e1 - nbr_e[env, i, 1]
            sync_sq[env, i] = d0 * d0 + d1 * d1
            sub = subtask[0] * s[env, i, 0] + subtask[1] * s[env, i, 1] + subtask[2] * s[env, i, 2]
            sub_sq[env, i] = sub * sub
            pair_sq[env, i, i] = 0.0
            for j in range(i + 1, agents):
                dx = x_ee[env, i, 0] - x_ee[env, j, 0]
                dy = x_ee[env, i, 1] - x_ee[env, j, 1]
                d2 = dx * dx + dy * dy
                pair_sq[env, i, j] = d2
                pair_sq[env, j, i] = d2
            v = s[env, i, n]
            speed = v * v
            for k in range(1, n):
                v = s[env, i, n + k]
                speed = speed + v * v
            x, y = jac[env, i, 0, 0], jac[env, i, 1, 0]
            a00, a11, a01 = x * x, y * y, x * y
            for k in range(1, n):
                x, y = jac[env, i, 0, k], jac[env, i, 1, k]
                a00 = a00 + x * x
                a11 = a11 + y * y
                a01 = a01 + x * y
            tr = a00 + a11
            det = a00 * a11 - a01 * a01
            disc = _max(tr * tr - 4.0 * det, 0.0)
            lam = _max(0.5 * (tr - np.sqrt(disc)), 0.0)
            sigma = np.sqrt(lam)
            fastest = speed if i == 0 else _max(fastest, speed)
            weakest = sigma if i == 0 else _min(weakest, sigma)
        speed_sq[env], smin[env] = fastest, weakest


def measure(task: Any) -> None:
    """``task._measure()`` by :func:`measure_kernel` (the reference signal and the angles'
    tangents by NumPy)."""
    task.xd, task.xd_dot, task.xd_ddot = task.desired(task.t)
    arm = task.arm
    half = 0.5 * arm._phi(task.q)
    np.tan(half, out=half)
    envs, agents, n = half.shape
    constants = task.__dict__.get("_compiled_measure")
    if constants is None:
        constants = (np.ascontiguousarray(np.broadcast_to(arm.lengths, (agents, n)), dtype=float),
                     np.ascontiguousarray(np.broadcast_to(task.bases, (agents, 2)), dtype=float),
                     float(task.c_rf))
        task._compiled_measure = constants
    lengths, bases, c_rf = constants
    jac, x_ee = np.empty((envs, agents, 2, n)), np.empty((envs, agents, 2))
    e, rf = np.empty((envs, agents, 2)), np.empty((envs, agents, 2))
    measure_kernel(half, lengths, bases, task.xd, np.ascontiguousarray(task.p, dtype=float), c_rf, jac, x_ee,
                   e, rf)
    task.jac, task.x_ee, task.e, task.rf = jac, x_ee, e, rf


def signals(task: Any) -> tuple[np.ndarray, ...]:
    """``(track_sq, sync_sq, sub_sq, pair_sq, speed_sq, smin)`` of ``task`` by
    :func:`signals_kernel` (what ``DelayedSync._signals`` gives in NumPy)."""
    from .delayed_sync_model import SUBTASK_S

    envs, agents = task.e.shape[:2]
    out = (np.empty((envs, agents)), np.empty((envs, agents)), np.empty((envs, agents)),
           np.empty((envs, agents, agents)), np.empty(envs), np.empty(envs))
    signals_kernel(task.e, np.ascontiguousarray(task.nbr_e, dtype=float),
                   np.ascontiguousarray(task.x["s"], dtype=float), task.jac, task.x_ee, SUBTASK_S, *out)
    # kept for errors() while the signals they come from are the current ones
    task._signals_of = (task.e, task.nbr_e, task.x_ee, out)
    return out


def errors(task: Any) -> dict[str, np.ndarray]:
    """``task.errors()`` from the signals :func:`signals` kept, when they are those of the
    current errors and end-effectors (else by the NumPy form)."""
    from .delayed_sync_signals import ee_pair_sq, planar_norm_sq, subtask_error

    kept = task.__dict__.get("_signals_of")
    if kept is not None and kept[0] is task.e and kept[1] is task.nbr_e and kept[2] is task.x_ee:
        track_sq, sync_sq, _, pair_sq = kept[3][:4]
    else:
        track_sq, sync_sq = planar_norm_sq(task.e), planar_norm_sq(task.e - task.nbr_e)
        pair_sq = ee_pair_sq(task.x_ee)
    return {"track": np.sqrt(track_sq), "sync": np.sqrt(sync_sq), "pair": np.sqrt(pair_sq),
            "s": subtask_error(task.q)}


__all__ = ["errors", "measure", "measure_kernel", "signals", "signals_kernel"]
