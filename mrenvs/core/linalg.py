"""Small batched linear algebra that stays bit-identical across batch sizes."""

from __future__ import annotations

import numpy as np


def small_matvec(v: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """``out[..., n, :] = v[..., n, :] @ maps[n]`` for a short ``v`` axis, term by term.

    ``v`` is ``(..., N, k)`` and ``maps`` ``(N, k, m)``. For the tiny matrices of the
    tasks (k, m <= 6) ``k`` elementwise products over the whole batch replace a batched
    ``matmul`` (:func:`reference_small_matvec`) that NumPy runs matrix by matrix, and the
    terms are summed in index order, so every row's result is independent of the batch size
    (a BLAS product may round differently for different shapes): row ``i`` of a batch
    stays bit-identical to a single env. A large batch is first moved to the innermost axis
    (:data:`BATCH_INNERMOST_ROWS`): the same products and sums, the same bits.
    """
    n, k = v.shape[-2:]
    m = maps.shape[-1]
    rows = v.size // k
    if (rows >= BATCH_INNERMOST_ROWS and k <= 6 and m <= 6 and v.ndim >= 3
            and maps.shape[:2] == (n, k)):
        return _small_matvec_batch_innermost(v, maps)
    out = v[..., 0, None] * maps[:, 0]
    for i in range(1, k):
        out = out + v[..., i, None] * maps[:, i]
    return out


#: From this many rows (batch x ``N``) :func:`small_matvec` moves the batch to the innermost
#: axis first: ``v[..., i, None] * maps[:, i]`` has an innermost axis of length ``m`` (2 or
#: 3), which NumPy loops over a few elements at a time (measured 1.6-2.2x slower at 1024 x 6
#: rows, k = m = 2 or 3; the two transposes cost more than that below ~100 rows).
BATCH_INNERMOST_ROWS = 512


def _small_matvec_batch_innermost(v: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """:func:`small_matvec` with the batch as the innermost axis: the same products, summed
    in the same index order, so the same bits."""
    n, k = v.shape[-2:]
    m = maps.shape[-1]
    planes = np.ascontiguousarray(v.reshape(-1, n * k).T).reshape(n, k, -1)  # (N, k, B)
    coefficients = maps[..., None]                                            # (N, k, m, 1)
    out = np.empty((m, n, planes.shape[-1]), dtype=np.result_type(v, maps))
    for j in range(m):
        acc = np.multiply(planes[:, 0], coefficients[:, 0, j], out=out[j])
        for i in range(1, k):
            acc += planes[:, i] * coefficients[:, i, j]
    return np.ascontiguousarray(out.transpose(2, 1, 0)).reshape(v.shape[:-2] + (n, m))


#: Up to this many rows (outputs) NumPy's own reduction is cheaper than the elementwise loop.
SMALL_REDUCTION = 16


def reduce_short_axis(ufunc: np.ufunc, x: np.ndarray, axis: int | tuple[int, ...] = -1) -> np.ndarray:
    """``ufunc.reduce(x, axis)`` for a short ``axis`` (a handful of agents or coordinates).

    NumPy reduces a short innermost axis one row at a time; written as ``len(axis) - 1``
    elementwise calls, every call runs over the whole batch instead. Sums combine the
    elements in index order, ``((x_0 + x_1) + x_2) + ...``, row by row, so they do not
    depend on the batch size (NumPy's own sum associates differently and agrees to
    rounding only, :func:`reference_reduce_short_axis`); min, max, and, or are exact
    either way and use NumPy's reduction when there are only a few rows (a single env),
    where one call has less fixed cost. A tuple of adjacent axes is reduced as one.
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
    """``np.stack(arrays, axis=-1)`` (:func:`reference_stack_last`) for equal-shape 1-D float
    arrays, bit for bit: one C-level copy into ``(k, n)`` and one transposed copy, where
    ``np.stack`` does Python-level work per array (it matters for many short columns)."""
    return np.ascontiguousarray(np.array(arrays, dtype=float).T)


# ---- the plain forms the kernels above replace (tests/test_kernels.py compares them) ----
def reference_small_matvec(v: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """:func:`small_matvec` as a batched matrix product, ``out[..., n, :] = v[..., n, :] @ maps[n]``
    (equal to rounding: BLAS may sum the ``k`` products in another order)."""
    return (v[..., :, None, :] @ maps)[..., 0, :]


def reference_reduce_short_axis(ufunc: np.ufunc, x: np.ndarray,
                                axis: int | tuple[int, ...] = -1) -> np.ndarray:
    """:func:`reduce_short_axis` as NumPy's own reduction, ``ufunc.reduce(x, axis)``."""
    return ufunc.reduce(x, axis=axis)


def reference_stack_last(arrays: list[np.ndarray]) -> np.ndarray:
    """:func:`stack_last` as written in NumPy, ``np.stack(arrays, axis=-1)``."""
    return np.stack(arrays, axis=-1)
