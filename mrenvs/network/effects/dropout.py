"""Lost sensor readings (``obs_channel["dropout"]``): a reading that does not arrive leaves the
agent its last one.

Setting: a probability ``p`` (0: off). At every env step each agent's new observation is lost
with probability ``p``, independently, and the agent keeps the last one that arrived (the one
of the episode's start always arrives). The draws come from a generator spawned from each env's
seeded generator at its reset.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.layout import Layout
from ._settings import probability


class Dropout(ObservationEffect):
    key = "dropout"
    order = 40
    needs_input = True

    @classmethod
    def parse(cls, value: Any, name: str) -> float | None:
        return probability(value, name)

    def __init__(self, setting: float, layout: Layout, num_envs: int, n_agents: int, name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        self.held = np.zeros((num_envs, n_agents, layout.width))
        self._rngs = [None] * num_envs

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], x: np.ndarray) -> None:
        self._spawn(env_ids, rngs, self.num_envs)
        self.held[env_ids] = x[env_ids]

    def step(self, x: np.ndarray) -> None:
        arrived = np.ones((self.num_envs, self.n_agents), dtype=bool)
        for e, rng in enumerate(self._rngs):
            if rng is not None:
                arrived[e] = rng.random(self.n_agents) >= self.setting
        np.copyto(self.held, x, where=arrived[..., None])

    def output(self, x: np.ndarray) -> np.ndarray:
        return self.held.copy()
