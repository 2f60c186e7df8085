r"""A regular 2-D grid over the XY plane: the one indexing every map of the library uses.

Cells are square, ``cell_m`` metres wide, row-major with rows along y: cell ``(r, c)``
covers :math:`[o_x + c\,h,\ o_x + (c+1)\,h) \times [o_y + r\,h,\ o_y + (r+1)\,h)`, where
:math:`o` is ``origin`` (the lower-left corner of cell (0, 0)) and :math:`h` = ``cell_m``.
The voxel map (eq. 1), the segmenter's tiles and ground surface, the traversability
layer and the online map are all such grids; values stored per cell are read back at
any point by :meth:`Grid.bilinear` (between cell centres, clamped at the border), the
same interpolation the numba readers of :mod:`ompl_tactical.terrain._grid_kernels` use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import column_max, column_min
from ..errors import MapSizeError, TerrainError

__all__ = ["Grid", "MAX_GRID_CELLS", "grade"]

#: The most cells a grid may have: 10 km x 10 km at 1 m, 0.8 GB per float64 layer. A
#: larger grid is refused before it is allocated (an outlier far away, a tiny cell size).
MAX_GRID_CELLS = 100_000_000


#: From this many points on, :meth:`Grid.index` runs its numba kernel (below, numpy's copies cost
#: less than a kernel call and numba's import).
KERNEL_MIN_POINTS = 200_000


@dataclass(frozen=True)
class Grid:
    """Origin (2,) metres, cell size in metres and shape ``(ny, nx)``."""

    origin: tuple[float, float]
    cell_m: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        if not (np.isfinite(self.cell_m) and self.cell_m > 0):
            raise TerrainError(f"`cell_m` must be > 0, got {self.cell_m!r}")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "cell_m", float(self.cell_m))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))

    @classmethod
    def covering(cls, xy: np.ndarray, cell_m: float, origin: np.ndarray | None = None,
                 upper: np.ndarray | None = None) -> Grid:
        """The smallest grid of ``cell_m`` cells holding every (N, 2) point.

        ``origin`` defaults to the points' lower-left bound floored to a multiple of ``cell_m``;
        ``upper``: the points' upper-right bound, when the caller has it (a pass over them saved).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if origin is None:
            origin = np.floor(column_min(xy) / cell_m) * cell_m
        origin = np.asarray(origin, dtype=np.float64)
        span = (column_max(xy) if upper is None else np.asarray(upper, dtype=np.float64)) - origin
        nx, ny = (np.floor(span / cell_m) + 1).tolist()
        if nx * ny > MAX_GRID_CELLS:
            raise MapSizeError(
                f"a grid of {cell_m:g} m cells over {span[0]:,.0f} m x {span[1]:,.0f} m would need "
                f"{nx * ny:,.0f} cells (at most {MAX_GRID_CELLS:,})"
            )
        return cls((origin[0], origin[1]), cell_m, (int(ny), int(nx)))

    # -- geometry ----------------------------------------------------------------------
    @property
    def origin_xy(self) -> np.ndarray:
        """(2,) float64: the lower-left corner of cell (0, 0)."""
        return np.asarray(self.origin, dtype=np.float64)

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.shape[0] * self.shape[1]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in metres."""
        ny, nx = self.shape
        ox, oy = self.origin
        return (ox, ox + nx * self.cell_m, oy, oy + ny * self.cell_m)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: the (N, 2) points lie on the grid (closed at the far edges)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, x1, y0, y1 = self.extent
        return (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of (N, 2) points; row and col are clipped to the grid.

        From :data:`KERNEL_MIN_POINTS` points on, one numba pass
        (:func:`~ompl_tactical.terrain._grid_kernels.cell_indices`: no float and int copies of the
        whole input); the same answer either way."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ny, nx = self.shape
        if len(pts) >= KERNEL_MIN_POINTS:
            from .._parallel import over_cores
            from ._grid_kernels import cell_indices

            row = np.empty(len(pts), np.int64)
            col = np.empty(len(pts), np.int64)
            inside = np.empty(len(pts), np.bool_)
            over_cores(len(pts), lambda r: cell_indices(pts, self.origin[0], self.origin[1], self.cell_m, ny, nx,
                                                        row, col, inside, r.start, r.stop))
            return row, col, inside
        f = pts - self.origin_xy
        f /= self.cell_m
        np.floor(f, out=f)
        with np.errstate(invalid="ignore"):  # NaN, inf and huge values cast to INT64_MIN: outside
            ij = f.astype(np.int64)
        col, row = ij[:, 0], ij[:, 1]
        inside = (col >= 0) & (col < nx) & (row >= 0) & (row < ny)
        return np.clip(row, 0, ny - 1, out=row), np.clip(col, 0, nx - 1, out=col), inside

    @property
    def index_dtype(self) -> type:
        """The smallest of int32 and int64 that holds every flat index of the grid."""
        return np.int32 if self.size < 2 ** 31 else np.int64

    def flat_index(self, xy: np.ndarray, dtype=np.int64) -> np.ndarray:
        """(N,) row-major cell index of (N, 2) points, clipped to the grid (from
        :data:`KERNEL_MIN_POINTS` points on, one numba pass with no row and column arrays, a
        chunk of the points per core). ``dtype``: :attr:`index_dtype` for half the memory of
        int64 where it holds the grid (the segmenter's per-point indices)."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if np.iinfo(dtype).max < self.size - 1:
            raise TerrainError(f"{np.dtype(dtype).name} cannot index a grid of {self.size} cells")
        if len(pts) >= KERNEL_MIN_POINTS:
            from .._parallel import over_cores
            from ._grid_kernels import flat_cell_indices

            flat = np.empty(len(pts), dtype)
            ny, nx = self.shape
            over_cores(len(pts), lambda r: flat_cell_indices(pts, self.origin[0], self.origin[1], self.cell_m, ny, nx,
                                                             flat, r.start, r.stop))
            return flat
        r, c, _ = self.index(pts)
        return (r * self.shape[1] + c).astype(dtype, copy=False)

    def centres(self) -> np.ndarray:
        """(ny, nx, 2) float64: cell centre coordinates."""
        ny, nx = self.shape
        out = np.empty((ny, nx, 2))  # one array, filled by broadcasting a row and a column
        out[:, :, 0] = self.origin_xy[0] + (np.arange(nx) + 0.5) * self.cell_m
        out[:, :, 1] = (self.origin_xy[1] + (np.arange(ny) + 0.5) * self.cell_m)[:, None]
        return out

    def flat_centres(self) -> np.ndarray:
        """(ny * nx, 2) float64: cell centres in row-major order."""
        return self.centres().reshape(-1, 2)

    # -- values on the grid ------------------------------------------------------------
    def bilinear(self, values: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """(N,) bilinear interpolation of per-cell ``values`` (ny, nx) at (N, 2) points.

        Between cell centres; clamped to the outermost centres beyond them: the numba
        reader :func:`ompl_tactical.terrain._grid_kernels.bilinear` the kernels use.
        """
        values = np.asarray(values)
        if values.shape != self.shape:
            raise TerrainError(f"`values` must have the grid's shape {self.shape}, got {values.shape}")
        from ._grid_kernels import bilinear_many

        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return bilinear_many(np.ascontiguousarray(values, np.float64), self.origin[0], self.origin[1], self.cell_m,
                             np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]))

    def window(self, rows: slice, cols: slice, margin: int = 0) -> tuple[slice, slice]:
        """The row and column slices grown by ``margin`` cells and clipped to the grid."""
        ny, nx = self.shape
        return (slice(max(0, rows.start - margin), min(ny, rows.stop + margin)),
                slice(max(0, cols.start - margin), min(nx, cols.stop + margin)))

    def sub(self, rows: slice, cols: slice) -> Grid:
        """The grid of the cells in ``rows`` x ``cols``."""
        return Grid((self.origin[0] + cols.start * self.cell_m, self.origin[1] + rows.start * self.cell_m),
                    self.cell_m, (rows.stop - rows.start, cols.stop - cols.start))


def grade(z: np.ndarray, cell_m: float) -> np.ndarray:
    """|grad z| of a filled (ny, nx) height grid: central differences, one-sided at the border;
    zeros for a grid less than two cells across (the ground's grade, rise over run)."""
    if min(z.shape) < 2:
        return np.zeros(z.shape)
    gy, gx = np.gradient(z, cell_m)
    return np.hypot(gx, gy)
