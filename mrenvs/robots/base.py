"""The robot-model interface shared by every task.

A robot model is a plug-in that maps a batch of states and inputs to state
derivatives. It knows nothing about tasks, networks or disturbances: a task adds
those around it (for example by offsetting the inputs with a disturbance before
calling :meth:`RobotModel.derivative`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class RobotModel(ABC):
    """Continuous-time robot dynamics ``x' = f(x, u)`` on batched arrays.

    ``state`` has shape ``(..., state_dim)`` and ``inputs`` ``(..., input_dim)``; the
    leading dimensions are usually ``(num_envs, n_agents)``. Models with
    configuration (masses, link lengths, wheel radius) hold it as attributes,
    set once at construction.
    """

    state_dim: int
    input_dim: int
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    @abstractmethod
    def derivative(self, state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Time derivative of ``state`` under ``inputs`` (same leading shape)."""

    def position(self, state: np.ndarray) -> np.ndarray:
        """Planar position of the robot's reference point, shape ``(..., 2)``."""
        return state[..., :2]
