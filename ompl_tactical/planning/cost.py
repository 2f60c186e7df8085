r"""The tactical cost terms of Section II-C, shared by A* and the OMPL objective.

.. math::
   \kappa(\alpha) = 1 - \mu_2\, e^{4\mu_1\mu_3 - (\mu_3\alpha + \mu_1\alpha^{-1})^2},
   \quad \alpha > 0 \qquad (5)

By the AM-GM inequality :math:`\mu_3\alpha + \mu_1/\alpha \ge 2\sqrt{\mu_1\mu_3}`, so the
exponent is never positive: :math:`\kappa \in [1 - \mu_2, 1)`, with its minimum
:math:`1 - \mu_2` at :math:`\alpha^* = \sqrt{\mu_1/\mu_3}`.

The cost-to-come (eq. 3) weighs each step by kappa,
:math:`g_k = \sum_q \kappa(d_2(\hat r_q, \mathcal{O}))\, d_2(\hat r_q, \hat r_{q-1})`; a step
(a graph edge, an OMPL motion, a grid move online) is costed in the limit of fine
sub-steps, :math:`\int \kappa(d_2(r(s), \mathcal{O}))\, ds` along its 3-D length, exactly
for the traversability layer's per-cell d2 (each cell the motion crosses adds kappa of
its d2 times the length inside it), by one numba kernel (``_cost_kernels.segment_cost``)
that A*, the OMPL objective and the online loop all call. The heuristic (eq. 4) is :math:`h_k = (1 - \mu_2)\, d_2(\hat r_k, \mathcal{G})`,
where the goal set :math:`\mathcal{G}` is a horizontal disk and the distance is the
horizontal distance to it (zero inside). Since every step costs at least
:math:`(1 - \mu_2)` times its 3-D length, which is at least its horizontal length, h is
admissible; since the distance to a disk is 1-Lipschitz, it is also consistent.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..config import PlannerConfig
from ..errors import ConfigError

__all__ = ["TacticalCost", "GoalDisk", "kappa"]

log = logging.getLogger(__name__)


def kappa(alpha: np.ndarray, mu1: float, mu2: float, mu3: float) -> np.ndarray:
    """Eq. (5) at obstacle distances ``alpha`` (metres, clipped to at least 1e-6 m), any shape.

    The numba kernel ``_cost_kernels.kappa`` over the array: the one definition of kappa.
    """
    from ._cost_kernels import kappa_array

    a = np.asarray(alpha, dtype=np.float64)
    return kappa_array(np.ascontiguousarray(a.reshape(-1)), float(mu1), float(mu2), float(mu3)).reshape(a.shape)


@dataclass(frozen=True)
class TacticalCost:
    """kappa's parameters, validated (mu1 > 0, mu3 > 0, 0 <= mu2 <= 1)."""

    mu1: float
    mu2: float
    mu3: float
    mu4: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mu1", "mu3"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"`{name}` must be > 0, got {v!r}")
        if not (np.isfinite(self.mu4) and self.mu4 >= 0.0):
            raise ConfigError(f"`mu4` must be a finite number >= 0, got {self.mu4!r}")
        if not (np.isfinite(self.mu2) and 0.0 <= self.mu2 <= 1.0):
            raise ConfigError(f"`mu2` must be in [0, 1], got {self.mu2!r}")
        if self.mu2 == 1.0:
            log.warning("mu2 = 1: kappa's minimum is 0 and the heuristic vanishes (A* becomes Dijkstra)")

    @classmethod
    def from_config(cls, planner: PlannerConfig) -> TacticalCost:
        """kappa's parameters from a planner configuration."""
        return cls(planner.mu1, planner.mu2, planner.mu3, planner.mu4)

    def kappa(self, alpha: np.ndarray) -> np.ndarray:
        """Eq. (5) at obstacle distances ``alpha`` (metres)."""
        return kappa(alpha, self.mu1, self.mu2, self.mu3)

    @property
    def kappa_min(self) -> float:
        """The smallest value of kappa, 1 - mu2."""
        return 1.0 - self.mu2

    def heuristic(self, xy: np.ndarray, goal: GoalDisk) -> np.ndarray:
        """Eq. (4) for (N, 2+) positions."""
        return (1.0 - self.mu2) * goal.distance(xy)

    def field(self, layer) -> np.ndarray:
        """(ny, nx) what the eq. (3) kernels integrate per metre in each cell: kappa of the layer's
        d2, plus ``mu4`` x the layer's visibility prior (the probability that an observer of the
        threat model sees the vehicle there, :mod:`ompl_tactical.terrain.visibility`) when
        ``mu4 > 0``. The added term is >= 0, so every cell still costs >= 1 - mu2 per metre and
        eq. (4)'s heuristic stays admissible and consistent; ``mu4 = 0`` is the paper's cost,
        bit for bit."""
        k = self.kappa(layer.d2)
        if self.mu4 > 0:
            prior = getattr(layer, "visibility", None)
            if prior is None:
                raise ConfigError(f"`mu4` = {self.mu4:g} weighs the visibility prior, which this traversability layer "
                                  "has not: give the map one (TerrainMap.with_visibility_prior, or plan with a "
                                  "mission that sets mu4 through the pipeline)")
            k = k + self.mu4 * prior
        return k

    def path_cost(self, layer, path_xy: np.ndarray, field: np.ndarray | None = None) -> float:
        """Eq. (3) along a polyline (K, 2+) over a traversability layer: the sum of its motions' costs.

        The same kernel A*'s edge costs, the OMPL objective and the online loop use;
        ``field`` is :meth:`field` of the layer, when the caller already has it.
        """
        from ._cost_kernels import path_cost

        xy = np.asarray(path_xy, dtype=np.float64)
        if len(xy) < 2:
            return 0.0
        kf = self.field(layer) if field is None else field
        return float(path_cost(*layer.cost_args(kf), np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])))


