r"""The distance to the obstacle set, :math:`d_2(r, \mathcal{O})`, for batches of points.

The obstacle points, thinned first on a voxel grid to the mean of each voxel's points
(``obstacle_voxel_m``; :func:`voxel_down_sample`: Open3D's ``voxel_down_sample``'s points, ~10x
faster), are sorted into square columns of :data:`COLUMN_M` (a counting sort,
:mod:`._nearest_kernels`), and each query searches rings of columns outwards from its own,
skipping a column whose points' box is no nearer than the best so far, until no nearer point can
lie further out. The queries are 3-D points anywhere (cell centres, spline samples, path
metrics), so the exact Euclidean distance to the points is wanted rather than a grid
approximation: it is the distance scipy's ``cKDTree`` returns, bit for bit (a test), in a
third of its time on the cells of a map (1 M cells against 0.6 M obstacle points: 0.40-0.53 s
against 1.39 s on one core), where most queries find their nearest obstacle within a few columns.
Distances are capped at ``cap_m``: kappa (eq. 5) is flat far from obstacles, so the cap both
bounds the search and changes nothing the planner sees. Large batches are split over the cores by
:func:`~ompl_tactical._parallel.over_cores` (joined before a Ctrl-C leaves).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._parallel import over_cores
from ..errors import TerrainError

__all__ = ["ObstacleDistance", "voxel_down_sample"]

def voxel_down_sample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(M, 3) the mean of the points in each voxel of side ``voxel_m``: the points of Open3D's
    ``PointCloud.voxel_down_sample`` (its voxels: corner at the cloud's minimum less half a
    voxel; its sums, in the points' order; bit for bit, a test), sorted by voxel rather than in
    Open3D's hash order, by a linear-time numba kernel (:mod:`._thinning_kernels`), so a command
    that thins need not import Open3D (~1 s)."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not (voxel_m > 0):
        raise TerrainError(f"`voxel_m` must be > 0 m, got {voxel_m!r}")
    if len(pts) == 0:
        return pts.copy()
    if not np.isfinite(pts).all():
        raise TerrainError(f"the points to thin must be finite, got {int((~np.isfinite(pts)).any(1).sum())} "
                           "with NaN or inf")
    lo = pts.min(axis=0) - voxel_m * 0.5  # Open3D's voxel_min_bound
    n_vox = [int(np.floor((hi - l) / voxel_m)) + 1 for hi, l in zip(pts.max(axis=0), lo)]
    if n_vox[0] * n_vox[1] * n_vox[2] >= 2 ** 62:
        raise TerrainError(f"the points to thin span {' x '.join(f'{n:,}' for n in n_vox)} voxels of {voxel_m:g} m, "
                           "more than 2**62: a larger `obstacle_voxel_m`, or a cloud without far stray points")
    from ._thinning_kernels import voxel_means

    block = 1  # squares of block x block columns, about as many as points (a counting sort's bins)
    while -(-n_vox[0] // block) * -(-n_vox[1] // block) > len(pts) + 1024:
        block *= 2
    return voxel_means(pts, float(lo[0]), float(lo[1]), float(lo[2]), float(voxel_m), *n_vox, block)


#: Batches at least this large are queried on every core; smaller ones on one.
PARALLEL_QUERIES = 20_000


@dataclass(eq=False)
class ObstacleDistance:
    """Distance queries against a fixed obstacle point set (metres)."""

    points: np.ndarray  # (M, 3), the thinned obstacle points
    cap_m: float = 50.0
    _index: Any = field(default=None, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def from_points(cls, obstacle_points: np.ndarray, voxel_m: float = 0.25, cap_m: float = 50.0
                    ) -> ObstacleDistance:
        pts = np.asarray(obstacle_points, dtype=np.float64).reshape(-1, 3)
        if len(pts) and voxel_m > 0:
            pts = voxel_down_sample(pts, voxel_m)
        return cls(pts, float(cap_m))

    def __call__(self, query: np.ndarray) -> np.ndarray:
        """(N,) distance from each (N, 3) query point to the nearest obstacle, <= ``cap_m``."""
        try:
            query = np.asarray(query, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TerrainError(f"`query` must be numbers, (N, 3) points in metres: {exc}") from None
        if query.ndim > 2 or query.shape[-1:] != (3,):
            raise TerrainError(f"`query` must be (N, 3) points (x, y, z) in metres, got shape {query.shape}")
        query = query.reshape(-1, 3)
        if not np.isfinite(query).all():
            raise TerrainError(f"`query` must hold finite (x, y, z) points, got {int((~np.isfinite(query)).any(1).sum())} "
                               "with NaN or inf")
        if len(self.points) == 0:
            return np.full(len(query), self.cap_m)
        from ._nearest_kernels import nearest_distances
        columns = self._built()
        out = np.empty(len(query))
        args = (columns.starts, columns.points, columns.boxes, columns.x0, columns.y0, columns.size,
                columns.nbx, columns.nby, float(self.cap_m), out)
        if len(query) < PARALLEL_QUERIES:
            nearest_distances(query, 0, len(query), *args)
        else:
            over_cores(len(query), lambda r: nearest_distances(query, r.start, r.stop, *args))
        return out

    def prepare(self) -> ObstacleDistance:
        """Build the index now (else the first query does); returns self."""
        if len(self.points):
            self._built()
        return self

    def _built(self) -> _Columns:
        with self._lock:  # built once, by whichever thread asks first; queries need no lock
            if self._index is None:
                self._index = _Columns.of(self.points)
        return self._index


#: Side of the columns the obstacle points are sorted into (metres): 16 voxels of the default
#: 0.25 m thinning; 2-8 m measured within 1.3x of each other on the cells of a 10 M point map,
#: 1 m 3x slower (more rings), 16 m 2x slower (more points a column).
COLUMN_M = 4.0

#: Columns at most this many times the points (doubling the side): stray far points cannot make
#: the grid of columns larger than the points themselves.
MAX_COLUMNS_PER_POINT = 4


@dataclass(frozen=True, eq=False)
class _Columns:
    """The obstacle points sorted into square columns (:func:`._nearest_kernels.bucket_points`)."""

    starts: np.ndarray
    points: np.ndarray
    boxes: np.ndarray
    x0: float
    y0: float
    size: float
    nbx: int
    nby: int

    @classmethod
    def of(cls, points: np.ndarray) -> _Columns:
        from ._nearest_kernels import bucket_points

        pts = np.ascontiguousarray(points, dtype=np.float64)
        x0, y0 = float(pts[:, 0].min()), float(pts[:, 1].min())
        span_x, span_y = float(pts[:, 0].max()) - x0, float(pts[:, 1].max()) - y0
        size = COLUMN_M
        while (int(span_x / size) + 1) * (int(span_y / size) + 1) > MAX_COLUMNS_PER_POINT * len(pts) + 64:
            size *= 2.0
        nbx, nby = int(span_x / size) + 1, int(span_y / size) + 1
        starts, ordered, boxes = bucket_points(pts, x0, y0, size, nbx, nby)
        return cls(starts, ordered, boxes, x0, y0, size, nbx, nby)
