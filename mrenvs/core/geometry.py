"""Planar geometry shared by the mobile-robot tasks."""

from __future__ import annotations

import numpy as np


def pairwise_squared_distance_planes(points: np.ndarray) -> np.ndarray:
    """Squared distances between every pair of points, batch axis last:
    ``(E, K, 2) -> (K, K, E)``, ``inf`` on the diagonal; exactly symmetric.

    Written on the coordinate planes with the batch axis innermost, so every operation
    runs along the long axis: several times faster than ``hypot`` of a strided
    ``(E, K, K, 2)`` difference, and twice as fast as the same planes as ``(E, K, K)``
    for a few robots in many envs. Callers that need only the nearest neighbour take
    the square root of the minimum (``sqrt`` is monotone and correctly rounded, so that
    is the smallest distance bit for bit).
    """
    x = np.ascontiguousarray(points[..., 0].T)
    y = np.ascontiguousarray(points[..., 1].T)
    dx = x[:, None, :] - x[None, :, :]
    dy = y[:, None, :] - y[None, :, :]
    np.multiply(dx, dx, out=dx)
    np.multiply(dy, dy, out=dy)
    dx += dy
    k = points.shape[1]
    dx[np.arange(k), np.arange(k)] = np.inf
    return dx
