"""A uniform quantizer on named observation fields (``obs_channel["quantize"]``).

Setting: ``{field: step}``: the named fields are read to the nearest multiple of ``step`` (in
the field's physical units; one step for the field, or one per column, > 0): an encoder's
resolution or an ADC's least significant bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...core.channels import ObservationEffect
from ...core.layout import Layout
from ._settings import per_field


class Quantize(ObservationEffect):
    key = "quantize"
    order = 30

    @classmethod
    def parse(cls, value: Any, name: str) -> dict[str, Any]:
        return per_field(value, name, "quantization step", low_open=True)

    def __init__(self, setting: dict[str, Any], layout: Layout, num_envs: int, n_agents: int,
                 name: str) -> None:
        super().__init__(setting, layout, num_envs, n_agents, name)
        step = self.columns(setting, "step")
        self.cols = step > 0
        self.quantum = step[self.cols]
        self.active = bool(self.cols.any())

    def output(self, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[..., self.cols] = np.round(out[..., self.cols] / self.quantum) * self.quantum
        return out
