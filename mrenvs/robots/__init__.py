"""Shared robot models (plug-ins used by the tasks)."""

from .arm import PlanarArm, two_link_arm
from .base import RobotModel
from .unicycle import Unicycle

__all__ = ["PlanarArm", "RobotModel", "Unicycle", "two_link_arm"]
