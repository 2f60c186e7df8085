"""The library's exception hierarchy.

Every error a user can cause derives from :class:`TacticalError`; each subclass also
inherits the builtin exception it refines, so ``except ValueError`` keeps working.
Messages name the file, field or value and what was expected.
"""

from __future__ import annotations

__all__ = [
    "TacticalError",
    "ConfigError",
    "CloudFileNotFoundError",
    "CloudFormatError",
    "CloudContentError",
    "SegmentationError",
    "NoGroundPlaneError",
    "TerrainError",
    "MapSizeError",
    "PlanningError",
    "TrajectoryError",
    "SimulationError",
    "OutputError",
    "Terminated",
    "interrupt_behind",
]


class TacticalError(Exception):
    """Base class of every error raised by ompl_tactical for bad input or misuse."""


class ConfigError(TacticalError, ValueError):
    """A configuration field is missing, unknown or out of range."""


class CloudFileNotFoundError(TacticalError, FileNotFoundError):
    """A point-cloud file does not exist."""


class CloudFormatError(TacticalError, ValueError):
    """A point-cloud file has an unknown extension or cannot be parsed."""


class CloudContentError(TacticalError, ValueError):
    """A point cloud was read but its points cannot be used (empty, degenerate, ...)."""


class SegmentationError(TacticalError, RuntimeError):
    """Terrain/obstacle segmentation found no admissible ground plane."""


class NoGroundPlaneError(SegmentationError):
    """The whole-map segmenter found no ground plane within the cone anywhere in the cloud (too
    few returns, or none near level): what a tile of a few stray returns gives."""


class TerrainError(TacticalError, ValueError):
    """The terrain map cannot be built from the segmented cloud."""


class MapSizeError(TerrainError, MemoryError):
    """A grid over the cloud would need more cells than memory allows (an outlier far away,
    a tiny cell size); refused with the numbers before anything is allocated."""


class PlanningError(TacticalError, ValueError):
    """A plan could not be made: start or goal invalid, or the goal unreachable.

    ``status`` is the :class:`~ompl_tactical.status.PlanStatus` of the failure, when known.
    """

    def __init__(self, message: str, status=None) -> None:
        super().__init__(message)
        self.status = status


class TrajectoryError(TacticalError, ValueError):
    """A trajectory cannot be made from the given waypoints or limits."""


class OutputError(TacticalError, OSError):
    """An output cannot be written where asked (a file in the way, no permission, busy)."""


class SimulationError(TacticalError, RuntimeError):
    """The online loop was asked for something it cannot do (bad seed, no world)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is (the CLI's handler), so it unwinds and cleans up
    like Ctrl-C; the exit status is 143, not 130."""


def interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (Ctrl-C, or SIGTERM raised as one) behind ``exc``, if any.

    A Ctrl-C that lands while a numba-compiled function returns reaches Python as a
    ``SystemError`` ("CPUDispatcher ... returned a result with an exception set") caused by
    the KeyboardInterrupt; it is an interrupt like any other.
    """
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None
