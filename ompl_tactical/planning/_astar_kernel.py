"""The numba-compiled A* kernel (imported lazily: numba's import takes most of a second).

An indexed 4-ary heap with decrease-key: each node is in the heap at most once
(``pos`` holds its slot, -1 if never reached, -2 once closed), which halved the run
time against a binary heap with lazy deletion on a 1 M-node grid.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def astar_kernel(indptr, indices, lengths, node_kappa, h, is_goal, start):  # pragma: no cover (JIT)
    n = indptr.shape[0] - 1
    g = np.empty(n, np.float64)  # valid where pos != -1 (saves initialising n floats)
    parent = np.empty(n, np.int32)  # valid where pos != -1
    pos = np.full(n, -1, np.int32)
    hf = np.empty(n, np.float64)
    hn = np.empty(n, np.int32)
    g[start] = 0.0
    parent[start] = -1
    hf[0] = h[start]
    hn[0] = start
    pos[start] = 0
    size = 1
    expanded = 0
    while size > 0:
        u = hn[0]
        pos[u] = -2
        size -= 1
        if size > 0:  # move the last entry to the root, sift it down
            lf = hf[size]
            ln = hn[size]
            i = 0
            while True:
                c = 4 * i + 1
                if c >= size:
                    break
                m = c
                mf = hf[c]
                end = c + 4
                if end > size:
                    end = size
                for k in range(c + 1, end):
                    if hf[k] < mf:
                        mf = hf[k]
                        m = k
                if mf < lf:
                    hf[i] = mf
                    hn[i] = hn[m]
                    pos[hn[m]] = i
                    i = m
                else:
                    break
            hf[i] = lf
            hn[i] = ln
            pos[ln] = i
        expanded += 1
        if is_goal[u]:
            return u, g, parent, pos, expanded
        gu = g[u]
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            pv = pos[v]
            if pv == -2:  # closed: with a consistent h it is never reopened
                continue
            ng = gu + node_kappa[v] * lengths[e]  # eq. (3)
            if not ng < 1e300:  # an edge of infinite length (blocked): not an edge
                continue
            if pv == -1 or ng < g[v]:
                g[v] = ng
                parent[v] = u
                fv = ng + h[v]  # eq. (2)
                if pv == -1:
                    i = size
                    size += 1
                else:
                    i = pv
                while i > 0:  # sift up (decrease-key or insert)
                    p = (i - 1) >> 2
                    if hf[p] > fv:
                        hf[i] = hf[p]
                        hn[i] = hn[p]
                        pos[hn[p]] = i
                        i = p
                    else:
                        break
                hf[i] = fv
                hn[i] = v
                pos[v] = i
    return -1, g, parent, pos, expanded
