"""numba loop of Algorithm 2 (double reflection), lines 3-9."""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def double_reflection(points, tangents, b0):  # pragma: no cover (JIT)
    n = points.shape[0]
    b = np.empty((n, 3))
    b[0] = b0
    for i in range(n - 1):
        v1 = points[i + 1] - points[i]  # line 3
        c1 = v1 @ v1  # line 4
        if c1 < 1e-24:  # repeated point: nothing to reflect
            bl = b[i].copy()
            tl = tangents[i].copy()
        else:
            bl = b[i] - (2.0 / c1) * (v1 @ b[i]) * v1  # line 5
            tl = tangents[i] - (2.0 / c1) * (v1 @ tangents[i]) * v1  # line 6
        v2 = tangents[i + 1] - tl  # line 7
        c2 = v2 @ v2  # line 8
        if c2 < 1e-24:
            nb = bl
        else:
            nb = bl - (2.0 / c2) * (v2 @ bl) * v2  # line 9
        # re-orthonormalise against T (removes round-off drift over many steps)
        nb = nb - (nb @ tangents[i + 1]) * tangents[i + 1]
        b[i + 1] = nb / np.sqrt(nb @ nb)
    return b
