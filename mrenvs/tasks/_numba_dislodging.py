"""numba kernels of the dislodging step (see :mod:`mrenvs.robots.kernels`).

Each kernel is the element-by-element form of NumPy code of the task, with the same
floating-point operations in the same order, so the same bits:

* :func:`period_start`, :func:`rk4_stage`: one stage of RK4 (:func:`mrenvs.core.integrator.rk4_step`) of the
  wheeled robot, eq. 3 as :meth:`mrenvs.robots.DynamicUnicycle.derivative` evaluates it
  (the gains folded per term, the heading from the half-angle tangent of
  :func:`mrenvs.core.trig.cos_sin`), the stage's slope summed into the RK4 combination,
  the next stage's state formed; the last stage keeps the period's result inside the
  robot's envelope (:func:`mrenvs.core.envelope.keep_inside`);
* :func:`enemy_from_table`: the paper's enemy (eqs. 90-92) at the end of a period, read
  from a table of :func:`mrenvs.tasks.dislodging_scenario.paper_enemy` over the periods;
* :func:`geometry_offsets`, :func:`sample_record`: the record of a sample
  (:func:`mrenvs.tasks.dislodging_record.write_geometry`), its failures
  (:func:`~mrenvs.tasks.dislodging_record.failure_code`) and the episode statistics of
  :meth:`mrenvs.tasks.dislodging.Dislodging.post_step`.

The transcendental functions whose NumPy form is vectorised (``tan``, ``arctan2``,
``exp``) stay NumPy's: the caller evaluates them between the kernels (``tan`` of the half
angles, ``arctan2`` of the bearing) or tabulates them over the periods (the funnel's
decay, the enemy's path), so that no result depends on the C library. ``hypot`` is the C
library's on both paths.

The loops that run over the whole batch take one quantity at a time along contiguous rows
(the period's stage buffer, :data:`STAGE_ROWS`; the episode statistics), branch-free, so
that the compiler vectorises them; each env's operations stay the reference's.

Importing this module imports numba; the kernels compile on their first call (or load
from numba's on-disk cache).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..core._numba_float import cos_sin_half, fmax, fmin, maximum, minimum
from ._numba_dislodging_starts import (
    _finite,
    cost_block,
    drawn_starts,
    restart_rows,
    robots_behind_enemy,
    saturated_observation,
)

# (the kernels of the reset and of the observation, re-exported: :func:`kernels` loads this module)
__all__ = ["cost_block", "drawn_starts", "restart_rows", "robots_behind_enemy", "saturated_observation"]

HALF_PI = 0.5 * np.pi












#: the rows of the period's stage buffer (:func:`period_start`, :func:`rk4_stage`): the state
#: at the step's start ``x`` (5 rows), the stage's state ``xs`` (5), the RK4 combination of
#: the slopes (5), half the stage's heading, its tangent, the cosine and sine from it and the
#: wheel torques held (2)
STAGE_X, STAGE_XS, STAGE_ACC = 0, 5, 10
STAGE_HALF, STAGE_TAN, STAGE_COS, STAGE_SIN, STAGE_U = 15, 16, 17, 18, 19
STAGE_ROWS = 21


@numba.njit(cache=True)
def period_start(robot: np.ndarray, u: np.ndarray, buf: np.ndarray) -> None:
    """The robots ``robot`` ``(5, E)`` into the stage buffer ``buf`` (rows ``STAGE_*``, one
    contiguous row per component: the stages then run as loops the compiler vectorises),
    half their headings and the wheel torques ``u`` ``(E, 2)`` held over the period."""
    n = robot.shape[1]
    for j in range(5):
        for i in range(n):
            buf[STAGE_X + j, i] = robot[j, i]
    for i in range(n):
        buf[STAGE_HALF, i] = 0.5 * robot[2, i]
    for c in range(2):
        for i in range(n):
            buf[STAGE_U + c, i] = u[i, c]


@numba.njit(cache=True, inline="always")
def _slope(stage: int, acc: np.ndarray, i: int, k: float) -> float:
    """The RK4 combination of the slopes after stage ``stage``'s ``k`` (``k1``, then
    ``+ 2 k2``, ``+ 2 k3``, ``+ k4``, :func:`~mrenvs.core.integrator.rk4_step`'s order),
    written to ``acc[i]`` and returned."""
    if stage == 0:
        a = k
    elif stage < 3:
        a = acc[i] + 2.0 * k
    else:
        a = acc[i] + k
    acc[i] = a
    return a


@numba.njit(cache=True, inline="always")
def _component(stage: int, h: float, buf: np.ndarray, j: int, i: int, k: float) -> None:
    """Stage ``stage``'s slope ``k`` of component ``j`` of env ``i``: into the RK4 combination,
    then the next stage's state (stages 0-2) or the step's result (stage 3, into ``x``)."""
    a = _slope(stage, buf[STAGE_ACC + j], i, k)
    if stage < 3:
        buf[STAGE_XS + j, i] = buf[STAGE_X + j, i] + (0.5 * h if stage < 2 else h) * k
    else:
        buf[STAGE_X + j, i] = a * (h / 6.0) + buf[STAGE_X + j, i]


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def rk4_stage(stage: int, h: float, buf: np.ndarray, gains: np.ndarray, robot: np.ndarray, last: bool,
              bound: float, left: np.ndarray) -> None:
    """Stage ``stage`` (0-3) of one RK4 step of size ``h`` of the robots in the stage buffer
    ``buf`` (rows ``STAGE_*``, :func:`period_start`; ``STAGE_TAN`` the tangent of half the
    stage's heading).

    The stage's state is ``x`` (stage 0) or ``xs``. The slope ``k`` (eq. 3) goes into the
    combination (:func:`_slope`); stages 0-2 write the next stage's state into ``xs``, stage 3
    ``x + h/6 acc`` into ``x``, and half the new heading into ``STAGE_HALF``. With ``last``
    (the period's last step) stage 3 writes ``x`` into ``robot`` ``(5, E)`` where every
    component is within the envelope ``bound``, and flags the other envs in ``left`` (their
    ``robot`` stays the period's start, :func:`mrenvs.core.envelope.keep_inside`).

    ``gains``: ``(a_v, a_w, b_v, b_w, c_v, c_w)`` of the rate pair
    (``DynamicUnicycle._pair_gains``), then ``m_v``, ``m_w`` of the input terms
    (``DynamicUnicycle.drive``). One component at a time over the batch."""
    a0, a1, b0, b1, c0, c1 = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    m_v, m_w = gains[6], gains[7]
    n = robot.shape[1]
    src = STAGE_X if stage == 0 else STAGE_XS
    for i in range(n):
        cos, sin = cos_sin_half(buf[STAGE_TAN, i])
        buf[STAGE_COS, i], buf[STAGE_SIN, i] = cos, sin
    for i in range(n):
        _component(stage, h, buf, 0, i, buf[src + 3, i] * buf[STAGE_COS, i])    # x' = v cos(phi)
    for i in range(n):
        _component(stage, h, buf, 1, i, buf[src + 3, i] * buf[STAGE_SIN, i])    # y' = v sin(phi)
    for i in range(n):
        _component(stage, h, buf, 2, i, buf[src + 4, i])                        # phi' = omega
    for i in range(n):  # (one loop: each reads the stage's v and omega, which stages 1-2 replace)
        v, w, u1, u2 = buf[src + 3, i], buf[src + 4, i], buf[STAGE_U, i], buf[STAGE_U + 1, i]
        k3 = ((a0 * w + b0) * w - c0 * v) + m_v * (u1 + u2)   # eq. 3, v'
        k4 = ((a1 * w + b1) * v - c1 * w) + m_w * (u1 - u2)   # eq. 3, omega'
        _component(stage, h, buf, 3, i, k3)
        _component(stage, h, buf, 4, i, k4)
    row = STAGE_XS + 2 if stage < 3 else STAGE_X + 2
    for i in range(n):
        buf[STAGE_HALF, i] = 0.5 * buf[row, i]
    if stage == 3 and last:
        for i in range(n):
            inside = True
            for j in range(5):
                if not abs(buf[STAGE_X + j, i]) <= bound:  # NaN too
                    inside = False
            if inside:
                for j in range(5):
                    robot[j, i] = buf[STAGE_X + j, i]
            else:
                left[i] = True


@numba.njit(cache=True)
def enemy_from_table(t: np.ndarray, dt: float, table: np.ndarray, enemy: np.ndarray,
                     velocity: np.ndarray, heading: np.ndarray, moving: bool) -> bool:
    """The paper's enemy at times ``t`` from ``table`` ``(K, 8)`` (columns ``t, x_d, y_d,
    phi_d, v_d, w_d, cos phi_d, sin phi_d`` at ``t = k dt``): ``enemy`` ``(E, 3)``,
    ``velocity`` ``(E, 2)`` (when ``moving``: the command changes, Example 2) and
    ``heading`` ``(2, E)``. False (nothing written past the first miss) when a time is not
    on the table's grid."""
    rows = table.shape[0]
    for i in range(t.shape[0]):
        k = int(np.rint(t[i] / dt))
        if k < 0 or k >= rows or table[k, 0] != t[i]:
            return False
        enemy[i, 0], enemy[i, 1], enemy[i, 2] = table[k, 1], table[k, 2], table[k, 3]
        if moving:
            velocity[i, 0], velocity[i, 1] = table[k, 4], table[k, 5]
        heading[0, i], heading[1, i] = table[k, 6], table[k, 7]
    return True


@numba.njit(cache=True, error_model="numpy")
def theta_and_decay(t: np.ndarray, dt: float, table: np.ndarray, e_omega: np.ndarray, robot: np.ndarray,
                    enemy: np.ndarray, theta: np.ndarray, half: np.ndarray, decay: np.ndarray) -> bool:
    """``theta = e_omega + phi - phi_d`` (eq. 28) of the robots ``robot`` ``(5, E)`` and the
    enemies ``enemy`` ``(E, 3)``, half of it into ``half``, and the funnel's decay
    ``e^{-mu t}`` (eq. 14) at times ``t`` from ``table`` ``(K, 2)`` (columns ``t, e^{-mu t}``
    at ``t = k dt``) into ``decay``; False (``decay`` not all written) when a time is not on
    the table's grid."""
    rows, on_grid = table.shape[0], True
    for i in range(t.shape[0]):
        theta[i] = (e_omega[i] + robot[2, i]) - enemy[i, 2]
        half[i] = theta[i] * 0.5
        k = int(np.rint(t[i] / dt))
        if k < 0 or k >= rows or table[k, 0] != t[i]:
            on_grid = False
        else:
            decay[i] = table[k, 1]
    return on_grid


@numba.njit(cache=True, error_model="numpy")
def geometry_offsets(robot: np.ndarray, enemy: np.ndarray, tan_half: np.ndarray, record: np.ndarray,
                     cols: np.ndarray, xt: np.ndarray, yt: np.ndarray) -> None:
    """Eqs. 5-6 into ``record`` (rows ``cols``, see :func:`sample_record`): the offset
    ``(x_d - x, y_d - y)``, ``cos phi``, ``sin phi``, ``e_v``; ``x~``, ``y~`` into ``xt``,
    ``yt`` (for NumPy's ``arctan2``). ``robot`` ``(5, E)``."""
    # the row indices, gains and bounds as locals: loaded once, not after every store
    row_0, row_1, row_2, row_3, row_4 = cols[0], cols[1], cols[2], cols[3], cols[4]
    for i in range(robot.shape[1]):
        dx = enemy[i, 0] - robot[0, i]
        dy = enemy[i, 1] - robot[1, i]
        c, s = cos_sin_half(tan_half[i])
        record[row_0, i], record[row_1, i] = dx, dy
        record[row_2, i], record[row_3, i] = c, s
        xt[i] = c * dx + s * dy                                  # eq. 5
        yt[i] = c * dy - s * dx
        record[row_4, i] = math.hypot(dx, dy)                  # eq. 6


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
    for i in range(t.shape[0]):
        ti = t[i]
        # ---- record (write_geometry) ----
        e_v = record[row_4, i]
        e_w = record[row_5, i]
        c_t, s_t = cos_sin_half(theta_tan[i])
        record[row_7, i], record[row_8, i] = c_t, s_t
        z_v = e_v - 1.0                                            # eq. 11 (E_bar_v = 1)
        z_w = e_w - 0.0                                            # (E_bar_w = 0)
        record[row_9, i], record[row_10, i] = z_v, z_w
        funnel, h_v, h_w = _envelopes(record, i, row_11, row_12, row_13, row_14, z_v, z_w, decay[i], ppf_0,
                                      ppf_1, band_low, band_high)
        record[row_15, i], record[row_16, i] = robot[3, i], robot[4, i]
        record[row_17, i], record[row_18, i] = velocity[i, 0], velocity[i, 1]
        record[row_19, i], record[row_19 + 1, i] = channels[i, 0], channels[i, 1]
        record[row_20, i], record[row_21, i] = cos_d[i], sin_d[i]
        record[row_22, i] = ti
        # ---- band, failure (failure_code) ----
        out_v = not h_v > 0
        out_w = not h_w > 0
        out_band = out_v or out_w
        outside[0, i], outside[1, i], outside[2, i] = out_v, out_w, out_band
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
        # ---- torques ----
        u1, u2 = u[i, 0], u[i, 1]
        sq = u1 ** 2 + u2 ** 2
        u_sq[i] = sq
        change = abs(u1 - u_prev[i, 0]) + abs(u2 - u_prev[i, 1])
        u_prev[i, 0], u_prev[i, 1] = u1, u2
        a1, a2 = abs(u1), abs(u2)
        if limit > 0:
            at_limit[i] = a1 >= limit or a2 >= limit
        scratch[0, i], scratch[1, i] = maximum(a1, a2), change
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
        out_v = not h_v > 0
        out_w = not h_w > 0
        out_band = out_v or out_w
        outside[0, i], outside[1, i], outside[2, i] = out_v, out_w, out_band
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


@numba.njit(cache=True, inline="always")
def _rounded(x: float) -> float:
    """``np.round(x, 9)`` (NumPy: ``rint(x * 10^9) / 10^9``), NaN where not finite."""
    r = np.rint(x * 1e9) / 1e9
    return r if math.isfinite(r) else np.nan


@numba.njit(cache=True, error_model="numpy")
def summary_block(ids: np.ndarray, t: np.ndarray, dt: float, failed: np.ndarray, stat: np.ndarray,
                  counts: np.ndarray, first: np.ndarray, e_v: np.ndarray, e_omega: np.ndarray,
                  sent: np.ndarray, longest: np.ndarray, shortest: np.ndarray, floats: np.ndarray,
                  ints: np.ndarray) -> None:
    """The numeric columns of the episode summaries of the envs ``ids``
    (``Dislodging.summary_columns``): ``floats`` rows in the order of ``SUMMARY_FLOATS``,
    ``ints`` of ``SUMMARY_COUNTS`` (the task's), from the statistics (``stat``, ``counts``:
    rows of ``COMPILED_STATS``), the first sample (``first``: rows of ``FIRST_LAYOUT``), the
    last sample (``e_v``, ``e_omega``) and the link's counts and intervals (``(2, E)``)."""
    for m in range(ids.shape[0]):
        i = ids[m]
        end = stat[3, i] if failed[i] else t[i]  # the time of the last sample
        samples = np.int64(np.rint(end / dt))    # the steps (time-triggered transmissions)
        per_sample = max(samples, 1)
        n_after = counts[2, i]
        per_after = max(n_after, 1)
        out_band = counts[0, i] + np.int64(first[2, i])
        out_funnel = counts[1, i] + np.int64(first[3, i])
        sent_v, sent_w = sent[0, i], sent[1, i]
        end_next = end + dt
        # enter-and-stay time of H_i: 0 if never outside it, NaN (None) if outside at the end
        since_v = maximum(stat[4, i], first[4, i])
        since_w = maximum(stat[5, i], first[5, i])
        tc_v = np.nan if since_v == end_next else since_v
        tc_w = np.nan if since_w == end_next else since_w
        rounded = (stat[3, i], fmin(stat[0, i], first[0, i]), fmax(stat[1, i], first[0, i]),
                   fmax(stat[2, i], first[1, i]), tc_v, tc_w, maximum(tc_v, tc_w), e_v[i], e_omega[i],
                   longest[0, i], longest[1, i], shortest[0, i], shortest[1, i])
        for r in range(13):
            floats[r, m] = _rounded(rounded[r])
        if n_after == 0:  # no sample after the grace period: None
            for r in range(13, 18):
                floats[r, m] = np.nan
        else:
            floats[13, m] = math.sqrt(stat[12, i] / per_after)   # rms_z_v
            floats[14, m] = math.sqrt(stat[13, i] / per_after)   # rms_z_omega
            floats[15, m] = stat[14, i]                          # max_abs_z_v
            floats[16, m] = stat[15, i]                          # max_abs_z_omega
            floats[17, m] = stat[11, i] / per_after              # mean_e_v
        floats[18, m] = t[i]
        floats[19, m], floats[20, m] = stat[10, i], stat[6, i]   # safety_cost, effort
        floats[21, m], floats[22, m] = stat[7, i], stat[8, i]    # max_abs_torque, torque_variation
        floats[23, m] = out_band * dt
        floats[24, m] = out_funnel * dt
        if samples > 0:  # the fraction of the time-triggered count saved
            floats[25, m] = 1 - np.float64(sent_v) / per_sample
            floats[26, m] = 1 - np.float64(sent_w) / per_sample
            floats[27, m] = 1 - 0.5 * (sent_v + sent_w) / per_sample
            floats[28, m] = stat[9, i] / per_sample
        else:
            floats[25, m] = floats[26, m] = floats[27, m] = floats[28, m] = 0.0
        ints[0, m], ints[1, m], ints[2, m] = out_band, out_funnel, sent_v
        ints[3, m], ints[4, m], ints[5, m] = sent_w, sent_w, samples


@numba.njit(cache=True, error_model="numpy")
def reward(z_v: np.ndarray, z_omega: np.ndarray, u_sq: np.ndarray, failed: np.ndarray,
           transmitted: np.ndarray, t: np.ndarray, scale_v: float, scale_omega: float,
           effort_weight: float, u_ref_sq: float, step_dt: float, comm_weight: float,
           failure_penalty: float, version: int, bound: float, horizon_steps: float,
           out: np.ndarray) -> None:
    """The pursuer's reward (``Dislodging.reward``) into ``out``: the tracking and effort
    cost over the step, the transmissions (``comm_weight > 0``), then by ``version``

    * 0: the failure penalty; NaN reads ``-failure_penalty``, the reward is bounded below by
      ``-1e6``;
    * 1: NaN and ``-inf`` read ``-bound`` (``W``, ``Dislodging.step_cost_bound``), the cost is
      capped at ``W``, the failing step ``k`` charged ``failure_penalty`` and
      ``max(H - k + 1, 1) W`` (:func:`mrenvs.core.failure_cost.failure_cost`, ``H``
      ``horizon_steps``, ``k`` from ``t``)."""
    big = np.finfo(np.float64).max
    for i in range(z_v.shape[0]):
        track = (z_v[i] / scale_v) ** 2 + (z_omega[i] / scale_omega) ** 2
        r = -(track + effort_weight * (u_sq[i] / u_ref_sq)) * step_dt
        if comm_weight != 0.0:
            sent = (1.0 if transmitted[i, 0] else 0.0) + (1.0 if transmitted[i, 1] else 0.0)
            r = r - comm_weight * sent
        lost = 1.0 if failed[i] else 0.0
        if version == 0:
            r = r - failure_penalty * lost
            r = _finite(r, -failure_penalty, big, -1e6)
            out[i] = maximum(r, -1e6)
        else:
            r = maximum(_finite(r, -bound, big, -bound), -bound)
            cost = maximum((horizon_steps - np.rint(t[i] / step_dt)) + 1.0, 1.0) * bound if failed[i] else 0.0
            out[i] = (r - failure_penalty * lost) - cost


@numba.njit(cache=True, error_model="numpy")
def metrics_block(record: np.ndarray, cols: np.ndarray, outside_band: np.ndarray,
                  transmitted: np.ndarray, u: np.ndarray, at_limit: np.ndarray, radius: np.ndarray,
                  out: np.ndarray) -> None:
    """The per-step metrics (``Dislodging.metrics``) as the rows of ``out`` ``(14, E)``:
    ``e_v, e_omega, z_v, z_omega, funnel_margin, band_margin, band_violation, outside_band,
    transmit_v, transmit_omega, u1, u2, at_limit, wheel_radius``, non-finite values as
    ``np.nan_to_num`` makes them."""
    big = np.finfo(np.float64).max
    row_4, row_5, row_9, row_10, row_12 = cols[4], cols[5], cols[9], cols[10], cols[12]
    row_14 = cols[14]
    for i in range(out.shape[1]):
        band_margin = record[row_14, i]
        values = (record[row_4, i], record[row_5, i], record[row_9, i], record[row_10, i],
                  record[row_12, i], band_margin, maximum(-band_margin, 0.0),
                  1.0 if outside_band[i] else 0.0, 1.0 if transmitted[i, 0] else 0.0,
                  1.0 if transmitted[i, 1] else 0.0, u[i, 0], u[i, 1], 1.0 if at_limit[i] else 0.0,
                  radius[i])
        for r in range(14):
            out[r, i] = _finite(values[r], 0.0, big, -big)


@numba.njit(cache=True, error_model="numpy")
def received_torques(command: np.ndarray, t: np.ndarray, held: np.ndarray, last_time: np.ndarray,
                     longest: np.ndarray, shortest: np.ndarray, count: np.ndarray, started: np.ndarray,
                     transmitted: np.ndarray, channels: np.ndarray, u: np.ndarray, limit: float) -> None:
    """``Dislodging.apply_action`` on an ideal channel: the link log of
    :class:`mrenvs.network.triggers.ChangeDetector` (a channel transmits when its value
    changes; rows ``(2, E)``), the received torques ``channels`` ``(E, 2)`` and the wheel
    torques ``u`` (eq. 61, clipped to ``limit``; ``<= 0``: no limit)."""
    for i in range(command.shape[0]):
        for c in range(2):
            value = command[i, c]
            fire = (not started[i]) or value != held[c, i]
            transmitted[c, i] = fire
            if fire:
                interval = t[i] - last_time[c, i]
                if math.isfinite(interval):
                    longest[c, i] = fmax(longest[c, i], interval)
                    shortest[c, i] = fmin(shortest[c, i], interval)
                last_time[c, i] = t[i]
                held[c, i] = value
                count[c, i] += 1
            channels[i, c] = value
        started[i] = True
        u1 = (command[i, 0] + command[i, 1]) * 0.5
        u2 = (command[i, 0] - command[i, 1]) * 0.5
        if limit > 0:
            u1 = minimum(maximum(u1, -limit), limit)
            u2 = minimum(maximum(u2, -limit), limit)
        u[i, 0], u[i, 1] = u1, u2

