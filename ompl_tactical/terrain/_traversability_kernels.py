"""numba readers of the traversability layer (:mod:`ompl_tactical.terrain.traversability`).

One rule, read the same way by the A* graph, the OMPL validity checker and motion
validator, and the online grid: every caller passes the layer's arrays
(``TraversabilityMap.kernel_args``) followed by the query.
"""

import math

import numpy as np
from numba import njit

from ._grid_kernels import bilinear, cell_at


@njit(cache=True, nogil=True, error_model="numpy")
def heading_bin(dx, dy, bins):  # pragma: no cover (JIT)
    """Bin of the heading atan2(dy, dx) modulo a half turn (the box is symmetric under it)."""
    a = math.atan2(dy, dx) % math.pi
    return int(a / math.pi * bins + 0.5) % bins


@njit(cache=True, nogil=True, error_model="numpy")
def heading_bins(dx, dy, bins):  # pragma: no cover (JIT)
    """:func:`heading_bin` of (N,) direction vectors."""
    out = np.empty(dx.shape[0], np.int64)
    for i in range(dx.shape[0]):
        out[i] = heading_bin(dx[i], dy[i], bins)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def cell_valid(valid, ox, oy, cell, x, y):  # pragma: no cover (JIT)
    """The vehicle fits at (x, y) at some heading (False off the grid and for NaN)."""
    i = cell_at(ox, oy, cell, valid.shape[0], valid.shape[1], x, y)
    if i < 0:
        return False
    return valid.flat[i]


@njit(cache=True, nogil=True, error_model="numpy")
def _fits(valid3, ox, oy, cell, x, y, b):  # pragma: no cover (JIT)
    ny, nx, _ = valid3.shape
    i = cell_at(ox, oy, cell, ny, nx, x, y)
    if i < 0:
        return False
    return valid3[i // nx, i % nx, b]


@njit(cache=True, nogil=True, error_model="numpy")
def pose_valid(valid3, ox, oy, cell, x, y, yaw):  # pragma: no cover (JIT)
    """The box fits at (x, y) heading ``yaw`` (radians); False off the grid and for NaN."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        return False
    return _fits(valid3, ox, oy, cell, x, y, heading_bin(math.cos(yaw), math.sin(yaw), valid3.shape[2]))


@njit(cache=True, nogil=True, error_model="numpy")
def motion_dz(ground, known, ox, oy, cell, x1, y1, x2, y2):  # pragma: no cover (JIT)
    """Height change along the motion; 0 where either end's ground is unknown (unseen)."""
    ny, nx = ground.shape
    i = cell_at(ox, oy, cell, ny, nx, x1, y1)
    j = cell_at(ox, oy, cell, ny, nx, x2, y2)
    if i < 0 or j < 0 or not (known.flat[i] and known.flat[j]):
        return 0.0
    return bilinear(ground, ox, oy, cell, x2, y2) - bilinear(ground, ox, oy, cell, x1, y1)


@njit(cache=True, nogil=True, error_model="numpy")
def motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, x1, y1, x2, y2):  # pragma: no cover
    """The straight motion (x1, y1) -> (x2, y2) is traversable.

    Both ends valid; the grade |dz| / horizontal length within ``max_grade`` (where the
    ground at both ends is known); the box, heading along the motion, fits at both ends
    and at every half cell between them (the footprint swept along it stays clear).
    """
    dx = x2 - x1
    dy = y2 - y1
    return motion_valid_given(valid, valid3, ox, oy, cell, max_grade, x1, y1, x2, y2,
                              heading_bin(dx, dy, valid3.shape[2]),
                              motion_dz(ground, known, ox, oy, cell, x1, y1, x2, y2))


@njit(cache=True, nogil=True, error_model="numpy")
def motion_valid_given(valid, valid3, ox, oy, cell, max_grade, x1, y1, x2, y2, b, dz):  # pragma: no cover
    """:func:`motion_valid` with the motion's heading bin ``b`` and height change ``dz`` known
    (a grid's eight moves have eight bins; the caller may need dz for the cost too)."""
    ny, nx = valid.shape
    i = cell_at(ox, oy, cell, ny, nx, x1, y1)
    j = cell_at(ox, oy, cell, ny, nx, x2, y2)
    if i < 0 or j < 0 or not (valid.flat[i] and valid.flat[j]):
        return False
    return motion_valid_from_cells(valid3, ox, oy, cell, max_grade, x1, y1, x2, y2, i, j, b, dz)


@njit(cache=True, nogil=True, error_model="numpy")
def motion_valid_from_cells(valid3, ox, oy, cell, max_grade, x1, y1, x2, y2, i, j, b, dz):  # pragma: no cover
    """The rest of :func:`motion_valid_given` once both ends are known to lie in valid cells,
    the flat indices ``i`` and ``j`` (of the layer's grid, valid3's first two axes): the box at
    heading bin ``b`` fits at both ends, the grade ``dz`` / horizontal length is within
    ``max_grade``, and the box fits at every half cell between the ends."""
    dx = x2 - x1
    dy = y2 - y1
    horiz = math.sqrt(dx * dx + dy * dy)
    if horiz <= 1e-12:
        return True
    nx = valid3.shape[1]
    if not (valid3[i // nx, i % nx, b] and valid3[j // nx, j % nx, b]):
        return False
    if abs(dz) > max_grade * horiz:
        return False
    n = int(horiz / (0.5 * cell))
    for k in range(1, n + 1):
        t = k / (n + 1)
        if not _fits(valid3, ox, oy, cell, x1 + dx * t, y1 + dy * t, b):
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def motions_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, xa, ya, xb, yb):  # pragma: no cover
    """:func:`motion_valid` for (E,) motions."""
    out = np.empty(xa.shape[0], np.bool_)
    for e in range(xa.shape[0]):
        out[e] = motion_valid(valid, valid3, ground, known, ox, oy, cell, max_grade, xa[e], ya[e], xb[e], yb[e])
    return out
