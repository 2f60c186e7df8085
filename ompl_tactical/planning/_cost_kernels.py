r"""numba kernels of the tactical cost: kappa (eq. 5) and the eq. (3) cost of a motion.

Written once; the A* graph's edge costs, the OMPL objective, the shortcut and the
online grid all call them. Imported lazily (numba's import takes most of a second).
"""

import math

import numpy as np
from numba import njit

from ..terrain._traversability_kernels import (
    heading_bin,
    motion_dz,
    motion_valid,
    motion_valid_given,
)


@njit(cache=True, nogil=True, error_model="numpy")
def kappa(alpha, mu1, mu2, mu3):  # pragma: no cover (JIT)
    """Eq. (5) at obstacle distance ``alpha`` (metres, clipped to at least 1e-6 m)."""
    a = max(alpha, 1e-6)
    q = mu3 * a + mu1 / a
    return 1.0 - mu2 * math.exp(4.0 * mu1 * mu3 - q * q)


@njit(cache=True, nogil=True, error_model="numpy")
def kappa_array(alpha, mu1, mu2, mu3):  # pragma: no cover (JIT)
    """Eq. (5) over a 1-D array."""
    out = np.empty(alpha.shape[0])
    for i in range(alpha.shape[0]):
        out[i] = kappa(alpha[i], mu1, mu2, mu3)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def segment_cost(kfield, ground, known, ox, oy, cell, x1, y1, x2, y2):  # pragma: no cover (JIT)
    r"""Eq. (3) along the straight motion: :math:`\int \kappa(d_2(r(s)))\,ds` over its 3-D length.

    ``kfield`` is kappa of the layer's per-cell d2 (:func:`kappa_array` over the grid, once
    per mission), so the integral is exact: the motion is walked cell by cell
    (Amanatides-Woo traversal) and each cell adds its kappa times the share of the
    motion inside it (a motion through a cell corner touches neither of the corner's
    other cells). Points off the grid read the nearest edge cell. The 3-D
    length uses the ground height change (0 where the ground is unknown, as the validity
    rule). Since kappa >= 1 - mu2 and the 3-D length is at least the horizontal one, the
    cost is at least (1 - mu2) x the horizontal length: the eq. (4) heuristic stays consistent.
    """
    return segment_cost_given(kfield, ox, oy, cell, x1, y1, x2, y2,
                              motion_dz(ground, known, ox, oy, cell, x1, y1, x2, y2))


@njit(cache=True, nogil=True, error_model="numpy")
def segment_cost_given(kfield, ox, oy, cell, x1, y1, x2, y2, dz):  # pragma: no cover (JIT)
    """:func:`segment_cost` with the motion's height change ``dz`` known."""
    dx = x2 - x1
    dy = y2 - y1
    horiz = math.sqrt(dx * dx + dy * dy)
    if horiz <= 0.0:
        return 0.0
    length = math.sqrt(horiz * horiz + dz * dz)
    ny, nx = kfield.shape
    fx = (x1 - ox) / cell
    fy = (y1 - oy) / cell
    cx = int(math.floor(fx))
    cy = int(math.floor(fy))
    step_x, t_x, dt_x = _axis_crossings(cx, ox, x1, dx, cell)
    step_y, t_y, dt_y = _axis_crossings(cy, oy, y1, dy, cell)
    t = 0.0
    acc = 0.0
    for _ in range(nx + ny + 4 + int(horiz / cell) * 2):
        t_next = min(t_x, t_y, 1.0)
        r = min(max(cy, 0), ny - 1)
        c = min(max(cx, 0), nx - 1)
        acc += kfield[r, c] * (t_next - t)
        t = t_next
        if t >= 1.0:
            break
        if t_x <= t_y:
            if t_y == t_x:
                cy += step_y
                t_y += dt_y
            cx += step_x
            t_x += dt_x
        else:
            cy += step_y
            t_y += dt_y
    return acc * length


@njit(cache=True, nogil=True, error_model="numpy")
def _axis_crossings(c, o, p, d, cell):  # pragma: no cover (JIT)
    """Along one axis of a motion from coordinate ``p`` (cell ``c``) by ``d``: the cell step,
    the motion parameter t of the first cell border crossed, and t between borders."""
    if d > 0.0:
        return 1, ((c + 1) * cell + o - p) / d, cell / d
    if d < 0.0:
        return -1, (c * cell + o - p) / d, -cell / d
    return 0, math.inf, math.inf


