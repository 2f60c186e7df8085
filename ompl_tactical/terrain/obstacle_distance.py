r"""The distance to the obstacle set, :math:`d_2(r, \mathcal{O})`, for batches of points.

A k-d tree over the obstacle points (scipy's ``cKDTree``, sliding-midpoint splits:
``balanced_tree=False, compact_nodes=False``), thinned first on a voxel grid to the mean of each voxel's points (``obstacle_voxel_m``;
:func:`voxel_down_sample`: Open3D's ``voxel_down_sample``'s points, ~10x faster). Why a k-d tree: the queries are 3-D points
anywhere (cell centres, spline samples, path metrics), so an exact Euclidean distance to the
points is wanted rather than a grid approximation; each query is O(log n), large batches run on
all cores, small ones on one (no thread start per call). Why unbalanced: it builds in ~40 % of
the balanced tree's time and of Open3D's (0.85 s against 2.0 s for a 2 km map's 2.5 M points,
which every ``plan`` on a saved map pays once) and answers the cells' 4 M queries as fast
(2.7 s against 2.9 s for Open3D's): the same distances either way (a test). Distances are
capped at ``cap_m``: kappa (eq. 5) is flat far from obstacles, so the cap both bounds the
search and changes nothing the planner sees. Large batches are split over the cores by
:func:`~ompl_tactical._parallel.tree_query`, not scipy's ``workers=-1`` (whose threads outlive a
Ctrl-C and crash the process).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._parallel import tree_query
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
        d, _ = tree_query(self._built(), query, PARALLEL_QUERIES, k=1, distance_upper_bound=self.cap_m)
        return np.minimum(d, self.cap_m)

    def prepare(self) -> ObstacleDistance:
        """Build the index now (else the first query does); returns self."""
        if len(self.points):
            self._built()
        return self

    def _built(self):
        with self._lock:  # built once, by whichever thread asks first; queries need no lock
            if self._index is None:
                from scipy.spatial import cKDTree

                self._index = cKDTree(np.ascontiguousarray(self.points, dtype=np.float64), balanced_tree=False,
                                      compact_nodes=False)
        return self._index
