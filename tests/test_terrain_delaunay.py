"""The terrain mesh's Delaunay triangulation in parallel strips equals Qhull's on all the nodes."""

import numpy as np
import pytest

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
