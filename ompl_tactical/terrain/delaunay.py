"""The Delaunay triangulation of the terrain nodes in XY (the mesh of section II-B), on all cores
for large maps.

Qhull is serial: 1 M nodes take 7-8 s here. From :data:`PARALLEL_MIN_VERTICES` nodes on (and where
only triangles with edges up to ``max_edge_m`` are wanted, as the terrain mesh wants) the nodes are
cut into vertical strips at the x quantiles (:data:`STRIPS_PER_CORE` per core, a core's strips one
after the other, so Qhull's memory is that of a strip: 1 M nodes 0.7 GB at once, 0.4 GB in four
strips), each strip widened by a margin ``w`` of at least ``max_edge_m`` on both sides, and the
cores' strips triangulated in threads (scipy releases the GIL inside Qhull). A triangle of the whole set is kept from the strip that holds its
centroid, so it is kept once. Why the result is the whole set's triangulation (for points in general
position):

- a short triangle (edges <= ``max_edge_m`` <= ``w``) of the whole triangulation whose centroid
  lies in a strip has its vertices inside the widened strip, and its circumcircle, empty of all
  the nodes, is empty of the strip's: it is a triangle of the strip's triangulation;
- a triangle of the strip's triangulation is one of the whole set's when its circumcircle holds
  none of the nodes outside the widened strip: certain when the circle lies inside the widened
  strip's x range, otherwise checked by the nearest outside node to its circumcentre (a k-d tree
  query; a few hundred triangles per strip, along the map's edges and around large voids; the
  tree holds only the outside nodes in the box around those circles, ~1 s a strip saved at 4 M
  nodes).

Co-circular nodes (a Delaunay triangulation that is not unique) can be split differently on the two
sides of a cut; the terrain mesh jitters the nodes that sit at cell centres for Qhull's sake anyway.
Below the threshold, or for one core, Qhull runs once on all the nodes (the same answer as
before this module, in Qhull's order).

**On a lattice** (the terrain map's nodes: at most one per cell of the voxel grid, ``lattice`` =
the grid's origin and cell size), from :data:`LATTICE_MIN_VERTICES` nodes, most triangles are not
asked of Qhull at all. In every 2 x 2 block of cells that holds four nodes the in-circle test picks
a diagonal, and each of the two triangles is *certified* when its circumcircle holds no other node
(the cells under the circle's bounding box are looked at, with a relative margin of 1e-9, and
circles wider than three cells are left alone): a triangle whose circle is empty of every node is a
Delaunay triangle of the whole set. A node whose certified triangles close its fan (their angles
sum to 2 pi) has no other triangle. The nodes whose fans stay open (along voids, the map's edge,
where a sparse survey left nodes off-centre) go to Qhull (in strips from
:data:`OPEN_PARALLEL_MIN_VERTICES` of them), and of
its triangles those whose circle holds no node of the whole set clearly inside are kept, the
certified ones skipped. Every Delaunay triangle of the whole set is found once: either certified,
or all its nodes have open fans, and then, its circle being empty of all nodes, it is a triangle
of theirs. On the 10 M point tile 98 % of the triangles are certified and 5 % of the nodes go to
Qhull: 4.1-5.3 s -> 0.5 s for the same 1,974,755 triangles (a test compares the sets with Qhull's on
lattices with voids, ragged edges and sparse corners). The triangles come block by block in
row-major order, then Qhull's, whatever the cores.
"""

from __future__ import annotations

import numpy as np

from .._parallel import core_count, over_cores
from ..errors import TerrainError

__all__ = ["LATTICE_MIN_VERTICES", "OPEN_PARALLEL_MIN_VERTICES", "PARALLEL_MIN_VERTICES", "delaunay_triangles"]

PARALLEL_MIN_VERTICES = 500_000
#: The lattice route's open-fan nodes go to Qhull in strips from this many on: they lie along voids
#: and edges, where one Qhull is slowest (a 10 M point park tile's 121 k: 1.1-1.5 s at once, 0.7 s
#: in strips on two cores; 51 k of a hills tile: 0.29 s against 0.18-0.27, and the built-in
#: world's 36 k stay with one Qhull and its order)
OPEN_PARALLEL_MIN_VERTICES = 100_000
LATTICE_MIN_VERTICES = 50_000  # smaller maps: one Qhull, in Qhull's order, as before the lattice route
LATTICE_BLOCK_ROWS = 256        # rows of blocks per task of the lattice kernels
STRIPS_PER_CORE = 2  # run a core's strips one after the other: Qhull's memory (~0.7 kB a node) per strip
MARGIN_EDGES = 4.0  # the strips' margin w, in longest kept edges (at least 1): wider, fewer circles to check
QHULL_OPTIONS = "Qbb Qc Qz Q12"


