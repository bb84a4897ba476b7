"""Gaussian sensor noise on named observation fields (``obs_noise``, ``obs_channel["noise"]``).

Setting: ``{field: std}``, zero-mean Gaussian noise added to the named fields of the task's
observation, the standard deviation in the field's physical units (one number for the field,
or one per column). The noise of an instant is drawn once, after a reset and after every env
step, so that reading the observation twice gives the same numbers. A std of 0 draws nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.layout import Layout
from ._settings import per_field


class Noise(ObservationEffect):
    key = "noise"
    order = 20

    @classmethod
    def parse(cls, value: Any, name: str) -> dict[str, Any]:
        return per_field(value, name, "standard deviation")

    def __init__(self, setting: dict[str, Any], layout: Layout, num_envs: int, n_agents: int,
                 name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        self.std = self.columns(setting, "std")
        self.active = bool(np.any(self.std > 0))
        self.sample = np.zeros((num_envs, n_agents, layout.width)) if self.active else None
        self._rngs = [None] * num_envs

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], x: Any) -> None:
        self._spawn(env_ids, rngs, self.num_envs)
        self._draw(np.asarray(env_ids, dtype=np.int64).tolist())

    def step(self, x: Any) -> None:
        self._draw(range(self.num_envs))

    def _draw(self, env_ids: Any) -> None:
        shape = self.sample.shape[1:]
        for e in env_ids:
            rng = self._rngs[e]
            if rng is not None:
                self.sample[e] = rng.standard_normal(shape) * self.std

    def output(self, x: np.ndarray) -> np.ndarray:
        return x + self.sample
