"""The terrain mesh's Delaunay triangulation in parallel strips equals Qhull's on all the nodes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.terrain import delaunay as D


def _nodes(seed: int) -> np.ndarray:
    """A jittered 1 m grid with voids (buildings), a ragged edge and a sparse corner."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(0.5, 260), np.arange(0.5, 140))
    xy = np.column_stack([gx.ravel(), gy.ravel()]) + rng.uniform(-0.45, 0.45, (gx.size, 2))
    keep = np.ones(len(xy), bool)
    for _ in range(12):  # voids of 5-40 m, some across the cuts
        c = rng.uniform([0, 0], [260, 140])
        half = rng.uniform(2.5, 20, 2)
        keep &= ~((np.abs(xy[:, 0] - c[0]) < half[0]) & (np.abs(xy[:, 1] - c[1]) < half[1]))
    keep &= xy[:, 1] < 130 + 8 * np.sin(xy[:, 0] / 9.0)  # ragged top edge: slivers on the hull
    sparse = (xy[:, 0] > 200) & (xy[:, 1] < 40)
    keep &= ~sparse | (rng.random(len(xy)) < 0.3)
    return xy[keep] - [60.0, 20.0]  # recentred, as the readers recentre map coordinates


def _as_set(tri: np.ndarray) -> set:
    return set(map(tuple, np.sort(tri, axis=1).tolist()))


@pytest.mark.parametrize("cores,per_core", [(2, 1), (3, 1), (2, 2), (5, 1)])
@pytest.mark.parametrize("max_edge", [1.5, 2.5])
@pytest.mark.parametrize("margin", [1.0, 4.0])
def test_strips_give_qhulls_triangles(monkeypatch, cores, per_core, max_edge, margin):
    xy = _nodes(seed=cores + per_core)
    serial = D.delaunay_triangles(xy, max_edge)  # below the threshold: Qhull once
    monkeypatch.setattr(D, "PARALLEL_MIN_VERTICES", 1)
    monkeypatch.setattr(D, "MARGIN_EDGES", margin)
    monkeypatch.setattr(D, "STRIPS_PER_CORE", per_core)
    monkeypatch.setattr(D, "core_count", lambda: cores)
    strips = []
    real = D._in_strips
    monkeypatch.setattr(D, "_in_strips", lambda xy, m, k: strips.append(k) or real(xy, m, k))
    parallel = D.delaunay_triangles(xy, max_edge)
    assert strips == [cores * per_core]
    assert len(parallel) == len(serial) > 0.5 * len(xy)
    assert _as_set(parallel) == _as_set(serial)


def test_strips_check_the_circles_that_cross_the_margin(monkeypatch):
    """The k-d tree check runs and rejects strip triangles that are not the whole set's."""
    from scipy.spatial import cKDTree

    seen = []
    real_query = cKDTree.query

    class Spy(cKDTree):
        def query(self, x, *a, **k):
            d, i = real_query(self, x, *a, **k)
            seen.append(len(np.atleast_2d(x)))
            return d, i

    monkeypatch.setattr("scipy.spatial.cKDTree", Spy)
    monkeypatch.setattr(D, "PARALLEL_MIN_VERTICES", 1)
    monkeypatch.setattr(D, "MARGIN_EDGES", 1.0)
    monkeypatch.setattr(D, "core_count", lambda: 4)
    D.delaunay_triangles(_nodes(seed=1), 2.5)
    assert seen and sum(seen) > 0


def test_one_core_or_no_edge_limit_is_one_qhull(monkeypatch):
    xy = _nodes(seed=0)
    monkeypatch.setattr(D, "PARALLEL_MIN_VERTICES", 1)
    monkeypatch.setattr(D, "core_count", lambda: 1)
    one = D.delaunay_triangles(xy, 2.5)
    monkeypatch.setattr(D, "core_count", lambda: 4)
    unlimited = D.delaunay_triangles(xy, None)
    from scipy.spatial import Delaunay

    assert np.array_equal(unlimited, Delaunay(xy, qhull_options=D.QHULL_OPTIONS).simplices)
    assert _as_set(one) <= _as_set(unlimited)


LATTICE = (np.array([-60.0, -20.0]), 1.0)  # _nodes' 1 m cells, recentred


def _lattice_route(monkeypatch, cores: int, strips_from: int | None = None) -> list:
    """Force the lattice route on small inputs with ``cores`` threads; record Qhull's inputs."""
    import ompl_tactical._parallel as P

    monkeypatch.setattr(D, "LATTICE_MIN_VERTICES", 1)
    monkeypatch.setattr(D, "LATTICE_BLOCK_ROWS", 16)  # several tasks per core
    monkeypatch.setattr(D, "core_count", lambda: cores)
    monkeypatch.setattr(P, "core_count", lambda: cores)
    if strips_from is not None:
        monkeypatch.setattr(D, "PARALLEL_MIN_VERTICES", strips_from)
        monkeypatch.setattr(D, "OPEN_PARALLEL_MIN_VERTICES", strips_from)
    calls: list = []
    real = D._qhull
    monkeypatch.setattr(D, "_qhull", lambda p: calls.append(len(p)) or real(p))
    return calls


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("max_edge", [1.5, 2.5])
@pytest.mark.parametrize("cores", [1, 2, 3])
def test_lattice_gives_qhulls_triangles(monkeypatch, seed, max_edge, cores):
    """Certified block triangles plus Qhull on the open-fan nodes: the same set as one Qhull on
    all the nodes (voids, a ragged edge, a sparse corner), Qhull seeing a minority of them."""
    xy = _nodes(seed)
    serial = D.delaunay_triangles(xy, max_edge)
    calls = _lattice_route(monkeypatch, cores)
    got = D.delaunay_triangles(xy, max_edge, lattice=LATTICE)
    assert len(calls) == 1 and calls[0] < 0.35 * len(xy), (calls, len(xy))
    assert len(got) == len(serial) and _as_set(got) == _as_set(serial)


