r"""The trajectory checked like the path: every sample in the corridor, no turn tighter than the radius.

The planner validates its path (graph edges or kinematic arcs) against the
traversability layer; the C2 spline through a subsequence of the path's points (eqs. 6-9)
can cut corners, overshoot and turn tighter than the path. :func:`fit_trajectory` builds
the trajectory, then checks every time sample:

- the footprint rule of the layer at the sample's own heading (:func:`~.drivability.in_corridor`);
- with a turning radius, the turn curvature :math:`|\kappa_z| \le (1 + \text{tolerance}) / R`.

Where a sample leaves the corridor, the spline segment holding it and its two neighbours
get the path point half-way between their knots as a new knot (the spline then follows the validated path more
closely there); where a sample turns too tight although the path does not (the spline
overshoots the curvature steps between a kinematic plan's arcs), the knot nearest to it
is removed (a longer span rounds the step more gently) and is not added back. The
trajectory is rebuilt; up to ``max_rounds`` rounds. A failure that remains (the
failing segment's knots are adjacent path points, or the rounds ran out) raises a
:class:`~ompl_tactical.errors.TrajectoryError` that names where and why.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config import AttitudeConfig, SpeedConfig
from ..errors import TrajectoryError
from .drivability import in_corridor
from .reference import Trajectory, build_trajectory
from .spline import WaypointSpline

__all__ = ["fit_trajectory", "FittedTrajectory", "CURVATURE_TOLERANCE"]

#: Relative tolerance on the turn curvature limit (the issue's +1 %).
CURVATURE_TOLERANCE = 0.01


@dataclass(frozen=True, eq=False)
class FittedTrajectory:
    """The checked trajectory, the path indices of its knots and the refinement rounds taken."""

    trajectory: Trajectory
    knots: np.ndarray
    rounds: int
    added_knots: int
    failures: int = 0  # samples still failing (``strict=False`` only)


def _failures(traj: Trajectory, layer, max_curvature: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool outside the corridor, (N,) bool turning too tight."""
    outside = ~in_corridor(traj.position[:, :2], traj.velocity[:, :2], layer)
    if max_curvature is None:
        tight = np.zeros(len(traj.t), bool)
    else:
        tight = np.abs(traj.turn_curvature) > max_curvature * (1.0 + CURVATURE_TOLERANCE)
    return outside, tight


def fit_trajectory(path: np.ndarray, knots: np.ndarray, layer, distance: Callable[[np.ndarray], np.ndarray],
                   speed: SpeedConfig | None = None, attitude: AttitudeConfig | None = None,
                   terrain_normal=None, timing: str | None = None, min_turn_radius_m: float | None = None,
                   v_start_mps: float = 0.0, max_rounds: int = 8, end_headings=None,
                   strict: bool = True) -> FittedTrajectory:
    """The trajectory through ``path[knots]`` (path (K, 3), knots increasing indices), refined
    until every sample passes (module docstring). ``min_turn_radius_m`` None checks the
    corridor only; ``end_headings`` clamps the spline's ends (kinematic plans).

    ``strict`` False returns the last trajectory instead of raising: the paper's graph
    path turns on the spot at its nodes, so the spline's heading there, between the two
    edges', may be one no edge was checked at; the count is then in ``failures``.
    """
    path = np.asarray(path, float)
    knots = np.unique(np.r_[0, np.asarray(knots, np.int64), len(path) - 1])
    kmax = None if min_turn_radius_m is None else 1.0 / float(min_turn_radius_m)
    added = 0
    removed: set[int] = set()
    for rnd in range(max_rounds + 1):
        traj = build_trajectory(path[knots], distance, speed, attitude, terrain_normal=terrain_normal,
                                timing=timing, v_start_mps=v_start_mps, end_headings=end_headings)
        outside, tight = _failures(traj, layer, kmax)
        bad = outside | tight
        if not bad.any():
            return FittedTrajectory(traj, knots, rnd, added, 0)
        # the spline merges repeated waypoints; map its segments back to path indices
        kept = _kept_knots(path, knots)
        new, drop = [], []
        segs = np.unique(traj.spline.segment_of(traj.xi[outside]))
        segs = np.unique(np.clip(np.r_[segs - 1, segs, segs + 1], 0, len(kept) - 2))  # a sample at a knot
        for i in segs:
            a, b = kept[i], kept[i + 1]
            mid = (a + b) // 2
            if b - a > 1 and mid not in removed:
                new.append(mid)
        for j in np.flatnonzero(tight & ~outside):
            # too tight where the path is not: the spline overshoots the arcs' curvature steps;
            # the knot nearest the sample goes (a longer span rounds the step more gently)
            i = int(np.argmin(np.abs(traj.spline.knots - traj.xi[j])))
            i = min(max(i, 1), len(kept) - 2)  # the ends stay: their neighbours go
            if 0 < i < len(kept) - 1:
                drop.append(int(kept[i]))
        if (not new and not drop) or rnd == max_rounds:
            break
        added += len(new)
        removed.update(drop)
        knots = np.setdiff1d(np.unique(np.r_[knots, np.array(new, np.int64)]), np.array(drop, np.int64))
    if not strict:
        return FittedTrajectory(traj, knots, rnd, added, int(bad.sum()))
    j = int(np.flatnonzero(bad)[0])
    x, y = traj.position[j, :2]
    n_out, n_tight = int(outside.sum()), int(tight.sum())
    if outside[j]:
        why = "leaves the traversable corridor (the vehicle's footprint at its heading hits an obstacle or a slope)"
    else:
        why = (f"turns at radius {1.0 / abs(traj.turn_curvature[j]):.2f} m, tighter than min_turn_radius_m = "
               f"{min_turn_radius_m:g} m")
    raise TrajectoryError(f"the trajectory {why} at ({x:.1f}, {y:.1f}) m, t = {traj.t[j]:.1f} s, and adding "
                          f"knots did not cure it ({n_out} samples outside the corridor, {n_tight} too tight, after "
                          f"{added} added knots)")


def _kept_knots(path: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """The path indices of the spline's knots (the spline drops repeated consecutive waypoints)."""
    return knots[WaypointSpline.distinct(path[knots])]
