r"""The voxel map of eq. (1): terrain height, occupied and unexplored flags per cell.

The map is a 2.5-D grid in the global frame I with resolution matched to the vehicle
(by default half its width). Per cell :math:`(i, j)`:

- ``height[j, i]``: mean height of the terrain points in the cell (NaN if none);
- ``occupied[j, i]`` (:math:`v_{i,j} = 1`): an obstacle point lies in the band the
  vehicle sweeps, higher than ``ground_clearance_m`` and at most ``height_m`` above the
  ground, or something was seen in a cell where no ground was (a roof, a wall top);
  a canopy higher than the vehicle over visible ground leaves the cell free;
- ``unexplored[j, i]``: no point at all fell in the cell, and nothing says it was
  looked at. Unexplored cells count as traversable, as in the paper (Section II-A);
- ``void[j, i]``: no point fell in the cell although the sensor looked at it
  (rule ``airborne`` only, below). Void cells are blocked, like occupied ones.

What "unexplored" means depends on the sensor (``TerrainConfig.unseen``):

``traversable``
    The paper's rule, for maps a vehicle builds as it drives (the built-in world):
    a cell without returns has not been seen yet, and is traversable.
``airborne``
    An airborne survey looks down on every cell of its footprint, so a cell inside
    the footprint (the convex hull of the returns) without a return was seen and gave
    nothing back: water, a glass or dark roof, the ground under a roof whose returns
    are missing. Such a cell is *void* (blocked) when it lies farther than
    ``gap_fill_m`` from every terrain return, and so are the no-return cells around it
    out to the hole's rim; a hole with no such cell is a sampling gap between scan
    lines, and stays traversable, on the interpolated ground. Water also gives a few scattered returns
    that look like flat ground; so wherever fewer than ``min_return_share`` of the
    cells around (a window of about twice ``gap_fill_m``) returned anything, every
    cell is void, returns or not. Outside the footprint nothing was seen,
    and the paper's rule holds. The ground under a roof is never traversable: the
    roof's returns mark the cells occupied (obstacle points over no ground), and
    cells with no return at all are void.
``auto``
    ``airborne`` for LAS/LAZ input (the format of airborne surveys), ``traversable``
    otherwise.

The terrain map :math:`\mathcal{M}_\mathcal{T}` of eq. (1) is the set of cells with
terrain points that are not occupied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import VehicleConfig
from ..errors import TerrainError
from ..pointcloud.cloud import OBSTACLE, TERRAIN
from .grid import KERNEL_MIN_POINTS, Grid
from .ground_surface import GroundSurface

__all__ = ["VoxelMap", "MAX_MAP_CELLS", "check_map_size", "hull_corners"]


@dataclass(frozen=True, eq=False)
class VoxelMap:
    """A row-major grid (rows along y) over the XY plane; see the module docstring.

    Attributes
    ----------
    origin : (2,) float64, metres — the lower-left corner of cell (0, 0)
    cell_m : float, metres
    height : (ny, nx) float64, metres — mean terrain height, NaN where none was seen
    ground : (ny, nx) float64, metres — ``height`` with holes filled (for every cell)
    occupied, unexplored, void : (ny, nx) bool
    terrain_count : (ny, nx) int32 — terrain points per cell
    terrain_xy : (ny, nx, 2) float64 — mean XY of the terrain points (cell centre if none)
    """

    origin: np.ndarray
    cell_m: float
    height: np.ndarray
    ground: np.ndarray
    occupied: np.ndarray
    unexplored: np.ndarray
    terrain_count: np.ndarray
    terrain_xy: np.ndarray
    void: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.void is None:
            object.__setattr__(self, "void", np.zeros(self.height.shape, bool))

    @property
    def blocked(self) -> np.ndarray:
        """(ny, nx) bool: cells no vehicle may enter, occupied or void."""
        return self.occupied | self.void

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape

    @property
    def terrain_cells(self) -> np.ndarray:
        """(ny, nx) bool: the cells of :math:`\\mathcal{M}_\\mathcal{T}` (eq. 1, v = 0)."""
        return (self.terrain_count > 0) & ~self.occupied & ~self.void

    @property
    def grid(self) -> Grid:
        """The map's grid (origin, cell size, shape; indexing and cell centres)."""
        return Grid(tuple(self.origin), self.cell_m, self.shape)

    @classmethod
    def build(cls, points: np.ndarray, labels: np.ndarray, cell_m: float, vehicle: VehicleConfig,
              origin: np.ndarray | None = None, shape: tuple[int, int] | None = None,
              unseen: str = "traversable", gap_fill_m: float = 2.0, min_return_share: float = 0.15
              ) -> VoxelMap:
        """Register labelled points (N, 3) into a map with ``cell_m`` cells.

        ``origin``/``shape`` default to the points' XY bounding box. ``unseen`` is
        ``traversable`` or ``airborne`` (see the module docstring).
        """
        if unseen not in ("traversable", "airborne"):
            raise TerrainError(f"`unseen` must be 'traversable' or 'airborne', got {unseen!r}")
        points = np.asarray(points, dtype=np.float64)
        labels = np.asarray(labels)
        if not (cell_m > 0):
            raise TerrainError(f"`cell_size_m` must be > 0, got {cell_m!r}")
        if not (labels == TERRAIN).any():
            raise TerrainError("no terrain points: the segmentation labelled every point an obstacle")
        given_extent = origin is not None or shape is not None
        grid = Grid.covering(points[:, :2], cell_m, origin)
        if shape is not None:
            grid = Grid(grid.origin, cell_m, shape)
        origin = grid.origin_xy
        ny, nx = grid.shape
        check_map_size(grid)
        size = nx * ny
        kernels = len(points) >= KERNEL_MIN_POINTS  # one pass each, no (N,) masks and copies
        if kernels:
            from ._grid_kernels import voxel_sums

            pts = np.ascontiguousarray(points)
            lab = np.ascontiguousarray(labels)
            any_count, t_count, sz, sx, sy = voxel_sums(pts, lab, TERRAIN, origin[0], origin[1], float(cell_m), ny, nx)
            inside = None
        else:
            rows, cols, inside = grid.index(points[:, :2])
            flat = rows * nx + cols
            any_count = np.bincount(flat[inside], minlength=size)
            t_sel = inside & (labels == TERRAIN)
            tf = flat[t_sel]
            t_count = np.bincount(tf, minlength=size)
            sz = np.bincount(tf, points[t_sel, 2], size)
            sx = np.bincount(tf, points[t_sel, 0], size)
            sy = np.bincount(tf, points[t_sel, 1], size)
        if kernels:
            def occupied_of(ground_flat: np.ndarray) -> np.ndarray:
                from ._grid_kernels import voxel_occupancy

                return voxel_occupancy(pts, lab, OBSTACLE, ground_flat, t_count, origin[0], origin[1], float(cell_m),
                                       ny, nx, vehicle.ground_clearance_m, vehicle.height_m)
        else:
            def occupied_of(ground_flat: np.ndarray) -> np.ndarray:
                o_sel = inside & (labels == OBSTACLE)
                of = flat[o_sel]
                h_above = points[o_sel, 2] - ground_flat[of]
                no_ground = t_count[of] == 0
                hit = (h_above > vehicle.ground_clearance_m) & ((h_above <= vehicle.height_m) | no_ground)
                return np.bincount(of[hit], minlength=size) > 0

        def footprint_xy() -> np.ndarray:  # the returns whose convex hull is the survey's footprint
            if inside is None:  # the kernel path: the points on the grid (all of them on a grid that covers them)
                return points[slice(None) if not given_extent else grid.index(points[:, :2])[2], :2]
            return points[inside, :2]

        return cls._assemble(grid, (any_count, t_count, sz, sx, sy), occupied_of, footprint_xy, unseen, gap_fill_m,
                             min_return_share)

    @classmethod
    def from_sums(cls, grid: Grid, sums: tuple, obstacle_points: np.ndarray, footprint_xy: np.ndarray | None,
                  vehicle: VehicleConfig, unseen: str = "traversable", gap_fill_m: float = 2.0,
                  min_return_share: float = 0.15) -> VoxelMap:
        """The map :meth:`build` makes, from what it sums over the points: ``sums`` = (returns of
        any label, terrain returns, and the sums of their z, x and y) per cell of ``grid``
        (flat, :func:`~ompl_tactical.terrain._grid_kernels.voxel_sums`), the (M, 3) obstacle
        points and, for ``unseen = "airborne"``, points whose convex hull is the survey's
        footprint (the hull's corners suffice). For a cloud summed piece by piece
        (:mod:`ompl_tactical.terrain.tiled`): the same map when each cell's sums are the
        one-pass ones."""
        if unseen not in ("traversable", "airborne"):
            raise TerrainError(f"`unseen` must be 'traversable' or 'airborne', got {unseen!r}")
        if unseen == "airborne" and footprint_xy is None:
            raise TerrainError("`unseen = airborne` needs the survey's footprint points")
        ny, nx = grid.shape
        if not (np.asarray(sums[1]) > 0).any():
            raise TerrainError("no terrain points: the segmentation labelled every point an obstacle")
        obstacles = np.ascontiguousarray(obstacle_points, dtype=np.float64).reshape(-1, 3)
        t_count = np.asarray(sums[1])

        def occupied_of(ground_flat: np.ndarray) -> np.ndarray:
            from ._grid_kernels import voxel_occupancy

            labels = np.full(len(obstacles), OBSTACLE, np.int8)
            return voxel_occupancy(obstacles, labels, OBSTACLE, ground_flat, t_count, grid.origin[0],
                                   grid.origin[1], float(grid.cell_m), ny, nx, vehicle.ground_clearance_m,
                                   vehicle.height_m)

        return cls._assemble(grid, sums, occupied_of, lambda: footprint_xy, unseen, gap_fill_m, min_return_share)

    @classmethod
    def _assemble(cls, grid: Grid, sums: tuple, occupied_of, footprint_xy, unseen: str, gap_fill_m: float,
                  min_return_share: float) -> VoxelMap:
        """The map from the per-cell sums; ``occupied_of(ground)`` gives the occupied cells (flat)
        over the filled ground (flat), ``footprint_xy()`` the points of the survey's footprint."""
        any_count, t_count, sz, sx, sy = sums
        ny, nx = grid.shape
        origin, cell_m = grid.origin_xy, grid.cell_m
        with np.errstate(invalid="ignore", divide="ignore"):
            denom = np.maximum(t_count, 1)
            mean_z = np.where(t_count > 0, sz / denom, np.nan)
            mx = sx / denom
            my = sy / denom
        height = mean_z.reshape(ny, nx)
        surface = GroundSurface(origin, float(cell_m), height.copy())
        surface.fill_holes()
        ground = surface.z
        # occupancy: obstacle points in the band the vehicle sweeps (or over unseen ground)
        occupied = np.asarray(occupied_of(np.ascontiguousarray(ground.reshape(-1)))).reshape(ny, nx)
        centres = grid.centres()
        txy = centres.copy()  # the terrain points' mean XY where the cell has some, else its centre
        has = (t_count > 0).reshape(ny, nx)
        txy[has, 0] = mx.reshape(ny, nx)[has]
        txy[has, 1] = my.reshape(ny, nx)[has]
        no_return = (any_count == 0).reshape(ny, nx)
        void = np.zeros_like(no_return)
        if unseen == "airborne":
            from scipy import ndimage

            seen = _inside_hull(footprint_xy(), centres)
            far = no_return & (_distance_to(t_count.reshape(ny, nx) > 0, cell_m) > gap_fill_m)
            # a hole with a far cell is no sampling gap: void out to its rim (a glass roof)
            hole = no_return & (_distance_to(far, cell_m) <= gap_fill_m + cell_m)
            win = 2 * max(1, int(np.ceil(gap_fill_m / cell_m))) + 1
            share = ndimage.uniform_filter((~no_return).astype(np.float64), win, mode="nearest")
            void = seen & (hole | (share < min_return_share))
        return cls(origin=origin, cell_m=float(cell_m), height=height, ground=ground,
                   occupied=occupied, unexplored=no_return & ~void,
                   terrain_count=t_count.reshape(ny, nx).astype(np.int32), terrain_xy=txy, void=void)


