r"""What a vehicle would be asked to do along a trajectory, measured against the terrain.

Reported for ``summary.json`` (and the planned work on drivable trajectories):
``max_curvature_per_m`` (eq. 20), ``max_lateral_accel_mps2`` (:math:`v^2 \kappa`),
``max_long_accel_mps2`` (:math:`|dv/dt|` between samples: the paper timing's speed steps at
segment joints show up here), ``max_steering_deg``, ``min_clearance_m`` (the smallest
horizontal distance from a sample, the vehicle's centre line, to a blocked cell) and
``samples_outside_corridor`` (samples where the traversability layer's footprint rule fails
at the sample's own heading: the trajectory leaves the corridor A* validated).
"""

from __future__ import annotations

import numpy as np

from .reference import Trajectory

__all__ = ["drivability"]


def drivability(traj: Trajectory, layer, blocked: np.ndarray | None = None) -> dict:
    """The measures of the module docstring for ``traj`` on a traversability ``layer``.

    ``blocked`` (ny, nx) bool, the occupied and void cells of the layer's grid, gives
    ``min_clearance_m``; without it that field is None.
    """
    from ..terrain._traversability_kernels import heading_bin

    v = traj.speed
    curv = np.nan_to_num(traj.curvature, nan=0.0)
    dt = np.diff(traj.t)
    long = np.abs(np.diff(v)) / np.where(dt > 0, dt, np.inf) if len(v) > 1 else np.zeros(1)
    xy = traj.position[:, :2]
    r, c, inside = layer.grid.index(xy)
    bins = layer.valid_heading.shape[2]
    b = np.array([heading_bin(float(vx), float(vy), bins) for vx, vy in traj.velocity[:, :2]])
    ok = inside & layer.valid_heading[r, c, b]
    out = {
        "max_curvature_per_m": round(float(curv.max()), 4),
        "max_lateral_accel_mps2": round(float((v ** 2 * curv).max()), 4),
        "max_long_accel_mps2": round(float(long.max()), 4),
        "max_steering_deg": round(float(np.degrees(np.abs(traj.steering).max())), 3),
        "min_clearance_m": None,
        "samples_outside_corridor": int((~ok).sum()),
        "samples": int(len(xy)),
    }
    if blocked is not None and blocked.any():
        out["min_clearance_m"] = round(float(_distance_to_cells(xy, blocked, layer.grid).min()), 3)
    return out


def _distance_to_cells(xy: np.ndarray, blocked: np.ndarray, grid) -> np.ndarray:
    """(N,) horizontal distance from points to the nearest blocked cell's square (0 inside one)."""
    from scipy.spatial import cKDTree

    centres = grid.centres()[blocked]
    half = 0.5 * grid.cell_m
    _, idx = cKDTree(centres).query(xy, k=min(8, len(centres)))
    idx = np.atleast_2d(idx.T).T if idx.ndim == 1 else idx
    gap = np.maximum(np.abs(xy[:, None, :] - centres[idx]) - half, 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1)
