r"""The ground elevation grid of the segmenter and the voxel map: plateau (roof) rejection,
hole filling, bilinear height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import KERNEL_MIN_POINTS, Grid

__all__ = ["GroundSurface", "raised_components"]

#: From this many cells on, :meth:`GroundSurface.reject_plateaus` pairs and joins the cells in one
#: numba pass (no edge lists: 4 M cells ~2.5 -> ~0.5 s); below, NumPy and scipy's components.
PLATEAU_KERNEL_CELLS = 250_000


@dataclass
class GroundSurface:
    """A ground elevation grid (NaN where unknown), bilinearly interpolated."""

    origin: np.ndarray
    cell_m: float
    z: np.ndarray  # (ny, nx), NaN where no ground point fell

    @property
    def grid(self) -> Grid:
        """The surface's grid (its cells are ``z``'s)."""
        return Grid(tuple(self.origin), self.cell_m, self.z.shape)

    def reject_plateaus(self, step_m: float, max_side_m: float, max_gap_m: float,
                        gradient: tuple[np.ndarray, np.ndarray] | None = None, known_share: float = 1.0) -> None:
        """Clear raised plateaus of cells (see :func:`raised_components`): roofs, low boxes.

        Each cell is paired with the next known cell along its row and its column, up
        to ``max_gap_m`` away (a roof is often ringed by cells with no ground at all);
        a pair is continuous when the two differ by at most ``step_m``, so a wall of any
        height breaks continuity. With ``gradient`` ((ny, nx) dz/dx and dz/dy of the local
        ground, e.g. the RANSAC tiles' planes), the step is measured from the plane: the
        rise the slope itself makes between the two cells (their mean gradient times their
        offset) is taken off first, so a hillside seen through gaps of several cells is one
        component however steep, while a wall on it still breaks. ``known_share``: the share
        of cells a survey this dense has returns in (a component's area is its known cells over
        it). Cleared cells are filled from their rims later.
        """
        ny, nx = self.z.shape
        max_gap = max(1, int(np.ceil(max_gap_m / self.cell_m)))
        max_nodes = int(max_side_m ** 2 / self.cell_m ** 2)
        if ny * nx >= PLATEAU_KERNEL_CELLS:  # the same pairs and components, without edge lists
            from ._segmentation_kernels import plateau_steps

            gx, gy = ((np.zeros((ny, nx)), np.zeros((ny, nx))) if gradient is None else
                      (np.nan_to_num(np.asarray(g, np.float64).reshape(ny, nx)) for g in gradient))
            comp, in_pairs, breaks = plateau_steps(np.ascontiguousarray(self.z, np.float64), gx, gy, self.cell_m,
                                                   max_gap, float(step_m), gradient is not None)
            raised = _raised(comp, int(comp.max()) + 1, in_pairs, comp[breaks[:, 0]], comp[breaks[:, 1]],
                             max_nodes, known_share)
            self.z[raised.reshape(ny, nx)] = np.nan
            return
        flat_z = self.z.reshape(-1)
        pairs, steps = [], []
        for grid, to_flat in ((self.z, lambda r, c: r * nx + c), (self.z.T, lambda r, c: c * nx + r)):
            rows, cols = np.nonzero(np.isfinite(grid))  # row-major: cols ascend within a row
            nxt = (rows[1:] == rows[:-1]) & (cols[1:] - cols[:-1] <= max_gap)
            i = np.flatnonzero(nxt)
            a, b = to_flat(rows[i], cols[i]), to_flat(rows[i + 1], cols[i + 1])
            pairs.append(np.column_stack([a, b]))
            steps.append(flat_z[a] - flat_z[b])
        pairs_all, steps_all = np.vstack(pairs), np.concatenate(steps)
        if gradient is not None:
            gx, gy = (np.nan_to_num(np.asarray(g, np.float64).reshape(-1)) for g in gradient)
            a, b = pairs_all[:, 0], pairs_all[:, 1]
            dx = (a % nx - b % nx) * self.cell_m
            dy = (a // nx - b // nx) * self.cell_m
            steps_all = steps_all - 0.5 * ((gx[a] + gx[b]) * dx + (gy[a] + gy[b]) * dy)
        raised = raised_components(pairs_all, steps_all, step_m, ny * nx, max_nodes, known_share=known_share)
        self.z[raised.reshape(ny, nx)] = np.nan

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

    def _padded(self) -> tuple[np.ndarray, float]:
        """(z, shift): the grid padded by a cell of linear extrapolation where it has two rows and
        columns, and how far before the surface's origin the padded grid starts (0 unpadded)."""
        if min(self.z.shape) >= 2:
            return np.pad(self.z, 1, mode="reflect", reflect_type="odd"), self.cell_m
        return self.z, 0.0

    def bilinear_args(self) -> tuple[np.ndarray, float, float, float]:
        """(grid, ox, oy, cell) for :func:`~ompl_tactical.terrain._grid_kernels.bilinear`, whose
        value at a point is :meth:`height_at`'s (on the padded grid)."""
        z, shift = self._padded()
        return (np.ascontiguousarray(z, np.float64), float(self.origin[0] - shift), float(self.origin[1] - shift),
                float(self.cell_m))

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear ground height at (N, 2) points.

        Within half a cell of the grid's edge the surface is extrapolated linearly
        from the last two cells (clamping there would flatten a slope at the border).
        """
        if len(xy) >= KERNEL_MIN_POINTS:  # one numba pass, no (N, 2) temporaries: large clouds
            from ._grid_kernels import bilinear_many

            return bilinear_many(*self.bilinear_args(), xy[:, 0], xy[:, 1])
        z, shift = self._padded()
        from scipy import ndimage

        f = (xy - self.origin) / self.cell_m + (0.5 if shift else -0.5)
        return ndimage.map_coordinates(z, [f[:, 1], f[:, 0]], order=1, mode="nearest")


#: A plateau stands above the ground, not only above pits: the largest component it stands above
#: has at least this share of its nodes.
PLATEAU_BASE = 0.05


def raised_components(pairs: np.ndarray, steps: np.ndarray, max_step: float, n_nodes: int,
                      max_nodes: int, known_share: float = 1.0) -> np.ndarray:
    """Nodes of raised plateaus, from the height steps between neighbouring nodes.

    ``pairs`` (E, 2) are neighbouring nodes (tiles or cells) and ``steps`` (E,) the
    height of the first above the second where they meet. Pairs within ``max_step``
    are continuous and join components. A component of S nodes is *raised* when,
    counting only breaks to components not yet raised, it stands above along more of
    its rim than it lies below, and along at least sqrt(S) breaks (a quarter of a
    compact rim: the wide ground, which stands above a stray low cell here and there,
    is not a plateau), and is smaller than ``max_nodes`` nodes, its size its known nodes over
    ``known_share`` (the share of nodes the survey knows: a sparse survey's wide ground, which
    knows a quarter of its cells, is not taken for a roof); repeated until nothing changes, so
    a lower roof leaning on a higher one is judged against the ground. Breaks between two nodes
    of the same component are not counted. Returns an (n_nodes,) bool mask.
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
    return _raised(comp, n_comp, in_pairs, high, low, max_nodes, known_share)


def _raised(comp: np.ndarray, n_comp: int, in_pairs: np.ndarray, high: np.ndarray, low: np.ndarray,
            max_nodes: int, known_share: float) -> np.ndarray:
    """:func:`raised_components` from the components (``comp`` per node, ``n_comp`` of them),
    the nodes in some pair, and each break's higher and lower component."""
    # a break inside one component (its two cells joined some other way round) says nothing
    # about it standing above another: counted, it could tip the wide ground into a plateau
    between = high != low
    high, low = high[between], low[between]
    size = np.bincount(comp[in_pairs], minlength=n_comp)
    # a component's area: its known nodes over the share of nodes a survey this dense knows
    small = size / max(known_share, 1e-9) < max_nodes
    raised = np.zeros(n_comp, bool)
    for _ in range(n_comp):
        live = ~raised[high] & ~raised[low]
        above = np.bincount(high[live], minlength=n_comp)
        below = np.bincount(low[live], minlength=n_comp)
        base = np.zeros(n_comp, np.int64)  # the largest component each stands above
        np.maximum.at(base, high[live], size[low[live]])
        new = small & ~raised & (above > below) & (above >= np.sqrt(size)) & (base >= PLATEAU_BASE * size)
        if not new.any():
            break
        raised |= new
    return raised[comp] & in_pairs
