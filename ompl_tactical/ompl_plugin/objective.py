r"""The kappa objective as an OMPL optimization objective.

``motionCost(a, b)`` is eq. (3) along the straight motion,
:math:`\int_a^b \kappa(d_2(r(s), \mathcal{O}))\,ds` over the 3-D segment on the terrain:
the kernel (``planning._cost_kernels.segment_cost``) that gives A*'s edge costs, on
the same traversability layer, so the objective's cost of an A* path is A*'s cost.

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

from ..planning import _cost_kernels as ck
from ..planning.cost import TacticalCost
from ..terrain.traversability import TraversabilityMap

__all__ = ["KappaObjective"]

log = logging.getLogger(__name__)


class KappaObjective(ob.PathLengthOptimizationObjective):
    """Eq. (3) as an OMPL objective, scaled by 1 / (1 - mu2) (see the module docstring)."""

    def __init__(self, si, layer: TraversabilityMap, cost: TacticalCost):
        super().__init__(si)
        self.layer = layer
        self.cost = cost
        self.field = cost.field(layer)
        self._args = layer.cost_args(self.field)
        if cost.mu2 < 1.0:
            self.scale = 1.0 / (1.0 - cost.mu2)
        else:
            self.scale = 1.0
            log.warning("mu2 = 1: the kappa objective has no admissible cost-to-go; informed planners "
                        "fall back to uninformed sampling")
        self.calls = 0

    def segment_cost(self, x1: float, y1: float, x2: float, y2: float) -> float:
        """Eq. (3) on the segment, unscaled (metres of kappa-weighted length)."""
        return ck.segment_cost(*self._args, x1, y1, x2, y2)

    def motionCost(self, s1, s2):  # noqa: N802 (OMPL's name)
        self.calls += 1
        return ob.Cost(self.scale * self.segment_cost(s1[0], s1[1], s2[0], s2[1]))

    def motionCostHeuristic(self, s1, s2):  # noqa: N802
        return ob.Cost(math.hypot(s1[0] - s2[0], s1[1] - s2[1]))

    def path_cost(self, xy: np.ndarray) -> float:
        """Unscaled eq. (3) cost of a polyline (K, 2+), the same for every planner."""
        return self.cost.path_cost(self.layer, np.asarray(xy, float), self.field)
