r"""Precomputed grids that the OMPL callbacks index: validity, ground height, d2.

OMPL calls the validity checker and the objective hundreds of thousands of times a
second, so they only index these arrays (built once from the terrain map, with the
same rules as A*'s graph, see :mod:`ompl_tactical.planning.graph`):

- ``valid_heading[r, c, b]``: the vehicle's box, posed on the terrain at the cell with
  heading bin b, clears the obstacles (FCL, :mod:`ompl_tactical.terrain.footprint`),
  the terrain slope in the cell is within the limit, and the cell is on the mesh;
  ``valid[r, c]``: that holds for some heading;
- ``ground[r, c]``: terrain height (bilinear between cell centres);
- ``distance[r, c]``: :math:`d_2(\cdot, \mathcal{O})` at the cell centre on the ground
  (the same KD-tree distance A* uses at its nodes), bilinear in between.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import PlannerConfig, VehicleConfig
from ..terrain.terrain_map import TerrainMap

__all__ = ["TerrainLookup"]


@dataclass(eq=False)
class TerrainLookup:
    origin: np.ndarray
    cell_m: float
    valid: np.ndarray  # (ny, nx) bool
    valid_heading: np.ndarray  # (ny, nx, B) bool
    ground: np.ndarray  # (ny, nx) float64, metres
    distance: np.ndarray  # (ny, nx) float64, metres
    max_grade: float  # tan(max slope)

    @classmethod
    def build(cls, tmap: TerrainMap, vehicle: VehicleConfig, planner: PlannerConfig, footprint=None
              ) -> TerrainLookup:
        from ..terrain.footprint import FootprintGrid

        v = tmap.voxels
        if footprint is None:
            footprint = FootprintGrid.build(tmap, vehicle, planner.footprint_margin_m)
        centres = v.cell_centres().reshape(-1, 2)
        prim, z = tmap.mesh.locate(centres)
        on_mesh = (prim >= 0).reshape(v.shape)
        cos_slope = np.where(prim >= 0, tmap.mesh.normals[np.maximum(prim, 0), 2], 1.0).reshape(v.shape)
        slope_ok = cos_slope >= np.cos(np.deg2rad(vehicle.max_slope_deg))
        ground = np.where(np.isfinite(z), z, v.ground.reshape(-1)).reshape(v.shape)
        dist = tmap.distance(np.column_stack([centres, ground.reshape(-1)])).reshape(v.shape)
        cell_ok = slope_ok & on_mesh & ~v.occupied
        valid_heading = footprint.valid & cell_ok[:, :, None]
        return cls(np.asarray(v.origin, float), float(v.cell_m), valid_heading.any(axis=2),
                   np.ascontiguousarray(valid_heading), ground, dist,
                   float(np.tan(np.deg2rad(vehicle.max_slope_deg))))

    @property
    def shape(self) -> tuple[int, int]:
        return self.valid.shape

    def is_valid(self, x: float, y: float) -> bool:
        """The validity checker's rule (the same numba kernel)."""
        from ._kernels import cell_valid

        return bool(cell_valid(self.valid, self.origin[0], self.origin[1], self.cell_m, x, y))

    def _bilinear(self, grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        fx = (np.asarray(x, float) - self.origin[0]) / self.cell_m - 0.5
        fy = (np.asarray(y, float) - self.origin[1]) / self.cell_m - 0.5
        ny, nx = grid.shape
        fx = np.clip(fx, 0.0, nx - 1.0)
        fy = np.clip(fy, 0.0, ny - 1.0)
        x0 = np.minimum(fx.astype(np.int64), nx - 2 if nx > 1 else 0)
        y0 = np.minimum(fy.astype(np.int64), ny - 2 if ny > 1 else 0)
        tx, ty = fx - x0, fy - y0
        x1, y1 = np.minimum(x0 + 1, nx - 1), np.minimum(y0 + 1, ny - 1)
        return ((grid[y0, x0] * (1 - tx) + grid[y0, x1] * tx) * (1 - ty)
                + (grid[y1, x0] * (1 - tx) + grid[y1, x1] * tx) * ty)

    def height(self, x, y) -> np.ndarray:
        """Ground height at arrays of points: the ``_kernels.bilinear`` interpolation, vectorised."""
        return self._bilinear(self.ground, x, y)
