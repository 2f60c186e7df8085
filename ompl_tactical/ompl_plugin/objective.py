r"""The kappa objective as an OMPL optimization objective.

``motionCost(a, b)`` integrates eq. (3) along the straight motion in the limit of fine
steps: :math:`\int_a^b \kappa(d_2(r(s), \mathcal{O}))\,ds` over the 3-D segment on the
terrain, by the midpoint rule on sub-steps of at most half a cell, with the same
kappa (eq. 5) and the same d2 (the KD-tree distance, tabulated on the map's cells)
A* uses.

Informed planners need an admissible cost-to-go, and the bindings give one only
through ``PathLengthOptimizationObjective`` (the Euclidean distance to the goal),
which is admissible when a motion never costs less than its Euclidean length. Since
:math:`\kappa \ge 1 - \mu_2` and a 3-D length is at least the 2-D one, the cost divided
by :math:`(1 - \mu_2)` satisfies that and has the same minimisers; that is what this
objective reports (``scale = 1 / (1 - mu2)``). With :math:`\mu_2 = 1` no such scale
exists: the objective then keeps scale 1 and informed planners lose their
admissible heuristic (a warning is logged). ``motionCostHeuristic`` returns the
Euclidean distance, a cheap lower bound (BIT* calls it very often).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from ompl import base as ob

from ..planning.cost import TacticalCost
from . import _kernels
from .lookup import TerrainLookup

__all__ = ["KappaObjective"]

log = logging.getLogger(__name__)


class KappaObjective(ob.PathLengthOptimizationObjective):
    """Eq. (3) as an OMPL objective, scaled by 1 / (1 - mu2) (see the module docstring)."""

    def __init__(self, si, lookup: TerrainLookup, cost: TacticalCost):
        super().__init__(si)
        self.lookup = lookup
        self.cost = cost
        if cost.mu2 < 1.0:
            self.scale = 1.0 / (1.0 - cost.mu2)
        else:
            self.scale = 1.0
            log.warning("mu2 = 1: the kappa objective has no admissible cost-to-go; informed planners "
                        "fall back to uninformed sampling")
        self.calls = 0

    def segment_cost(self, x1: float, y1: float, x2: float, y2: float) -> float:
        """Eq. (3) on the segment, unscaled (metres of kappa-weighted length)."""
        lk, c = self.lookup, self.cost
        return _kernels.segment_cost(lk.distance, lk.ground, lk.origin[0], lk.origin[1], lk.cell_m,
                                     c.mu1, c.mu2, c.mu3, x1, y1, x2, y2)

    def motionCost(self, s1, s2):  # noqa: N802 (OMPL's name)
        self.calls += 1
        return ob.Cost(self.scale * self.segment_cost(s1[0], s1[1], s2[0], s2[1]))

    def motionCostHeuristic(self, s1, s2):  # noqa: N802
        return ob.Cost(math.hypot(s1[0] - s2[0], s1[1] - s2[1]))

    def path_cost(self, xy: np.ndarray) -> float:
        """Unscaled eq. (3) cost of a polyline (K, 2+), the same for every planner."""
        xy = np.asarray(xy, float)
        return float(sum(self.segment_cost(xy[i, 0], xy[i, 1], xy[i + 1, 0], xy[i + 1, 1])
                         for i in range(len(xy) - 1)))
