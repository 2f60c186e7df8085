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

__all__ = ["KappaObjective", "KappaCurveObjective"]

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


class KappaCurveObjective(KappaObjective):
    """Eq. (3) along the state space's own curves (Dubins or Reeds-Shepp): each motion is
    interpolated by the space every ``step_m`` metres (at least two pieces) and the chords'
    exact kappa integrals summed, scaled as :class:`KappaObjective`. The heuristic stays the
    straight-line distance, a lower bound of any curve's length."""

    def __init__(self, si, layer: TraversabilityMap, cost: TacticalCost, step_m: float = 0.5):
        super().__init__(si, layer, cost)
        self.space = si.getStateSpace()
        self.step_m = float(step_m)
        self._tmp = si.allocState()

    def curve_xy(self, s1, s2) -> np.ndarray:
        """(n, 2) points along the space's curve from s1 to s2."""
        d = self.space.distance(s1, s2)
        n = max(2, int(math.ceil(d / self.step_m)))
        out = np.empty((n + 1, 2))
        out[0] = s1.getX(), s1.getY()
        for i in range(1, n):
            self.space.interpolate(s1, s2, i / n, self._tmp)
            out[i] = self._tmp.getX(), self._tmp.getY()
        out[n] = s2.getX(), s2.getY()
        return out

    def motionCost(self, s1, s2):  # noqa: N802 (OMPL's name)
        self.calls += 1
        xy = self.curve_xy(s1, s2)
        return ob.Cost(self.scale * ck.path_cost(*self._args, np.ascontiguousarray(xy[:, 0]),
                                                 np.ascontiguousarray(xy[:, 1])))

    def motionCostHeuristic(self, s1, s2):  # noqa: N802
        return ob.Cost(math.hypot(s1.getX() - s2.getX(), s1.getY() - s2.getY()))
