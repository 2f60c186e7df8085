"""numba kernels of the search graph's construction (:mod:`ompl_tactical.planning.graph`).

The mesh's candidate edges in one pass over the sorted triangle edges, the validity of each
candidate read with the traversability layer's own motion rule, and the CSR arrays by a
counting sort: linear in the edges, where numpy needed fancy-index copies and an argsort
(6.4 s -> about 1 s for the built-in world's 5.6 M directed edges). Each function gives the
arrays the numpy version gave, in the same order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..terrain._grid_kernels import bilinear, cell_at
from ..terrain._traversability_kernels import (
    heading_bin,
    motion_valid,
    motion_valid_from_cells,
)


@njit(cache=True, nogil=True)
def edge_keys(tri, n_v):  # pragma: no cover
    """(3T,) int64 keys lo * (n_v + 1) + hi of each triangle's edges (0-1, 1-2, 2-0 blocks)."""
    t = tri.shape[0]
    keys = np.empty(3 * t, np.int64)
    for k in range(3):
        a_col, b_col = k, (k + 1) % 3
        for i in range(t):
            a, b = tri[i, a_col], tri[i, b_col]
            lo, hi = (a, b) if a < b else (b, a)
            keys[k * t + i] = lo * (n_v + 1) + hi
    return keys


@njit(cache=True, nogil=True)
def mesh_edges(tri, n_v, keys, order):  # pragma: no cover
    """Undirected node-index edges, (M, 2) int32 (node indices below 2**31; half the memory of
    int64: 10.9 M edges 175 MB): the distinct vertex-vertex edges (ascending
    key), each incenter to its triangle's three corners, and incenter-incenter for triangles
    that share an edge (``order`` is the stable argsort of ``keys``)."""
    t = tri.shape[0]
    m = keys.shape[0]
    n_vv = 0
    n_ii = 0
    for j in range(m):
        if j == 0 or keys[order[j]] != keys[order[j - 1]]:
            n_vv += 1
        else:
            n_ii += 1
    out = np.empty((n_vv + 3 * t + n_ii, 2), np.int32)
    w = 0
    for j in range(m):
        kj = keys[order[j]]
        if j == 0 or kj != keys[order[j - 1]]:
            out[w, 0] = kj // (n_v + 1)
            out[w, 1] = kj % (n_v + 1)
            w += 1
    for i in range(t):
        for c in range(3):
            out[w, 0] = n_v + i
            out[w, 1] = tri[i, c]
            w += 1
    for j in range(1, m):
        if keys[order[j]] == keys[order[j - 1]]:
            out[w, 0] = n_v + order[j - 1] % t
            out[w, 1] = n_v + order[j] % t
            w += 1
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def valid_edges(edges, lo, hi, node_valid, px, py, valid, valid3, ground, known, ox, oy, cell,
                max_grade, keep):  # pragma: no cover
    """``keep[e]`` for edges ``lo <= e < hi``: both nodes valid and the layer's motion rule holds."""
    for e in range(lo, hi):
        a, b = edges[e, 0], edges[e, 1]
        keep[e] = node_valid[a] and node_valid[b] and motion_valid(
            valid, valid3, ground, known, ox, oy, cell, max_grade, px[a], py[a], px[b], py[b])


@njit(cache=True, nogil=True, error_model="numpy")
def node_cells(px, py, ground, known, ox, oy, cell, lo, hi, cell_of, ground_of, known_of):  # pragma: no cover
    """For nodes ``lo <= n < hi``: the flat index of the layer cell holding node n (-1 off the
    grid), whether its ground is known and (if so) the bilinear ground there: what
    :func:`~ompl_tactical.terrain._traversability_kernels.motion_valid` reads at a motion's ends,
    once a node instead of once for each of its edges."""
    ny, nx = ground.shape
    for n in range(lo, hi):
        i = cell_at(ox, oy, cell, ny, nx, px[n], py[n])
        cell_of[n] = i
        k = i >= 0 and known.flat[i]
        known_of[n] = k
        ground_of[n] = bilinear(ground, ox, oy, cell, px[n], py[n]) if k else 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def valid_edges_of_nodes(edges, lo, hi, node_valid, cell_of, ground_of, known_of, px, py, valid, valid3, ox, oy,
                         cell, max_grade, keep):  # pragma: no cover
    """:func:`valid_edges` with the ends' cells and ground read from :func:`node_cells`' arrays:
    the same ``keep`` (the same rule in the same order: the ends' cells valid, then the box at
    both ends and between, the grade where both ends' ground is known)."""
    for e in range(lo, hi):
        a, b = edges[e, 0], edges[e, 1]
        if not (node_valid[a] and node_valid[b]):
            keep[e] = False
            continue
        ca, cb = cell_of[a], cell_of[b]
        if ca < 0 or cb < 0 or not (valid.flat[ca] and valid.flat[cb]):
            keep[e] = False
            continue
        x1, y1, x2, y2 = px[a], py[a], px[b], py[b]
        keep[e] = motion_valid_from_cells(valid3, ox, oy, cell, max_grade, x1, y1, x2, y2, ca, cb,
                                          heading_bin(x2 - x1, y2 - y1, valid3.shape[2]),
                                          ground_of[b] - ground_of[a] if known_of[a] and known_of[b] else 0.0)


