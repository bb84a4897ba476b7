"""Planar geometry shared by the mobile-robot tasks."""

from __future__ import annotations

import numpy as np


def pairwise_squared_distances(points: np.ndarray) -> np.ndarray:
    """Squared distances between every pair of points ``(E, K, 2) -> (E, K, K)``, ``inf`` on
    the diagonal; exactly symmetric.

    Written on the coordinate planes: several times faster than ``hypot`` of a strided
    ``(E, K, K, 2)`` difference. Callers that need only the nearest neighbour take the
    square root of the minimum instead of the whole matrix.
    """
    x, y = points[..., 0], points[..., 1]
    dx = x[:, :, None] - x[:, None, :]
    dy = y[:, :, None] - y[:, None, :]
    pair = dx * dx + dy * dy
    k = points.shape[1]
    pair[:, np.arange(k), np.arange(k)] = np.inf
    return pair


def pairwise_squared_distance_planes(points: np.ndarray) -> np.ndarray:
    """:func:`pairwise_squared_distances` with the batch axis last: ``(E, K, 2) -> (K, K, E)``.

    Every operation then runs along the long batch axis instead of rows of K; about
    twice as fast for a few robots in many envs. Entry ``[i, j, e]`` equals
    ``pairwise_squared_distances(points)[e, i, j]`` bit for bit.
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


def pairwise_distances(points: np.ndarray) -> np.ndarray:
    """Distances between every pair of points ``(E, K, 2) -> (E, K, K)``, ``inf`` on the diagonal."""
    return np.sqrt(pairwise_squared_distances(points))
