"""Late messages on a task's edges (``message_channel["delay"]``): every message arrives a
fixed number of transmission slots after it was sent.

Setting: a whole number of slots ``d`` (0: off). A message sent at slot ``k`` (and not lost)
reaches its receiver at slot ``k + d``, which keeps it until the next one arrives; until the
first one does, the receiver holds the messages of the reset instant. Only for tasks that send
their messages by value (a task whose messages are sampling instants it holds itself refuses it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import MessageEffect
from ._settings import steps


class MessageDelay(MessageEffect):
    key = "delay"
    order = 20
    needs_values = True

    @classmethod
    def parse(cls, value: Any, name: str) -> int | None:
        return steps(value, name, "transmission slots")

    def __init__(self, setting: int, num_envs: int, held: tuple[int, ...], n_edges: int, name: str) -> None:
        super().__init__(setting, num_envs, held, n_edges, name)
        self.values = np.zeros((setting, num_envs) + tuple(held))
        self.arrived = np.zeros((setting, num_envs, n_edges), dtype=bool)
        self.now = 0

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], value: Any) -> None:
        self.arrived[:, env_ids] = False  # nothing in flight: the receivers hold the reset's messages

    def slot(self, value: np.ndarray | None, arrived: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        k = self.now
        out_value, out_arrived = self.values[k].copy(), self.arrived[k].copy()
        self.values[k], self.arrived[k] = value, arrived
        self.now = (k + 1) % self.setting
        return out_value, out_arrived
