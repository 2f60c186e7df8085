"""Measures of a path: 3-D length, distance to obstacles along it, share near cover."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._polyline import polyline_length, resample_polyline

__all__ = ["PathMetrics", "path_metrics"]


@dataclass(frozen=True)
class PathMetrics:
    """3-D length (m), mean d2 along the path (m) and the share of it within 3 m of obstacles."""

    path_length_m: float
    mean_obstacle_distance_m: float
    share_within_3m: float


def path_metrics(waypoints: np.ndarray, distance: Callable[[np.ndarray], np.ndarray],
                 step_m: float = 0.5) -> PathMetrics:
    """Length (sum of 3-D segments) and d2(., O) sampled every ``step_m`` along the path."""
    waypoints = np.asarray(waypoints, float)
    length = polyline_length(waypoints)
    samples = resample_polyline(waypoints, step_m)
    d = distance(samples)
    return PathMetrics(length, float(np.mean(d)), float(np.mean(d < 3.0)))
