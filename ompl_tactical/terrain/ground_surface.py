r"""The ground elevation grid of the segmenter and the voxel map: lowest surface, plateau
and bump rejection, hole filling, bilinear height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid

__all__ = ["GroundSurface", "raised_components"]


@dataclass
class GroundSurface:
    """A ground elevation grid (cell means of ground points), bilinearly interpolated."""

    origin: np.ndarray
    cell_m: float
    z: np.ndarray  # (ny, nx), NaN where no ground point fell

    @classmethod
    def lowest(cls, pts: np.ndarray, origin: np.ndarray, cell_m: float, hi: np.ndarray,
               band_m: float) -> GroundSurface:
        """Per cell, the mean height of the points within ``band_m`` of the cell's lowest point.

        The lowest-surface statistic: a wall foot or a rock flank that reaches into a
        cell does not lift its ground height, as a plain mean would.
        """
        grid = Grid.covering(np.vstack([np.asarray(origin, float), np.asarray(hi, float)]), cell_m, origin)
        ny, nx = grid.shape
        z = np.full(nx * ny, np.nan)
        if len(pts):
            flat = grid.flat_index(pts[:, :2])
            order = np.argsort(flat, kind="stable")
            fs = flat[order]
            first = np.flatnonzero(np.r_[True, fs[1:] != fs[:-1]])
            cell_min = np.minimum.reduceat(pts[order, 2], first)
            low = np.full(nx * ny, np.inf)
            low[fs[first]] = cell_min
            keep = pts[:, 2] <= low[flat] + band_m
            cnt = np.bincount(flat[keep], minlength=nx * ny)
            tot = np.bincount(flat[keep], weights=pts[keep, 2], minlength=nx * ny)
            has = cnt > 0
            z[has] = tot[has] / cnt[has]
        return cls(np.asarray(origin, float), float(cell_m), z.reshape(ny, nx))

    @property
    def grid(self) -> Grid:
        """The surface's grid (its cells are ``z``'s)."""
        return Grid(tuple(self.origin), self.cell_m, self.z.shape)

    def add_planes(self, tiles: Grid, planes: np.ndarray) -> None:
        """Turn residual heights into heights: add each cell's tile plane at its centre."""
        xy = self.grid.flat_centres()
        t = tiles.flat_index(xy)
        c = tiles.flat_centres()[t]
        pz = planes[t, 2] + planes[t, 0] * (xy[:, 0] - c[:, 0]) + planes[t, 1] * (xy[:, 1] - c[:, 1])
        self.z = self.z + pz.reshape(self.z.shape)

    def reject_plateaus(self, step_m: float, max_side_m: float, max_gap_m: float) -> None:
        """Clear raised plateaus of cells (see :func:`raised_components`): roofs, low boxes.

        Each cell is paired with the next known cell along its row and its column, up
        to ``max_gap_m`` away (a roof is often ringed by cells with no ground at all);
        a pair is continuous when the two differ by at most ``step_m`` (the caller
        allows for the steepest admissible slope over one cell), so a wall of any
        height breaks continuity. Cleared cells are filled from their rims later.
        """
        ny, nx = self.z.shape
        max_gap = max(1, int(np.ceil(max_gap_m / self.cell_m)))
        pairs, steps = [], []
        for grid, to_flat in ((self.z, lambda r, c: r * nx + c), (self.z.T, lambda r, c: c * nx + r)):
            rows, cols = np.nonzero(np.isfinite(grid))  # row-major: cols ascend within a row
            nxt = (rows[1:] == rows[:-1]) & (cols[1:] - cols[:-1] <= max_gap)
            i = np.flatnonzero(nxt)
            a, b = to_flat(rows[i], cols[i]), to_flat(rows[i + 1], cols[i + 1])
            pairs.append(np.column_stack([a, b]))
            steps.append(self.z.reshape(-1)[a] - self.z.reshape(-1)[b])
        raised = raised_components(np.vstack(pairs), np.concatenate(steps), step_m, ny * nx,
                                   int(max_side_m ** 2 / self.cell_m ** 2))
        self.z[raised.reshape(ny, nx)] = np.nan

    def reject_bumps(self, step_m: float) -> None:
        """Clear cells standing more than ``step_m`` above what their neighbours predict.

        The prediction is the median, over the four lines through the cell (row, column,
        two diagonals), of the mean of the two opposite neighbours: exact on any plane,
        so a steep slope is no bump, and defined at the map's edge (one line) too.
        """
        lines = np.stack([0.5 * (_shift(self.z, dy, dx) + _shift(self.z, -dy, -dx))
                          for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1))])
        have = np.isfinite(lines).sum(axis=0)
        pred = _nanmedian0(lines)
        bump = (have >= 1) & np.isfinite(self.z) & (self.z - pred > step_m)
        self.z[bump] = np.nan

    def fill_holes(self) -> None:
        """Fill empty cells by normalised Gaussian convolution of the known cells.

        Widths double (1, 2, 4, ... cells) until every hole is filled, so small holes
        take their close neighbours and large ones a smooth blend of their rims.
        """
        from scipy import ndimage

        known = np.isfinite(self.z)
        if known.all() or not known.any():
            return
        z0 = np.where(known, self.z, 0.0)
        w0 = known.astype(np.float64)
        out = self.z.copy()
        sigma = 1.0
        while True:
            num = ndimage.gaussian_filter(z0, sigma, mode="nearest", truncate=3.0)
            den = ndimage.gaussian_filter(w0, sigma, mode="nearest", truncate=3.0)
            fill = ~np.isfinite(out) & (den > 1e-3)
            out[fill] = num[fill] / den[fill]
            if np.isfinite(out).all() or sigma > max(self.z.shape):
                break
            sigma *= 2.0
        out[~np.isfinite(out)] = np.nanmean(self.z)
        self.z = out

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear ground height at (N, 2) points.

        Within half a cell of the grid's edge the surface is extrapolated linearly
        from the last two cells (clamping there would flatten a slope at the border).
        """
        from scipy import ndimage

        z = self.z
        if min(z.shape) >= 2:
            z = np.pad(z, 1, mode="reflect", reflect_type="odd")
            f = (xy - self.origin) / self.cell_m + 0.5
        else:
            f = (xy - self.origin) / self.cell_m - 0.5
        return ndimage.map_coordinates(z, [f[:, 1], f[:, 0]], order=1, mode="nearest")


def raised_components(pairs: np.ndarray, steps: np.ndarray, max_step: float, n_nodes: int,
                      max_nodes: int) -> np.ndarray:
    """Nodes of raised plateaus, from the height steps between neighbouring nodes.

    ``pairs`` (E, 2) are neighbouring nodes (tiles or cells) and ``steps`` (E,) the
    height of the first above the second where they meet. Pairs within ``max_step``
    are continuous and join components. A component of S nodes is *raised* when,
    counting only breaks to components not yet raised, it stands above along more of
    its rim than it lies below, and along at least sqrt(S) breaks (a quarter of a
    compact rim: the wide ground, which stands above a stray low cell here and there,
    is not a plateau), and has fewer than ``max_nodes`` nodes; repeated until nothing
    changes, so a lower roof leaning on a higher one is judged against the ground.
    Returns an (n_nodes,) bool mask.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    cont = np.abs(steps) <= max_step
    graph = coo_matrix((np.ones(int(cont.sum())), (pairs[cont, 0], pairs[cont, 1])),
                       shape=(n_nodes, n_nodes))
    n_comp, comp = connected_components(graph, directed=False)
    brk = ~cont
    up = steps[brk] > 0
    high = np.where(up, comp[pairs[brk, 0]], comp[pairs[brk, 1]])
    low = np.where(up, comp[pairs[brk, 1]], comp[pairs[brk, 0]])
    in_pairs = np.zeros(n_nodes, bool)
    in_pairs[pairs.reshape(-1)] = True
    size = np.bincount(comp[in_pairs], minlength=n_comp)
    small = size < max_nodes
    raised = np.zeros(n_comp, bool)
    for _ in range(n_comp):
        live = ~raised[high] & ~raised[low]
        above = np.bincount(high[live], minlength=n_comp)
        below = np.bincount(low[live], minlength=n_comp)
        new = small & ~raised & (above > below) & (above >= np.sqrt(size))
        if not new.any():
            break
        raised |= new
    return raised[comp] & in_pairs


def _nanmedian0(stack: np.ndarray) -> np.ndarray:
    """NaN-ignoring median over axis 0; NaN where every entry is NaN (no warning)."""
    with np.errstate(all="ignore"):
        srt = np.sort(stack, axis=0)  # NaNs sort last
    n = np.isfinite(stack).sum(axis=0)
    lo = np.clip((n - 1) // 2, 0, None)
    hi = np.clip(n // 2, 0, None)
    a = np.take_along_axis(srt, lo[None], 0)[0]
    b = np.take_along_axis(srt, hi[None], 0)[0]
    out = 0.5 * (a + b)
    out[n == 0] = np.nan
    return out


def _shift(arr: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """out[i, j] = arr[i + dy, j + dx] (NaN outside)."""
    out = np.full(arr.shape, np.nan)
    ny, nx = arr.shape
    ys = slice(max(0, -dy), ny - max(0, dy))
    xs = slice(max(0, -dx), nx - max(0, dx))
    ys2 = slice(max(0, dy), ny - max(0, -dy))
    xs2 = slice(max(0, dx), nx - max(0, -dx))
    out[ys, xs] = arr[ys2, xs2]
    return out
