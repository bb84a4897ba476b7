"""Small batched linear algebra that stays bit-identical across batch sizes."""

from __future__ import annotations

import numpy as np


def small_matvec(v: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """``out[..., n, :] = v[..., n, :] @ maps[n]`` for a short ``v`` axis, term by term.

    ``v`` is ``(..., N, k)`` and ``maps`` ``(N, k, m)``. For the tiny matrices of the
    tasks (k, m <= 6) elementwise products beat ``einsum``/``matmul`` on large
    batches, and every row's result is independent of the batch size (a BLAS
    product may round differently for different shapes), which keeps row ``i`` of a
    batch bit-identical to a single env.
    """
    out = v[..., 0, None] * maps[:, 0]
    for i in range(1, v.shape[-1]):
        out = out + v[..., i, None] * maps[:, i]
    return out


#: Up to this many rows (outputs) NumPy's own reduction is cheaper than the elementwise loop.
SMALL_REDUCTION = 16


def reduce_short_axis(ufunc: np.ufunc, x: np.ndarray, axis: int | tuple[int, ...] = -1) -> np.ndarray:
    """``ufunc.reduce(x, axis)`` for a short ``axis`` (a handful of agents or coordinates).

    NumPy reduces a short innermost axis one row at a time, which on a large batch is
    5-10x slower than the same reduction written as ``len(axis) - 1`` elementwise
    calls over the whole batch. Sums combine the elements in index order, row by row,
    so they do not depend on the batch size (NumPy's own sum associates differently);
    min, max, and, or are exact either way and use NumPy's reduction when there are only
    a few rows (a single env), where its single call is cheaper. A tuple of adjacent axes
    is reduced as one.
    """
    if isinstance(axis, tuple):
        first = min(a % x.ndim for a in axis)
        x = x.reshape(x.shape[:first] + (-1,) + x.shape[first + len(axis):])
        axis = first
    axis = axis % x.ndim
    n = x.shape[axis]
    if ufunc is not np.add and n > 2 and x.size <= SMALL_REDUCTION * n:
        return ufunc.reduce(x, axis=axis)
    lead = (slice(None),) * axis
    if n == 1:
        return x[lead + (0,)].copy()
    out = ufunc(x[lead + (0,)], x[lead + (1,)])
    for k in range(2, n):
        ufunc(out, x[lead + (k,)], out=out)
    return out


def stack_last(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.stack(arrays, axis=-1)`` for equal-shape 1-D arrays, as one C-level copy and a
    transposed copy (np.stack does per-array Python work: 9 us for 13 single values here,
    2 us this way; 24 vs 11 us for 13 columns of 1024)."""
    return np.ascontiguousarray(np.array(arrays, dtype=float).T)
