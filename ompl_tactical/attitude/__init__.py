"""Attitude along a trajectory (Section IV): frames, Euler angles, steering."""

from .frames import frenet_serret, rotation_minimizing, terrain_aligned
from .orientation import body_z_curvature, euler_321, frame_roll_rate, steering_angle

__all__ = ["frenet_serret", "rotation_minimizing", "terrain_aligned", "euler_321", "frame_roll_rate",
           "steering_angle", "body_z_curvature"]
