"""Tactical path planning (Section II-C): cost terms, search graph, A*, planner."""

from ..status import PlanStatus
from .astar import AStarResult, astar_csr, compile_astar
from .cost import GoalDisk, TacticalCost, kappa
from .graph import SearchGraph, build_search_graph
from .kinematic import KinematicPath, KinematicPlanner
from .missions import PRESETS, TABLE_I, mission_config
from .path_metrics import PathMetrics, path_metrics
from .planner import PlanResult, TacticalPlanner

__all__ = [
    "kappa",
    "TacticalCost",
    "GoalDisk",
    "SearchGraph",
    "build_search_graph",
    "astar_csr",
    "compile_astar",
    "AStarResult",
    "TacticalPlanner",
    "KinematicPlanner",
    "KinematicPath",
    "PlanResult",
    "PlanStatus",
    "PathMetrics",
    "path_metrics",
    "TABLE_I",
    "PRESETS",
    "mission_config",
]
