"""A fixed sensing delay (``obs_channel["delay"]``): every observation is ``d`` env steps old.

Setting: a whole number of env steps ``d`` (0: off). The policy reads at step ``k`` what the
sensors measured at step ``k - d``; in the first ``d`` steps of an episode, what they measured
at its start. :class:`History` is the ring of past observations it reads from (the other
delaying effects read it too).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.layout import Layout
from ._settings import steps


class History:
    """The last ``depth + 1`` observations ``(E, N, width)`` of every env, the newest at
    :attr:`now`; a reset fills a row's whole ring with its first observation."""

    def __init__(self, depth: int, num_envs: int, n_agents: int, width: int) -> None:
        self.size = depth + 1
        self.ring = np.zeros((self.size, num_envs, n_agents, width))
        self.now = 0
        self._rows = np.arange(num_envs)[:, None]
        self._agents = np.arange(n_agents)[None, :]

    def reset(self, env_ids: np.ndarray, x: np.ndarray) -> None:
        self.ring[:, env_ids] = x[env_ids]

    def push(self, x: np.ndarray) -> None:
        self.now = (self.now + 1) % self.size
        self.ring[self.now] = x

    def read(self, age: int | np.ndarray) -> np.ndarray:
        """The observation ``age`` env steps old: one age, or one per ``(env, agent)``."""
        slot = (self.now - age) % self.size
        if np.ndim(slot) == 0:
            return self.ring[slot].copy()
        return self.ring[slot, self._rows, self._agents]


class Delay(ObservationEffect):
    key = "delay"
    order = 50
    needs_input = True

    @classmethod
    def parse(cls, value: Any, name: str) -> int | None:
        return steps(value, name)

    def __init__(self, setting: int, layout: Layout, num_envs: int, n_agents: int, name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        self.history = History(setting, num_envs, n_agents, layout.width)

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], x: np.ndarray) -> None:
        self.history.reset(env_ids, x)

    def step(self, x: np.ndarray) -> None:
        self.history.push(x)

    def output(self, x: np.ndarray) -> np.ndarray:
        return self.history.read(self.setting)
