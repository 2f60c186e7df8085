r"""numba kernels of the kinematic (Hybrid-A*) search: see :mod:`ompl_tactical.planning.kinematic`.

Imported lazily (numba's import takes most of a second). The validity of a motion and
its eq. (3) cost are the layer's kernels (``motion_valid_given``, ``segment_cost_given``),
called on the chords of each arc.
"""

import heapq
import math

import numpy as np
from numba import njit, types
from numba.typed import Dict

from ..terrain._traversability_kernels import (
    _fits,
    heading_bin,
    motion_dz,
    motion_valid_given,
)
from ._cost_kernels import segment_cost_given

# 16 moves of the heuristic grid: the 8 neighbours and the 8 knight moves (an 16-connected
# grid path is at most 2.7 % longer than the straight line, an 8-connected one 8.2 %)
_DR = np.array([0, 1, 1, 1, 0, -1, -1, -1, 1, 2, 2, 1, -1, -2, -2, -1], np.int64)
_DC = np.array([1, 1, 0, -1, -1, -1, 0, 1, 2, 1, -1, -2, -2, -1, 1, 2], np.int64)


@njit(cache=True, nogil=True, error_model="numpy")
def grid_cost_to_go(valid, ground, known, ox, oy, cell, kfield, goal, limit):  # pragma: no cover (JIT)
    """Eq. (3) cost-to-go from every cell to the ``goal`` cells over a 16-connected grid of the
    ``valid`` cells (Dijkstra from the goal, cell centre to cell centre).

    The search stops once the settled cost exceeds ``limit``; cells not settled by then get
    the last settled cost, a lower bound of their own. Returns ((ny, nx) float64, that bound).
    """
    ny, nx = valid.shape
    h = np.full((ny, nx), np.inf)
    done = np.zeros((ny, nx), np.bool_)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for r in range(ny):
        for c in range(nx):
            if goal[r, c] and valid[r, c]:
                h[r, c] = 0.0
                heapq.heappush(heap, (0.0, np.int64(r * nx + c)))
    last = 0.0
    while len(heap) > 0:
        d, i = heapq.heappop(heap)
        r = i // nx
        c = i % nx
        if done[r, c]:
            continue
        done[r, c] = True
        last = d
        if d > limit:
            break
        x1 = ox + (c + 0.5) * cell
        y1 = oy + (r + 0.5) * cell
        for k in range(16):
            rr = r + _DR[k]
            cc = c + _DC[k]
            if rr < 0 or rr >= ny or cc < 0 or cc >= nx or done[rr, cc] or not valid[rr, cc]:
                continue
            if k >= 8:  # a knight move also crosses the two cells beside its line
                if not (valid[r + _DR[k] // 2, c + _DC[k] // 2] and valid[rr - _DR[k] // 2, cc - _DC[k] // 2]):
                    continue
            x2 = ox + (cc + 0.5) * cell
            y2 = oy + (rr + 0.5) * cell
            dz = ground[rr, cc] - ground[r, c] if known[r, c] and known[rr, cc] else 0.0
            nd = d + segment_cost_given(kfield, ox, oy, cell, x2, y2, x1, y1, dz)
            if nd < h[rr, cc]:
                h[rr, cc] = nd
                heapq.heappush(heap, (nd, np.int64(rr * nx + cc)))
    for r in range(ny):
        for c in range(nx):
            if not done[r, c] and valid[r, c]:
                h[r, c] = last
    return h, last


@njit(cache=True, nogil=True, error_model="numpy")
def arc_point(x, y, th, k, s):  # pragma: no cover (JIT)
    """The pose after driving ``s`` metres forward at curvature ``k`` from (x, y, th)."""
    if abs(k) < 1e-12:
        return x + s * math.cos(th), y + s * math.sin(th), th
    t2 = th + k * s
    return x + (math.sin(t2) - math.sin(th)) / k, y - (math.cos(t2) - math.cos(th)) / k, t2


@njit(cache=True, nogil=True, error_model="numpy")
def fits_near(valid3, ox, oy, cell, x, y, th, eps, dth):  # pragma: no cover (JIT)
    """The footprint fits at (x, y) heading ``th`` and at every corner of the ``eps`` square
    around it, at headings ``th`` +- ``dth`` (the trajectory's spline strays that little from
    the arcs; its samples then fall in cells and heading bins the search checked)."""
    bins = valid3.shape[2]
    for a in (th - dth, th + dth):
        b = heading_bin(math.cos(a), math.sin(a), bins)
        for sx in (-eps, eps):
            for sy in (-eps, eps):
                if not _fits(valid3, ox, oy, cell, x + sx, y + sy, b):
                    return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def arc_motion(valid, valid3, ground, known, ox, oy, cell, max_grade, kfield, x, y, th, k, length, chords,
               gx, gy, gr, eps, dth, check):  # pragma: no cover (JIT)
    """Drive the arc (curvature ``k``, ``length`` m) from (x, y, th) in ``chords`` straight pieces.

    Every chord must pass the layer's motion rule at its own heading, and the arc, sampled
    every fifth of a cell, :func:`fits_near` at its tangent. Returns (ok, eq. (3) cost, end
    x, end y, end th, chords driven): the arc stops at the first chord end inside the goal
    disk (centre gx, gy, radius gr). ``check`` False drives it unchecked (the way out of a
    start the layer no longer accepts).
    """
    cost = 0.0
    xa = x
    ya = y
    bins = valid3.shape[2]
    for j in range(1, chords + 1):
        xb, yb, tb = arc_point(x, y, th, k, length * j / chords)
        dz = motion_dz(ground, known, ox, oy, cell, xa, ya, xb, yb)
        b = heading_bin(xb - xa, yb - ya, bins)
        if check and not motion_valid_given(valid, valid3, ox, oy, cell, max_grade, xa, ya, xb, yb, b, dz):
            return False, cost, xa, ya, tb, j - 1
        s0 = length * (j - 1) / chords
        sub = max(1, int(math.ceil(length / chords / (0.2 * cell))))
        for q in range(1, sub + 1):
            xq, yq, tq = arc_point(x, y, th, k, s0 + length / chords * q / sub)
            if check and not fits_near(valid3, ox, oy, cell, xq, yq, tq, eps, dth):
                return False, cost, xa, ya, tb, j - 1
        cost += segment_cost_given(kfield, ox, oy, cell, xa, ya, xb, yb, dz)
        xa = xb
        ya = yb
        if (xb - gx) ** 2 + (yb - gy) ** 2 <= gr * gr:
            return True, cost, xb, yb, tb, j
    return True, cost, xa, ya, th + k * length, chords


@njit(cache=True, nogil=True, error_model="numpy")
def hybrid_astar(valid, valid3, ground, known, ox, oy, cell, max_grade, kfield, h_grid, h_floor, kappa_min,
                 sx, sy, sth, free_heading, gx, gy, gr, curvatures, step_m, chords, heading_bins,
                 switch_penalty, h_weight, eps, dth, v0sq, a_long, a_lat, free_m, max_nodes):  # pragma: no cover
    """Hybrid-A* over (x, y, heading) with forward arcs of the given ``curvatures``.

    Consecutive arcs differ in curvature by at most the largest curvature (a reversal from
    full left to full right lock passes through a milder arc).
    A node is closed per (cell, heading bin); g is eq. (3) plus ``switch_penalty`` metres
    per change of curvature; h = max(h_grid at the cell, kappa_min x distance to the disk),
    weighted by ``h_weight`` (>= 1 trades optimality for speed: the path costs at most that
    factor more than the search's optimum).
    ``free_heading`` seeds every heading bin at the start. A vehicle already moving
    (``v0sq`` = its speed squared > 0) cannot turn tighter than a_lat / v^2 while it brakes
    at ``a_long``: an arc starting s metres out may curve at most a_lat / (v0^2 - 2 a_long s).
    Arcs that start within ``free_m`` metres of the start are not checked (a start the map
    has just found too close to an obstacle: the vehicle is there and has to drive out).
    Returns (goal node or -1, the
    node arrays x, y, th, parent, primitive, chords driven, g, expanded count).
    """
    ny, nx = valid.shape
    px = np.empty(max_nodes)
    py = np.empty(max_nodes)
    pth = np.empty(max_nodes)
    pg = np.empty(max_nodes)
    pdist = np.empty(max_nodes)
    parent = np.empty(max_nodes, np.int64)
    prim = np.empty(max_nodes, np.int64)
    nch = np.empty(max_nodes, np.int64)
    closed = np.zeros(max_nodes, np.bool_)
    best = Dict.empty(key_type=types.int64, value_type=types.int64)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    n = 0
    two_pi = 2.0 * math.pi
    seeds = heading_bins if free_heading else 1
    for b in range(seeds):
        th = sth if not free_heading else two_pi * b / heading_bins
        px[n] = sx
        py[n] = sy
        pth[n] = th
        pg[n] = 0.0
        pdist[n] = 0.0
        parent[n] = -1
        prim[n] = -1
        nch[n] = 0
        r = int((sy - oy) / cell)
        c = int((sx - ox) / cell)
        hb = int(round((th % two_pi) / two_pi * heading_bins)) % heading_bins
        best[(r * nx + c) * heading_bins + hb] = n
        hv = h_grid[min(max(r, 0), ny - 1), min(max(c, 0), nx - 1)]
        heapq.heappush(heap, (hv, np.int64(n)))
        n += 1
    expanded = 0
    kmax = max(np.abs(curvatures).max(), 1e-12)
    while len(heap) > 0:
        f, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        expanded += 1
        if prim[u] >= 0 and (px[u] - gx) ** 2 + (py[u] - gy) ** 2 <= gr * gr:
            return u, px[:n], py[:n], pth[:n], parent[:n], prim[:n], nch[:n], pg[:n], expanded
        vsq = v0sq - 2.0 * a_long * pdist[u]
        for p in range(curvatures.shape[0]):
            if prim[u] >= 0 and abs(curvatures[p] - curvatures[prim[u]]) > kmax * (1.0 + 1e-9):
                continue  # no full-lock reversal in one step: the spline would overshoot it
            if vsq > 0.0 and abs(curvatures[p]) * vsq > a_lat * (1.0 + 1e-9):
                continue  # too fast for this turn yet
            ok, cost, x2, y2, t2, driven = arc_motion(valid, valid3, ground, known, ox, oy, cell, max_grade,
                                                       kfield, px[u], py[u], pth[u], curvatures[p], step_m,
                                                       chords, gx, gy, gr, eps, dth, pdist[u] >= free_m)
            if not ok:
                continue
            g2 = pg[u] + cost
            if prim[u] >= 0 and prim[u] != p:
                g2 += switch_penalty * abs(curvatures[p] - curvatures[prim[u]]) / kmax
            r = int((y2 - oy) / cell)
            c = int((x2 - ox) / cell)
            if r < 0 or r >= ny or c < 0 or c >= nx:
                continue
            if h_grid[r, c] == np.inf:  # cut off from the goal even without a turning radius
                continue
            hb = int(round((t2 % two_pi) / two_pi * heading_bins)) % heading_bins
            key = (r * nx + c) * heading_bins + hb
            if key in best:
                j = best[key]
                if closed[j] or pg[j] <= g2:
                    continue
            if n >= max_nodes:
                return -2, px[:n], py[:n], pth[:n], parent[:n], prim[:n], nch[:n], pg[:n], expanded
            px[n] = x2
            py[n] = y2
            pth[n] = t2
            pg[n] = g2
            pdist[n] = pdist[u] + step_m * driven / chords
            parent[n] = u
            prim[n] = p
            nch[n] = driven
            best[key] = n
            d = math.sqrt((x2 - gx) ** 2 + (y2 - gy) ** 2) - gr
            hv = max(h_grid[r, c], kappa_min * max(d, 0.0))
            heapq.heappush(heap, (g2 + h_weight * hv, np.int64(n)))
            n += 1
    return -1, px[:n], py[:n], pth[:n], parent[:n], prim[:n], nch[:n], pg[:n], expanded
