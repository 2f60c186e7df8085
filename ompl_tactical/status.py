"""Outcomes as values: one family of status enums for plans, OMPL planner runs and drives.

:class:`PlanStatus` mirrors ``ompl.base.PlannerStatus`` (the names are OMPL's, the values
its ``asString()`` texts) and is what :class:`~ompl_tactical.planning.PlanResult`, our A*
inside OMPL and the online loop's replans report; :class:`DriveStatus` is how an online
drive ended. Both derive from :class:`Status`, whose ``ok`` says whether the outcome is
a success. Failures a caller must act on are raised as the library's exceptions
(:mod:`ompl_tactical.errors`) only on request (``PlanResult.raise_for_status``).
"""

from __future__ import annotations

import enum

__all__ = ["Status", "PlanStatus", "DriveStatus"]


class Status(enum.Enum):
    """Base of the outcome enums; ``str(status)`` is its value."""

    @property
    def ok(self) -> bool:
        """The outcome is a success."""
        return self in _SUCCESS

    def __str__(self) -> str:
        return str(self.value)


class PlanStatus(Status):
    """Mirrors ``ompl.base.PlannerStatus``."""

    EXACT_SOLUTION = "Exact solution"
    APPROXIMATE_SOLUTION = "Approximate solution"
    INVALID_START = "Invalid start"
    INVALID_GOAL = "Invalid goal"
    INFEASIBLE = "Infeasible"
    TIMEOUT = "Timeout"

    def to_ompl(self):
        """The matching ``ompl.base.PlannerStatus`` (imports OMPL)."""
        from ompl import base as ob

        return ob.PlannerStatus(getattr(ob.PlannerStatus, self.name))


class DriveStatus(Status):
    """How an online drive (``GuidanceLoop.run``) ended."""

    REACHED_GOAL = "reached_goal"
    COLLISION = "collision"
    NO_PATH = "no_path"
    MAX_CYCLES = "max_cycles"
    INTERRUPTED = "interrupted"


_SUCCESS = frozenset({PlanStatus.EXACT_SOLUTION, DriveStatus.REACHED_GOAL})