@dataclass(frozen=True)
class GoalDisk:
    """The goal set: a horizontal disk of ``radius_m`` around ``centre_xy`` (metres)."""

    centre_xy: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        c = self.centre_xy
        ok = (isinstance(c, (tuple, list, np.ndarray)) and len(c) == 2
              and all(isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(v) for v in c))
        if not ok:
            shown = tuple(float(v) if isinstance(v, (np.floating, np.integer)) else v for v in c) \
                if isinstance(c, (tuple, list, np.ndarray)) else c
            raise ConfigError(f"`goal` centre must be two finite numbers (x, y) in metres, got {shown!r}")
        object.__setattr__(self, "centre_xy", (float(c[0]), float(c[1])))
        r = self.radius_m
        if not (isinstance(r, (int, float, np.floating, np.integer)) and np.isfinite(r) and r > 0):
            raise ConfigError(f"`goal_radius_m` must be a finite number > 0, got {r!r}")

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Horizontal distance (N,) from (N, 2+) points to the disk, zero inside."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, np.shape(xy)[-1])[:, :2]
        return np.maximum(np.linalg.norm(xy - np.asarray(self.centre_xy), axis=1) - self.radius_m, 0.0)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: the (N, 2+) points lie in the disk (horizontally).

        The distance is computed only for the points in the disk's bounding square (widened by
        1e-9 of the radius, so rounding cannot leave out a point the norm would take): 12 M
        nodes 1.0 -> 0.06 s, the same answer (a test)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, np.shape(xy)[-1])[:, :2]
        (cx, cy), r = self.centre_xy, self.radius_m
        reach = r * (1.0 + 1e-9)
        near = np.abs(xy[:, 0] - cx) <= reach
        idx = np.flatnonzero(near)
        idx = idx[np.abs(xy[idx, 1] - cy) <= reach]
        out = np.zeros(len(xy), bool)
        out[idx] = np.linalg.norm(xy[idx] - np.asarray(self.centre_xy), axis=1) <= r
        return out
