"""Kinematic unicycle: state ``(x, y, theta)``, inputs ``(v, omega)``."""

from __future__ import annotations

import numpy as np

from ..core.trig import cos_sin
from .base import RobotModel


class Unicycle(RobotModel):
    """``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``.

    ``theta`` is integrated unwrapped and is only ever used through cos/sin.
    """

    state_dim = 3
    input_dim = 2
    state_names = ("x", "y", "theta")
    input_names = ("v", "omega")

    def derivative(self, state: np.ndarray, inputs: np.ndarray,
                   trig: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """The state derivative; ``trig = (cos theta, sin theta)`` when the caller has them."""
        c, s = cos_sin(state[..., 2]) if trig is None else trig
        v = inputs[..., 0]
        out = np.empty(np.broadcast_shapes(c.shape, v.shape) + (3,))
        np.multiply(v, c, out=out[..., 0])
        np.multiply(v, s, out=out[..., 1])
        out[..., 2] = inputs[..., 1]
        return out

    @staticmethod
    def heading(state: np.ndarray) -> np.ndarray:
        return state[..., 2]
