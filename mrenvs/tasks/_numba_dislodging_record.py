"""numba kernels of dislodging's record of a sample (see :mod:`mrenvs.tasks._numba_dislodging`).

* :func:`sample_record`: the record of a sample (:func:`mrenvs.tasks.dislodging_record.write_geometry`
  after the offsets), its failures (:func:`~mrenvs.tasks.dislodging_record.failure_code`) and
  the episode statistics of :meth:`mrenvs.tasks.dislodging.Dislodging.post_step`;
* :func:`first_offsets`, :func:`first_theta`, :func:`first_record`: the first sample of the
  envs that restart (``Dislodging._first_sample``).

The same floating-point operations in the same order as the NumPy reference, so the same bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..core._numba_float import cos_sin_half, fmax, fmin, maximum, minimum

HALF_PI = 0.5 * np.pi


@numba.njit(cache=True, inline="always")
def _envelopes(record: np.ndarray, i: int, row_funnel: int, row_margin: int, row_gap: int, row_band: int,
               z_v: float, z_w: float, decay: float, ppf_0: tuple, ppf_1: tuple, band_low: tuple,
               band_high: tuple) -> tuple[float, float, float]:
    """The funnel ``B(t) = (B(0) - B(inf)) decay + B(inf)`` (eq. 14, rows ``(B1v, B2v,
    B1w, B2w)``), the margin of ``z`` to it (eq. 15) and its distances to the band ``H``
    (eqs. 12-13), written into env ``i`` of the record; returns ``(funnel margin, h_v, h_w)``."""
    b = (ppf_0[0] * decay + ppf_1[0], ppf_0[1] * decay + ppf_1[1],
         ppf_0[2] * decay + ppf_1[2], ppf_0[3] * decay + ppf_1[3])
    for j in range(4):
        record[row_funnel + j, i] = b[j]
    funnel = minimum(minimum(b[0] - z_v, z_v + b[1]), minimum(b[2] - z_w, z_w + b[3]))
    record[row_margin, i] = funnel                               # > 0 inside F
    h_v = minimum(band_high[0] - z_v, z_v - band_low[0])
    h_w = minimum(band_high[1] - z_w, z_w - band_low[1])
    record[row_gap, i], record[row_gap + 1, i] = h_v, h_w
    record[row_band, i] = minimum(h_v, h_w)                     # > 0 inside H
    return funnel, h_v, h_w


@numba.njit(cache=True, inline="always")
def _envelope_rows(record: np.ndarray, n: int, row_z_v: int, row_z_w: int, row_funnel: int, row_margin: int,
                   row_gap: int, row_band: int, decay: np.ndarray, ppf_0: tuple, ppf_1: tuple,
                   band_low: tuple, band_high: tuple) -> None:
    """:func:`_envelopes` of the envs ``0..n-1`` (``z`` from the record, ``decay`` per env), a
    row at a time."""
    for j in range(4):
        for i in range(n):
            record[row_funnel + j, i] = ppf_0[j] * decay[i] + ppf_1[j]
    for i in range(n):
        b0, b1 = ppf_0[0] * decay[i] + ppf_1[0], ppf_0[1] * decay[i] + ppf_1[1]
        b2, b3 = ppf_0[2] * decay[i] + ppf_1[2], ppf_0[3] * decay[i] + ppf_1[3]
        z_v, z_w = record[row_z_v, i], record[row_z_w, i]
        record[row_margin, i] = minimum(minimum(b0 - z_v, z_v + b1), minimum(b2 - z_w, z_w + b3))
    for c in range(2):
        row = row_z_v if c == 0 else row_z_w
        for i in range(n):
            z = record[row, i]
            record[row_gap + c, i] = minimum(band_high[c] - z, z - band_low[c])
    for i in range(n):
        record[row_band, i] = minimum(record[row_gap, i], record[row_gap + 1, i])


@numba.njit(cache=True, inline="always")
def _failure_code(out_funnel: bool, e_omega: float, finite: bool) -> int:
    """``dislodging_record.failure_code`` of one env: 1 outside the funnel, 2 enemy behind
    (``|e_omega| >= pi/2``), 3 a non-finite state (overrides), else 0."""
    if not finite:
        return 3
    return 1 if out_funnel else (2 if not abs(e_omega) < HALF_PI else 0)


@numba.njit(cache=True, inline="always")
def _update_statistics(stat: np.ndarray, counts: np.ndarray, t: np.ndarray, step_dt: float, grace: float,
                       active: np.ndarray, new: np.ndarray, outside: np.ndarray, record: np.ndarray,
                       rows: tuple, u_sq: np.ndarray, torque: np.ndarray, change: np.ndarray,
                       limited: bool, at_limit: np.ndarray) -> None:
    """The statistics of the envs ``active`` at their samples ``t`` (``Dislodging.post_step``
    and ``_record_after_grace``): ``stat`` and ``counts`` rows in the order of
    ``COMPILED_STATS``, from the record's rows ``rows`` (``e_v, e_omega, z_v, z_omega,
    funnel_margin``), the band flags ``outside`` and the torques' ``u_sq``, largest
    magnitude ``torque`` and ``change``; a new failure (``new``) is counted, then frozen
    (``EpisodeStats.freeze``). One statistic at a time over the batch (loops without
    branches, which the compiler vectorises); each env's operations are the reference's."""
    row_e_v, row_e_w, row_z_v, row_z_w, row_funnel = rows
    n = t.shape[0]
    for i in range(n):  # steps_outside_band, steps_outside_funnel
        on = active[i]
        counts[0, i] += 1 if on and outside[2, i] else 0
        counts[1, i] += 1 if on and not record[row_funnel, i] > 0 else 0
    for i in range(n):  # min_e_v, max_e_v, max_abs_e_omega
        on, e_v = active[i], record[row_e_v, i]
        stat[0, i] = fmin(stat[0, i], e_v) if on else stat[0, i]
        stat[1, i] = fmax(stat[1, i], e_v) if on else stat[1, i]
        stat[2, i] = fmax(stat[2, i], abs(record[row_e_w, i])) if on else stat[2, i]
    for i in range(n):  # failure_time
        if active[i] and new[i] and stat[3, i] != stat[3, i]:
            stat[3, i] = t[i]
    for c in range(2):  # in_band_since_v, in_band_since_omega
        for i in range(n):
            since = t[i] + step_dt if outside[c, i] else 0.0
            stat[4 + c, i] = maximum(stat[4 + c, i], since) if active[i] else stat[4 + c, i]
    for i in range(n):  # effort (Integral: u^2 dt), max_abs_torque, torque_variation
        on = active[i]
        stat[6, i] = stat[6, i] + u_sq[i] * step_dt if on else stat[6, i]
        stat[7, i] = maximum(stat[7, i], torque[i]) if on else stat[7, i]
        stat[8, i] = stat[8, i] + fmax(change[i], 0.0) if on else stat[8, i]
    if limited:
        for i in range(n):  # samples_at_limit
            stat[9, i] = stat[9, i] + (1.0 if at_limit[i] else 0.0) if active[i] else stat[9, i]
    for i in range(n):  # after the grace period: safety_cost, samples_after_grace, sum_e_v
        on = active[i] and t[i] >= grace
        stat[10, i] = stat[10, i] + (1.0 if outside[2, i] else 0.0) if on else stat[10, i]
        counts[2, i] += 1 if on else 0
        stat[11, i] = stat[11, i] + record[row_e_v, i] if on else stat[11, i]
    for c in range(2):  # sum_sq_z_v, sum_sq_z_omega, max_abs_z_v, max_abs_z_omega
        row = row_z_v if c == 0 else row_z_w
        for i in range(n):
            on, z = active[i] and t[i] >= grace, record[row, i]
            stat[12 + c, i] = stat[12 + c, i] + z ** 2 if on else stat[12 + c, i]
            stat[14 + c, i] = fmax(stat[14 + c, i], abs(z)) if on else stat[14 + c, i]
    for i in range(n):  # a new failure freezes its row
        active[i] = active[i] and not new[i]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _band_flags(h_v: float, h_w: float, outside: np.ndarray, i: int) -> tuple[bool, bool, bool]:
    """Env ``i`` outside the band of ``v``, of ``w``, of either (into ``outside (3, E)``)."""
    out_v = not h_v > 0
    out_w = not h_w > 0
    out_band = out_v or out_w
    outside[0, i], outside[1, i], outside[2, i] = out_v, out_w, out_band
    return out_v, out_w, out_band


@numba.njit(cache=True, inline="always", error_model="numpy")
def _torques(u: np.ndarray, u_prev: np.ndarray, u_sq: np.ndarray, at_limit: np.ndarray, limit: float,
             scratch: np.ndarray, i: int) -> None:
    """Env ``i``'s wheel torques: ``|u|^2``, the change since the last sample (then kept),
    whether a wheel is at its limit (``limit > 0``), the larger magnitude and the change
    into ``scratch[:, i]`` for the statistics."""
    u1, u2 = u[i, 0], u[i, 1]
    sq = u1 ** 2 + u2 ** 2
    u_sq[i] = sq
    change = abs(u1 - u_prev[i, 0]) + abs(u2 - u_prev[i, 1])
    u_prev[i, 0], u_prev[i, 1] = u1, u2
    a1, a2 = abs(u1), abs(u2)
    if limit > 0:
        at_limit[i] = a1 >= limit or a2 >= limit
    scratch[0, i], scratch[1, i] = maximum(a1, a2), change


@numba.njit(cache=True, error_model="numpy")
def sample_record(t: np.ndarray, robot: np.ndarray, enemy: np.ndarray, velocity: np.ndarray,
                  channels: np.ndarray, cos_d: np.ndarray, sin_d: np.ndarray, theta_tan: np.ndarray,
                  decay: np.ndarray, ppf: np.ndarray, band: np.ndarray, record: np.ndarray, cols: np.ndarray,
                  outside: np.ndarray, left: np.ndarray, failed: np.ndarray, code: np.ndarray,
                  new: np.ndarray, u: np.ndarray, u_prev: np.ndarray, u_sq: np.ndarray,
                  limit: float, at_limit: np.ndarray, step_dt: float, grace: float,
                  active: np.ndarray, stat: np.ndarray, counts: np.ndarray, scratch: np.ndarray) -> None:
    """The rest of the record of the sample at ``t`` (eqs. 11, 14-15, 28, the band margins), its
    failure code and the episode statistics (``Dislodging.post_step``). ``record`` rows by
    ``cols`` (``COMPILED_ROWS``); ``e_omega`` (NumPy's ``arctan2``) and the half-angle tangent
    of ``theta`` come from the caller; ``ppf`` is ``(B0 - Binf, Binf)``, ``band`` ``(low_v,
    low_w, high_v, high_w)``, ``decay`` ``e^{-mu t}``. ``stat``, ``counts``: the statistics'
    states (``COMPILED_STATS``), updated in the rows ``active`` (a new failure freezes its
    row, ``EpisodeStats.freeze``). ``limit``: the torque counted as at the limit (``<= 0``:
    none); ``grace``: the first time after the grace period; ``scratch``: ``(2, E)``."""
    # the row indices, gains and bounds as locals: loaded once, not after every store
    row_4, row_5, row_7, row_8, row_9 = cols[4], cols[5], cols[7], cols[8], cols[9]
    row_10, row_11, row_12, row_13, row_14 = cols[10], cols[11], cols[12], cols[13], cols[14]
    row_15, row_16, row_17, row_18, row_19 = cols[15], cols[16], cols[17], cols[18], cols[19]
    row_20, row_21, row_22 = cols[20], cols[21], cols[22]
    ppf_0, ppf_1 = (ppf[0, 0], ppf[0, 1], ppf[0, 2], ppf[0, 3]), (ppf[1, 0], ppf[1, 1], ppf[1, 2], ppf[1, 3])
    band_low, band_high = (band[0], band[1]), (band[2], band[3])
    n = t.shape[0]
    # ---- record (write_geometry), a row at a time ----
    for i in range(n):
        c_t, s_t = cos_sin_half(theta_tan[i])
        record[row_7, i], record[row_8, i] = c_t, s_t
    for i in range(n):
        record[row_9, i] = record[row_4, i] - 1.0                  # eq. 11 (E_bar_v = 1)
        record[row_10, i] = record[row_5, i] - 0.0                 # (E_bar_w = 0)
    _envelope_rows(record, n, row_9, row_10, row_11, row_12, row_13, row_14, decay, ppf_0, ppf_1, band_low,
                   band_high)
    for i in range(n):
        record[row_15, i] = robot[3, i]
    for i in range(n):
        record[row_16, i] = robot[4, i]
    for c in range(2):
        row = row_17 if c == 0 else row_18
        for i in range(n):
            record[row, i] = velocity[i, c]
        for i in range(n):
            record[row_19 + c, i] = channels[i, c]
    for i in range(n):
        record[row_20, i] = cos_d[i]
    for i in range(n):
        record[row_21, i] = sin_d[i]
    for i in range(n):
        record[row_22, i] = t[i]
    for i in range(n):
        e_w = record[row_5, i]
        h_v, h_w, funnel = record[row_13, i], record[row_13 + 1, i], record[row_12, i]
        # ---- band, failure (failure_code) ----
        out_v, out_w, out_band = _band_flags(h_v, h_w, outside, i)
        out_funnel = not funnel > 0
        finite = True
        for j in range(5):
            finite = finite and math.isfinite(robot[j, i])
        for j in range(3):
            finite = finite and math.isfinite(enemy[i, j])
        c = _failure_code(out_funnel, e_w, finite)
        if left[i] and c == 0:
            c = 4
        fresh = (not failed[i]) and c > 0
        new[i] = fresh
        if fresh:
            code[i] = c
            failed[i] = True
        _torques(u, u_prev, u_sq, at_limit, limit, scratch, i)
    _update_statistics(stat, counts, t, step_dt, grace, active, new, outside, record,
                       (row_4, row_5, row_9, row_10, row_12), u_sq, scratch[0], scratch[1], limit > 0,
                       at_limit)


@numba.njit(cache=True, error_model="numpy")
def first_offsets(ids: np.ndarray, robot: np.ndarray, enemy: np.ndarray, tan_half: np.ndarray,
                  record: np.ndarray, cols: np.ndarray, xt: np.ndarray, yt: np.ndarray) -> None:
    """:func:`geometry_offsets` of the first sample of the envs ``ids``: the robots ``robot``
    ``(E, 5)``, the enemy at its start ``enemy`` ``(3,)``."""
    # the row indices, gains and bounds as locals: loaded once, not after every store
    row_0, row_1, row_2, row_3, row_4 = cols[0], cols[1], cols[2], cols[3], cols[4]
    for m in range(ids.shape[0]):
        i = ids[m]
        dx = enemy[0] - robot[i, 0]
        dy = enemy[1] - robot[i, 1]
        c, s = cos_sin_half(tan_half[m])
        record[row_0, i], record[row_1, i] = dx, dy
        record[row_2, i], record[row_3, i] = c, s
        xt[m] = c * dx + s * dy                                  # eq. 5
        yt[m] = c * dy - s * dx
        record[row_4, i] = math.hypot(dx, dy)                  # eq. 6


@numba.njit(cache=True, error_model="numpy")
def first_theta(ids: np.ndarray, robot: np.ndarray, e_omega: np.ndarray, phi_d: float, theta: np.ndarray,
                half: np.ndarray) -> None:
    """``theta = e_omega + phi - phi_d`` (eq. 28) of the first sample of the envs ``ids``
    (robots ``robot`` ``(E, 5)``) and half of it."""
    for m in range(ids.shape[0]):
        theta[m] = (e_omega[m] + robot[ids[m], 2]) - phi_d
        half[m] = 0.5 * theta[m]


@numba.njit(cache=True, error_model="numpy")
def first_record(ids: np.ndarray, robot: np.ndarray, enemy: np.ndarray, e_omega: np.ndarray,
                 theta: np.ndarray, theta_tan: np.ndarray, velocity: np.ndarray, cos_d: float,
                 sin_d: float, decay: float, ppf: np.ndarray, band: np.ndarray, record: np.ndarray,
                 cols: np.ndarray, outside: np.ndarray, code: np.ndarray, failed: np.ndarray,
                 first: np.ndarray, step_dt: float) -> None:
    """The rest of the first sample (t = 0, nothing received) of the envs ``ids`` (robots
    ``robot`` ``(E, 5)``, ``Dislodging._first_sample``): the record as :func:`sample_record`
    writes it, the band flags, the failure code (no envelope yet) and the values the summary
    joins to the statistics, ``first`` rows in the order of ``FIRST_LAYOUT``."""
    # the row indices, gains and bounds as locals: loaded once, not after every store
    row_4, row_5, row_6, row_7, row_8 = cols[4], cols[5], cols[6], cols[7], cols[8]
    row_9, row_10, row_11, row_12, row_13 = cols[9], cols[10], cols[11], cols[12], cols[13]
    row_14, row_15, row_16, row_17, row_18 = cols[14], cols[15], cols[16], cols[17], cols[18]
    row_19, row_20, row_21, row_22 = cols[19], cols[20], cols[21], cols[22]
    ppf_0, ppf_1 = (ppf[0, 0], ppf[0, 1], ppf[0, 2], ppf[0, 3]), (ppf[1, 0], ppf[1, 1], ppf[1, 2], ppf[1, 3])
    band_low, band_high = (band[0], band[1]), (band[2], band[3])
    for m in range(ids.shape[0]):
        i = ids[m]
        e_v = record[row_4, i]
        e_w = e_omega[m]
        record[row_5, i], record[row_6, i] = e_w, theta[m]
        c_t, s_t = cos_sin_half(theta_tan[m])
        record[row_7, i], record[row_8, i] = c_t, s_t
        z_v = e_v - 1.0                                            # eq. 11
        z_w = e_w - 0.0
        record[row_9, i], record[row_10, i] = z_v, z_w
        funnel, h_v, h_w = _envelopes(record, i, row_11, row_12, row_13, row_14, z_v, z_w, decay, ppf_0,
                                      ppf_1, band_low, band_high)
        record[row_15, i], record[row_16, i] = robot[i, 3], robot[i, 4]
        record[row_17, i], record[row_18, i] = velocity[0], velocity[1]
        record[row_19, i], record[row_19 + 1, i] = 0.0, 0.0
        record[row_20, i], record[row_21, i] = cos_d, sin_d
        record[row_22, i] = 0.0
        out_v, out_w, out_band = _band_flags(h_v, h_w, outside, i)
        out_funnel = not funnel > 0
        finite = True
        for j in range(5):
            finite = finite and math.isfinite(robot[i, j])
        for j in range(3):
            finite = finite and math.isfinite(enemy[j])
        c = _failure_code(out_funnel, e_w, finite)
        code[i] = c
        failed[i] = c > 0
        first[0, i] = e_v
        first[1, i] = abs(e_w)
        first[2, i] = 1.0 if out_band else 0.0
        first[3, i] = 1.0 if out_funnel else 0.0
        first[4, i] = step_dt if out_v else 0.0
        first[5, i] = step_dt if out_w else 0.0
