"""numba kernels of the lattice route of :func:`~ompl_tactical.terrain.delaunay.delaunay_triangles`:
the terrain nodes lie one per cell of the voxel grid, so most Delaunay triangles are the two halves
of a 2 x 2 block of cells, found and certified here (empty circumcircle) without Qhull.

Every kernel works on a range of rows (or of triangles) and writes only its own part of the
output, so the callers run them on every core in threads (``nogil``).

A block's code (int8): bit 0 set when its first triangle is certified, bit 1 its second;
bits 2-3 the diagonal: 1 when it runs from the block's lower-left node ``a`` to its upper-right
``d`` (triangles ``a b d`` and ``a d c``), 2 when from ``b`` to ``c`` (``a b c`` and ``b d c``);
``a b`` is the lower row of the block, ``c d`` the upper.

Imported lazily: numba's import takes most of a second.
"""

import math

from numba import njit


@njit(cache=True, nogil=True)
def circumcircle(ax, ay, bx, by, cx, cy):  # pragma: no cover (JIT)
    """Centre and squared radius of the circle through three points (radius^2 < 0: collinear),
    computed relative to the first (no cancellation in map coordinates far from the origin)."""
    bx -= ax
    by -= ay
    cx -= ax
    cy -= ay
    d = 2.0 * (bx * cy - by * cx)
    if d == 0.0:
        return 0.0, 0.0, -1.0
    bb = bx * bx + by * by
    cc = cx * cx + cy * cy
    ux = (cy * bb - by * cc) / d
    uy = (bx * cc - cx * bb) / d
    return ax + ux, ay + uy, ux * ux + uy * uy


@njit(cache=True, nogil=True)
def circle_is_empty(xy, node_of_cell, ox, oy, h, i0, i1, i2, ux, uy, r2, tol):  # pragma: no cover (JIT)
    """True when no node but ``i0, i1, i2`` lies within ``r2 * (1 + tol)`` (squared) of
    ``(ux, uy)``: ``tol > 0`` asks for a margin (certain), ``tol < 0`` rejects only nodes clearly
    inside. Only the cells the circle's bounding box covers are looked at (one node per cell)."""
    ny, nx = node_of_cell.shape
    r = math.sqrt(r2)
    c0 = max(0, int(math.floor((ux - r - ox) / h)))
    c1 = min(nx - 1, int(math.floor((ux + r - ox) / h)))
    r0 = max(0, int(math.floor((uy - r - oy) / h)))
    r1 = min(ny - 1, int(math.floor((uy + r - oy) / h)))
    limit = r2 * (1.0 + tol)
    for row in range(r0, r1 + 1):
        for col in range(c0, c1 + 1):
            k = node_of_cell[row, col]
            if k < 0 or k == i0 or k == i1 or k == i2:
                continue
            dx = xy[k, 0] - ux
            dy = xy[k, 1] - uy
            if dx * dx + dy * dy <= limit:
                return False
    return True


@njit(cache=True, nogil=True)
def block_triangle(node_of_cell, code, i, j, m):  # pragma: no cover (JIT)
    """The nodes of triangle ``m`` (0 or 1) of block ``(i, j)`` under its code's diagonal."""
    a = node_of_cell[i, j]
    b = node_of_cell[i, j + 1]
    c = node_of_cell[i + 1, j]
    d = node_of_cell[i + 1, j + 1]
    if (code >> 2) == 1:
        if m == 0:
            return a, b, d
        return a, d, c
    if m == 0:
        return a, b, c
    return b, d, c


