"""Measures of a path: 3-D length, distance to obstacles along it, share near cover."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["PathMetrics", "path_metrics", "resample_polyline"]


@dataclass(frozen=True)
class PathMetrics:
    path_length_m: float
    mean_obstacle_distance_m: float
    share_within_3m: float


def resample_polyline(points: np.ndarray, step_m: float) -> np.ndarray:
    """Points every ``step_m`` metres of arc length along a 3-D polyline (ends included)."""
    points = np.asarray(points, float)
    if len(points) < 2:
        return points.copy()
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(int(np.ceil(s[-1] / step_m)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, points[:, k]) for k in range(3)])


def path_metrics(waypoints: np.ndarray, distance: Callable[[np.ndarray], np.ndarray],
                 step_m: float = 0.5) -> PathMetrics:
    """Length (sum of 3-D segments) and d2(., O) sampled every ``step_m`` along the path."""
    waypoints = np.asarray(waypoints, float)
    length = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()) if len(waypoints) > 1 else 0.0
    samples = resample_polyline(waypoints, step_m)
    d = distance(samples)
    return PathMetrics(length, float(np.mean(d)), float(np.mean(d < 3.0)))
