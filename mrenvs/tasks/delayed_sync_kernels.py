"""The compiled sample instant of delayed_sync (numba; ``MRENVS_KERNELS=numba``).

At the end of every control period :class:`~mrenvs.tasks.delayed_sync.DelayedSync` measures
the end-effectors (the Jacobian's first column, eq. 3's filter output) and feeds its
statistics and reward with the error signals of :mod:`.delayed_sync_signals`: some forty
NumPy calls over ``(E, N, ...)`` planes. :func:`measure_kernel` and :func:`signals_kernel`
do the same operations in the same order, element by element (the ``cos``/``sin`` of the
absolute link angles from NumPy's ``tan``, :func:`mrenvs.core.trig.cos_sin`'s identities;
sums in index order; maxima and minima that keep a NaN), so the values are the NumPy
form's bits (tests/test_kernels_arm_period.py). :func:`read_history` reads the delayed
messages (:meth:`mrenvs.network.delays.HistoryBuffer.read`'s interpolation, edge by edge)
and :func:`observe` fills the observation (each field cast to float32 as NumPy's assignment
casts, or saturated as the simulator saturates it), both the NumPy values bit for bit
(tests/test_kernels_arm_step.py, tests/test_kernels_delayed_sync.py). These serve the reset
and the periods :mod:`.delayed_sync_period` leaves to the NumPy form (a lossy ring); with an
ideal ring, the whole end of a period is :func:`.delayed_sync_period.period`.

Importing this module imports numba.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..core._numba_float import cos_sin_half, maximum, minimum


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
                cos, sin = cos_sin_half(half_tan[env, i, k])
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


@numba.njit(cache=True, inline="always", error_model="numpy")
def env_signals(env: int, e: np.ndarray, nbr_e: np.ndarray, s: np.ndarray, jac: np.ndarray,
                x_ee: np.ndarray, subtask: np.ndarray, track_sq: np.ndarray, sync_sq: np.ndarray,
                sub_sq: np.ndarray, pair_sq: np.ndarray, speed_sq: np.ndarray, smin: np.ndarray) -> None:
    """Env ``env``'s row of :func:`signals_kernel` (also the compiled period's,
    :mod:`.delayed_sync_period`)."""
    agents, n = e.shape[1], jac.shape[3]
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
        disc = maximum(tr * tr - 4.0 * det, 0.0)
        lam = maximum(0.5 * (tr - np.sqrt(disc)), 0.0)
        sigma = np.sqrt(lam)
        fastest = speed if i == 0 else maximum(fastest, speed)
        weakest = sigma if i == 0 else minimum(weakest, sigma)
    speed_sq[env], smin[env] = fastest, weakest


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def signals_kernel(e: np.ndarray, nbr_e: np.ndarray, s: np.ndarray, jac: np.ndarray, x_ee: np.ndarray,
                   subtask: np.ndarray, track_sq: np.ndarray, sync_sq: np.ndarray, sub_sq: np.ndarray,
                   pair_sq: np.ndarray, speed_sq: np.ndarray, smin: np.ndarray) -> None:
    """The error signals of ``DelayedSync._update_stats``: per arm ``|e|^2``,
    ``|e - e_j|^2``, ``(S^T q)^2`` (``s (E, N, 2n)`` the plant state ``[q, q']``); the pair
    distances ``(E, N, N)``; per env the largest ``|q'|^2`` and the smallest ``sigma_min(J)``
    over the arms (:func:`~mrenvs.tasks.delayed_sync_signals.sigma_min`'s closed form)."""
    for env in range(e.shape[0]):
        env_signals(env, e, nbr_e, s, jac, x_ee, subtask, track_sq, sync_sq, sub_sq, pair_sq, speed_sq, smin)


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
    measure_kernel(half, lengths, bases, task.xd, np.asarray(task.p, dtype=float), c_rf, jac, x_ee,
                   e, rf)
    task.jac, task.x_ee, task.e, task.rf = jac, x_ee, e, rf


def signals(task: Any) -> tuple[np.ndarray, ...]:
    """``(track_sq, sync_sq, sub_sq, pair_sq, speed_sq, smin)`` of ``task`` by
    :func:`signals_kernel` (what ``DelayedSync._signals`` gives in NumPy)."""
    from .delayed_sync_model import SUBTASK_S

    envs, agents = task.e.shape[:2]
    out = (np.empty((envs, agents)), np.empty((envs, agents)), np.empty((envs, agents)),
           np.empty((envs, agents, agents)), np.empty(envs), np.empty(envs))
    signals_kernel(task.e, np.asarray(task.nbr_e, dtype=float),
                   np.asarray(task.x["s"], dtype=float), task.jac, task.x_ee, SUBTASK_S, *out)
    # kept for metrics() while the signals they come from are the current ones
    task._signals_of = (task.e, task.nbr_e, task.x_ee, out)
    return out


@numba.njit(cache=True, error_model="numpy")
def metrics_kernel(track_sq: np.ndarray, sync_sq: np.ndarray, pair_sq: np.ndarray, q: np.ndarray,
                   subtask: np.ndarray, u: np.ndarray, nbr: np.ndarray, out: np.ndarray) -> None:
    """``DelayedSync.metrics``'s per-arm values into ``out (6, E, N)``: the tracking, sync
    and in-neighbour distances (square roots of the signals), the largest pair distance of
    the env (a NaN wins, as ``np.maximum``), ``S^T q`` and ``|tau|``, by the reference's
    operations in its order."""
    envs, agents = track_sq.shape
    for env in range(envs):
        widest = 0.0  # sqrt is monotone and correctly rounded: the root of the largest square
        for i in range(agents):
            for j in range(agents):
                widest = pair_sq[env, i, j] if (i == 0) & (j == 0) else maximum(widest, pair_sq[env, i, j])
        widest = np.sqrt(widest)
        for i in range(agents):
            out[0, env, i] = np.sqrt(track_sq[env, i])
            out[1, env, i] = np.sqrt(sync_sq[env, i])
            out[2, env, i] = np.sqrt(pair_sq[env, i, nbr[i]])
            out[3, env, i] = widest
            out[4, env, i] = subtask[0] * q[env, i, 0] + subtask[1] * q[env, i, 1] + subtask[2] * q[env, i, 2]
            torque = u[env, i, 0] * u[env, i, 0] + u[env, i, 1] * u[env, i, 1]
            for k in range(2, u.shape[2]):
                torque = torque + u[env, i, k] * u[env, i, k]
            out[5, env, i] = np.sqrt(torque)


#: the metrics of :func:`metrics_kernel`, in the order of its ``out``
METRICS = ("tracking_error", "sync_error", "ee_distance", "max_pair_distance", "subtask_error", "torque_norm")


def metrics(task: Any) -> dict[str, np.ndarray]:
    """``task.metrics()`` by :func:`metrics_kernel`, from the signals :func:`signals` kept
    when they are those of the current errors and end-effectors (else their NumPy forms)."""
    from .delayed_sync_model import SUBTASK_S
    from .delayed_sync_signals import ee_pair_sq, planar_norm_sq

    kept = task.__dict__.get("_signals_of")
    if kept is not None and kept[0] is task.e and kept[1] is task.nbr_e and kept[2] is task.x_ee:
        track_sq, sync_sq, _, pair_sq = kept[3][:4]
    else:
        track_sq, sync_sq = planar_norm_sq(task.e), planar_norm_sq(task.e - task.nbr_e)
        pair_sq = ee_pair_sq(task.x_ee)
    out = np.empty((len(METRICS),) + track_sq.shape)
    metrics_kernel(track_sq, sync_sq, pair_sq, task.q, SUBTASK_S, task.u, np.asarray(task.in_neighbour), out)
    return {**dict(zip(METRICS, out)), "delay": task.delay_now.copy()}


@numba.njit(cache=True, error_model="numpy")
def read_kernel(rows: np.ndarray, step: np.ndarray, sources: np.ndarray, delay: np.ndarray, dt: float,
                capacity: int, n_sources: int, out: np.ndarray) -> bool:
    """``HistoryBuffer.read`` into ``out (E, K, dim)``: for each edge ``m(t_k - T)``, linear
    interpolation between the slots ``a = floor(k - T/dt)`` and ``min(a + 1, k)`` (the
    first slot before the history starts), by the reference's operations. ``rows``: the
    buffer's flat ``(slot, env, source)`` rows. False (nothing read) when a delay is
    negative, not finite or beyond the buffer: the reference then names the problem."""
    envs, edges, dim = out.shape
    block = envs * n_sources
    for e in range(envs):
        for k in range(edges):
            lag = delay[e, k] / dt
            if not lag >= 0 or lag > capacity - 2 + 1e-9:
                return False
    for e in range(envs):
        for k in range(edges):
            tau = step[e] - delay[e, k] / dt
            a = np.floor(tau)
            w = tau - a
            before = a < 0
            slot = 0 if before else np.int64(a)
            w = 0.0 if before else w
            nxt = min(slot + 1, step[e])
            lo = (slot % capacity) * block + e * n_sources + sources[k]
            hi = (nxt % capacity) * block + e * n_sources + sources[k]
            for d in range(dim):
                out[e, k, d] = rows[lo, d] + w * (rows[hi, d] - rows[lo, d])
    return True


def read_history(history: Any, sources: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """``history.read(sources, delay)`` (a :class:`~mrenvs.network.delays.HistoryBuffer`) by
    :func:`read_kernel`; the reference's error where a delay is out of range."""
    envs = history.step.shape[0]
    out = np.empty((envs, len(sources), history.data.shape[-1]))
    delay = np.ascontiguousarray(delay, dtype=float)
    if not read_kernel(history._rows, history.step, np.asarray(sources, dtype=np.int64), delay, history.dt,
                       history.capacity, history.data.shape[2], out):
        return history.read(sources, delay)  # raises DelayError
    return out


@numba.njit(cache=True, error_model="numpy")
def observe_kernel(q: np.ndarray, x_ee: np.ndarray, e: np.ndarray, xd: np.ndarray, xd_dot: np.ndarray,
                   xd_ddot: np.ndarray, rf: np.ndarray, ef: np.ndarray, nbr_e: np.ndarray, nbr_rf: np.ndarray,
                   cols: np.ndarray, obs: np.ndarray, low: np.ndarray, high: np.ndarray,
                   saturate: bool) -> None:
    """``DelayedSync.observe``'s fields written into the float32 ``obs (E, N, W)`` (``cols``:
    the first column of each of :data:`OBS_FIELDS`), the reference signal ``(E, 2)`` shared
    by the arms of an env; each value cast to float32 as NumPy's assignment casts. With
    ``saturate``, NaN as 0 and each value clipped into ``[low, high]`` of its column: what
    ``BatchedSim.observe`` makes of ``finite_or_replaced``'s observation (``+-inf`` saturate
    at the bounds either way); else ``low`` and ``high`` are not read."""
    envs, agents, n = q.shape
    row = np.empty(obs.shape[2])
    for env in range(envs):
        for i in range(agents):
            for k in range(n):
                row[cols[0] + k] = q[env, i, k]
            for d in range(2):
                row[cols[1] + d] = x_ee[env, i, d]
                row[cols[2] + d] = e[env, i, d]
                row[cols[3] + d] = xd[env, d]
                row[cols[4] + d] = xd_dot[env, d]
                row[cols[5] + d] = xd_ddot[env, d]
                row[cols[6] + d] = rf[env, i, d]
                row[cols[7] + d] = ef[env, i, d]
                row[cols[8] + d] = nbr_e[env, i, d]
                row[cols[9] + d] = nbr_rf[env, i, d]
            if saturate:
                for j in range(row.shape[0]):
                    v = np.float32(row[j])
                    v = np.float32(0.0) if np.isnan(v) else v
                    obs[env, i, j] = minimum(maximum(v, low[j]), high[j])
            else:
                for j in range(row.shape[0]):
                    obs[env, i, j] = np.float32(row[j])


#: the observation's fields in the order of :func:`observe_kernel`'s ``cols``
OBS_FIELDS = ("q", "x", "e", "xd", "xd_dot", "xd_ddot", "r_f", "e_f", "neighbour_e", "neighbour_r_f")


def observe(task: Any, out: np.ndarray | None = None, low: np.ndarray | None = None,
            high: np.ndarray | None = None) -> np.ndarray:
    """``task``'s observation buffer filled by :func:`observe_kernel` (before
    ``DelayedSync.observe``'s replacement of non-finite values); with ``out``, ``low`` and
    ``high``, ``out`` filled with the observation saturated into the bounds ``(W,)``."""
    cols = task.__dict__.get("_compiled_obs_cols")
    if cols is None:
        cols = np.array([task.obs_layout.slice(name).start for name in OBS_FIELDS], dtype=np.int64)
        task._compiled_obs_cols = cols
    saturate = out is not None
    if not saturate:
        out = task._obs.array
        low = high = np.zeros(0, dtype=np.float32)
    observe_kernel(task.q, task.x_ee, task.e, task.xd, task.xd_dot, task.xd_ddot, task.rf, task.ef,
                   task.nbr_e, task.nbr_rf, cols, out, low, high, saturate)
    return out


__all__ = ["METRICS", "OBS_FIELDS", "measure", "measure_kernel", "metrics", "metrics_kernel", "observe",
           "observe_kernel", "read_history", "read_kernel", "signals", "signals_kernel"]
