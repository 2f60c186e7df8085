"""The numba-compiled A* kernel (imported lazily: numba's import takes most of a second)."""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def astar_kernel(indptr, indices, lengths, node_kappa, h, is_goal, start):  # pragma: no cover (JIT)
    n = indptr.shape[0] - 1
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    cap = 1024
    hf = np.empty(cap, np.float64)
    hn = np.empty(cap, np.int64)
    size = 0
    g[start] = 0.0
    hf[0] = h[start]
    hn[0] = start
    size = 1
    expanded = 0
    while size > 0:
        f_u = hf[0]
        u = hn[0]
        size -= 1
        if size > 0:  # move the last entry to the root and sift down
            lf = hf[size]
            ln = hn[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and hf[c + 1] < hf[c]:
                    c += 1
                if hf[c] < lf:
                    hf[i] = hf[c]
                    hn[i] = hn[c]
                    i = c
                else:
                    break
            hf[i] = lf
            hn[i] = ln
        if closed[u]:
            continue
        closed[u] = True
        expanded += 1
        if is_goal[u]:
            return u, g, parent, expanded
        gu = g[u]
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            if closed[v]:
                continue
            ng = gu + node_kappa[v] * lengths[e]
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                if size == cap:
                    cap *= 2
                    nf = np.empty(cap, np.float64)
                    nn = np.empty(cap, np.int64)
                    nf[:size] = hf[:size]
                    nn[:size] = hn[:size]
                    hf = nf
                    hn = nn
                fv = ng + h[v]
                i = size
                size += 1
                while i > 0:  # sift up
                    p = (i - 1) // 2
                    if hf[p] > fv:
                        hf[i] = hf[p]
                        hn[i] = hn[p]
                        i = p
                    else:
                        break
                hf[i] = fv
                hn[i] = v
    return -1, g, parent, expanded

