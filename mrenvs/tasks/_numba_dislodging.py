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
* :func:`geometry_offsets`, :func:`sample_record` (:mod:`mrenvs.tasks._numba_dislodging_record`,
  with the first sample's kernels): the record of a sample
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
from ._numba_dislodging_record import first_offsets, first_record, first_theta, sample_record
from ._numba_dislodging_starts import (
    _finite,
    cost_block,
    drawn_starts,
    restart_rows,
    robots_behind_enemy,
    saturated_observation,
)

# (the kernels of the record, the reset and the observation, re-exported: :func:`kernels` loads
# this module)
__all__ = ["cost_block", "drawn_starts", "first_offsets", "first_record", "first_theta", "restart_rows",
           "robots_behind_enemy", "sample_record", "saturated_observation"]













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
    """The per-step metrics (``Dislodging.metrics``) of the ``E`` envs (``radius`` ``(E,)``)
    as the rows of ``out`` (``(14, >= E)``): ``e_v, e_omega, z_v, z_omega, funnel_margin,
    band_margin, band_violation, outside_band, transmit_v, transmit_omega, u1, u2, at_limit,
    wheel_radius``, non-finite values as ``np.nan_to_num`` makes them. A row at a time (loops
    the compiler vectorises, over C-contiguous buffers)."""
    big = np.finfo(np.float64).max
    n = radius.shape[0]
    for r, row in enumerate((cols[4], cols[5], cols[9], cols[10], cols[12], cols[14])):
        for i in range(n):
            out[r, i] = _finite(record[row, i], 0.0, big, -big)
    row = cols[14]
    for i in range(n):
        out[6, i] = _finite(maximum(-record[row, i], 0.0), 0.0, big, -big)
    for i in range(n):
        out[7, i] = 1.0 if outside_band[i] else 0.0
    for i in range(n):
        out[12, i] = 1.0 if at_limit[i] else 0.0
    for c in range(2):
        for i in range(n):
            out[8 + c, i] = 1.0 if transmitted[i, c] else 0.0
        for i in range(n):
            out[10 + c, i] = _finite(u[i, c], 0.0, big, -big)
    for i in range(n):
        out[13, i] = _finite(radius[i], 0.0, big, -big)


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

