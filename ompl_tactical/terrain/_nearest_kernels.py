"""numba kernels of :class:`~ompl_tactical.terrain.obstacle_distance.ObstacleDistance`: the
obstacle points sorted into square columns of a horizontal grid (a counting sort), and the exact
distance from each query to the nearest of them, searched in rings of columns outwards from the
query's own until no nearer point can lie further out.

The distance is the Euclidean one, summed x, y, z in order and then square-rooted: the same
float64 value scipy's ``cKDTree.query`` returns (tested). A column is skipped when the box
around its points is already no nearer than the best point so far.

Imported lazily: numba's import takes most of a second.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def bucket_points(points, x0, y0, size, nbx, nby):  # pragma: no cover (JIT)
    """(starts (nbx * nby + 1,), the points sorted by column (M, 3), boxes (nbx * nby, 6): each
    column's min x, max x, min y, max y, min z, max z, +-inf when empty). Column (bx, by) holds
    the points with ``int((x - x0) / size) == bx`` (clipped to the grid), ``k = by * nbx + bx``."""
    n = points.shape[0]
    m = nbx * nby
    starts = np.zeros(m + 1, np.int64)
    key = np.empty(n, np.int64)
    for i in range(n):
        bx = min(int((points[i, 0] - x0) / size), nbx - 1)
        by = min(int((points[i, 1] - y0) / size), nby - 1)
        k = by * nbx + bx
        key[i] = k
        starts[k + 1] += 1
    for k in range(m):
        starts[k + 1] += starts[k]
    fill = starts[:-1].copy()
    ordered = np.empty((n, 3))
    boxes = np.empty((m, 6))
    for k in range(m):
        boxes[k, 0] = boxes[k, 2] = boxes[k, 4] = np.inf
        boxes[k, 1] = boxes[k, 3] = boxes[k, 5] = -np.inf
    for i in range(n):
        k = key[i]
        j = fill[k]
        fill[k] += 1
        for a in range(3):
            v = points[i, a]
            ordered[j, a] = v
            boxes[k, 2 * a] = min(boxes[k, 2 * a], v)
            boxes[k, 2 * a + 1] = max(boxes[k, 2 * a + 1], v)
    return starts, ordered, boxes


@njit(cache=True, nogil=True, error_model="numpy")
def nearest_distances(queries, lo, hi, starts, ordered, boxes, x0, y0, size, nbx, nby, cap, out):  # pragma: no cover
    """``out[i]`` for ``lo <= i < hi``: the distance from query i to the nearest point, at most
    ``cap`` (``cap`` when none is nearer). Ring r of columns around the query's lies at least
    (r - 1) x ``size`` away horizontally; the search stops at the first ring that far from the
    best distance so far or from ``cap``."""
    slack = 1e-6 * size  # the columns' edges are computed, so a point may sit a rounding outside its column
    for i in range(lo, hi):
        qx, qy, qz = queries[i, 0], queries[i, 1], queries[i, 2]
        cx = int(math.floor((qx - x0) / size))
        cy = int(math.floor((qy - y0) / size))
        best = np.inf
        r = max(0, -cx, cx - (nbx - 1), -cy, cy - (nby - 1))  # the first ring with a column of the grid
        while True:
            reach = (r - 1) * size - slack
            if reach > 0 and (reach * reach >= best or reach >= cap):
                break
            for by in range(max(cy - r, 0), min(cy + r, nby - 1) + 1):
                whole_row = by == cy - r or by == cy + r
                step = 1 if whole_row or r == 0 else 2 * r  # inside rows: the ring's two ends only
                bx = max(cx - r, 0) if whole_row else cx - r
                last = min(cx + r, nbx - 1)
                while bx <= last:
                    if bx >= 0:
                        k = by * nbx + bx
                        if starts[k + 1] > starts[k]:
                            ex = max(boxes[k, 0] - qx, 0.0, qx - boxes[k, 1])
                            ey = max(boxes[k, 2] - qy, 0.0, qy - boxes[k, 3])
                            ez = max(boxes[k, 4] - qz, 0.0, qz - boxes[k, 5])
                            if ex * ex + ey * ey + ez * ez < best:
                                for j in range(starts[k], starts[k + 1]):
                                    dx = ordered[j, 0] - qx
                                    dy = ordered[j, 1] - qy
                                    dz = ordered[j, 2] - qz
                                    d2 = dx * dx + dy * dy + dz * dz
                                    if d2 < best:
                                        best = d2
                    bx += step
            r += 1
        out[i] = min(math.sqrt(best), cap) if best < np.inf else cap
