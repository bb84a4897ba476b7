"""Lost messages on a task's edges (``message_loss``, ``message_channel["loss"]``).

Setting: a drop probability ``p`` (independent Bernoulli drops) or a mapping of Gilbert-Elliott
burst parameters (:class:`mrenvs.network.loss.LossSpec`); every edge of every env is its own
two-state chain (:class:`mrenvs.network.loss.MessageLoss`). A receiver keeps the last message
that arrived; the messages of the reset instant always arrive. With ``p = 0`` nothing is lost,
but the messages are counted (``messages_sent``, ``messages_lost`` of the summaries).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.channels import MessageEffect
from ..loss import LossSpec, MessageLoss, loss_spec


class Loss(MessageEffect):
    key = "loss"
    order = 10
    drops = True

    @classmethod
    def parse(cls, value: Any, name: str) -> LossSpec | None:
        return loss_spec(value, name)

    def __init__(self, setting: LossSpec, num_envs: int, held: tuple[int, ...], n_edges: int,
                 name: str) -> None:
        super().__init__(setting, num_envs, held, n_edges, name)
        self.loss = MessageLoss(setting, num_envs, n_edges)

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], value: Any) -> None:
        self.loss.reset(env_ids, rngs)

    def slot(self, value: np.ndarray | None, arrived: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        return value, self.loss.transmit(arrived)
