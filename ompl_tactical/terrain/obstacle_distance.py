r"""The distance to the obstacle set, :math:`d_2(r, \mathcal{O})`, for batches of points.

A k-d tree over the obstacle points (Open3D's ``NearestNeighborSearch``, float64), thinned
first on a voxel grid (Open3D's ``voxel_down_sample``, ``obstacle_voxel_m``). Why a k-d
tree: the queries are 3-D points anywhere (terrain nodes, incenters, spline samples), so an
exact Euclidean distance to the points is wanted rather than a grid approximation; each
query is O(log n) and batches run on all cores. Open3D's rather than scipy's ``cKDTree``:
the same distances, bit for bit (a test), 1.5-2x faster on the 3 M nodes of a 10 M point
tile and 5-20x on the small batches of trajectory checks (no thread start per call).
Distances are capped at ``cap_m``: kappa (eq. 5) is flat far from obstacles, so the cap
changes nothing the planner sees.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import TerrainError

__all__ = ["ObstacleDistance"]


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
            import open3d as o3d

            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            pts = np.asarray(pc.voxel_down_sample(voxel_m).points)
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
        import open3d as o3d

        with self._lock:  # one index, built once; queries from several threads take turns
            _, d2 = self._built().knn_search(o3d.core.Tensor(np.ascontiguousarray(query, dtype=np.float64)), 1)
        return np.minimum(np.sqrt(d2.numpy().reshape(-1)), self.cap_m)

    def prepare(self) -> ObstacleDistance:
        """Build the index now (else the first query does); returns self."""
        if len(self.points):
            with self._lock:
                self._built()
        return self

    def _built(self):
        if self._index is None:
            import open3d as o3d

            index = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(np.ascontiguousarray(self.points,
                                                                                              dtype=np.float64)))
            index.knn_index()
            self._index = index
        return self._index