def delaunay_triangles(xy: np.ndarray, max_edge_m: float | None = None,
                       lattice: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """(T, 3) int64 vertex indices of the Delaunay triangles of (V, 2) points, those with an edge
    longer than ``max_edge_m`` dropped (none dropped when it is None).

    ``lattice`` = (origin (2,), cell size): the points lie at most one per cell of that grid
    (the terrain map's nodes), which lets most triangles be found without Qhull (module doc). A
    lattice the points do not fit (two in a cell) is ignored."""
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    if lattice is not None and max_edge_m is not None and len(xy) >= LATTICE_MIN_VERTICES:
        found = _on_lattice(xy, float(max_edge_m), np.asarray(lattice[0], np.float64), float(lattice[1]))
        if found is not None:
            return found
    cores = core_count()
    if max_edge_m is not None and len(xy) >= PARALLEL_MIN_VERTICES and cores >= 2:
        return _in_strips(xy, float(max_edge_m), cores * STRIPS_PER_CORE)
    simplices = _qhull(xy).astype(np.int64)
    if max_edge_m is not None:
        simplices = simplices[_longest_edge(xy[simplices]) <= max_edge_m]
    return simplices


def _qhull(xy: np.ndarray) -> np.ndarray:
    from scipy.spatial import Delaunay, QhullError

    try:
        return Delaunay(xy, qhull_options=QHULL_OPTIONS).simplices
    except QhullError as exc:
        raise TerrainError(f"Delaunay triangulation of the terrain failed ({str(exc).splitlines()[0]})") from None


def _longest_edge(p: np.ndarray) -> np.ndarray:
    """(T,) the longest edge of triangles (T, 3, 2), sqrt(dx^2 + dy^2) as ``np.linalg.norm``."""
    d = p[:, [1, 2, 0]] - p
    d *= d
    return np.sqrt(d[:, :, 0] + d[:, :, 1]).max(axis=1)


def _circumcircles(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (T, 2) and radii (T,) of triangles (T, 3, 2), taken relative to their first vertex
    (no cancellation in map coordinates far from the origin)."""
    b = p[:, 1] - p[:, 0]
    c = p[:, 2] - p[:, 0]
    d = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    bb = (b * b).sum(axis=1)
    cc = (c * c).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):  # a flat triangle: an infinite circle
        ux = (c[:, 1] * bb - b[:, 1] * cc) / d
        uy = (b[:, 0] * cc - c[:, 0] * bb) / d
    return p[:, 0] + np.column_stack([ux, uy]), np.hypot(ux, uy)


def _in_strips(xy: np.ndarray, max_edge_m: float, strips: int) -> np.ndarray:
    from scipy.spatial import cKDTree

    x = xy[:, 0]
    cuts = np.quantile(x, np.linspace(0.0, 1.0, strips + 1)[1:-1])
    lo = np.concatenate([[-np.inf], cuts])
    hi = np.concatenate([cuts, [np.inf]])
    w = max(1.0, MARGIN_EDGES) * max_edge_m

    def strip(j: int) -> np.ndarray:
        inside = (x >= lo[j] - w) & (x < hi[j] + w)
        sel = np.flatnonzero(inside)
        if len(sel) < 3:
            return np.zeros((0, 3), np.int64)
        local = _qhull(xy[sel]).astype(np.int64)
        tri = sel[local]
        p = xy[tri]
        short = _longest_edge(p) <= max_edge_m
        cx = p[:, :, 0].mean(axis=1)
        mine = short & (cx >= lo[j]) & (cx < hi[j])
        tri, p = tri[mine], p[mine]
        centre, radius = _circumcircles(p)
        certain = (centre[:, 0] - radius > lo[j] - w) & (centre[:, 0] + radius < hi[j] + w)
        doubt = np.flatnonzero(~certain)
        if len(doubt):
            # a node inside a doubtful circle lies in the box around them all: only those are looked at
            c, r = centre[doubt], radius[doubt][:, None]
            (x0, y0), (x1, y1) = (c - r).min(axis=0), (c + r).max(axis=0)
            outside = np.flatnonzero(~inside & (x >= x0) & (x <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
            keep = np.ones(len(doubt), bool)
            if len(outside):
                near, _ = cKDTree(xy[outside]).query(centre[doubt], k=1)
                # a node strictly inside the circle: not a Delaunay triangle of the whole set
                keep = ~(near < radius[doubt] * (1.0 - 1e-12))
            certain[doubt] = keep
        return tri[certain]

    parts = over_cores(strips, lambda idx: [strip(int(j)) for j in idx])
    return np.concatenate([t for chunk in parts for t in chunk])


def _on_lattice(xy: np.ndarray, max_edge_m: float, origin: np.ndarray, cell_m: float) -> np.ndarray | None:
    """The short Delaunay triangles of nodes at most one per cell of the lattice (module doc);
    None when the nodes do not fit it."""
    from . import _delaunay_kernels as K

    ox, oy = float(origin[0]), float(origin[1])
    cols = np.floor((xy[:, 0] - ox) / cell_m).astype(np.int64)
    rows = np.floor((xy[:, 1] - oy) / cell_m).astype(np.int64)
    if len(xy) < 3 or cols.min() < 0 or rows.min() < 0:
        return None
    ny, nx = int(rows.max()) + 1, int(cols.max()) + 1
    if ny < 2 or nx < 2 or ny * nx > 16 * len(xy) + 4096:  # mostly empty cells: no gain, and no huge grid
        return None
    node_of_cell = np.full(ny * nx, -1, np.int64)
    node_of_cell[rows * nx + cols] = np.arange(len(xy))
    del rows, cols
    if np.count_nonzero(node_of_cell >= 0) != len(xy):  # two nodes in one cell: not this lattice
        return None
    node_of_cell = node_of_cell.reshape(ny, nx)
    code = np.zeros((ny - 1, nx - 1), np.int8)
    tasks = [(r, min(r + LATTICE_BLOCK_ROWS, ny - 1)) for r in range(0, ny - 1, LATTICE_BLOCK_ROWS)]

    def on_tasks(fn):
        """``fn(k, row0, row1)`` for every task k, on every core; the results in task order."""
        return [x for part in over_cores(len(tasks), lambda ks: [fn(k, *tasks[k]) for k in ks]) for x in part]

    max_r2 = (3.0 * cell_m) ** 2
    on_tasks(lambda k, r0, r1: K.block_codes(xy, node_of_cell, ox, oy, cell_m, 1e-9, max_r2, r0, r1, code))
    # the short ones only: the long ones' fans count above, but the mesh drops them
    blocks = np.empty((0, 3), np.int64)
    counts = on_tasks(lambda k, r0, r1: K.block_triangles(xy, node_of_cell, code, max_edge_m, r0, r1, blocks, 0,
                                                          False))
    starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    blocks = np.empty((int(starts[-1]), 3), np.int64)
    on_tasks(lambda k, r0, r1: K.block_triangles(xy, node_of_cell, code, max_edge_m, r0, r1, blocks, starts[k], True))
    is_open = np.zeros(len(xy), np.bool_)
    row_tasks = [(r, min(r + LATTICE_BLOCK_ROWS, ny)) for r in range(0, ny, LATTICE_BLOCK_ROWS)]
    over_cores(len(row_tasks), lambda ks: [K.open_fans(xy, node_of_cell, code, *row_tasks[k], is_open) for k in ks])
    open_nodes = np.flatnonzero(is_open)
    rest = np.zeros((0, 3), np.int64)
    if len(open_nodes) >= 3:
        sub = xy[open_nodes]
        try:
            if len(sub) >= OPEN_PARALLEL_MIN_VERTICES and core_count() >= 2:
                local = _in_strips(sub, max_edge_m, core_count() * STRIPS_PER_CORE)
            else:
                local = _qhull(sub).astype(np.int64)
        except TerrainError:  # the open nodes alone are degenerate (collinear): ask Qhull for all
            return None
        rest = open_nodes[local]
        rest = rest[_longest_edge(xy[rest]) <= max_edge_m]  # long ones are dropped anyway: no circle check
        keep = np.zeros(len(rest), np.bool_)
        over_cores(len(rest), lambda r: K.keep_remaining(xy, rest, node_of_cell, ox, oy, cell_m, -1e-9, code,
                                                         r.start, r.stop, keep))
        rest = rest[keep]
    return np.concatenate([blocks, rest])