def test_lattice_order_does_not_depend_on_the_cores(monkeypatch):
    xy = _nodes(seed=4)
    runs = []
    for cores in (1, 2, 3):
        _lattice_route(monkeypatch, cores, strips_from=10**9)
        runs.append(D.delaunay_triangles(xy, 2.5, lattice=LATTICE))
    assert all(np.array_equal(runs[0], r) for r in runs[1:])


def test_lattice_remainder_in_strips(monkeypatch):
    """Many open-fan nodes (a sparse survey) go to Qhull in strips: still Qhull's set."""
    xy = _nodes(seed=5)
    serial = D.delaunay_triangles(xy, 2.5)
    strips = []
    real = D._in_strips
    _lattice_route(monkeypatch, 2, strips_from=1)
    monkeypatch.setattr(D, "_in_strips", lambda p, m, k: strips.append(len(p)) or real(p, m, k))
    got = D.delaunay_triangles(xy, 2.5, lattice=LATTICE)
    assert strips and strips[0] < len(xy)
    assert _as_set(got) == _as_set(serial)


def test_a_lattice_the_nodes_do_not_fit_is_ignored(monkeypatch):
    """Two nodes in one cell (a lattice coarser than the nodes' spacing) or nodes below the
    origin: the general route, the same triangles."""
    xy = _nodes(seed=6)
    serial = D.delaunay_triangles(xy, 2.5)
    calls = _lattice_route(monkeypatch, 2, strips_from=10**9)
    for lattice in ((LATTICE[0], 2.0), (LATTICE[0] + 5.0, 1.0)):
        calls.clear()
        got = D.delaunay_triangles(xy, 2.5, lattice=lattice)
        assert calls == [len(xy)] and np.array_equal(got, serial)


@settings(max_examples=60, deadline=None)
@given(ny=st.integers(2, 24), nx=st.integers(2, 24), share=st.floats(0.3, 1.0), seed=st.integers(0, 2**31 - 1),
       max_edge=st.sampled_from([1.5, 2.5, 4.0]))
def test_lattice_equals_qhull_on_random_lattices(ny, nx, share, seed, max_edge):
    """Nodes anywhere inside their cells, cells missing at random: Qhull's short triangles."""
    rng = np.random.default_rng(seed)
    cells = np.argwhere(rng.random((ny, nx)) < share)
    if len(cells) < 4:
        return
    xy = cells[:, ::-1] + rng.uniform(0.02, 0.98, (len(cells), 2)) + [1000.0, -500.0]
    if np.linalg.matrix_rank(xy[1:] - xy[0]) < 2:
        return
    serial = D.delaunay_triangles(xy, max_edge)
    old = D.LATTICE_MIN_VERTICES
    D.LATTICE_MIN_VERTICES = 1
    try:
        got = D.delaunay_triangles(xy, max_edge, lattice=(np.array([1000.0, -500.0]), 1.0))
    finally:
        D.LATTICE_MIN_VERTICES = old
    assert _as_set(got) == _as_set(serial)


def test_a_lattice_of_mostly_empty_cells_is_ignored(monkeypatch):
    """A node far from the others would make the lattice's grid huge: the general route."""
    xy = np.vstack([_nodes(seed=7), [[5000.0, 5000.0]]])
    serial = D.delaunay_triangles(xy, 2.5)
    calls = _lattice_route(monkeypatch, 2, strips_from=10**9)
    got = D.delaunay_triangles(xy, 2.5, lattice=LATTICE)
    assert calls == [len(xy)] and np.array_equal(got, serial)


@pytest.mark.parametrize("seed", [0, 1])
def test_mesh_kernel_gives_numpys_orientation_normals_and_incenters(monkeypatch, seed):
    """TerrainMesh.triangulate on large meshes (one numba pass per core) gives the NumPy path's
    triangles, normals and incenters bit for bit, on rough terrain with steep faces."""
    from ompl_tactical.terrain import mesh as M

    xy = _nodes(seed)
    rng = np.random.default_rng(seed)
    z = 3 * np.sin(xy[:, 0] / 7) + rng.normal(0, 0.2, len(xy)) + 5 * (xy[:, 1] > 40)  # a 5 m step
    vertices = np.column_stack([xy, z])
    out = []
    for k in (10**12, 1):
        monkeypatch.setattr(M, "KERNEL_MIN_TRIANGLES", k)
        out.append(M.TerrainMesh.triangulate(vertices, 2.5))
    numpy_mesh, kernel_mesh = out
    for name in ("triangles", "normals", "incenters"):
        assert np.array_equal(getattr(numpy_mesh, name), getattr(kernel_mesh, name)), name
    assert (kernel_mesh.normals[:, 2] > 0).all()
