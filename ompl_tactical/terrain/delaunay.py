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
"""

from __future__ import annotations

import numpy as np

from .._parallel import core_count, over_cores
from ..errors import TerrainError

__all__ = ["PARALLEL_MIN_VERTICES", "delaunay_triangles"]

PARALLEL_MIN_VERTICES = 500_000
STRIPS_PER_CORE = 2  # run a core's strips one after the other: Qhull's memory (~0.7 kB a node) per strip
MARGIN_EDGES = 4.0  # the strips' margin w, in longest kept edges (at least 1): wider, fewer circles to check
QHULL_OPTIONS = "Qbb Qc Qz Q12"


def delaunay_triangles(xy: np.ndarray, max_edge_m: float | None = None) -> np.ndarray:
    """(T, 3) int64 vertex indices of the Delaunay triangles of (V, 2) points, those with an edge
    longer than ``max_edge_m`` dropped (none dropped when it is None)."""
    xy = np.ascontiguousarray(xy, dtype=np.float64)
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
