"""The OMPL extension points for terrain validity: a state validity checker and a
motion validator, with the rules A*'s graph uses (:mod:`ompl_tactical.planning.graph`).

A state (x, y) is valid when it lies on the map and the vehicle's box fits in its cell
at some heading (FCL table), on the mesh and within the slope limit. A motion is valid
when both ends are, its grade |dz| / horizontal length is within the vehicle's limit,
and the box, heading along the motion, fits at both ends and every half cell along it:
the vehicle's footprint swept along it stays clear.
"""

from __future__ import annotations

from ompl import base as ob

from . import _kernels
from .lookup import TerrainLookup

__all__ = ["TerrainValidityChecker", "TerrainMotionValidator"]


class TerrainValidityChecker(ob.StateValidityChecker):
    """``isValid`` indexes :attr:`TerrainLookup.valid`; counts its calls."""

    def __init__(self, si, lookup: TerrainLookup):
        super().__init__(si)
        self.lookup = lookup
        self.calls = 0

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        lk = self.lookup
        return bool(_kernels.cell_valid(lk.valid, lk.origin[0], lk.origin[1], lk.cell_m, state[0], state[1]))


class TerrainMotionValidator(ob.MotionValidator):
    """``checkMotion(s1, s2)``: grade limit and validity every half cell along the segment."""

    def __init__(self, si, lookup: TerrainLookup):
        super().__init__(si)
        self.lookup = lookup
        self.calls = 0

    def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        lk = self.lookup
        return bool(_kernels.check_motion(lk.valid, lk.valid_heading, lk.ground, lk.origin[0], lk.origin[1],
                                          lk.cell_m,
                                          lk.max_grade, s1[0], s1[1], s2[0], s2[1]))