@njit(cache=True, nogil=True)
def csr_indptr(pairs, n, like):  # pragma: no cover
    """(n + 1,) of ``like``'s dtype (int32 below 2**31 directed edges, else int64): where each
    source's directed edges start (both directions of each pair)."""
    count = np.zeros(n + 1, like.dtype)
    for k in range(pairs.shape[0]):
        count[pairs[k, 0] + 1] += 1
        count[pairs[k, 1] + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    return count


@njit(cache=True, nogil=True)
def csr_fill(pairs, indptr, s_lo, s_hi, indices, pair_of):  # pragma: no cover
    """Write the directed edges whose source lies in ``s_lo <= s < s_hi`` into their CSR slots:
    within a source, first the pairs where it is the first node, then where it is the second,
    each in pair order. Chunks of sources write disjoint slots, so they can run side by side.
    An empty ``pair_of``: not written. The lengths come from the CSR alone (:func:`csr_lengths`)."""
    m = pairs.shape[0]
    fill = indptr[s_lo:s_hi].copy()
    for side in range(2):
        for k in range(m):
            s = pairs[k, side]
            if s < s_lo or s >= s_hi:
                continue
            d = pairs[k, 1 - side]
            slot = fill[s - s_lo]
            fill[s - s_lo] += 1
            indices[slot] = d
            if pair_of.shape[0]:  # empty: not asked for
                pair_of[slot] = k


@njit(cache=True, nogil=True)
def csr_lengths(indptr, indices, positions, s_lo, s_hi, lengths):  # pragma: no cover
    """``lengths`` of the slots of sources ``s_lo <= s < s_hi``: each edge's 3-D length rounded up
    to float32 (as :func:`~ompl_tactical.planning.astar.csr_lengths` does), from the CSR alone (so
    the pairs can be freed first)."""
    for s in range(s_lo, s_hi):
        for slot in range(indptr[s], indptr[s + 1]):
            d = indices[slot]
            dx = positions[s, 0] - positions[d, 0]
            dy = positions[s, 1] - positions[d, 1]
            dz = positions[s, 2] - positions[d, 2]
            v = math.sqrt(dx * dx + dy * dy + dz * dz)
            y = np.float32(v)
            if np.float64(y) < v:
                y = np.nextafter(y, np.float32(np.inf))
            lengths[slot] = y


@njit(cache=True, nogil=True)
def first_counts(pairs, n):  # pragma: no cover
    """(n,) int32: how many pairs each node begins (``np.bincount(pairs[:, 0])``, without its
    int64 copy of the column)."""
    out = np.zeros(n, np.int32)
    for k in range(pairs.shape[0]):
        out[pairs[k, 0]] += 1
    return out


def csr_from_pairs(pairs, n, positions, pair_of_edge=True, lengths=True):
    """(indptr int32, indices int32, lengths float32, pair_of_edge int32): both directions of each
    undirected edge, grouped by source; within a source, first the edges where it is the pair's
    first node, then where it is the second, each in pair order (a stable sort by source). Lengths
    are rounded up to float32, as :func:`~ompl_tactical.planning.astar.csr_lengths` does.
    ``pair_of_edge=False``: not that array (None; :func:`pairs_from_csr` numbers it again).
    ``lengths=False``: not the lengths either (None): :func:`fill_lengths` computes them from the
    CSR once the caller has freed the pairs (a large graph then never holds pairs, indices and
    lengths at once: 12 bytes a directed edge instead of 16).

    The slots are filled on every core (:func:`csr_fill`), each core taking the sources that hold
    its share of the edges: the writes scatter over memory, so one core waited on them (6.4 s for a
    2 km map's 87 M directed edges). Not JIT-compiled itself: it calls the kernels."""
    from .._parallel import over_cores

    m = pairs.shape[0]
    indptr = csr_indptr(pairs, n, np.empty(0, np.int32 if 2 * m < 2 ** 31 else np.int64))
    indices = np.empty(2 * m, np.int32)
    pair_of = np.empty(2 * m if pair_of_edge else 0, np.int32)  # not asked for: None returned
    cuts = _source_cuts(indptr, n)
    over_cores(len(cuts) - 1, lambda chunk: [csr_fill(pairs, indptr, cuts[i], cuts[i + 1], indices, pair_of)
                                             for i in chunk])
    indptr = indptr.astype(np.int32, copy=False)
    return (indptr, indices, fill_lengths(indptr, indices, positions) if lengths else None,
            pair_of if pair_of_edge else None)


def fill_lengths(indptr, indices, positions):
    """(E,) float32 lengths of a CSR graph's edges, the ones :func:`csr_from_pairs` gives, filled
    on every core."""
    from .._parallel import over_cores

    n = len(indptr) - 1
    lengths = np.empty(len(indices), np.float32)
    cuts = _source_cuts(indptr, n)
    over_cores(len(cuts) - 1, lambda chunk: [csr_lengths(indptr, indices, positions, cuts[i], cuts[i + 1], lengths)
                                             for i in chunk])
    return lengths


def _source_cuts(indptr, n) -> list[int]:
    """Source boundaries splitting the directed edges into one share per core."""
    from .._parallel import core_count

    parts = max(1, min(core_count(), n))
    bounds = [min(int(b), n) for b in np.searchsorted(indptr, np.linspace(0, int(indptr[-1]), parts + 1)[1:-1])]
    return [0, *bounds, n]


@njit(cache=True, nogil=True)
def kept_rows(edges, keep):  # pragma: no cover
    """``edges[keep]`` for (M, 2) edges, without numpy's boolean-mask copy of a 2-D array."""
    n = 0
    for e in range(keep.shape[0]):
        n += keep[e]
    out = np.empty((n, 2), edges.dtype)
    w = 0
    for e in range(keep.shape[0]):
        if keep[e]:
            out[w, 0] = edges[e, 0]
            out[w, 1] = edges[e, 1]
            w += 1
    return out


@njit(cache=True, nogil=True)
def stable_key_order(keys, n_v):  # pragma: no cover
    """``np.argsort(keys, kind="stable")`` for edge keys lo * (n_v + 1) + hi: a counting sort
    by ``lo`` (stable), then an insertion sort by ``hi`` inside each ``lo`` (a vertex has a
    handful of edges): linear, where a merge sort of 6 M keys took ~1 s."""
    m = keys.shape[0]
    start = np.zeros(n_v + 1, np.int64)
    for j in range(m):
        start[keys[j] // (n_v + 1) + 1] += 1
    for v in range(n_v):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(m, np.int64)
    for j in range(m):
        lo = keys[j] // (n_v + 1)
        order[fill[lo]] = j
        fill[lo] += 1
    for v in range(n_v):
        for a in range(start[v] + 1, start[v + 1]):
            j = order[a]
            b = a
            while b > start[v] and keys[order[b - 1]] > keys[j]:  # strict: equal keys keep their order
                order[b] = order[b - 1]
                b -= 1
            order[b] = j
    return order


@njit(cache=True, nogil=True)
def candidate_edges(tri, n_v):  # pragma: no cover
    """:func:`mesh_edges` of a triangle array (keys and their stable sort included): one
    compiled entry point, so a fresh process loads one cached kernel, not three."""
    keys = edge_keys(tri, n_v)
    return mesh_edges(tri, n_v, keys, stable_key_order(keys, n_v))


@njit(cache=True, nogil=True)
def pair_numbers(indptr, indices, first, pairs, pair_of):  # pragma: no cover
    """The undirected edges of a CSR graph whose sources list first the edges they begin
    (``first[s]`` of them, as :func:`csr_fill` writes them): ``pairs[k]`` = (source, target) of
    the k-th such slot in CSR order, and ``pair_of`` of those slots = k. Returns the count."""
    k = 0
    for s in range(indptr.shape[0] - 1):
        for slot in range(indptr[s], indptr[s] + first[s]):
            pairs[k, 0] = s
            pairs[k, 1] = indices[slot]
            pair_of[slot] = k
            k += 1
    return k


@njit(cache=True, nogil=True)
def reverse_pair_numbers(indptr, indices, first, pair_of, lo, hi):  # pragma: no cover
    """``pair_of`` of the slots of sources ``lo <= s < hi`` that end their pair: the number of the
    slot (d, s) among d's first ones (a source has a handful of edges). Returns the count of
    slots whose reverse is missing (0 for a graph :func:`csr_from_pairs` made)."""
    missing = 0
    for s in range(lo, hi):
        for slot in range(indptr[s] + first[s], indptr[s + 1]):
            d = indices[slot]
            found = -1
            for other in range(indptr[d], indptr[d] + first[d]):
                if indices[other] == s:
                    found = pair_of[other]
                    break
            if found < 0:
                missing += 1
            pair_of[slot] = found
    return missing


def pairs_from_csr(indptr, indices, first):
    """(pairs (M, 2) int32, pair_of_edge (E,) int32) of a CSR graph from :func:`csr_from_pairs`
    given only how many of each source's edges it begins (``first``): the pairs numbered in CSR
    order (not their original order; every per-pair value, the edge costs included, is the same
    in either numbering), each oriented as it was. Raises ValueError when a slot has no reverse."""
    from .._parallel import over_cores

    indptr = np.ascontiguousarray(indptr)
    first = np.ascontiguousarray(first)
    n = len(indptr) - 1
    m = int(first.sum())
    if len(first) != n or 2 * m != len(indices) or (first < 0).any() or (first > np.diff(indptr)).any():
        raise ValueError(f"{m} first edges of {n} sources do not make a graph of {len(indices)} directed edges")
    pairs = np.empty((m, 2), np.int32)
    pair_of = np.empty(len(indices), np.int32)
    pair_numbers(indptr, indices, first, pairs, pair_of)
    missing = sum(over_cores(n, lambda r: reverse_pair_numbers(indptr, indices, first, pair_of, r.start, r.stop)))
    if missing:
        raise ValueError(f"{missing} directed edges have no reverse among their targets' first edges")
    return pairs, pair_of
