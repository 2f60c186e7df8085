"""ompl_tactical: tactical motion planning for UGVs over point-cloud terrain, as an OMPL plugin.

The nouns a user needs, from cloud to trajectory::

    import ompl_tactical as ot

    cloud = ot.read_cloud("tile.las")
    labels = ot.segment_cloud(cloud)                     # Algorithm 1
    config = ot.mission_config("mission5")               # Table I's mu values over the defaults
    tmap = ot.build_terrain_map(cloud, labels, config)   # eq. (1), Delaunay, incenters
    result = ot.TacticalPlanner(tmap, config.vehicle, config.planner).plan(start, goal)
    traj = ot.trajectory_for(result, tmap, config)       # eqs. (6)-(17), Algorithm 2

Importing the package is cheap and silent: every name below is loaded on first use,
and heavy dependencies (Open3D, OMPL, FCL, numba, matplotlib) only by the modules that
need them. ``TerrainProblem`` imports OMPL.
"""

from __future__ import annotations

import importlib
import logging

from ._version import __version__
from .errors import (
    CloudContentError,
    CloudFileNotFoundError,
    CloudFormatError,
    ConfigError,
    PlanningError,
    SegmentationError,
    SimulationError,
    TacticalError,
    TerrainError,
    TrajectoryError,
)
from .status import DriveStatus, PlanStatus, Status

logging.getLogger(__name__).addHandler(logging.NullHandler())

#: Public name -> the module that defines it (imported on first access).
_LAZY = {
    "TacticalConfig": ".config",
    "load_config": ".config",
    "DEFAULT_CONFIG_PATH": ".config",
    "PointCloud": ".pointcloud",
    "read_cloud": ".pointcloud",
    "write_cloud": ".pointcloud",
    "segment_cloud": ".terrain",
    "segmentation_scores": ".terrain",
    "build_terrain_map": ".terrain",
    "TerrainMap": ".terrain",
    "TraversabilityMap": ".terrain",
    "Grid": ".terrain",
    "mission_config": ".planning",
    "TacticalCost": ".planning",
    "GoalDisk": ".planning",
    "TacticalPlanner": ".planning",
    "PlanResult": ".planning",
    "plan": ".pipeline",
    "load_saved_map": ".saved_map",
    "save_map": ".saved_map",
    "SavedMap": ".saved_map",
    "trajectory_for": ".pipeline",
    "build_trajectory": ".trajectory",
    "Trajectory": ".trajectory",
    "GuidanceLoop": ".guidance",
    "DriveResult": ".guidance",
    "build_world": ".world",
    "builtin_cloud": ".world",
    "TerrainProblem": ".ompl_plugin",
}

__all__ = [
    "__version__",
    *_LAZY,
    "Status",
    "PlanStatus",
    "DriveStatus",
    "TacticalError",
    "ConfigError",
    "CloudFileNotFoundError",
    "CloudFormatError",
    "CloudContentError",
    "SegmentationError",
    "TerrainError",
    "PlanningError",
    "TrajectoryError",
    "SimulationError",
]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