@njit(cache=True, nogil=True)
def block_codes(xy, node_of_cell, ox, oy, h, tol, max_r2, row0, row1, code):  # pragma: no cover (JIT)
    """Fill ``code[row0:row1]`` (see the module doc): in every block whose four cells hold a
    node, the diagonal the in-circle test picks, and which of its two triangles have a
    circumcircle empty of every other node by the margin ``tol`` (and a radius^2 <= ``max_r2``:
    larger circles, thin triangles, are left to Qhull)."""
    nx = node_of_cell.shape[1]
    for i in range(row0, row1):
        for j in range(nx - 1):
            a = node_of_cell[i, j]
            b = node_of_cell[i, j + 1]
            c = node_of_cell[i + 1, j]
            d = node_of_cell[i + 1, j + 1]
            code[i, j] = 0
            if a < 0 or b < 0 or c < 0 or d < 0:
                continue
            ux, uy, r2 = circumcircle(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1])
            if r2 < 0.0:
                continue
            dx = xy[d, 0] - ux
            dy = xy[d, 1] - uy
            diag = 1 if dx * dx + dy * dy < r2 else 2
            bits = diag << 2
            for m in range(2):
                p, q, s = block_triangle(node_of_cell, bits, i, j, m)
                ux, uy, r2 = circumcircle(xy[p, 0], xy[p, 1], xy[q, 0], xy[q, 1], xy[s, 0], xy[s, 1])
                if r2 <= 0.0 or r2 > max_r2:
                    continue
                if circle_is_empty(xy, node_of_cell, ox, oy, h, p, q, s, ux, uy, r2, tol):
                    bits |= 1 << m
            code[i, j] = bits


@njit(cache=True, nogil=True)
def _angle_at(xy, a, b, c):  # pragma: no cover (JIT)
    """The triangle's angle at ``a``."""
    ux = xy[b, 0] - xy[a, 0]
    uy = xy[b, 1] - xy[a, 1]
    vx = xy[c, 0] - xy[a, 0]
    vy = xy[c, 1] - xy[a, 1]
    return abs(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))


@njit(cache=True, nogil=True)
def open_fans(xy, node_of_cell, code, row0, row1, is_open):  # pragma: no cover (JIT)
    """``is_open[k]`` for the nodes in rows ``row0:row1``: the certified triangles of the (up to)
    four blocks around node k's cell do not close its fan (their angles at k sum to less than
    2 pi), so some of its triangles are not block triangles and Qhull must find them."""
    ny, nx = node_of_cell.shape
    full = 2.0 * math.pi - 1e-6
    for i in range(row0, row1):
        for j in range(nx):
            k = node_of_cell[i, j]
            if k < 0:
                continue
            total = 0.0
            for bi in range(i - 1, i + 1):
                for bj in range(j - 1, j + 1):
                    if bi < 0 or bj < 0 or bi >= ny - 1 or bj >= nx - 1:
                        continue
                    cd = code[bi, bj]
                    for m in range(2):
                        if not (cd >> m) & 1:
                            continue
                        p, q, s = block_triangle(node_of_cell, cd, bi, bj, m)
                        if p == k:
                            total += _angle_at(xy, p, q, s)
                        elif q == k:
                            total += _angle_at(xy, q, s, p)
                        elif s == k:
                            total += _angle_at(xy, s, p, q)
            is_open[k] = total < full


@njit(cache=True, nogil=True)
def keep_remaining(xy, tri, node_of_cell, ox, oy, h, tol, code, t0, t1, keep):  # pragma: no cover (JIT)
    """``keep[t0:t1]``: triangle t of Qhull's triangulation of the open-fan nodes is one of the
    whole set's (no node clearly inside its circumcircle, ``tol < 0``) and not a certified block
    triangle already."""
    ny, nx = node_of_cell.shape
    for t in range(t0, t1):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        keep[t] = False
        ca = int(math.floor((xy[a, 0] - ox) / h))
        cb = int(math.floor((xy[b, 0] - ox) / h))
        cc = int(math.floor((xy[c, 0] - ox) / h))
        ra = int(math.floor((xy[a, 1] - oy) / h))
        rb = int(math.floor((xy[b, 1] - oy) / h))
        rc = int(math.floor((xy[c, 1] - oy) / h))
        i, j = min(ra, rb, rc), min(ca, cb, cc)
        if max(ra, rb, rc) - i == 1 and max(ca, cb, cc) - j == 1 and i < ny - 1 and j < nx - 1:
            cd = code[i, j]
            duplicate = False
            for m in range(2):
                if (cd >> m) & 1:
                    p, q, s = block_triangle(node_of_cell, cd, i, j, m)
                    if p + q + s == a + b + c and (p == a or q == a or s == a) and (p == b or q == b or s == b) \
                            and (p == c or q == c or s == c):
                        duplicate = True
            if duplicate:
                continue
        ux, uy, r2 = circumcircle(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1])
        if r2 <= 0.0:
            continue
        keep[t] = circle_is_empty(xy, node_of_cell, ox, oy, h, a, b, c, ux, uy, r2, tol)


