"""Polylines: 3-D length and resampling by arc length (path metrics, exposure, the online loop)."""

from __future__ import annotations

import numpy as np

__all__ = ["resample_polyline", "polyline_length"]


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


def polyline_length(points: np.ndarray) -> float:
    """Sum of the segment lengths (m) of a (K, D) polyline; 0 for fewer than two points."""
    points = np.asarray(points, float)
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0
