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
between — a ring about a metre wide around each obstacle — is checked once, when the map is
built: first by two exact bounds per pose and voxel in numba (:mod:`._footprint_kernels`: a face
axis of the box or the cube separating them, or the cube's inscribed ball meeting the box), and by
FCL on the poses those leave undecided (the same table as FCL on every pose, tested; on a 1 km
airborne tile FCL is asked about 2 % of them). The traversability layer
(:mod:`ompl_tactical.terrain.traversability`) holds the table; A*, the OMPL checkers and the
online map read it through the same kernels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._signals import DeferredSignals
from ..config import VehicleConfig

__all__ = ["FootprintGrid", "HEADING_BINS", "clearance_grid", "voxel_objects"]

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
    bound_decided: int = 0  # band poses the voxel bounds decided without FCL

    @property
    def any_heading(self) -> np.ndarray:
        """(ny, nx) bool: the vehicle fits in the cell at some heading."""
        return self.valid.any(axis=2)

    @classmethod
    def build(cls, tmap, vehicle: VehicleConfig, margin_m: float = 0.0, obstacle_points: np.ndarray | None = None,
              bins: int = HEADING_BINS, bounds: bool = True) -> FootprintGrid:
        """The table: FCL checks in the band between the inscribed and the circumscribed radius,
        on the poses the voxel bounds leave undecided (``bounds=False``: FCL on every pose;
        the same table, tested)."""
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
        rows, cols = np.nonzero(band)
        centres = v.grid.centres()[rows, cols]
        prim = tmap.mesh.locate_cells(v.grid)[0].reshape(v.shape)[rows, cols]  # the layer's triangles too
        normals = np.where((prim >= 0)[:, None], tmap.mesh.normals[np.maximum(prim, 0)], np.nan)
        ground = v.ground[rows, cols]
        h = vehicle.height_m - vehicle.ground_clearance_m
        angles = (np.arange(bins) + 0.0) * np.pi / bins
        rots, poses, ok = _box_poses(centres, ground, normals, angles, vehicle.ground_clearance_m + 0.5 * h)
        valid[rows[~ok], cols[~ok], :] = False  # no terrain normal there: no pose to check
        voxel = tmap.obstacle_voxel_m
        ask = np.zeros((len(rows), bins), bool)
        ask[ok] = True
        decided = 0
        half = np.array([0.5 * vehicle.length_m, 0.5 * vehicle.width_m, 0.5 * h])  # the box's half sides
        if bounds:  # what the face axes and the inscribed ball decide (_footprint_kernels)
            from ._footprint_kernels import COLLIDES, UNDECIDED

            verdict = _bound_verdicts(rots, poses, np.flatnonzero(ok), half, pts, voxel)
            known = ask & (verdict != UNDECIDED)
            k, b = np.nonzero(known)
            valid[rows[k], cols[k], b] = verdict[k, b] != COLLIDES
            ask &= ~known
            decided = len(k)
        ask_cells = np.flatnonzero(ask.any(axis=1))
        if len(ask_cells) == 0:
            return cls(valid, 0, n_band, clear, decided)
        import fcl

        # only obstacle voxels whose bounding ball meets the box's, about its centre at a cell FCL
        # is asked about (every heading turns the box about that centre), can touch it: 3-D, so
        # the canopy over the band is left out (a 10 M point park: 180 k -> 28 k voxels)
        reach = float(np.linalg.norm(half)) + 0.5 * np.sqrt(3.0) * voxel + 0.01
        near = _near_band(pts, poses[ask_cells], reach)
        objs = voxel_objects(pts[near], voxel)
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objs)
        manager.setup()
        box = fcl.CollisionObject(fcl.Box(vehicle.length_m, vehicle.width_m, h), fcl.Transform())
        request = fcl.CollisionRequest()
        checks = 0
        with DeferredSignals() as deferred:  # FCL's Cython callback swallows a KeyboardInterrupt
            for i in ask_cells:
                deferred.raise_if_any()
                r, c = rows[i], cols[i]
                for b in np.flatnonzero(ask[i]):
                    box.setTransform(fcl.Transform(rots[i, b], poses[i]))
                    data = fcl.CollisionData(request=request)
                    manager.collide(box, data, fcl.defaultCollisionCallback)
                    valid[r, c, b] = not data.result.is_collision
                    checks += 1
        deferred.raise_if_any()
        return cls(valid, checks, n_band, clear, decided)