@njit(cache=True, nogil=True)
def _short(xy, p, q, s, max_edge):  # pragma: no cover (JIT)
    """No edge of triangle (p, q, s) longer than ``max_edge`` (``sqrt(dx^2 + dy^2)`` per edge, the
    same floats as the NumPy filter of the other routes)."""
    for a, b in ((p, q), (q, s), (s, p)):
        dx = xy[b, 0] - xy[a, 0]
        dy = xy[b, 1] - xy[a, 1]
        if math.sqrt(dx * dx + dy * dy) > max_edge:
            return False
    return True


@njit(cache=True, nogil=True)
def block_triangles(xy, node_of_cell, code, max_edge, row0, row1, out, start, write):  # pragma: no cover (JIT)
    """The certified triangles of rows ``row0:row1`` of blocks with no edge over ``max_edge``:
    how many (``write`` False: a counting pass), or written into ``out[start:]`` block by block
    in row-major order, a block's first triangle before its second; returns the count."""
    n = 0
    for i in range(row0, row1):
        for j in range(code.shape[1]):
            cd = code[i, j]
            for m in range(2):
                if (cd >> m) & 1:
                    p, q, s = block_triangle(node_of_cell, cd, i, j, m)
                    if _short(xy, p, q, s, max_edge):
                        if write:
                            out[start + n, 0] = p
                            out[start + n, 1] = q
                            out[start + n, 2] = s
                        n += 1
    return n


@njit(cache=True, nogil=True, inline="always")
def _side(vertices, p, q):  # pragma: no cover (JIT)
    """|vertices[p] - vertices[q]| in 3-D (``np.linalg.norm``'s sum of squares in order)."""
    dx = vertices[p, 0] - vertices[q, 0]
    dy = vertices[p, 1] - vertices[q, 1]
    dz = vertices[p, 2] - vertices[q, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, nogil=True)
def orient_normals_incenters(vertices, tri, normals, centres, t0, t1):  # pragma: no cover (JIT)
    """For triangles ``t0:t1``: turn each counter-clockwise in XY (two vertices swapped in place
    where it was not), its unit upward normal into ``normals`` and its 3-D incenter (the sides'
    lengths weighting the opposite vertices) into ``centres``: the NumPy expressions of
    :meth:`TerrainMesh.triangulate` and :func:`~ompl_tactical.terrain.mesh.incenters`, operation
    by operation (the same floats), without their (T, 3, 3) gathers."""
    for t in range(t0, t1):
        i0, i1, i2 = tri[t, 0], tri[t, 1], tri[t, 2]
        ux = vertices[i1, 0] - vertices[i0, 0]
        uy = vertices[i1, 1] - vertices[i0, 1]
        uz = vertices[i1, 2] - vertices[i0, 2]
        vx = vertices[i2, 0] - vertices[i0, 0]
        vy = vertices[i2, 1] - vertices[i0, 1]
        vz = vertices[i2, 2] - vertices[i0, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        if nz < 0:
            tri[t, 1], tri[t, 2] = i2, i1
            i1, i2 = i2, i1
            nx, ny, nz = -nx, -ny, -nz
        ln = math.sqrt(nx * nx + ny * ny + nz * nz)
        normals[t, 0] = nx / ln
        normals[t, 1] = ny / ln
        normals[t, 2] = nz / ln
        a = _side(vertices, i1, i2)  # the sides opposite each vertex
        b = _side(vertices, i2, i0)
        c = _side(vertices, i0, i1)
        per = a + b + c
        if not per > 0:
            per = 1.0
        for d in range(3):
            centres[t, d] = (a * vertices[i0, d] + b * vertices[i1, d] + c * vertices[i2, d]) / per
