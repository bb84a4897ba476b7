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
