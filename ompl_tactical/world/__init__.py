"""The built-in procedural world, its ground truth and its simulated sensors."""

from .builtin import BuiltinWorld, build_world, builtin_cloud, sense_world, survey_poses
from .obstacles import Obstacle
from .relief import Relief

__all__ = ["BuiltinWorld", "build_world", "builtin_cloud", "sense_world", "survey_poses", "Obstacle",
           "Relief"]
