"""The OMPL plugin: the terrain as an OMPL problem, one class per extension point.

Importing this package imports OMPL. Use from your own OMPL code::

    from ompl_tactical.ompl_plugin import TerrainProblem, KappaObjective, TerrainGoal
"""

from ..config import DEFAULT_PLANNERS, PLANNERS
from .astar_planner import TacticalAStar
from .benchmark import benchmark_problem, format_runs, read_runs, run_benchmark
from .checkers import TerrainMotionValidator, TerrainValidityChecker
from .goal import TerrainGoal
from .objective import KappaObjective
from .problem import TerrainProblem

__all__ = [
    "TerrainProblem",
    "TerrainValidityChecker",
    "TerrainMotionValidator",
    "KappaObjective",
    "TerrainGoal",
    "TacticalAStar",
    "benchmark_problem",
    "run_benchmark",
    "read_runs",
    "format_runs",
    "PLANNERS",
    "DEFAULT_PLANNERS",
]
