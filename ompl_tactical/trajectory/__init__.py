"""Trajectory (Section III): C2 spline through the waypoints, tactical speed, timing."""

from .reference import CSV_COLUMNS, Trajectory, build_trajectory
from .spline import WaypointSpline
from .timing import ArcTiming, paper_timing, segment_speeds, toppra_timing

__all__ = ["WaypointSpline", "ArcTiming", "segment_speeds", "paper_timing", "toppra_timing", "Trajectory",
           "build_trajectory", "CSV_COLUMNS"]
