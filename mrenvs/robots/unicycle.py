"""Kinematic unicycle: state ``(x, y, theta)``, inputs ``(v, omega)``."""

from __future__ import annotations

import numpy as np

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
        c, s = (np.cos(state[..., 2]), np.sin(state[..., 2])) if trig is None else trig
        v = inputs[..., 0]
        return np.stack([v * c, v * s, inputs[..., 1]], axis=-1)

    @staticmethod
    def heading(state: np.ndarray) -> np.ndarray:
        return state[..., 2]
