"""A constant sensor bias on named observation fields (``obs_channel["bias"]``).

Setting: ``{field: offset}``, added to the named fields at every observation, in the field's
physical units (one number for the field, or one per column): a miscalibrated sensor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.config import MAX_MAGNITUDE
from ...core.layout import Layout
from ._settings import per_field


class Bias(ObservationEffect):
    key = "bias"
    order = 10

    @classmethod
    def parse(cls, value: Any, name: str) -> dict[str, Any]:
        return per_field(value, name, "offset", low=-MAX_MAGNITUDE)

    def __init__(self, setting: dict[str, Any], layout: Layout, num_envs: int, n_agents: int,
                 name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        self.offset = self.columns(setting, "offset")
        self.active = bool(np.any(self.offset != 0))

    def output(self, x: np.ndarray) -> np.ndarray:
        return x + self.offset
