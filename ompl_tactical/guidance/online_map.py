r"""The map the vehicle builds as it drives: eq. (1) on a fixed grid, updated where a scan lands.

Offline, the terrain map is rebuilt from the whole cloud (Delaunay over the cells'
mean points, incenters, a KD-tree of obstacle points). Online that costs seconds per
scan, so this map keeps the voxel grid of eq. (1) over the whole world and folds each
scan in, touching only the cells the scan reached and the band around them whose
derived values can change:

* per cell, terrain points' count and height sum, obstacle points' count and lowest
  and highest z, so occupancy (eq. 1) is re-decided whenever the ground under them is
  better known: a cell is occupied when ``[lo, hi]`` meets the band
  ``[ground + obstacle_floor_m, ground + vehicle height]``, the ground being the fused
  estimate below (seen, or filled from the cells around). Points a one-plane-per-scan
  segmentation wrongly calls obstacle lie at ground level and occupy nothing; a trunk,
  a wall or a rock rises through the band;
* the ground height: the mean terrain height where seen, filled from the seen cells
  around (normalised Gaussian) in the touched window, the start's height elsewhere;
* the obstacle distance :math:`d_2`: the Euclidean distance transform of the occupied
  cells (minus half a cell, capped at ``distance_cap_m``), recomputed in the window
  that a change can reach;
* the search graph: the cells, 8-connected, with fixed CSR topology (edge ``8 i + k``
  goes from cell ``i`` to its ``k``-th neighbour). On a regular grid the cell centres are
  co-circular, so both diagonals of a square are Delaunay edges; incenters would only
  repeat the cell centres' half-way points, so the online graph keeps the cells.
  A cell is a valid node when it is not occupied, its clearance is at least half the
  vehicle width plus ``margin_m`` and its slope within ``max_slope_deg``; an edge has
  its 3-D length when both ends are valid and its grade is within the limit, else
  infinite length. Where either end's ground is unseen, slope and grade are unknown:
  the edge is traversable and horizontal.

Unseen cells are traversable, as in the paper. What an update touched is returned, so
the planner knows whether its path is affected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import TacticalConfig
from ..planning.astar import csr_lengths
from ..pointcloud.cloud import OBSTACLE, TERRAIN
from ..terrain.segmentation import GroundSurface

__all__ = ["OnlineMap", "MapUpdate", "NEIGHBOURS"]

#: (dy, dx) of the 8 neighbours, in edge-slot order.
NEIGHBOURS = np.array([(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)])


@dataclass(frozen=True)
class MapUpdate:
    """What one scan changed: the window of cells recomputed (row/col slices) and counts."""

    rows: slice
    cols: slice
    points: int
    newly_seen: int
    newly_occupied: int


class OnlineMap:
    """A growing voxel map over ``size_m`` x ``size_m`` with its search graph (see module doc)."""

    def __init__(self, size_m: float, config: TacticalConfig, start_height_m: float = 0.0,
                 distance_cap_m: float = 20.0, margin_m: float = 0.0, obstacle_floor_m: float | None = None):
        self.config = config
        self.cell_m = float(config.cell_size_m)
        n = int(np.ceil(size_m / self.cell_m))
        self.shape = (n, n)
        self.origin = np.zeros(2)
        self.distance_cap_m = float(distance_cap_m)
        self.margin_m = float(margin_m)
        v = config.vehicle
        self.obstacle_floor_m = float(v.ground_clearance_m if obstacle_floor_m is None else obstacle_floor_m)
        self.t_n = np.zeros(self.shape, np.int32)
        self.t_sz = np.zeros(self.shape)
        self.o_n = np.zeros(self.shape, np.int32)
        self.o_lo = np.full(self.shape, np.inf)
        self.o_hi = np.full(self.shape, -np.inf)
        self.ground = np.full(self.shape, float(start_height_m))
        self.occupied = np.zeros(self.shape, bool)
        self.distance = np.full(self.shape, self.distance_cap_m)
        self.valid = np.ones(self.shape, bool)
        self.points_total = 0
        iy, ix = np.mgrid[0:n, 0:n]
        self.centres = np.stack([ix, iy], -1) * self.cell_m + 0.5 * self.cell_m
        self.indptr = np.arange(0, 8 * n * n + 1, 8, dtype=np.int32)
        nb = np.stack([iy[..., None] + NEIGHBOURS[:, 0], ix[..., None] + NEIGHBOURS[:, 1]], -1)  # (n, n, 8, 2)
        inside = (nb >= 0).all(-1) & (nb < n).all(-1)
        self._inside = inside
        self.indices = np.where(inside, nb[..., 0] * n + nb[..., 1], (iy * n + ix)[..., None]).astype(np.int32)
        self.indices = self.indices.reshape(-1)
        self.lengths = np.full((n, n, 8), np.inf, dtype=np.float32)  # the A* kernel's layout
        self._refresh(slice(0, n), slice(0, n))

    # -- queries ---------------------------------------------------------------------
    @property
    def seen(self) -> np.ndarray:
        return (self.t_n > 0) | (self.o_n > 0)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(N,) flat cell index of points (clipped to the grid)."""
        f = np.floor(np.asarray(xy, float).reshape(-1, 2) / self.cell_m).astype(np.int64)
        f = np.clip(f, 0, self.shape[0] - 1)
        return f[:, 1] * self.shape[1] + f[:, 0]

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """d2 at points (..., >=2), looked up in the grid (for eq. 17's speeds)."""
        p = np.asarray(points, float)
        return self.distance.reshape(-1)[self.cell_of(p[..., :2].reshape(-1, 2))].reshape(p.shape[:-1])

    def normal_at(self, xy: np.ndarray) -> np.ndarray:
        """Unit ground normals at (N, 2) points, from the ground grid's central differences."""
        gy, gx = np.gradient(self.ground, self.cell_m)
        c = self.cell_of(xy)
        n = np.column_stack([-gx.reshape(-1)[c], -gy.reshape(-1)[c], np.ones(len(c))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    # -- updates ---------------------------------------------------------------------
    def add_scan(self, points: np.ndarray, labels: np.ndarray) -> MapUpdate:
        """Fold labelled points (in I, metres) into the map; recompute the touched window."""
        pts = np.asarray(points, float)
        n = self.shape[0]
        f = np.floor(pts[:, :2] / self.cell_m).astype(np.int64)
        ok = (f >= 0).all(1) & (f < n).all(1)
        pts, f, labels = pts[ok], f[ok], np.asarray(labels)[ok]
        if len(pts) == 0:
            return MapUpdate(slice(0, 0), slice(0, 0), 0, 0, 0)
        flat = f[:, 1] * n + f[:, 0]
        # the window whose derived values can change: the scan's cells, plus the
        # distance cap and the ground fill's reach around them (nothing outside changes)
        margin = int(np.ceil((self.distance_cap_m + 4.0) / self.cell_m)) + 2
        r0, c0 = f[:, 1].min(), f[:, 0].min()
        r1, c1 = f[:, 1].max() + 1, f[:, 0].max() + 1
        rows = slice(max(0, r0 - margin), min(n, r1 + margin))
        cols = slice(max(0, c0 - margin), min(n, c1 + margin))
        seen_before = self.seen[rows, cols]
        occ_before = self.occupied[rows, cols].copy()
        t = labels == TERRAIN
        np.add.at(self.t_n.reshape(-1), flat[t], 1)
        np.add.at(self.t_sz.reshape(-1), flat[t], pts[t, 2])
        o = labels == OBSTACLE
        np.add.at(self.o_n.reshape(-1), flat[o], 1)
        np.minimum.at(self.o_lo.reshape(-1), flat[o], pts[o, 2])
        np.maximum.at(self.o_hi.reshape(-1), flat[o], pts[o, 2])
        self.points_total += len(pts)
        self._refresh(rows, cols)
        return MapUpdate(rows, cols, int(len(pts)), int((self.seen[rows, cols] & ~seen_before).sum()),
                         int((self.occupied[rows, cols] & ~occ_before).sum()))

    def _refresh(self, rows: slice, cols: slice) -> None:
        """Recompute ground, occupancy, distance, validity and edge lengths in a window."""
        v = self.config.vehicle
        cell = self.cell_m
        tn = self.t_n[rows, cols]
        known = tn > 0
        height = np.where(known, self.t_sz[rows, cols] / np.maximum(tn, 1), np.nan)
        if known.any():
            surf = GroundSurface(np.zeros(2), cell, height.copy())
            surf.fill_holes()
            self.ground[rows, cols] = surf.z
        g = self.ground[rows, cols]
        on = self.o_n[rows, cols] > 0
        lo, hi = self.o_lo[rows, cols], self.o_hi[rows, cols]
        band = (hi > g + self.obstacle_floor_m) & (lo <= g + v.height_m)
        self.occupied[rows, cols] = on & band
        self._distance(rows, cols)
        self._edges(rows, cols)

    def _distance(self, rows: slice, cols: slice) -> None:
        from scipy import ndimage

        n = self.shape[0]
        reach = int(np.ceil(self.distance_cap_m / self.cell_m)) + 1
        R = slice(max(0, rows.start - reach), min(n, rows.stop + reach))
        C = slice(max(0, cols.start - reach), min(n, cols.stop + reach))
        occ = self.occupied[R, C]
        if occ.any():
            d = ndimage.distance_transform_edt(~occ) * self.cell_m - 0.5 * self.cell_m
            d = np.clip(d, 0.0, self.distance_cap_m)
        else:
            d = np.full(occ.shape, self.distance_cap_m)
        self.distance[rows, cols] = d[rows.start - R.start: rows.stop - R.start,
                                      cols.start - C.start: cols.stop - C.start]

    def _edges(self, rows: slice, cols: slice) -> None:
        v = self.config.vehicle
        n = self.shape[0]
        # node validity in the window grown by one cell (edges into the window need it)
        R = slice(max(0, rows.start - 1), min(n, rows.stop + 1))
        C = slice(max(0, cols.start - 1), min(n, cols.stop + 1))
        gy, gx = np.gradient(self.ground[R, C], self.cell_m)
        known = self.t_n > 0  # unseen ground has no known slope: traversable, as in the paper
        slope_ok = ~known[R, C] | (np.hypot(gx, gy) <= np.tan(np.deg2rad(v.max_slope_deg)))
        clear = self.distance[R, C] >= 0.5 * v.width_m + self.margin_m
        self.valid[R, C] = ~self.occupied[R, C] & clear & slope_ok
        # outgoing edges of every cell in R x C
        iy, ix = np.mgrid[R, C]
        grade_max = np.tan(np.deg2rad(v.max_slope_deg))
        for k, (dy, dx) in enumerate(NEIGHBOURS):
            jy, jx = np.clip(iy + dy, 0, n - 1), np.clip(ix + dx, 0, n - 1)
            inside = self._inside[R, C, k]
            horiz = self.cell_m * np.hypot(dy, dx)
            both = known[R, C] & known[jy, jx]
            dz = np.where(both, self.ground[jy, jx] - self.ground[R, C], 0.0)
            ok = inside & self.valid[R, C] & self.valid[jy, jx] & (np.abs(dz) <= grade_max * horiz)
            self.lengths[R, C, k] = csr_lengths(np.where(ok, np.sqrt(horiz ** 2 + dz ** 2), np.inf))
