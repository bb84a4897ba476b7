"""Planar geometry shared by the mobile-robot tasks."""

from __future__ import annotations

import numpy as np


def pairwise_distances(points: np.ndarray) -> np.ndarray:
    """Distances between every pair of points ``(E, K, 2) -> (E, K, K)``, ``inf`` on the diagonal.

    Written on the coordinate planes: several times faster than ``hypot`` of a strided
    ``(E, K, K, 2)`` difference.
    """
    x, y = points[..., 0], points[..., 1]
    dx = x[:, :, None] - x[:, None, :]
    dy = y[:, :, None] - y[:, None, :]
    pair = np.sqrt(dx * dx + dy * dy)
    k = points.shape[1]
    pair[:, np.arange(k), np.arange(k)] = np.inf
    return pair
