r"""The tactical cost terms of Section II-C, shared by A* and the OMPL objective.

.. math::
   \kappa(\alpha) = 1 - \mu_2\, e^{4\mu_1\mu_3 - (\mu_3\alpha + \mu_1\alpha^{-1})^2},
   \quad \alpha > 0 \qquad (5)

By the AM-GM inequality :math:`\mu_3\alpha + \mu_1/\alpha \ge 2\sqrt{\mu_1\mu_3}`, so the
exponent is never positive: :math:`\kappa \in [1 - \mu_2, 1)`, with its minimum
:math:`1 - \mu_2` at :math:`\alpha^* = \sqrt{\mu_1/\mu_3}`.

The cost-to-come (eq. 3) weighs each step by kappa at its end point,
:math:`g_k = \sum_q \kappa(d_2(\hat r_q, \mathcal{O}))\, d_2(\hat r_q, \hat r_{q-1})`, and the
heuristic (eq. 4) is :math:`h_k = (1 - \mu_2)\, d_2(\hat r_k, \mathcal{G})`, where the goal
set :math:`\mathcal{G}` is a horizontal disk and the distance is the horizontal distance
to it (zero inside). Since every step costs at least :math:`(1 - \mu_2)` times its 3-D
length, which is at least its horizontal length, h is admissible; since the distance
to a disk is 1-Lipschitz, it is also consistent.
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
    """Eq. (5), vectorised; ``alpha`` (metres) is clipped to at least 1e-6 m."""
    a = np.maximum(np.asarray(alpha, dtype=np.float64), 1e-6)
    return 1.0 - mu2 * np.exp(4.0 * mu1 * mu3 - (mu3 * a + mu1 / a) ** 2)


@dataclass(frozen=True)
class TacticalCost:
    """kappa's parameters, validated (mu1 > 0, mu3 > 0, 0 <= mu2 <= 1)."""

    mu1: float
    mu2: float
    mu3: float

    def __post_init__(self) -> None:
        for name in ("mu1", "mu3"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"`{name}` must be > 0, got {v!r}")
        if not (np.isfinite(self.mu2) and 0.0 <= self.mu2 <= 1.0):
            raise ConfigError(f"`mu2` must be in [0, 1], got {self.mu2!r}")
        if self.mu2 == 1.0:
            log.warning("mu2 = 1: kappa's minimum is 0 and the heuristic vanishes (A* becomes Dijkstra)")

    @classmethod
    def from_config(cls, planner: PlannerConfig) -> TacticalCost:
        return cls(planner.mu1, planner.mu2, planner.mu3)

    def kappa(self, alpha: np.ndarray) -> np.ndarray:
        """Eq. (5) at obstacle distances ``alpha`` (metres)."""
        return kappa(alpha, self.mu1, self.mu2, self.mu3)

    @property
    def kappa_min(self) -> float:
        return 1.0 - self.mu2

    @property
    def best_distance_m(self) -> float:
        """The minimiser of kappa, sqrt(mu1 / mu3)."""
        return float(np.sqrt(self.mu1 / self.mu3))

    def heuristic(self, xy: np.ndarray, goal: GoalDisk) -> np.ndarray:
        """Eq. (4) for (N, 2+) positions."""
        return (1.0 - self.mu2) * goal.distance(xy)

    def path_cost(self, path_xyz: np.ndarray, obstacle_distance: np.ndarray) -> float:
        """Eq. (3) along a waypoint sequence, with d2 given at each waypoint."""
        path_xyz = np.asarray(path_xyz, float)
        if len(path_xyz) < 2:
            return 0.0
        step = np.linalg.norm(np.diff(path_xyz, axis=0), axis=1)
        return float(np.sum(self.kappa(np.asarray(obstacle_distance)[1:]) * step))


@dataclass(frozen=True)
class GoalDisk:
    """The goal set: a horizontal disk of ``radius_m`` around ``centre_xy`` (metres)."""

    centre_xy: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        if not (self.radius_m > 0):
            raise ConfigError(f"`goal_radius_m` must be > 0, got {self.radius_m!r}")

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Horizontal distance (N,) from (N, 2+) points to the disk, zero inside."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, np.shape(xy)[-1])[:, :2]
        return np.maximum(np.linalg.norm(xy - np.asarray(self.centre_xy), axis=1) - self.radius_m, 0.0)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, np.shape(xy)[-1])[:, :2]
        return np.linalg.norm(xy - np.asarray(self.centre_xy), axis=1) <= self.radius_m
