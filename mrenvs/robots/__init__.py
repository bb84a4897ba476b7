"""Shared robot models (plug-ins used by the tasks)."""

from .base import RobotModel
from .unicycle import Unicycle

__all__ = ["RobotModel", "Unicycle"]
