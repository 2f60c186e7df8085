"""The OMPL plugin: the terrain as an OMPL problem, one class per extension point.

Importing this package imports OMPL. Use from your own OMPL code::

    from ompl_tactical.ompl_plugin import TerrainProblem, KappaObjective, TerrainGoal
"""

from .astar_planner import TacticalAStar
from .benchmark import read_runs, run_benchmark
from .checkers import TerrainMotionValidator, TerrainValidityChecker
from .goal import TerrainGoal
from .lookup import TerrainLookup
from .objective import KappaObjective
from .problem import DEFAULT_PLANNERS, PLANNERS, TerrainProblem
from .quiet import quiet_ompl, silence_exit_leak_report

__all__ = [
    "TerrainProblem",
    "TerrainLookup",
    "TerrainValidityChecker",
    "TerrainMotionValidator",
    "KappaObjective",
    "TerrainGoal",
    "TacticalAStar",
    "run_benchmark",
    "read_runs",
    "PLANNERS",
    "DEFAULT_PLANNERS",
    "quiet_ompl",
    "silence_exit_leak_report",
]
