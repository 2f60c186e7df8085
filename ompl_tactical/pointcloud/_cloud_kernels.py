"""numba pass over a cloud's coordinates for :func:`~ompl_tactical.pointcloud.readers.prepare_cloud`.

Imported lazily (numba's import takes most of a second) and only for large clouds.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def finite_moments(xyz):  # pragma: no cover (JIT)
    """One pass over (N, 3) float64 rows: (rows with a NaN or inf, per-axis minimum (3,),
    maximum (3,), the first finite row (3,), the sum (3,) and the sum of outer products (3, 3)
    of the finite rows less that first row). Relative to a row of the cloud the sums do not
    cancel for coordinates far from the origin."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    first = np.zeros(3)
    total = np.zeros(3)
    cross = np.zeros((3, 3))
    bad = 0
    seen = False
    d = np.empty(3)
    for i in range(xyz.shape[0]):
        x, y, z = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            bad += 1
            continue
        if not seen:
            first[0], first[1], first[2] = x, y, z
            seen = True
        d[0], d[1], d[2] = x - first[0], y - first[1], z - first[2]
        for a in range(3):
            v = xyz[i, a]
            if v < lo[a]:
                lo[a] = v
            if v > hi[a]:
                hi[a] = v
            total[a] += d[a]
            for b in range(a, 3):
                cross[a, b] += d[a] * d[b]
    for a in range(3):
        for b in range(a):
            cross[a, b] = cross[b, a]
    return bad, lo, hi, first, total, cross
