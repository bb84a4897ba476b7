"""Shared robot models (plug-ins used by the tasks)."""

from .arm import PlanarArm, two_link_arm
from .base import RobotModel
from .dynamic_unicycle import DynamicUnicycle
from .unicycle import Unicycle

__all__ = ["DynamicUnicycle", "PlanarArm", "RobotModel", "Unicycle", "two_link_arm"]
