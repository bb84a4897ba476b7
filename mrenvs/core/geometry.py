"""Planar geometry shared by the mobile-robot tasks."""

from __future__ import annotations

import numpy as np


def pairwise_squared_distance_planes(points: np.ndarray) -> np.ndarray:
    """Squared distances between every pair of points, batch axis last:
    ``(E, K, 2) -> (K, K, E)``, ``inf`` on the diagonal; exactly symmetric.

    ``d2[i, j, e] = (x_i - x_j)^2 + (y_i - y_j)^2`` of env ``e``, the same floats as the
    plain form :func:`reference_pairwise_squared_distance` (transposed). Written on the
    coordinate planes with the batch axis innermost, so that every operation runs along
    the long, contiguous axis (a few robots in many envs), in place, instead of over a
    strided ``(E, K, K, 2)`` difference. Callers that need only the nearest neighbour take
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


def reference_pairwise_squared_distance(points: np.ndarray) -> np.ndarray:
    """The plain form of :func:`pairwise_squared_distance_planes`, batch axis first:
    ``d2[e, i, j] = ||p_i - p_j||^2`` for ``points (E, K, 2)``, ``inf`` on the diagonal."""
    diff = points[:, :, None, :] - points[:, None, :, :]
    d2 = (diff**2).sum(axis=-1)
    k = points.shape[1]
    d2[:, np.arange(k), np.arange(k)] = np.inf
    return d2