#: Cells a voxel map may have.
MAX_MAP_CELLS = 50_000_000


def check_map_size(grid: Grid) -> None:
    """Refuse a voxel map of more than :data:`MAX_MAP_CELLS` cells (before its grids are made)."""
    ny, nx = grid.shape
    if ny * nx > MAX_MAP_CELLS:
        raise TerrainError(f"a {nx} x {ny} map at {grid.cell_m:g} m cells is too large; raise `cell_size_m`")


def _hull_vertices(xy: np.ndarray) -> np.ndarray | None:
    """The corners of the convex hull of (N, 2) ``xy``, in order; None when it has no area."""
    from scipy.spatial import ConvexHull, QhullError

    if len(xy) >= KERNEL_MIN_POINTS:
        xy = _hull_candidates(xy)
    try:
        return xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # collinear or too few points: no area
        return None


def hull_corners(xy: np.ndarray) -> np.ndarray:
    """The points of (N, 2) ``xy`` at the corners of its convex hull (all of them if it has no area):
    what :meth:`VoxelMap.from_sums` needs of a piece of a survey's footprint."""
    xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
    corners = _hull_vertices(xy)
    return xy.copy() if corners is None else corners


def _inside_hull(xy: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(ny, nx) bool: cell centres ``query`` (ny, nx, 2) inside the convex hull of ``xy``."""
    from matplotlib.path import Path

    corners = _hull_vertices(xy)
    if corners is None:
        return np.zeros(query.shape[:2], bool)
    return Path(corners).contains_points(query.reshape(-1, 2)).reshape(query.shape[:2])


def _hull_candidates(xy: np.ndarray) -> np.ndarray:
    """The points of (N, 2) ``xy`` that can be corners of its convex hull: all but those strictly
    inside the polygon of its extreme points in eight directions (Akl-Toussaint), which are inside
    the hull; the hull is the same, from a few thousand points instead of millions."""
    from .._parallel import over_cores
    from ._grid_kernels import extreme_rows, not_strictly_inside

    corners = xy[np.unique(extreme_rows(xy))]  # argmin / argmax of x, y, x + y, x - y, one pass
    centre = corners.mean(axis=0)
    corners = corners[np.argsort(np.arctan2(corners[:, 1] - centre[1], corners[:, 0] - centre[0]))]
    if len(corners) < 3:
        return xy
    e = np.roll(corners, -1, axis=0) - corners
    if (e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1) <= 0).any():  # not strictly convex
        return xy
    poly = np.ascontiguousarray(corners)
    keep = np.empty(len(xy), np.bool_)
    over_cores(len(xy), lambda r: not_strictly_inside(xy, poly, keep, r.start, r.stop))
    return xy[keep]


def _distance_to(mask: np.ndarray, cell_m: float) -> np.ndarray:
    """(ny, nx) metres from each cell centre to the nearest cell where ``mask`` holds."""
    from scipy import ndimage

    if not mask.any():
        return np.full(mask.shape, np.inf)
    return ndimage.distance_transform_edt(~mask) * cell_m
