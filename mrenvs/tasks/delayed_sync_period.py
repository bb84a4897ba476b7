"""The end of delayed_sync's control period, its observation and its reward by compiled kernels
(numba; ``MRENVS_KERNELS=numba``).

:meth:`DelayedSync.after_period <mrenvs.tasks.delayed_sync.DelayedSync.after_period>` runs the
filter's exact step, the measurement, the push of every arm's message and the delayed read,
the error signals, the statistics, the period's cost and the trail's sample as some hundred
NumPy calls over ``(E, N, ...)`` planes. :func:`period_kernel` does the same operations in the
same order env by env, in one call (the pieces of :mod:`.delayed_sync_kernels` for the
measurement, the signals and the read, fused). What NumPy computes with a vectorised
transcendental function stays NumPy's: the ``tan`` of the half link angles is taken between
the kernels, and the reference signal and the delay laws (a sine) are tabulated by the task's
own functions on the grid of the periods ``k dt`` (the simulator's clock is ``periods * dt``,
so every instant is on the grid), so the results are the NumPy form's bits
(tests/test_kernels_delayed_sync.py). :func:`saturated_observation` forms the observation the
simulator would make of ``DelayedSync.observe`` (float32, non-finite values replaced, clipped
into the bounds) in one pass, and :func:`reward_v1` the version-1 reward
(:func:`mrenvs.core.failure_cost.capped_with_failure_cost`).

Not compiled (the task keeps its NumPy period): a ring whose messages go through a lossy or
delaying channel (``message_loss``, ``message_channel``), and instants off the table (an
episode run past its horizon).

Importing this module imports numba.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..core._numba_float import cos_sin_half, maximum, minimum
from .delayed_sync_kernels import env_signals

#: the statistics :func:`period_kernel` updates, in its order (``DelayedSync._declare_stats``)
PERIOD_STATS = ("tracking_sq", "sync_sq", "subtask_sq", "ee_distance_sq", "peak_tracking_sq", "peak_sync_sq",
                "peak_subtask_sq", "window_samples", "t_meet", "t_track", "peak_torque", "torque_sq",
                "control_periods", "peak_joint_speed_sq", "sigma_min", "failed", "failure_time")
#: ``float64``'s largest value: ``np.nan_to_num``'s replacement of ``+inf``
FLOAT64_MAX = float(np.finfo(np.float64).max)


@numba.njit(cache=True, error_model="numpy")
def half_link_angles(s: np.ndarray, half: np.ndarray) -> None:
    """``0.5 phi`` of the plant state ``s (E, N, 2n)`` into ``half (E, N, n)``: the absolute
    angles ``phi_k = q_1 + ... + q_k`` of :meth:`~mrenvs.robots.arm.PlanarArm._phi`, added in
    its order."""
    envs, agents, n = half.shape
    for env in range(envs):
        for i in range(agents):
            phi = s[env, i, 0]
            half[env, i, 0] = 0.5 * phi
            for k in range(1, n):
                phi = s[env, i, k] + phi
                half[env, i, k] = 0.5 * phi


@numba.njit(cache=True, inline="always", error_model="numpy")
def _measure_and_push(env: int, half_tan: np.ndarray, lengths: np.ndarray, bases: np.ndarray, xd: np.ndarray,
                      c_rf: float, p: np.ndarray, ef: np.ndarray, e_held: np.ndarray, ad: np.ndarray,
                      bd: np.ndarray, rows: np.ndarray, row0: int, out: tuple) -> None:
    """Env ``env``: the filter's step (ZOH of eqs. 4-5), then ``DelayedSync._measure``
    (:func:`~.delayed_sync_kernels.measure_kernel`'s operations) and the message ``(e, r_f)``
    of every arm into the history rows from ``row0``."""
    p_new, ef_new, jac, x_ee, e, rf = out[4], out[5], out[6], out[7], out[8], out[9]
    agents, n = half_tan.shape[1], half_tan.shape[2]
    for i in range(agents):
        for d in range(2):  # ZOH of eqs. 4-5
            p0, ef0, held = p[env, i, d], ef[env, i, d], e_held[env, i, d]
            p_new[env, i, d] = ad[0, 0] * p0 + ad[0, 1] * ef0 + bd[0] * held
            ef_new[env, i, d] = ad[1, 0] * p0 + ad[1, 1] * ef0 + bd[1] * held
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
            rf[env, i, d] = p_new[env, i, d] - c_rf * e[env, i, d]                 # eq. 3
            rows[row0 + i, d] = e[env, i, d]
            rows[row0 + i, 2 + d] = rf[env, i, d]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _read(env: int, now: int, delay_now: np.ndarray, history_dt: float, capacity: int, block: int,
          sources: np.ndarray, rows: np.ndarray, msg: np.ndarray) -> None:
    """Env ``env``'s delayed messages at its step ``now``
    (:func:`~.delayed_sync_kernels.read_kernel`'s operations)."""
    agents = msg.shape[1]
    for i in range(agents):
        tau = now - delay_now[env, i] / history_dt
        a = np.floor(tau)
        w = tau - a
        before = a < 0
        first = 0 if before else np.int64(a)
        w = 0.0 if before else w
        nxt = min(first + 1, now)
        lo = (first % capacity) * block + env * agents + sources[i]
        hi = (nxt % capacity) * block + env * agents + sources[i]
        for d in range(msg.shape[2]):
            msg[env, i, d] = rows[lo, d] + w * (rows[hi, d] - rows[lo, d])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _signals(env: int, s: np.ndarray, subtask: np.ndarray, out: tuple) -> None:
    """Env ``env``'s error signals (:func:`~.delayed_sync_kernels.env_signals`)."""
    env_signals(env, out[8], out[10], s, out[6], out[7], subtask, out[11], out[12], out[13], out[14],
                out[15], out[16])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _window_statistics(env: int, out: tuple, stats: tuple) -> None:
    """Env ``env``'s statistics over the metric window (``DelayedSync._update_stats``)."""
    track, sync, sub_sq, pair = out[11], out[12], out[13], out[14]
    tracking, syncing, subtasks, ee_distance, peak_tracking, peak_sync, peak_subtask, samples = stats[:8]
    agents = track.shape[1]
    for i in range(agents):
        tracking[env, i] = tracking[env, i] + track[env, i]
        syncing[env, i] = syncing[env, i] + sync[env, i]
        subtasks[env, i] = subtasks[env, i] + sub_sq[env, i]
        for j in range(agents):
            ee_distance[env, i, j] = ee_distance[env, i, j] + pair[env, i, j]
        peak_tracking[env, i] = maximum(peak_tracking[env, i], track[env, i])
        peak_sync[env, i] = maximum(peak_sync[env, i], sync[env, i])
        peak_subtask[env, i] = maximum(peak_subtask[env, i], sub_sq[env, i])
    samples[env] += 1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _episode_statistics(env: int, now_t: float, limits: tuple, out: tuple, stats: tuple) -> None:
    """Env ``env``'s statistics over the episode and its failures (``DelayedSync._update_stats``:
    the first time of each cause; a NaN speed or sigma is no failure by itself)."""
    speed_limit_sq, min_sigma, meet_sq, track_sq_limit = limits
    track, pair, fastest, weakest = out[11], out[14], out[15][env], out[16][env]
    t_meet, t_track, peak_speed, sigma_min, failed, failure_time = \
        stats[8], stats[9], stats[13], stats[14], stats[15], stats[16]
    agents = track.shape[1]
    widest = pair[env, 0, 0]  # np.maximum's reduction: a NaN wins, so the comparison fails
    for i in range(agents):
        for j in range(agents):
            widest = maximum(widest, pair[env, i, j])
    if widest < meet_sq and np.isnan(t_meet[env]):
        t_meet[env] = now_t
    farthest = track[env, 0]
    for i in range(1, agents):
        farthest = maximum(farthest, track[env, i])
    if farthest < track_sq_limit and np.isnan(t_track[env]):
        t_track[env] = now_t
    peak_speed[env] = maximum(peak_speed[env], fastest)
    sigma_min[env] = minimum(sigma_min[env], weakest)
    non_finite = not np.isfinite(fastest)
    too_fast = fastest > speed_limit_sq and not non_finite
    singular = weakest < min_sigma and not too_fast and not non_finite
    if non_finite or too_fast or singular:
        failed[env] = True
        for c, cause in enumerate((non_finite, too_fast, singular)):
            if cause and np.isnan(failure_time[env, c]):
                failure_time[env, c] = now_t


@numba.njit(cache=True, inline="always", error_model="numpy")
def _torque_and_cost(env: int, active: bool, u: np.ndarray, cost: tuple, out: tuple, reward: np.ndarray,
                     stats: tuple) -> None:
    """Env ``env``'s torque statistics and the period's cost taken off its reward
    (:func:`~.delayed_sync_reward.period_cost`)."""
    period, track_scale, sync_scale, subtask_scale, effort_weight = cost
    track, sync, sub_sq = out[11], out[12], out[13]
    peak_torque, torque_sq, control_periods = stats[10], stats[11], stats[12]
    width = u.shape[2]
    for i in range(u.shape[1]):
        tau_sq = u[env, i, 0] * u[env, i, 0] + u[env, i, 1] * u[env, i, 1]
        for j in range(2, width):
            tau_sq = tau_sq + u[env, i, j] * u[env, i, j]
        if active:
            for j in range(width):
                peak_torque[env, i, j] = maximum(peak_torque[env, i, j], np.abs(u[env, i, j]))
            torque_sq[env, i] = torque_sq[env, i] + tau_sq
        period_cost = (track[env, i] / track_scale + sync[env, i] / sync_scale
                       + sub_sq[env, i] / subtask_scale + effort_weight * tau_sq)
        reward[env, i] = reward[env, i] - period * period_cost
    if active:
        control_periods[env] += 1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _trail(env: int, x_ee: np.ndarray, trail: tuple) -> None:
    """``EndEffectorTrail.tick`` of env ``env`` (the float32 cast of NumPy's assignment)."""
    ticks, count, points, every = trail
    ticks[env] += 1
    if ticks[env] % every == 0:
        at = min(count[env], points.shape[1] - 1)
        for i in range(x_ee.shape[1]):
            for d in range(2):
                points[env, at, i, d] = np.float32(x_ee[env, i, d])
        count[env] += 1


@numba.njit(cache=True, error_model="numpy")
def _instants(t: np.ndarray, dt: float, times: np.ndarray, delay_table: np.ndarray, scale: np.ndarray,
              history_dt: float, capacity: int, delay_now: np.ndarray, at: np.ndarray) -> bool:
    """The row ``at`` of every env's instant in the tables and its delays into ``delay_now``
    (``c (T0 + A sin(w t))``); False when an instant is off the table or a delay out of the
    history's range (:meth:`~mrenvs.network.delays.HistoryBuffer.read`'s check)."""
    for env in range(t.shape[0]):
        row = np.floor(t[env] / dt + 0.5)
        if not (row >= 0 and row < times.shape[0]):
            return False
        k = np.int64(row)
        if times[k] != t[env]:
            return False
        at[env] = k
        for i in range(delay_now.shape[1]):
            delay = scale[env] * delay_table[k, i]
            delay_now[env, i] = delay
            lag = delay / history_dt
            if not lag >= 0 or lag > capacity - 2 + 1e-9:
                return False
    return True


@numba.njit(cache=True, error_model="numpy")
def period_kernel(t: np.ndarray, at: np.ndarray, reference: np.ndarray, s: np.ndarray, half_tan: np.ndarray,
                  lengths: np.ndarray, bases: np.ndarray, c_rf: float, p: np.ndarray, ef: np.ndarray,
                  e_held: np.ndarray, ad: np.ndarray, bd: np.ndarray, rows: np.ndarray, step: np.ndarray,
                  sources: np.ndarray, history_dt: float, capacity: int, u: np.ndarray, subtask: np.ndarray,
                  window_start: float, active: np.ndarray, limits: tuple, cost: tuple, out: tuple,
                  reward: np.ndarray, stats: tuple, trail: tuple) -> None:
    """``DelayedSync.after_period`` of every env, by the reference's operations in its order:
    the filter's exact step and the measurement, the history push and the delayed read, the
    error signals, the statistics of the instant and of the torque, the period's cost and
    the trail's sample.

    ``at``: each env's row of ``reference (P, 6)`` (``x_d, x_d', x_d''`` by NumPy at the
    periods ``k dt``; :func:`_instants`, which also wrote the delays ``out[3]``).
    ``half_tan``: ``tan`` of the half absolute link angles of ``s`` (by NumPy). ``limits``:
    the squared joint-speed limit, the smallest singular value, the squared meet and track
    distances; ``cost``: the period, the reward's squared scales and its effort weight.
    ``out``, ``stats`` and ``trail``: the arrays written, in :func:`period`'s order;
    ``reward``: the step's, the period's cost taken off."""
    xd, xd_dot, xd_ddot, delay_now, msg = out[0], out[1], out[2], out[3], out[10]
    envs, agents = half_tan.shape[0], half_tan.shape[1]
    block = envs * agents
    for env in range(envs):
        k = at[env]
        for d in range(2):
            xd[env, d] = reference[k, d]
            xd_dot[env, d] = reference[k, 2 + d]
            xd_ddot[env, d] = reference[k, 4 + d]
        now = step[env] + 1  # HistoryBuffer.push, then read
        step[env] = now
        _measure_and_push(env, half_tan, lengths, bases, xd, c_rf, p, ef, e_held, ad, bd, rows,
                          (now % capacity) * block + env * agents, out)
        _read(env, now, delay_now, history_dt, capacity, block, sources, rows, msg)
        _signals(env, s, subtask, out)
        if active[env]:  # frozen rows keep their statistics
            if t[env] > window_start:
                _window_statistics(env, out, stats)
            _episode_statistics(env, t[env], limits, out, stats)
        _torque_and_cost(env, active[env], u, cost, out, reward, stats)
        _trail(env, out[7], trail)


class PeriodTables:
    """What :func:`period_kernel` reads besides the task's arrays: the reference signal and
    the undelayed delay laws on the grid of the periods ``k dt`` of the horizon (by NumPy,
    the task's own functions), the constants of the measurement and scratch arrays."""

    def __init__(self, task: Any) -> None:
        from ..network.delays import SinusoidalDelays
        from .delayed_sync_model import MEET_DISTANCE, TRACK_DISTANCE

        self.num_envs = task.num_envs
        # the simulator's clock over the horizon and two more env steps (an autoreset's last step)
        periods = int(np.ceil(task.horizon / task.dt)) + 2 * int(round(task.step_dt / task.dt)) + 2
        self.times = np.arange(periods) * task.dt
        self.reference = np.ascontiguousarray(np.concatenate(task.desired(self.times), axis=-1))
        laws = task.delays
        unscaled = SinusoidalDelays(laws.offset, laws.amplitude, laws.frequency, laws.phase, scale=1.0)
        self.delay_table = np.ascontiguousarray(unscaled(self.times))
        self.scale = np.ascontiguousarray(np.broadcast_to(laws.scale, (task.num_envs,)), dtype=float)
        agents, n = task.n_agents, task.arm.n
        self.lengths = np.ascontiguousarray(np.broadcast_to(task.arm.lengths, (agents, n)), dtype=float)
        self.bases = np.ascontiguousarray(np.broadcast_to(task.bases, (agents, 2)), dtype=float)
        self.sources = np.asarray(task.in_neighbour, dtype=np.int64)
        self.half = np.empty((task.num_envs, agents, n))
        self.at = np.empty(task.num_envs, dtype=np.int64)
        cfg = task.config
        self.limits = (float(cfg.max_joint_speed**2), float(cfg.min_singular_value),
                       float(MEET_DISTANCE**2), float(TRACK_DISTANCE**2))


def period(task: Any) -> bool:
    """``task.after_period()`` by :func:`period_kernel` (the tangents of the half link angles
    by NumPy before it) when the ring's messages arrive as sent; False, having changed
    nothing (the task's NumPy form runs), otherwise or when :func:`_instants` refuses."""
    if task.messages.active:
        return False
    from .delayed_sync_model import SUBTASK_S
    from .delayed_sync_reward import SUBTASK_SCALE, SYNC_SCALE, TRACKING_SCALE

    tables = task.__dict__.get("_compiled_period")
    if tables is None or tables.num_envs != task.num_envs:
        tables = task._compiled_period = PeriodTables(task)
    envs, agents, n = tables.half.shape
    history = task.history
    delay_now = np.empty((envs, agents))
    if not _instants(task.t, task.dt, tables.times, tables.delay_table, tables.scale, history.dt,
                     history.capacity, delay_now, tables.at):
        return False
    s, half = task.x["s"], tables.half
    half_link_angles(s, half)
    np.tan(half, out=half)
    planes = [np.empty((envs, agents, 2)) for _ in range(5)]
    out = (np.empty((envs, 2)), np.empty((envs, 2)), np.empty((envs, 2)), delay_now, planes[0], planes[1],
           np.empty((envs, agents, 2, n)), planes[2], planes[3], planes[4], np.empty((envs, agents, 4)),
           np.empty((envs, agents)), np.empty((envs, agents)), np.empty((envs, agents)),
           np.empty((envs, agents, agents)), np.empty(envs), np.empty(envs))
    stats, trail, cfg = task.stats.stats, task.trail, task.config
    cost = (float(cfg.dt), TRACKING_SCALE**2, SYNC_SCALE**2, SUBTASK_SCALE**2, float(cfg.effort_weight))
    kept = tuple(stats[name].state for name in PERIOD_STATS)
    period_kernel(task.t, tables.at, tables.reference, s, half, tables.lengths, tables.bases,
                  float(task.c_rf), task.p, task.ef, task.e_held, task.Ad, task.Bd, history._rows,
                  history.step, tables.sources, history.dt, history.capacity, task.u, SUBTASK_S,
                  task.window_start, task.stats.active, tables.limits, cost, out, task.step_reward, kept,
                  (trail.ticks, trail.count, trail.points, trail.every))
    (task.xd, task.xd_dot, task.xd_ddot, task.delay_now, task.p, task.ef, task.jac, task.x_ee, task.e,
     task.rf, msg) = out[:11]
    task.nbr_e, task.nbr_rf = msg[..., :2], msg[..., 2:]  # MESSAGE's fields
    # kept for metrics() while the signals they come from are the current ones
    task._signals_of = (task.e, task.nbr_e, task.x_ee, out[11:])
    return True


def saturated_observation(task: Any, low: np.ndarray, high: np.ndarray) -> np.ndarray | None:
    """``BatchedSim.observe`` of ``task.observe()`` without an observation channel, float32
    ``(E, N, width)`` in one pass (:func:`~.delayed_sync_kernels.observe_kernel` saturating);
    None for bounds that differ between agents."""
    from .delayed_sync_kernels import observe

    if low.ndim != 1 or high.ndim != 1:
        return None
    return observe(task, np.empty(task._obs.array.shape, dtype=np.float32), low, high)


@numba.njit(cache=True, error_model="numpy")
def reward_v1_kernel(reward: np.ndarray, failed: np.ndarray, t: np.ndarray, step_dt: float, horizon: int,
                     bound: float, out: np.ndarray) -> None:
    """:func:`~mrenvs.core.failure_cost.capped_with_failure_cost` of ``reward (E, N)``: NaN and
    ``-inf`` as ``-W``, ``+inf`` as float64's largest, at least ``-W``; the failing envs
    charged ``max(H - rint(t / step_dt) + 1, 1) W``, by its operations in its order."""
    for env in range(reward.shape[0]):
        charge = 0.0
        if failed[env]:
            left = maximum((horizon - np.rint(t[env] / step_dt)) + 1.0, 1.0)
            charge = left * bound
        for i in range(reward.shape[1]):
            r = reward[env, i]
            r = -bound if np.isnan(r) or r == -np.inf else (FLOAT64_MAX if r == np.inf else r)
            out[env, i] = maximum(r, -bound) - charge


def reward_v1(task: Any) -> np.ndarray:
    """``DelayedSync.reward`` of version 1 by :func:`reward_v1_kernel`."""
    out = np.empty(task.step_reward.shape)
    reward_v1_kernel(task.step_reward, task.stats["failed"], task.t, float(task.step_dt),
                     int(task.horizon_steps), float(task.step_cost_bound()), out)
    return out


__all__ = ["FLOAT64_MAX", "PERIOD_STATS", "PeriodTables", "half_link_angles", "period", "period_kernel",
           "reward_v1", "reward_v1_kernel", "saturated_observation"]
