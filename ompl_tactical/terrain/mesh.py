r"""Delaunay refinement of the terrain (Section II-B) and look-ups on the mesh.

The vertices are the nodes of the terrain map: one per terrain cell (at the mean of
its terrain points) and one per unexplored cell (at its centre, on the filled ground
height), since unexplored space counts as traversable. Occupied cells are holes.
The vertices are triangulated in XY by Delaunay (scipy's Qhull), which maximises the
smallest angle; triangles with an edge longer than ``max_edge_cells`` cells bridge an
obstacle or the edge of the map and are dropped. The incenter of every kept triangle,

.. math:: I = \frac{a A + b B + c C}{a + b + c},

with :math:`a = |BC|`, :math:`b = |CA|`, :math:`c = |AB|` in 3-D, lies on the triangle
and is added to :math:`\mathcal{M}_\mathcal{T}`.

Height, normal and slope at any (x, y) come from casting a vertical ray on the mesh
with Open3D's ``RaycastingScene`` (a BVH in C++), which is much faster than scipy's
``find_simplex`` for large batches.

References
----------
B. Delaunay, "Sur la sphère vide", 1934; C. B. Barber et al., "The Quickhull
algorithm for convex hulls", ACM TOMS 22(4), 1996.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import TerrainError

if TYPE_CHECKING:
    from .grid import Grid

__all__ = ["TerrainMesh", "incenters"]

#: From this many triangles :meth:`TerrainMesh.triangulate` orients them and computes their
#: normals and incenters in a numba pass per core (10 M point tile: 1.5 -> 0.1 s), below in NumPy.
KERNEL_MIN_TRIANGLES = 100_000


def incenters(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Incenters (T, 3) of triangles (T, 3 indices) over 3-D vertices (V, 3)."""
    a_, b_, c_ = (vertices[triangles[:, k]] for k in range(3))
    a = np.linalg.norm(b_ - c_, axis=1)
    b = np.linalg.norm(c_ - a_, axis=1)
    c = np.linalg.norm(a_ - b_, axis=1)
    p = a + b + c
    p = np.where(p > 0, p, 1.0)
    return (a[:, None] * a_ + b[:, None] * b_ + c[:, None] * c_) / p[:, None]


