r"""Footprint validity with FCL: the vehicle's box, posed on the terrain, against the obstacles.

Per cell of the voxel map and per heading bin (``HEADING_BINS`` over :math:`[0, \pi)`;
the box is symmetric under a half turn), the cell is valid when the vehicle's box —
``length_m`` x ``width_m``, from ``ground_clearance_m`` to ``height_m`` above the
ground — centred on the cell, with body z along the terrain normal and body x along
the heading projected on the terrain (the terrain-aligned attitude), does not collide
with the obstacle set: the obstacle points thinned to ``obstacle_voxel_m`` voxels, each
an FCL box, in an FCL dynamic AABB tree (python-fcl).

FCL is only asked where the answer is not already known from the Euclidean distance
transform of the occupied cells: a cell closer than half the width to an occupied cell
collides at every heading (the box contains that disc), and a cell farther than half
the box's diagonal is clear at every heading (the disc contains the box). Everything
between — a ring about a metre wide around each obstacle — is checked with FCL, once,
when the map is built. The traversability layer (:mod:`ompl_tactical.terrain.traversability`) holds the
table; A*, the OMPL checkers and the online map read it through the same kernels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._signals import DeferredSignals
from ..config import VehicleConfig

__all__ = ["FootprintGrid", "HEADING_BINS", "clearance_grid"]

HEADING_BINS = 8


def clearance_grid(blocked: np.ndarray, cell_m: float) -> np.ndarray:
    """(ny, nx) metres from each cell centre to the nearest blocked cell's edge (inf if none)."""
    from scipy import ndimage

    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    edt = ndimage.distance_transform_edt(~blocked) * cell_m
    return np.maximum(edt - 0.5 * cell_m, 0.0)


@dataclass(eq=False)
class FootprintGrid:
    """``valid[r, c, b]``: the box at cell (r, c) with heading bin b is collision-free."""

    valid: np.ndarray  # (ny, nx, B) bool
    fcl_checks: int
    band_cells: int
    clearance: np.ndarray  # (ny, nx) metres to the nearest occupied cell (distance transform)

    @property
    def any_heading(self) -> np.ndarray:
        """(ny, nx) bool: the vehicle fits in the cell at some heading."""
        return self.valid.any(axis=2)

    @classmethod
    def build(cls, tmap, vehicle: VehicleConfig, margin_m: float = 0.0, obstacle_points: np.ndarray | None = None,
              bins: int = HEADING_BINS) -> FootprintGrid:
        """FCL checks in the band between the inscribed and the circumscribed radius."""
        v = tmap.voxels
        clear = clearance_grid(v.blocked, v.cell_m)
        inner = 0.5 * vehicle.width_m + margin_m
        outer = float(np.hypot(0.5 * vehicle.length_m, 0.5 * vehicle.width_m)) + margin_m
        valid = np.repeat((clear >= inner)[:, :, None], bins, axis=2)
        band = (clear >= inner) & (clear < outer)
        n_band = int(band.sum())
        pts = tmap.distance.points if obstacle_points is None else np.asarray(obstacle_points, float)
        if n_band == 0 or len(pts) == 0:
            return cls(valid, 0, n_band, clear)
        import fcl

        rows, cols = np.nonzero(band)
        centres = v.grid.centres()[rows, cols]
        normals = tmap.mesh.normal_at(centres)
        ground = v.ground[rows, cols]
        # only obstacle voxels near the band can touch a box there
        near = _near_band(pts, centres, outer + 1.0)
        voxel = tmap.obstacle_voxel_m
        objs = [fcl.CollisionObject(fcl.Box(voxel, voxel, voxel), fcl.Transform(p)) for p in pts[near]]
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objs)
        manager.setup()
        h = vehicle.height_m - vehicle.ground_clearance_m
        box = fcl.CollisionObject(fcl.Box(vehicle.length_m, vehicle.width_m, h), fcl.Transform())
        request = fcl.CollisionRequest()
        angles = (np.arange(bins) + 0.0) * np.pi / bins
        rots, poses, ok = _box_poses(centres, ground, normals, angles, vehicle.ground_clearance_m + 0.5 * h)
        valid[rows[~ok], cols[~ok], :] = False  # no terrain normal there: no pose to check
        checks = 0
        with DeferredSignals() as deferred:  # FCL's Cython callback swallows a KeyboardInterrupt
            for i in np.flatnonzero(ok):
                deferred.raise_if_any()
                r, c = rows[i], cols[i]
                for b in range(bins):
                    box.setTransform(fcl.Transform(rots[i, b], poses[i]))
                    data = fcl.CollisionData(request=request)
                    manager.collide(box, data, fcl.defaultCollisionCallback)
                    valid[r, c, b] = not data.result.is_collision
                checks += bins
        deferred.raise_if_any()
        return cls(valid, checks, n_band, clear)


def _box_poses(centres_xy: np.ndarray, ground: np.ndarray, normals: np.ndarray, angles: np.ndarray,
               lift_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box's rotation (K, B, 3, 3) and centre (K, 3) at each band cell, and where a pose exists
    (K,) (a finite terrain normal): body z along the normal, body x the heading projected on the
    terrain, the centre ``lift_m`` above the ground along the normal; all cells at once."""
    n = np.asarray(normals, np.float64)
    ok = np.isfinite(n).all(axis=1)
    n = np.where(ok[:, None], n, [0.0, 0.0, 1.0])
    centre = np.column_stack([centres_xy[:, 0], centres_xy[:, 1], ground]) + n * lift_m
    fwd = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)  # (B, 3)
    x = fwd[None, :, :] - n[:, None, :] * (fwd @ n.T).T[:, :, None]  # (K, B, 3)
    x /= np.sqrt((x * x).sum(axis=2))[:, :, None]
    y = np.cross(n[:, None, :], x)
    rots = np.ascontiguousarray(np.stack([x, y, np.broadcast_to(n[:, None, :], x.shape)], axis=3))
    return rots, centre, ok


def _near_band(points: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    from scipy.spatial import cKDTree

    d, _ = cKDTree(centres).query(points[:, :2], k=1, distance_upper_bound=radius, workers=-1)
    return np.isfinite(d)

