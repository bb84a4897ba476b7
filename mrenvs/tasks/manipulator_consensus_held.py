"""The input manipulator consensus holds over a control period, compiled with numba: the
hysteresis quantizer (eq. 6) and what the statistics take of the held torque, in one pass
over the batch.

:func:`held_input` gives the values of the NumPy form of
:meth:`~mrenvs.tasks.manipulator_consensus.ManipulatorConsensus.before_period` bit for
bit: :meth:`mrenvs.network.quantizers.HysteresisQuantizer.__call__` channel by channel
(its level index ``m``, sign ``s``, output and switch count advanced as there; the
ladder's counts ``#{k: U_k < |u|}`` and ``#{k: D_k < |u|}`` by a binary search of the
tables, which is what its :class:`~mrenvs.network.quantizers.LogBuckets` equal, a NaN
counting above every threshold), the effort ``|Q(u)|^2`` summed in index order, and the
maxima (which keep a NaN, as ``np.maximum``) and flags over each env's channels.
tests/test_kernels_arm_step.py compares the two.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _count_below(padded: np.ndarray, x: float, bits: int, shift: int, first_key: int,
                 base: np.ndarray) -> int:
    """``np.searchsorted(table, x, side="left")`` for ``x >= 0`` whose IEEE bits are
    ``bits``: the thresholds strictly below ``x`` (all of them for a NaN, which sorts last);
    ``padded`` is the table with ``+inf`` after it.

    A non-negative double's bits, read as an integer, grow with its value, so their top bits
    (``bits >> shift``) bucket ``x`` and the thresholds alike: every threshold in a lower
    bucket is below ``x``, every one in a higher bucket above it. ``base[k]`` counts the
    thresholds below bucket ``first_key + k`` (the first and last entries: below and above
    the table; a NaN's bits are above every number's); the comparisons with those sharing
    ``x``'s bucket (at most one, by the choice of ``shift``) finish the count. Exact, and
    without a branch that depends on ``x`` in the usual case."""
    key = min(max((bits >> shift) - first_key, 0), base.shape[0] - 1)
    c = base[key]
    c += padded[c] < x
    while padded[c] < x:  # a second threshold in the bucket (none for the usual ladders)
        c += 1
    return c


@numba.njit(cache=True, inline="always")
def _sign(x: float) -> float:
    """``np.sign``: +-1, 0.0 for either zero, NaN for NaN."""
    s = (1.0 if x > 0 else 0.0) - (1.0 if x < 0 else 0.0)
    return x if x != x else s


@numba.njit(cache=True, error_model="numpy")
def held_input_kernel(command: np.ndarray, command_bits: np.ndarray, quantize: bool, m_old: np.ndarray,
                      s_old: np.ndarray, out_old: np.ndarray, switches: np.ndarray, levels: np.ndarray,
                      up: np.ndarray, down: np.ndarray, shift: int, keys: np.ndarray, up_base: np.ndarray,
                      down_base: np.ndarray, bound: np.ndarray, applied: np.ndarray, m_new: np.ndarray,
                      s_new: np.ndarray, torque: np.ndarray, switched: np.ndarray, effort: np.ndarray,
                      peak: np.ndarray, peak_command: np.ndarray, clipped: np.ndarray) -> None:
    """``command (E, N, 2)`` through the quantizer (state ``m_old, s_old, out_old`` in,
    ``m_new, s_new, torque`` out, ``switches`` counted in place) or, without ``quantize``,
    copied to ``torque``; ``switched = torque != applied`` (the last period's torque);
    ``effort (E, N)``; ``peak, peak_command (E,)`` the largest ``|Q(u)|`` and ``|u|``;
    ``clipped (E,)`` some ``|u| >= bound (1 - 1e-12)`` (``bound (2,)`` per joint).
    ``shift, keys, up_base, down_base``: the buckets of :func:`_count_below` (``keys``: the
    first bucket of ``up``, then of ``down``)."""
    envs, n = command.shape[0], command.shape[1]
    for e in range(envs):
        pk, pc, cl = 0.0, 0.0, False
        for i in range(n):
            sq = 0.0
            for d in range(2):
                u = command[e, i, d]
                mag = np.abs(u)
                bits = command_bits[e, i, d] & 0x7FFFFFFFFFFFFFFF  # |u|'s
                if quantize:
                    sgn = _sign(u)
                    m = m_old[e, i, d]
                    m = 0 if (m > 0) & (sgn != s_old[e, i, d]) else m  # bitwise: no branches
                    m = max(m, _count_below(up, mag, bits, shift, keys[0], up_base))
                    m = min(m, _count_below(down, mag, bits, shift, keys[1], down_base))
                    s = sgn if m > 0 else 0.0
                    q = s * levels[m]
                    switches[e, i, d] += q != out_old[e, i, d]
                    m_new[e, i, d], s_new[e, i, d] = m, s
                else:
                    q = u
                torque[e, i, d] = q
                switched[e, i, d] = q != applied[e, i, d]
                sq = q * q if d == 0 else sq + q * q
                first = (i == 0) & (d == 0)
                aq = np.abs(q)
                # np.maximum: a NaN on either side wins
                pk = aq if first | (aq != aq) | ((pk == pk) & (aq > pk)) else pk
                pc = mag if first | (mag != mag) | ((pc == pc) & (mag > pc)) else pc
                cl = cl | (mag >= bound[d] * (1 - 1e-12))
            effort[e, i] = sq
        peak[e], peak_command[e], clipped[e] = pk, pc, cl


def held_input(task: Any) -> tuple[np.ndarray, ...]:
    """``(torque, switched, effort, peak, peak_command, clipped)`` of ``task``'s command at
    the period's start (advancing its quantizer, if it has one, as a call of it would)."""
    command, quant = task.command, task.quant
    envs, n = command.shape[:2]
    torque, switched = np.empty((envs, n, 2)), np.empty((envs, n, 2), dtype=bool)
    effort, peak, peak_command = np.empty((envs, n)), np.empty(envs), np.empty(envs)
    clipped = np.empty(envs, dtype=bool)
    bound = np.ascontiguousarray(np.broadcast_to(task.act_high, (2,)), dtype=float)
    if quant is None:
        dummy = np.zeros((1, 1, 1))
        none = np.zeros(1, dtype=np.int64)
        held_input_kernel(command, command.view(np.int64), False, dummy.astype(np.int64), dummy, dummy,
                          dummy.astype(np.int64), np.zeros(1), np.ones(1), np.ones(1), 0,
                          np.zeros(2, np.int64), none, none, bound, task.u, dummy.astype(np.int64), dummy,
                          torque, switched, effort, peak, peak_command, clipped)
    else:
        m, s = np.empty_like(quant.m), np.empty_like(quant.s)
        held_input_kernel(command, command.view(np.int64), True, quant.m, quant.s, quant.output,
                          quant.switches, quant.levels, *_buckets(quant), bound, task.u, m, s, torque,
                          switched, effort, peak, peak_command, clipped)
        quant.m, quant.s, quant.output = m, s, torque
    return torque, switched, effort, peak, peak_command, clipped


#: :func:`_buckets` keeps the top 4 of the 52 bits of the mantissa, fewer where the
#: ladder's thresholds span more than this many buckets
MAX_BUCKETS = 1 << 12


def _buckets(quant: Any) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray, np.ndarray]:
    """``(up, down, shift, keys, up_base, down_base)`` of :func:`_count_below` for
    ``quant``'s ladder (its thresholds are positive and sorted; ``up, down`` padded with
    ``+inf``), kept on the quantizer."""
    buckets = quant.__dict__.get("_compiled_buckets")
    if buckets is None:
        tables = [np.ascontiguousarray(t, dtype=np.float64) for t in (quant.up, quant.down)]
        shift = 52 - 4
        while True:
            keys = [t.view(np.int64) >> shift for t in tables]
            if max(int(k[-1] - k[0]) for k in keys) < MAX_BUCKETS:
                break
            shift += 1
        # one bucket below the table and one above it: clipped keys land there
        bases = [np.searchsorted(k, np.arange(k[0] - 1, k[-1] + 2), side="left").astype(np.int64)
                 for k in keys]
        padded = [np.append(t, np.inf) for t in tables]
        buckets = (*padded, shift, np.array([keys[0][0] - 1, keys[1][0] - 1], dtype=np.int64), *bases)
        quant.__dict__["_compiled_buckets"] = buckets
    return buckets


__all__ = ["held_input", "held_input_kernel"]