@njit(cache=True, nogil=True, error_model="numpy")
def path_cost(kfield, ground, known, ox, oy, cell, xs, ys):  # pragma: no cover (JIT)
    """Eq. (3) along a polyline: the sum of its segments' costs (float64)."""
    acc = 0.0
    for i in range(xs.shape[0] - 1):
        acc += segment_cost(kfield, ground, known, ox, oy, cell, xs[i], ys[i], xs[i + 1], ys[i + 1])
    return acc


@njit(cache=True, nogil=True, error_model="numpy")
def grid_edge_costs(valid, valid3, ground, known, ox, oy, cell, max_grade, kfield,
                    dys, dxs, r0, r1, c0, c1, out):  # pragma: no cover (JIT)
    """Costs of the outgoing edges of cells [r0, r1) x [c0, c1) of an 8-connected grid.

    ``out[r - r0, c - c0, k]`` is the eq. (3) cost of the motion from cell (r, c) to its
    neighbour (r + dys[k], c + dxs[k]) when :func:`motion_valid` accepts it, else inf.
    """
    ny, nx = valid.shape
    bins = np.empty(dys.shape[0], np.int64)
    for k in range(dys.shape[0]):
        bins[k] = heading_bin(float(dxs[k]), float(dys[k]), valid3.shape[2])
    for r in range(r0, r1):
        for c in range(c0, c1):
            x1 = ox + (c + 0.5) * cell
            y1 = oy + (r + 0.5) * cell
            for k in range(dys.shape[0]):
                rr = r + dys[k]
                cc = c + dxs[k]
                if rr < 0 or rr >= ny or cc < 0 or cc >= nx or not valid[r, c] or not valid[rr, cc]:
                    out[r - r0, c - c0, k] = np.inf
                    continue
                x2 = ox + (cc + 0.5) * cell
                y2 = oy + (rr + 0.5) * cell
                # at cell centres the bilinear ground is the cell's own value
                dz = ground[rr, cc] - ground[r, c] if known[r, c] and known[rr, cc] else 0.0
                if motion_valid_given(valid, valid3, ox, oy, cell, max_grade, x1, y1, x2, y2, bins[k], dz):
                    out[r - r0, c - c0, k] = segment_cost_given(kfield, ox, oy, cell, x1, y1, x2, y2, dz)
                else:
                    out[r - r0, c - c0, k] = np.inf


@njit(cache=True, nogil=True, error_model="numpy")
def shortcut(xs, ys, valid, valid3, ground, known, ox, oy, cell, max_grade, kfield, max_skip):  # pragma: no cover
    """Indices of a greedy shortcut of the polyline (xs, ys) that never raises its cost.

    From each kept point, jump to the farthest later point (at most ``max_skip`` ahead)
    whose straight motion is valid (:func:`motion_valid`) and costs (eq. 3,
    :func:`segment_cost`) no more than the stretch of path it replaces.
    """
    k = xs.shape[0]
    cum = np.zeros(k)
    for i in range(k - 1):
        cum[i + 1] = cum[i] + segment_cost(kfield, ground, known, ox, oy, cell, xs[i], ys[i], xs[i + 1], ys[i + 1])
    out = np.empty(k, np.int64)
    out[0] = 0
    m = 1
    i = 0
    while i < k - 1:
        nxt = i + 1
        for j in range(min(k - 1, i + max_skip), i + 1, -1):
            if not motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, xs[i], ys[i], xs[j], ys[j]):
                continue
            c = segment_cost(kfield, ground, known, ox, oy, cell, xs[i], ys[i], xs[j], ys[j])
            if c <= cum[j] - cum[i] + 1e-9:
                nxt = j
                break
        out[m] = nxt
        m += 1
        i = nxt
    return out[:m]


@njit(cache=True, nogil=True, error_model="numpy")
def _parts(xs, ys, i, spacing, valid, valid3, ground, known, ox, oy, cell, max_grade):  # pragma: no cover (JIT)
    """Pieces segment i splits into: ceil(length / spacing), or 1 when one of the pieces is not a
    valid motion (the footprint is sampled along each motion from its own start, so a piece of
    a valid motion is not always valid)."""
    parts = max(1, int(math.ceil(math.hypot(xs[i + 1] - xs[i], ys[i + 1] - ys[i]) / spacing)))
    for j in range(parts):
        t0 = j / parts
        t1 = (j + 1) / parts
        if not motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade,
                            xs[i] + t0 * (xs[i + 1] - xs[i]), ys[i] + t0 * (ys[i + 1] - ys[i]),
                            xs[i] + t1 * (xs[i + 1] - xs[i]), ys[i] + t1 * (ys[i + 1] - ys[i])):
            return 1
    return parts