def voxel_objects(centres: np.ndarray, voxel_m: float) -> list:
    """FCL collision objects of cubes of side ``voxel_m`` at ``centres`` (K, 3), sharing one
    ``fcl.Box`` geometry and placed by ``setTranslation`` (an ``fcl.Transform`` built from each
    numpy row costs more than the object: 180 k voxels of a 10 M point park took 0.39 s, 0.25 s
    this way). python-fcl keeps the shared geometry alive while any object refers to it and
    never deletes it from an object (tested: objects outliving the others and the geometry's
    own name)."""
    import fcl

    cube = fcl.Box(voxel_m, voxel_m, voxel_m)
    identity = fcl.Transform()
    objects = []
    for centre in centres:
        obj = fcl.CollisionObject(cube, identity)
        obj.setTranslation(centre)
        objects.append(obj)
    return objects


def _box_poses(centres_xy: np.ndarray, ground: np.ndarray, normals: np.ndarray, angles: np.ndarray,
               lift_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box's rotation (K, B, 3, 3) and centre (K, 3) at each band cell, and where a pose exists
    (K,) (a finite terrain normal and height): body z along the normal, body x the heading
    projected on the terrain, the centre ``lift_m`` above the ground along the normal; all cells
    at once."""
    n = np.asarray(normals, np.float64)
    ok = np.isfinite(n).all(axis=1) & np.isfinite(ground)
    n = np.where(ok[:, None], n, [0.0, 0.0, 1.0])
    centre = np.column_stack([centres_xy[:, 0], centres_xy[:, 1], ground]) + n * lift_m
    fwd = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)  # (B, 3)
    x = fwd[None, :, :] - n[:, None, :] * (fwd @ n.T).T[:, :, None]  # (K, B, 3)
    x /= np.sqrt((x * x).sum(axis=2))[:, :, None]
    y = np.cross(n[:, None, :], x)
    rots = np.ascontiguousarray(np.stack([x, y, np.broadcast_to(n[:, None, :], x.shape)], axis=3))
    return rots, centre, ok


def _bound_verdicts(rots: np.ndarray, poses: np.ndarray, cells: np.ndarray, half: np.ndarray, points: np.ndarray,
                    side: float) -> np.ndarray:
    """(K, B) verdicts of :func:`~ompl_tactical.terrain._footprint_kernels.box_verdicts` for the
    poses of ``cells``, the cells split over the cores."""
    from .._arrays import column_max, column_min
    from .._parallel import over_cores
    from ._footprint_kernels import UNDECIDED, box_verdicts, voxel_buckets

    pts = np.ascontiguousarray(points, np.float64)
    verdict = np.full(rots.shape[:2], UNDECIDED, np.int8)
    if len(cells) == 0:
        return verdict
    size = float(np.linalg.norm(half)) + side  # at least the reach of box_verdicts
    lo = column_min(pts[:, :2])
    nb = np.maximum(np.ceil((column_max(pts[:, :2]) - lo) / size).astype(np.int64), 1)
    order, starts = voxel_buckets(pts, lo[0], lo[1], size, nb[0], nb[1])
    rots, poses = np.ascontiguousarray(rots), np.ascontiguousarray(poses)
    over_cores(len(cells), lambda idx: box_verdicts(cells[idx], rots, poses, half, pts, order, starts, lo[0], lo[1],
                                                     size, nb[0], nb[1], side, 1e-6, verdict))
    return verdict


def _near_band(points: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: the ``points`` within ``radius`` of one of the ``centres`` (both (., 3))."""
    from scipy.spatial import cKDTree

    from .._parallel import tree_query

    d, _ = tree_query(cKDTree(centres), np.ascontiguousarray(points), k=1, distance_upper_bound=radius)
    return np.isfinite(d)

