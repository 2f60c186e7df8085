r"""What a vehicle would be asked to do along a trajectory, measured against the terrain.

Reported for ``summary.json``: ``max_curvature_per_m`` (the turn curvature about the body
z axis, what a turning radius bounds; ``max_curvature_3d_per_m`` is eq. (20)'s, which also
holds the ground's bumps), ``max_lateral_accel_mps2`` (:math:`v^2 \kappa_z`),
``max_long_accel_mps2`` (:math:`|dv/dt|` between samples: the paper timing's speed steps at
segment joints show up here), ``max_steering_deg``, ``min_clearance_m`` (the smallest
horizontal distance from a sample, the vehicle's centre line, to a blocked cell) and
``samples_outside_corridor`` (samples where the traversability layer's footprint rule fails
at the sample's own heading: the trajectory leaves the corridor the planner validated).
"""

from __future__ import annotations

import numpy as np

from .reference import Trajectory

__all__ = ["drivability", "in_corridor", "limit_measures"]


def in_corridor(position_xy: np.ndarray, velocity_xy: np.ndarray, layer) -> np.ndarray:
    """(N,) bool: the layer's footprint rule holds at each sample at its own heading
    (the bin of its velocity; the graph's edges and the kinematic arcs use the same rule)."""
    from ..terrain._traversability_kernels import heading_bins

    r, c, inside = layer.grid.index(position_xy)
    v = np.asarray(velocity_xy, np.float64)
    b = heading_bins(np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1]), layer.valid_heading.shape[2])
    return inside & layer.valid_heading[r, c, b]


def limit_measures(t: np.ndarray, speed: np.ndarray, turn_curvature: np.ndarray, steering: np.ndarray) -> dict:
    """The measures a vehicle's limits bound, from samples in time: ``max_curvature_per_m``
    (|turn curvature|), ``max_lateral_accel_mps2`` (v^2 |kappa_z|), ``max_long_accel_mps2``
    (|dv/dt| between samples) and ``max_steering_deg``. A trajectory's and a drive's rows
    (``simulate``) are measured alike."""
    kz = np.abs(np.nan_to_num(turn_curvature, nan=0.0))
    dt = np.diff(t)
    long = np.abs(np.diff(speed)) / np.where(dt > 0, dt, np.inf) if len(speed) > 1 else np.zeros(1)
    return {"max_curvature_per_m": round(float(kz.max()), 4),
            "max_lateral_accel_mps2": round(float((speed ** 2 * kz).max()), 4),
            "max_long_accel_mps2": round(float(long.max()), 4),
            "max_steering_deg": round(float(np.degrees(np.abs(steering).max())), 3)}


def drivability(traj: Trajectory, layer, blocked: np.ndarray | None = None) -> dict:
    """The measures of the module docstring for ``traj`` on a traversability ``layer``.

    ``blocked`` (ny, nx) bool, the occupied and void cells of the layer's grid, gives
    ``min_clearance_m``; without it that field is None.
    """
    xy = traj.position[:, :2]
    ok = in_corridor(xy, traj.velocity[:, :2], layer)
    out = limit_measures(traj.t, traj.speed, traj.turn_curvature, traj.steering)
    out.update({
        "max_curvature_3d_per_m": round(float(np.nan_to_num(traj.curvature, nan=0.0).max()), 4),
        "min_clearance_m": None,
        "samples_outside_corridor": int((~ok).sum()),
        "samples": int(len(xy)),
    })
    if blocked is not None and blocked.any():
        out["min_clearance_m"] = round(float(distance_to_cells(xy, blocked, layer.grid).min()), 3)
    return out


def distance_to_cells(xy: np.ndarray, blocked: np.ndarray, grid) -> np.ndarray:
    """(N,) horizontal distance from points to the nearest blocked cell's square (0 inside one)."""
    from scipy.spatial import cKDTree

    centres = grid.centres()[blocked]
    half = 0.5 * grid.cell_m
    _, idx = cKDTree(centres).query(xy, k=min(8, len(centres)))
    idx = np.atleast_2d(idx.T).T if idx.ndim == 1 else idx
    gap = np.maximum(np.abs(xy[:, None, :] - centres[idx]) - half, 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1)