@njit(cache=True, nogil=True, error_model="numpy")
def densify(xs, ys, spacing, valid, valid3, ground, known, ox, oy, cell, max_grade):  # pragma: no cover (JIT)
    """The polyline (xs, ys) with points inserted so no segment is longer than ``spacing``
    where every piece stays a valid motion (the same curve, more vertices for :func:`relax`)."""
    k = xs.shape[0]
    parts = np.empty(max(k - 1, 0), np.int64)
    n = 1
    for i in range(k - 1):
        parts[i] = _parts(xs, ys, i, spacing, valid, valid3, ground, known, ox, oy, cell, max_grade)
        n += parts[i]
    px = np.empty(n)
    py = np.empty(n)
    px[0] = xs[0]
    py[0] = ys[0]
    m = 1
    for i in range(k - 1):
        for j in range(1, parts[i] + 1):
            t = j / parts[i]
            px[m] = xs[i] + t * (xs[i + 1] - xs[i])
            py[m] = ys[i] + t * (ys[i + 1] - ys[i])
            m += 1
    return px, py


@njit(cache=True, nogil=True, error_model="numpy")
def relax(xs, ys, valid, valid3, ground, known, ox, oy, cell, max_grade, kfield, step0, step_min,
          max_rounds):  # pragma: no cover (JIT)
    """Move the interior vertices of (xs, ys) downhill in eq. (3) cost, never uphill.

    Each round tries, for every interior vertex in turn, eight moves of ``step`` (the compass
    directions) and keeps the one that lowers the cost of its two segments most, if both
    motions stay valid (:func:`motion_valid`); a round that moves nothing halves ``step``,
    down to ``step_min``. The ends stay where they are. Every accepted move lowers the total,
    so the result never costs more than the input. Returns new arrays.
    """
    xs = xs.copy()
    ys = ys.copy()
    k = xs.shape[0]
    step = step0
    for _ in range(max_rounds):
        moved = False
        for i in range(1, k - 1):
            base = (segment_cost(kfield, ground, known, ox, oy, cell, xs[i - 1], ys[i - 1], xs[i], ys[i])
                    + segment_cost(kfield, ground, known, ox, oy, cell, xs[i], ys[i], xs[i + 1], ys[i + 1]))
            best = base
            bx = xs[i]
            by = ys[i]
            for d in range(8):
                a = d * (math.pi / 4.0)
                x = xs[i] + step * math.cos(a)
                y = ys[i] + step * math.sin(a)
                c = (segment_cost(kfield, ground, known, ox, oy, cell, xs[i - 1], ys[i - 1], x, y)
                     + segment_cost(kfield, ground, known, ox, oy, cell, x, y, xs[i + 1], ys[i + 1]))
                if c < best - 1e-9:
                    if motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, xs[i - 1], ys[i - 1], x, y) \
                            and motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, x, y,
                                             xs[i + 1], ys[i + 1]):
                        best = c
                        bx = x
                        by = y
            if best < base - 1e-9:
                xs[i] = bx
                ys[i] = by
                moved = True
        if not moved:
            step *= 0.5
            if step < step_min:
                break
    return xs, ys


@njit(cache=True, nogil=True, error_model="numpy")
def pair_dz(ground, known, ox, oy, cell, positions, pairs):  # pragma: no cover (JIT)
    """(M,) the height change :func:`motion_dz` of each undirected edge (mission-independent)."""
    out = np.empty(pairs.shape[0])
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        b = pairs[i, 1]
        out[i] = motion_dz(ground, known, ox, oy, cell, positions[a, 0], positions[a, 1], positions[b, 0],
                           positions[b, 1])
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def graph_edge_costs(kfield, ox, oy, cell, positions, pairs, dz, pair_of_edge):  # pragma: no cover (JIT)
    """(E,) float32 eq. (3) costs of a CSR graph's directed edges, rounded up.

    One :func:`segment_cost_given` per undirected edge ``pairs`` (M, 2) between node
    ``positions`` (N, 3+) with its height change ``dz`` (:func:`pair_dz`); ``pair_of_edge``
    (E,) maps each directed edge to its pair. Rounding up to float32 keeps every stored
    cost >= the true one (see ``csr_lengths``).
    """
    m = pairs.shape[0]
    half = np.empty(m, np.float32)
    for i in range(m):
        a = pairs[i, 0]
        b = pairs[i, 1]
        v = segment_cost_given(kfield, ox, oy, cell, positions[a, 0], positions[a, 1], positions[b, 0],
                               positions[b, 1], dz[i])
        f = np.float32(v)
        if np.float64(f) < v:
            f = np.nextafter(f, np.float32(np.inf))
        half[i] = f
    out = np.empty(pair_of_edge.shape[0], np.float32)
    for e in range(pair_of_edge.shape[0]):
        out[e] = half[pair_of_edge[e]]
    return out
