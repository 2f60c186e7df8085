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
  that a change can reach. Offline, d2 is the distance to obstacle *points*; online the
  map keeps no points (a KD-tree over a million points per scan costs more than the
  cycle), so it measures to occupied cells: ``terrain.obstacle_distance: cells`` gives
  the offline planner the same definition (the README measures the difference);
* the traversability layer (:class:`~ompl_tactical.terrain.traversability.TraversabilityMap`)
  over the whole grid, rewritten in the window: ground, known ground, ``cell_ok`` (not
  occupied, slope within ``max_slope_deg`` or unknown), clearance = d2, and the
  footprint rule of the disc (clearance at least half the vehicle width plus
  ``margin_m``, at every heading: with 8-connected moves, a per-heading box rule leaves
  cells where the box fits only between the grid's headings, dead ends; measured);
* the search graph: the cells, 8-connected, with fixed CSR topology (edge ``8 i + k``
  goes from cell ``i`` to its ``k``-th neighbour). On a regular grid the cell centres are
  co-circular, so both diagonals of a square are Delaunay edges; incenters would only
  repeat the cell centres' half-way points, so the online graph keeps the cells. Each
  edge weighs the eq. (3) cost of its motion when the layer's motion rule accepts it
  (the same kernels as offline A* and OMPL), infinity otherwise; where either end's
  ground is unseen, the motion is horizontal and its grade unchecked.

Unseen cells are traversable, as in the paper. What an update touched is returned, so
the planner knows whether its path is affected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import TacticalConfig
from ..planning.astar import csr_lengths
from ..planning.cost import TacticalCost
from ..pointcloud.cloud import OBSTACLE, TERRAIN
from ..terrain.footprint import clearance_grid
from ..terrain.grid import Grid
from ..terrain.ground_surface import GroundSurface
from ..terrain.traversability import TraversabilityMap, slope_ok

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
    """A growing voxel map over ``size_m`` x ``size_m`` with its layer and search graph (module doc).

    ``cost`` (default: ``config.planner``'s kappa) weighs the graph's edges.
    """

    def __init__(self, size_m: float, config: TacticalConfig, start_height_m: float = 0.0,
                 distance_cap_m: float = 20.0, margin_m: float = 0.0, obstacle_floor_m: float | None = None,
                 cost: TacticalCost | None = None):
        self.config = config
        self.cell_m = float(config.cell_size_m)
        n = int(np.ceil(size_m / self.cell_m))
        self.grid = Grid((0.0, 0.0), self.cell_m, (n, n))
        self.shape = self.grid.shape
        self.distance_cap_m = float(distance_cap_m)
        self.margin_m = float(margin_m)
        self.cost = cost or TacticalCost.from_config(config.planner)
        v = config.vehicle
        self.obstacle_floor_m = float(v.ground_clearance_m if obstacle_floor_m is None else obstacle_floor_m)
        self.t_n = np.zeros(self.shape, np.int32)
        self.t_sz = np.zeros(self.shape)
        self.o_n = np.zeros(self.shape, np.int32)
        self.o_lo = np.full(self.shape, np.inf)
        self.o_hi = np.full(self.shape, -np.inf)
        self.occupied = np.zeros(self.shape, bool)
        self.driven = np.zeros(self.shape, bool)  # cells the vehicle has driven through (mark_driven)
        self.layer = TraversabilityMap.open_field(self.grid, np.full(self.shape, float(start_height_m)),
                                                  v.max_slope_deg, self.distance_cap_m, bins=1)
        self.points_total = 0
        self.centres = self.grid.centres()
        iy, ix = np.mgrid[0:n, 0:n]
        self.indptr = np.arange(0, 8 * n * n + 1, 8, dtype=np.int32)
        nb = np.stack([iy[..., None] + NEIGHBOURS[:, 0], ix[..., None] + NEIGHBOURS[:, 1]], -1)  # (n, n, 8, 2)
        inside = (nb >= 0).all(-1) & (nb < n).all(-1)
        self.indices = np.where(inside, nb[..., 0] * n + nb[..., 1], (iy * n + ix)[..., None]).astype(np.int32)
        self.indices = self.indices.reshape(-1)
        self.costs = np.full((n, n, 8), np.inf, dtype=np.float32)  # the A* kernel's layout (csr_lengths)
        self.kfield = np.empty(self.shape)  # kappa (eq. 5) of d2 per cell (+ mu4 x prior), for the cost kernel
        self._refresh(slice(0, n), slice(0, n))

    # -- queries ---------------------------------------------------------------------
    @property
    def seen(self) -> np.ndarray:
        """(n, n) bool: cells with any return."""
        return self._seen(slice(None), slice(None))

    def _seen(self, rows: slice, cols: slice) -> np.ndarray:
        """:attr:`seen` in a window, without the whole grid."""
        return (self.t_n[rows, cols] > 0) | (self.o_n[rows, cols] > 0)

    @property
    def ground(self) -> np.ndarray:
        """(n, n) metres: the fused ground height."""
        return self.layer.ground

    @property
    def distance(self) -> np.ndarray:
        """(n, n) metres: d2, the capped distance to the nearest occupied cell."""
        return self.layer.d2

    @property
    def valid(self) -> np.ndarray:
        """(n, n) bool: the layer's valid cells (nodes of the graph)."""
        return self.layer.valid

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(N,) flat cell index of points (clipped to the grid)."""
        return self.grid.flat_index(np.asarray(xy, float).reshape(-1, 2))

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """d2 at points (..., >=2), looked up in the grid (for eq. 17's speeds)."""
        p = np.asarray(points, float)
        return self.distance.reshape(-1)[self.cell_of(p[..., :2].reshape(-1, 2))].reshape(p.shape[:-1])

    @property
    def visibility(self) -> np.ndarray | None:
        """(n, n) the visibility prior the edges carry (:meth:`set_visibility`), or None."""
        return self.layer.visibility

    def surface(self) -> np.ndarray:
        """(n, n) metres: the 2.5-D maximum height, the fused ground raised to each cell's highest
        obstacle return (what lines of sight pass over)."""
        return np.where(self.o_n > 0, np.maximum(self.o_hi, self.ground), self.ground)

    def set_visibility(self, probability: np.ndarray) -> None:
        """Weigh the edges by ``cost.mu4`` x this visibility prior (per cell, in [0, 1]) from now
        on, as the offline cost field does (eq. 3 with the exposure term); every edge is re-costed."""
        self.layer.set_visibility(probability)  # checked there: a grid of probabilities in [0, 1]
        self.kfield[:, :] = self.cost.kappa(self.layer.d2) + self.cost.mu4 * self.visibility
        n = self.shape[0]
        self._edges(slice(0, n), slice(0, self.shape[1]))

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
        r, c, ok = self.grid.index(pts[:, :2])
        pts, r, c, labels = pts[ok], r[ok], c[ok], np.asarray(labels)[ok]
        if len(pts) == 0:
            return MapUpdate(slice(0, 0), slice(0, 0), 0, 0, 0)
        flat = r * self.shape[1] + c
        # the window whose derived values can change: the scan's cells, plus the
        # distance cap and the ground fill's reach around them (nothing outside changes)
        margin = int(np.ceil((self.distance_cap_m + 4.0) / self.cell_m)) + 2
        rows, cols = self.grid.window(slice(int(r.min()), int(r.max()) + 1), slice(int(c.min()), int(c.max()) + 1),
                                      margin)
        seen_before = self._seen(rows, cols)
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
        return MapUpdate(rows, cols, int(len(pts)), int((self._seen(rows, cols) & ~seen_before).sum()),
                         int((self.occupied[rows, cols] & ~occ_before).sum()))

    def mark_driven(self, xy: np.ndarray) -> int:
        """The cells under (N, 2) driven positions stay valid from now on (the vehicle has been
        there without touching anything): a passage whose walls are mapped only after the vehicle
        came through it, and that the clearance rule then closes, stays a way back. Returns how
        many cells were new."""
        r, c, inside = self.grid.index(np.asarray(xy, float).reshape(-1, 2))
        r, c = r[inside], c[inside]
        new = ~self.driven[r, c]
        if not new.any():
            return 0
        r, c = r[new], c[new]
        self.driven[r, c] = True
        rows, cols = self.grid.window(slice(int(r.min()), int(r.max()) + 1), slice(int(c.min()), int(c.max()) + 1), 0)
        self._derive(rows, cols)
        return int(len(np.unique(r * self.shape[1] + c)))

    def _refresh(self, rows: slice, cols: slice) -> None:
        """Re-fuse the ground in a window, then re-derive everything that follows from it."""
        tn = self.t_n[rows, cols]
        known = tn > 0
        if known.any():
            surf = GroundSurface(np.zeros(2), self.cell_m, np.where(known, self.t_sz[rows, cols] / np.maximum(tn, 1),
                                                                   np.nan))
            surf.fill_holes()
            self.layer.ground[rows, cols] = surf.z
        self._derive(rows, cols)

    def _derive(self, rows: slice, cols: slice) -> None:
        """Occupancy, d2, the layer and the edge costs in a window, from the per-cell state and ground."""
        v = self.config.vehicle
        ground = self.layer.ground
        g = ground[rows, cols]
        on = self.o_n[rows, cols] > 0
        lo, hi = self.o_lo[rows, cols], self.o_hi[rows, cols]
        self.occupied[rows, cols] = on & (hi > g + self.obstacle_floor_m) & (lo <= g + v.height_m)
        # the layer in the window grown by one cell (its slopes read the window's ground),
        # slopes by central differences over one more cell, as over the whole grid
        R, C = self.grid.window(rows, cols, 1)
        R2, C2 = self.grid.window(rows, cols, 2)
        inner = (slice(R.start - R2.start, R.stop - R2.start), slice(C.start - C2.start, C.stop - C2.start))
        ok = slope_ok(ground[R2, C2], self.t_n[R2, C2] > 0, self.cell_m, v.max_slope_deg)[inner]
        clear = self.layer.d2[R, C].copy()  # d2 changes in the window only; the ring keeps its value
        clear[rows.start - R.start: rows.stop - R.start, cols.start - C.start: cols.stop - C.start] = \
            self._distance(rows, cols)
        driven = self.driven[R, C]
        self.layer.set_window(R, C, ground=ground[R, C], known=self.t_n[R, C] > 0,
                              cell_ok=(~self.occupied[R, C] & ok) | driven, clearance=clear,
                              footprint=((clear >= 0.5 * v.width_m + self.margin_m) | driven)[:, :, None], d2=clear)
        self.kfield[R, C] = self.cost.kappa(clear)
        if self.visibility is not None:
            self.kfield[R, C] += self.cost.mu4 * self.visibility[R, C]
        self._edges(R, C)

    def _distance(self, rows: slice, cols: slice) -> np.ndarray:
        """d2 in the window: the capped distance transform of the occupied cells around it."""
        reach = int(np.ceil(self.distance_cap_m / self.cell_m)) + 1
        R, C = self.grid.window(rows, cols, reach)
        d = np.minimum(clearance_grid(self.occupied[R, C], self.cell_m), self.distance_cap_m)
        return d[rows.start - R.start: rows.stop - R.start, cols.start - C.start: cols.stop - C.start]

    def _edges(self, R: slice, C: slice) -> None:
        """Eq. (3) costs of the outgoing edges of every cell in R x C (inf where not traversable)."""
        from ..planning._cost_kernels import grid_edge_costs

        out = np.empty((R.stop - R.start, C.stop - C.start, 8))
        grid_edge_costs(*self.layer.kernel_args, self.kfield, _DYS, _DXS, R.start, R.stop, C.start, C.stop, out)
        self.costs[R, C] = csr_lengths(out.reshape(-1)).reshape(out.shape)


_DYS = np.ascontiguousarray(NEIGHBOURS[:, 0], np.int64)
_DXS = np.ascontiguousarray(NEIGHBOURS[:, 1], np.int64)
