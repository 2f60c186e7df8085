"""A subsequence of the planned waypoints for the spline (Section III-A).

The A* path steps from mesh node to mesh node every half metre or so and zig-zags at
that scale; a cubic spline through every node inherits the zig-zag as curvature no
vehicle can follow. The trajectory interpolates a *subsequence* of the path instead:
Ramer-Douglas-Peucker in 3-D keeps every waypoint needed to stay within
``tolerance_m`` of the path (so the path's coasting of obstacles is kept), and long
stretches are split so that consecutive kept waypoints are at most ``max_spacing_m``
apart (the speed of eq. 17 is set per segment). A kinematic path, whose arcs keep the
turning radius, takes knots every ``KNOT_SPACING_M`` instead (:func:`knot_indices`).
:func:`shortcut_polyline` is the cost-non-increasing shortcut (the ``astar_shortcut``
planner and ``TerrainProblem.simplify``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["simplify_path", "shortcut_polyline", "knot_indices", "KNOT_SPACING_M"]

#: Spacing of the spline's knots along a kinematic path (the trajectory stage adds more where needed).
KNOT_SPACING_M = 1.0


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = float(ab @ ab)
    if L2 == 0.0:
        return np.linalg.norm(p - a, axis=1)
    t = np.clip((p - a) @ ab / L2, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def simplify_path(points: np.ndarray, tolerance_m: float, max_spacing_m: float) -> np.ndarray:
    """Indices (M,) of the kept waypoints of ``points`` (K, 3), first and last included."""
    points = np.asarray(points, dtype=np.float64)
    k = len(points)
    if k <= 2:
        return np.arange(k)
    keep = np.zeros(k, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, k - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = _point_segment_distance(points[i + 1:j], points[i], points[j])
        m = int(np.argmax(d))
        if d[m] > tolerance_m:
            mid = i + 1 + m
            keep[mid] = True
            stack.append((i, mid))
            stack.append((mid, j))
    idx = np.flatnonzero(keep)
    # split long stretches: add intermediate original waypoints every max_spacing_m of arc
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    out = [idx[0]]
    for a, b in zip(idx[:-1], idx[1:]):
        span = s[b] - s[a]
        if span > max_spacing_m:
            n = int(np.ceil(span / max_spacing_m))
            targets = s[a] + span * np.arange(1, n) / n
            extra = np.searchsorted(s, targets)
            out.extend(int(e) for e in np.unique(np.clip(extra, a + 1, b - 1)) if a < e < b)
        out.append(b)
    return np.unique(np.array(out, dtype=np.int64))


def knot_indices(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """Indices of ``points`` (K, 3) about ``spacing_m`` apart along the polyline, first and last
    included: the spline's knots along a kinematic path, whose arcs already keep the radius."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    n = max(int(round(s[-1] / spacing_m)), 1)
    idx = np.searchsorted(s, np.linspace(0.0, s[-1], n + 1))
    return np.unique(np.clip(np.r_[0, idx, len(points) - 1], 0, len(points) - 1))


def shortcut_polyline(layer, kfield: np.ndarray, xy: np.ndarray, max_skip: int = 80, relax: bool = True,
                      spacing_m: float = 2.0) -> np.ndarray:
    """The cost-non-increasing shortcut of a (K, 2) polyline on a traversability ``layer``:
    from each kept point to the farthest later one (at most ``max_skip`` ahead) whose straight
    motion the layer accepts and whose eq. (3) cost (kappa field ``kfield``) is no more than
    the stretch it replaces (``_cost_kernels.shortcut``). Returns the kept points.

    ``relax`` then lets the corners settle: the shortcut is densified (a vertex every
    ``spacing_m``), every interior vertex is moved downhill in eq. (3) cost while both its
    motions stay valid (``_cost_kernels.relax``: compass moves from 2 m down to 2 cm) and the
    result is shortcut again. Each step only ever lowers the cost, so the output never costs
    more than the input (the property the tests check); a straight shortcut between graph
    vertices cannot bend towards the cover an eq. (3) optimum hugs, and relaxation can.
    """
    from ._cost_kernels import densify, path_cost, shortcut
    from ._cost_kernels import relax as relax_vertices

    xy = np.asarray(xy, np.float64)
    args = layer.kernel_args
    keep = shortcut(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), *args, kfield, int(max_skip))
    out = xy[keep]
    if not relax or len(out) < 2:
        return out
    valid, valid3, ground, known, ox, oy, cell, _ = args

    def cost(p: np.ndarray) -> float:
        return float(path_cost(kfield, ground, known, ox, oy, cell, np.ascontiguousarray(p[:, 0]),
                               np.ascontiguousarray(p[:, 1])))

    best, best_cost = out, cost(out)
    for _ in range(3):  # the second and third passes start from the settled, re-shortcut path
        xs, ys = densify(np.ascontiguousarray(out[:, 0]), np.ascontiguousarray(out[:, 1]), float(spacing_m), *args)
        xs, ys = relax_vertices(xs, ys, *args, kfield, 2.0, 0.01, 1000)
        keep = shortcut(xs, ys, *args, kfield, int(max_skip))
        out = np.column_stack([xs[keep], ys[keep]])
        c = cost(out)
        if c < best_cost:
            best, best_cost = out, c
    # Splitting a segment can raise its 3-D length over uneven ground (the pieces follow the
    # ground's heights at their ends), so a pass is kept only when it is cheaper.
    return best
