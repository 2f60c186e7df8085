"""The goal disk as an ``ob.GoalSampleableRegion``.

``distanceGoal`` is the horizontal distance to the disk (zero inside) and the
threshold is tiny, so "in the goal" means "in the disk". ``sampleGoal`` fills the
given state with one of the valid terrain-map nodes inside the disk, drawn with a
seeded generator. ``maxSampleCount`` stays small, as the informed planners need.
"""

from __future__ import annotations

import numpy as np
from ompl import base as ob

from ..planning.cost import GoalDisk

__all__ = ["TerrainGoal"]


class TerrainGoal(ob.GoalSampleableRegion):
    """The goal disk; samples are valid terrain-map nodes inside it (see the module docstring)."""

    def __init__(self, si, disk: GoalDisk, candidates_xy: np.ndarray, seed: int = 0, max_samples: int = 20,
                 headings: np.ndarray | None = None):
        super().__init__(si)
        #: SE(2) goals: ``headings`` (C, H) bool, the heading bins valid at each candidate
        self.headings = headings
        self.setThreshold(1e-9)
        self.disk = disk
        self.candidates = np.asarray(candidates_xy, float).reshape(-1, 2)
        self._rng = np.random.default_rng(seed)
        self._max = int(min(max_samples, len(self.candidates)))

    def distanceGoal(self, state) -> float:  # noqa: N802 (OMPL's name)
        x, y = (state.getX(), state.getY()) if self.headings is not None else (state[0], state[1])
        d = np.hypot(x - self.disk.centre_xy[0], y - self.disk.centre_xy[1]) - self.disk.radius_m
        return float(max(d, 0.0))

    def sampleGoal(self, state) -> None:  # noqa: N802
        i = int(self._rng.integers(len(self.candidates)))
        x, y = self.candidates[i]
        if self.headings is None:
            state[0] = float(x)
            state[1] = float(y)
            return
        ok = np.flatnonzero(self.headings[i])  # a heading the footprint fits at (bins modulo pi)
        b = int(ok[self._rng.integers(len(ok))]) if len(ok) else 0
        yaw = (b + self._rng.uniform(-0.45, 0.45)) * np.pi / self.headings.shape[1] + np.pi * self._rng.integers(2)
        state.setX(float(x))
        state.setY(float(y))
        state.setYaw(float(np.arctan2(np.sin(yaw), np.cos(yaw))))

    def maxSampleCount(self) -> int:  # noqa: N802
        return self._max
