"""numba kernels of dislodging's reset and observation (see :mod:`mrenvs.tasks._numba_dislodging`).

* :func:`restart_rows`: the rows of the envs that restart, but their robots;
* :func:`drawn_starts`, :func:`robots_behind_enemy`: the random starts of
  :func:`mrenvs.tasks.dislodging_scenario.random_initial_states`, the unit draws taken
  through the PCG64 bit generators' ctypes interface (NumPy's documented way to draw from a
  ``Generator``'s stream in numba; the fill of ``Generator.random``), the heading's ``cos``
  and ``sin`` NumPy's, between the two kernels;
* :func:`saturated_observation`: the observation as ``BatchedSim.observe`` saturates it;
* :func:`cost_block`: the safety cost.

The same floating-point operations in the same order as the NumPy reference, so the same bits.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _finite(x: float, nan: float, posinf: float, neginf: float) -> float:
    """``np.nan_to_num`` of one value."""
    if x != x:
        return nan
    if x == np.inf:
        return posinf
    if x == -np.inf:
        return neginf
    return x


@numba.njit(cache=True)
def drawn_starts(next_double: Any, rows: np.ndarray, states: np.ndarray, low: np.ndarray, span: np.ndarray,
                 out: np.ndarray, heading: np.ndarray) -> None:
    """Row ``k`` of ``out``: ``low + span * u`` of the unit draws ``u`` of the bit generator
    of env ``rows[k]``, whose state lies at ``states[rows[k]]`` (``next_double``, its
    ``ctypes.next_double``, once per entry in order: ``Generator.random(out=row)``;
    ``Generator.uniform``'s map); ``heading[k]``: the draws' ``phi + e_w``."""
    for k in range(rows.shape[0]):
        state = states[rows[k]]
        for j in range(out.shape[1]):
            out[k, j] = low[j] + span[j] * next_double(state)
        heading[k] = out[k, 2] + out[k, 1]


@numba.njit(cache=True)
def robots_behind_enemy(rows: np.ndarray, draw: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                        enemy: np.ndarray, robot: np.ndarray) -> None:
    """The robots ``robot[rows]`` ``(x, y, phi, v, w)`` from the draws ``(e_v, e_w, phi, v, w)``
    and ``cos``, ``sin`` of ``phi + e_w``: ``p_d - e_v (cos, sin)``
    (``dislodging_scenario._robot_behind_enemy``)."""
    for k in range(rows.shape[0]):
        i, e_v = rows[k], draw[k, 0]
        robot[i, 0] = enemy[0] - e_v * cos[k]
        robot[i, 1] = enemy[1] - e_v * sin[k]
        robot[i, 2], robot[i, 3], robot[i, 4] = draw[k, 2], draw[k, 3], draw[k, 4]


@numba.njit(cache=True)
def restart_rows(env_ids: np.ndarray, enemy_start: np.ndarray, enemy_vel0: np.ndarray, radius0: float,
                 enemy: np.ndarray, enemy_vel: np.ndarray, channels: np.ndarray, u: np.ndarray,
                 u_sq: np.ndarray, u_prev: np.ndarray, radius: np.ndarray, at_limit: np.ndarray,
                 held: np.ndarray, last_time: np.ndarray, longest: np.ndarray, shortest: np.ndarray,
                 sent: np.ndarray, started: np.ndarray, transmitted: np.ndarray,
                 stat: np.ndarray, stat_start: np.ndarray, counts: np.ndarray, count_start: np.ndarray,
                 active: np.ndarray) -> None:
    """``Dislodging._restart`` of the rows ``env_ids``: the enemy at its start with its first
    command, nothing received or applied, no torques before (NaN), the nominal wheel radius,
    no torque at the limit; the link forgets them (``ChangeDetector.reset``: the rows
    ``(C, E)`` of the held value at 0, of the last transmission time and the longest and
    shortest interval at NaN, no transmission); the statistics ``stat``, ``counts`` at their
    starts (``EpisodeStats.reset``; no rows: they reset themselves), unfrozen."""
    for k in range(env_ids.shape[0]):
        i = env_ids[k]
        for j in range(3):
            enemy[i, j] = enemy_start[j]
        for j in range(2):
            enemy_vel[i, j] = enemy_vel0[j]
            channels[i, j] = 0.0
            u[i, j] = 0.0
            u_prev[i, j] = np.nan
        u_sq[i] = 0.0
        radius[i] = radius0
        at_limit[i] = False
        for c in range(held.shape[0]):
            held[c, i] = 0.0
            last_time[c, i] = longest[c, i] = shortest[c, i] = np.nan
            sent[c, i] = 0
            transmitted[c, i] = False
        started[i] = False
        for r in range(stat_start.shape[0]):
            stat[r, i] = stat_start[r]
        for r in range(count_start.shape[0]):
            counts[r, i] = count_start[r]
        active[i] = True


@numba.njit(cache=True, error_model="numpy")
def saturated_observation(record: np.ndarray, low: np.ndarray, high: np.ndarray, out: np.ndarray) -> None:
    """The observation (the record's first ``out.shape[1]`` rows, ``Dislodging.observe``: NaN
    as 0, infinities as ``+-1e30``) into ``out`` ``(E, obs_dim)`` float32, saturated as
    ``BatchedSim.observe`` does it: cast to float32 (round to nearest), then ``np.maximum``
    with ``low`` and ``np.minimum`` with ``high``. Row by row of the record (contiguous
    reads)."""
    for j in range(out.shape[1]):
        lo, hi = low[j], high[j]
        for i in range(out.shape[0]):
            x = record[j, i]
            if not math.isfinite(x):
                x = _finite(x, 0.0, 1e30, -1e30)
            v = np.float32(x)
            v = lo if v < lo else v     # (no NaN is left)
            out[i, j] = hi if v > hi else v


@numba.njit(cache=True)
def cost_block(t: np.ndarray, grace: float, outside_band: np.ndarray, out: np.ndarray) -> None:
    """The safety cost ``(E, N)`` (``Dislodging.cost``): 1 where ``z`` is outside ``H`` at
    ``t >= grace``, for every agent."""
    for i in range(out.shape[0]):
        c = 1.0 if outside_band[i] and t[i] >= grace else 0.0
        for a in range(out.shape[1]):
            out[i, a] = c

