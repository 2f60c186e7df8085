"""numba kernels behind the OMPL callbacks: one call per callback, array look-ups only."""

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def cell_valid(valid, ox, oy, cell, x, y):  # pragma: no cover (JIT)
    if x < ox or y < oy:
        return False
    c = int((x - ox) / cell)
    r = int((y - oy) / cell)
    if r >= valid.shape[0] or c >= valid.shape[1]:
        return False
    return valid[r, c]


@njit(cache=True, nogil=True, error_model="numpy")
def bilinear(grid, ox, oy, cell, x, y):  # pragma: no cover (JIT)
    ny, nx = grid.shape
    fx = (x - ox) / cell - 0.5
    fy = (y - oy) / cell - 0.5
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    x0 = min(int(fx), max(nx - 2, 0))
    y0 = min(int(fy), max(ny - 2, 0))
    tx = fx - x0
    ty = fy - y0
    x1 = min(x0 + 1, nx - 1)
    y1 = min(y0 + 1, ny - 1)
    return ((grid[y0, x0] * (1 - tx) + grid[y0, x1] * tx) * (1 - ty)
            + (grid[y1, x0] * (1 - tx) + grid[y1, x1] * tx) * ty)


@njit(cache=True, nogil=True, error_model="numpy")
def cell_valid_heading(valid3, ox, oy, cell, x, y, b):  # pragma: no cover (JIT)
    if x < ox or y < oy:
        return False
    c = int((x - ox) / cell)
    r = int((y - oy) / cell)
    if r >= valid3.shape[0] or c >= valid3.shape[1]:
        return False
    return valid3[r, c, b]


@njit(cache=True, nogil=True, error_model="numpy")
def check_motion(valid, valid3, ground, ox, oy, cell, max_grade, x1, y1, x2, y2):  # pragma: no cover (JIT)
    """Both ends valid; grade within the limit; the box, heading along the motion, fits at both
    ends and every half cell (A*'s edge rule)."""
    if not (cell_valid(valid, ox, oy, cell, x1, y1) and cell_valid(valid, ox, oy, cell, x2, y2)):
        return False
    dx = x2 - x1
    dy = y2 - y1
    horiz = math.sqrt(dx * dx + dy * dy)
    if horiz <= 1e-12:
        return True
    nb = valid3.shape[2]
    a = math.atan2(dy, dx) % math.pi
    b = int(a / math.pi * nb + 0.5) % nb
    if not (cell_valid_heading(valid3, ox, oy, cell, x1, y1, b)
            and cell_valid_heading(valid3, ox, oy, cell, x2, y2, b)):
        return False
    dz = bilinear(ground, ox, oy, cell, x2, y2) - bilinear(ground, ox, oy, cell, x1, y1)
    if abs(dz) > max_grade * horiz:
        return False
    n = int(horiz / (0.5 * cell))
    for k in range(1, n + 1):
        t = k / (n + 1)
        if not cell_valid_heading(valid3, ox, oy, cell, x1 + dx * t, y1 + dy * t, b):
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def segment_cost(distance, ground, ox, oy, cell, mu1, mu2, mu3, x1, y1, x2, y2):  # pragma: no cover (JIT)
    """Eq. (3) along the segment: mean kappa (eq. 5) at midpoints of half-cell steps x 3-D length."""
    dx = x2 - x1
    dy = y2 - y1
    horiz = math.sqrt(dx * dx + dy * dy)
    n = max(1, int(math.ceil(horiz / (0.5 * cell))))
    dz = bilinear(ground, ox, oy, cell, x2, y2) - bilinear(ground, ox, oy, cell, x1, y1)
    length = math.sqrt(horiz * horiz + dz * dz)
    acc = 0.0
    for k in range(n):
        t = (k + 0.5) / n
        a = max(bilinear(distance, ox, oy, cell, x1 + dx * t, y1 + dy * t), 1e-6)
        q = mu3 * a + mu1 / a
        acc += 1.0 - mu2 * math.exp(4.0 * mu1 * mu3 - q * q)
    return acc / n * length


@njit(cache=True, nogil=True, error_model="numpy")
def shortcut(xs, ys, valid, valid3, ground, distance, ox, oy, cell, max_grade, mu1, mu2, mu3,
             max_skip):  # pragma: no cover (JIT)
    """Indices of a greedy shortcut of the polyline (xs, ys) that never raises its cost.

    From each kept point, jump to the farthest later point (at most ``max_skip`` ahead)
    whose straight motion is valid (:func:`check_motion`) and costs (eq. 3,
    :func:`segment_cost`) no more than the stretch of path it replaces.
    """
    k = xs.shape[0]
    cum = np.zeros(k)
    for i in range(k - 1):
        cum[i + 1] = cum[i] + segment_cost(distance, ground, ox, oy, cell, mu1, mu2, mu3,
                                           xs[i], ys[i], xs[i + 1], ys[i + 1])
    out = np.empty(k, np.int64)
    out[0] = 0
    m = 1
    i = 0
    while i < k - 1:
        nxt = i + 1
        for j in range(min(k - 1, i + max_skip), i + 1, -1):
            if not check_motion(valid, valid3, ground, ox, oy, cell, max_grade, xs[i], ys[i], xs[j], ys[j]):
                continue
            c = segment_cost(distance, ground, ox, oy, cell, mu1, mu2, mu3, xs[i], ys[i], xs[j], ys[j])
            if c <= cum[j] - cum[i] + 1e-9:
                nxt = j
                break
        out[m] = nxt
        m += 1
        i = nxt
    return out[:m]


def warm_up() -> None:
    """Compile (or load) the kernels once, outside any timed planner run."""
    v = np.ones((2, 2), np.bool_)
    v3 = np.ones((2, 2, 8), np.bool_)
    g = np.zeros((2, 2))
    cell_valid(v, 0.0, 0.0, 1.0, 0.5, 0.5)
    check_motion(v, v3, g, 0.0, 0.0, 1.0, 1.0, 0.5, 0.5, 1.5, 1.5)
    segment_cost(g + 1.0, g, 0.0, 0.0, 1.0, 1.0, 0.5, 1.0, 0.5, 0.5, 1.5, 1.5)
    shortcut(np.array([0.5, 1.0, 1.5]), np.array([0.5, 1.0, 1.5]), v, v3, g, g + 1.0, 0.0, 0.0, 1.0, 1.0,
             1.0, 0.5, 1.0, 4)