@dataclass(eq=False)
class TerrainMesh:
    """A triangulated terrain surface.

    Attributes
    ----------
    vertices : (V, 3) float64, metres
    triangles : (T, 3) int64 — indices into ``vertices``
    normals : (T, 3) float64 — unit upward triangle normals
    incenters : (T, 3) float64, metres
    """

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    incenters: np.ndarray
    _scene: Any = field(default=None, repr=False)
    _top: float = 0.0
    _cells: dict = field(default_factory=dict, repr=False)

    @classmethod
    def triangulate(cls, vertices: np.ndarray, max_edge_m: float | None = None,
                    lattice: tuple[np.ndarray, float] | None = None) -> TerrainMesh:
        """Delaunay-triangulate (V, 3) vertices in XY (:func:`~ompl_tactical.terrain.delaunay.delaunay_triangles`,
        on all cores for large maps; ``lattice`` = (origin, cell size) of a grid holding at most
        one vertex per cell, which spares Qhull most of the work); drop triangles with longer edges."""
        from .delaunay import delaunay_triangles

        vertices = np.asarray(vertices, dtype=np.float64)
        if len(vertices) < 3:
            raise TerrainError(f"the terrain map has {len(vertices)} nodes; at least 3 are needed")
        simplices = delaunay_triangles(vertices[:, :2], max_edge_m, lattice)
        if len(simplices) == 0:
            raise TerrainError("the terrain mesh has no triangles (the terrain nodes are too sparse)")
        if len(simplices) >= KERNEL_MIN_TRIANGLES:  # the same floats, one pass per core, no (T, 3, 3) gathers
            from .._parallel import over_cores
            from ._delaunay_kernels import orient_normals_incenters

            simplices = np.ascontiguousarray(simplices, np.int64)
            n = np.empty((len(simplices), 3))
            centres = np.empty((len(simplices), 3))
            over_cores(len(simplices), lambda r: orient_normals_incenters(vertices, simplices, n, centres,
                                                                          r.start, r.stop))
            return cls(vertices, simplices, n, centres)
        # counter-clockwise in XY so that normals point up
        p = vertices[simplices]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        flip = n[:, 2] < 0
        simplices[flip] = simplices[flip][:, [0, 2, 1]]
        n[flip] *= -1
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return cls(vertices, simplices, n, incenters(vertices, simplices))

    @property
    def slope_deg(self) -> np.ndarray:
        """(T,) slope of each triangle, degrees from horizontal."""
        return np.rad2deg(np.arccos(np.clip(self.normals[:, 2], -1.0, 1.0)))

    def _raycasting_scene(self):
        if self._scene is None:
            import open3d as o3d

            self._top = float(self.vertices[:, 2].max()) + 10.0
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                o3d.core.Tensor(self.triangles.astype(np.uint32)))
            self._scene = scene
        return self._scene

    def locate(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle index (N,) (-1 outside the mesh) and height (N,) (NaN outside)."""
        import open3d as o3d

        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        scene = self._raycasting_scene()
        rays = np.zeros((len(xy), 6), dtype=np.float32)
        rays[:, :2] = xy
        rays[:, 2] = self._top
        rays[:, 5] = -1.0
        ans = scene.cast_rays(o3d.core.Tensor(rays))
        t = ans["t_hit"].numpy().astype(np.float64)
        prim = ans["primitive_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t)
        prim[~hit] = -1
        return prim, self._plane_height(xy, prim)  # the exact plane height, in float64

    def _plane_height(self, xy: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """(N,) the height of triangle ``prim`` (-1: NaN) at ``xy``, from its plane in float64."""
        z = np.full(len(xy), np.nan)
        hit = prim >= 0
        if hit.any():
            tri = prim[hit]
            v0 = self.vertices[self.triangles[tri, 0]]
            nrm = self.normals[tri]
            z[hit] = v0[:, 2] - (nrm[:, 0] * (xy[hit, 0] - v0[:, 0]) + nrm[:, 1] * (xy[hit, 1] - v0[:, 1])) \
                / nrm[:, 2]
        return z

    def locate_cells(self, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`locate` at every cell centre of ``grid`` (row-major), kept for the next call.

        The centres are a lattice, so each triangle looks only at the centres in its bounding
        box (one numba pass, float64, exact side tests), instead of casting a ray per centre
        through Open3D's scene (float32; ~2.5 s to build and cast on a 1 M cell map, ~8 s at 4 M).
        Where a centre lies on an edge the two triangles share, either answer is the mesh's
        height; the lowest-numbered triangle is taken.
        """
        key = (float(grid.origin[0]), float(grid.origin[1]), float(grid.cell_m), *map(int, grid.shape))
        if key not in self._cells:
            from .._parallel import over_cores
            from ._grid_kernels import triangles_at_centres

            xy = np.ascontiguousarray(self.vertices[:, :2])
            tri = np.ascontiguousarray(self.triangles, dtype=np.int64)
            size = key[3] * key[4]
            # one range of triangles per core, each into its own answer; the lower range's
            # answer is taken where it has one (its triangles are the lower-numbered)
            def found_by(r: range) -> np.ndarray:
                out = np.full(size, -1, np.int64)
                triangles_at_centres(xy, tri, key[0], key[1], key[2], key[3], key[4], r.start, r.stop, out)
                return out

            parts = over_cores(len(tri), found_by)
            prim = parts[-1] if parts else np.full(size, -1, np.int64)
            for lower in reversed(parts[:-1]):
                prim = np.where(lower >= 0, lower, prim)
            self._cells = {key: (prim, self._plane_height(grid.flat_centres(), prim))}
        return self._cells[key]

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """(N,) terrain height (m) at (N, 2) points; NaN off the mesh."""
        return self.locate(xy)[1]

    def normal_at(self, xy: np.ndarray) -> np.ndarray:
        """(N, 3) unit upward normal at (N, 2) points; NaN off the mesh."""
        prim, _ = self.locate(xy)
        out = np.full((len(prim), 3), np.nan)
        out[prim >= 0] = self.normals[prim[prim >= 0]]
        return out

    def slope_deg_at(self, xy: np.ndarray) -> np.ndarray:
        """(N,) slope (degrees) at (N, 2) points; NaN off the mesh."""
        n = self.normal_at(xy)
        return np.rad2deg(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))

    def edges(self) -> np.ndarray:
        """(E, 2) unique undirected vertex-vertex edges of the mesh."""
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e.sort(axis=1)
        return np.unique(e, axis=0)
