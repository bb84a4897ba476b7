"""Batched running statistics used by the tasks' episode summaries."""

from __future__ import annotations

from typing import Any

import numpy as np


class SettlingTime:
    """First time after which an error stays below ``threshold``.

    Tracks, per element, the last time the error was at or above the threshold;
    the settling time is that instant (0 if it never was), and ``nan`` ("never")
    while the error is still above it.
    """

    def __init__(self, threshold: float, shape: tuple[int, ...]) -> None:
        self.threshold = threshold
        self.last_above = np.zeros(shape)
        self.above_now = np.zeros(shape, dtype=bool)

    def reset(self, env_ids: np.ndarray) -> None:
        self.last_above[env_ids] = 0.0
        self.above_now[env_ids] = False

    def update(self, error: np.ndarray, t: np.ndarray, rows: Any = slice(None)) -> None:
        """Record ``error`` (already restricted to ``rows``) at times ``t`` (per env)."""
        above = error >= self.threshold
        t_b = t.reshape(t.shape + (1,) * (error.ndim - t.ndim))
        self.last_above[rows] = np.where(above, t_b, self.last_above[rows])
        self.above_now[rows] = above

    def value(self) -> np.ndarray:
        return np.where(self.above_now, np.nan, self.last_above)
