"""Random sensing latency (``obs_channel["delay_jitter"]``): every env step, each agent's
observation is a random number of env steps old.

Setting: the largest delay ``d_max`` in env steps (0: off). At every env step each agent of
each env draws its delay uniformly from ``0 .. d_max`` (so an observation may be older than the
one before it: readings overtake each other, as packets on a jittery link do) and reads what
its sensors measured that many steps before; at the start of an episode (and for its first
``d_max`` steps, as far as they reach back) it reads the start. The delays come from a
generator spawned from each env's seeded generator at its reset.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.layout import Layout
from ._settings import steps
from .delay import History


class DelayJitter(ObservationEffect):
    key = "delay_jitter"
    order = 60
    needs_input = True

    @classmethod
    def parse(cls, value: Any, name: str) -> int | None:
        return steps(value, name)

    def __init__(self, setting: int, layout: Layout, num_envs: int, n_agents: int, name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        self.history = History(setting, num_envs, n_agents, layout.width)
        self.age = np.zeros((num_envs, n_agents), dtype=np.int64)  # of every agent's observation
        self._rngs = [None] * num_envs

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], x: np.ndarray) -> None:
        self._spawn(env_ids, rngs, self.num_envs)
        self.history.reset(env_ids, x)
        self.age[env_ids] = 0  # every age reads the start

    def step(self, x: np.ndarray) -> None:
        self.history.push(x)
        for e, rng in enumerate(self._rngs):
            if rng is not None:
                self.age[e] = rng.integers(0, self.setting + 1, size=self.n_agents)

    def output(self, x: np.ndarray) -> np.ndarray:
        return self.history.read(self.age)
