import math
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import (
    PlannerConfig,
    VehicleConfig,
    config_from_dict,
)
from ompl_tactical.errors import (
    ConfigError,
    PlanningError,
)
from ompl_tactical.planning import (
    GoalDisk,
    PlanStatus,
    SearchGraph,
    TacticalCost,
    TacticalPlanner,
    astar_csr,
    kappa,
    mission_config,
)
from ompl_tactical.planning.missions import COVERT, PRESETS, TABLE_I
from ompl_tactical.planning.simplify import simplify_path
from ompl_tactical.pointcloud import read_cloud
from ompl_tactical.terrain import build_terrain_map

ROOT = Path(__file__).resolve().parents[1]
mus = st.tuples(st.floats(0.01, 5), st.floats(0, 1), st.floats(0.01, 5))


@settings(max_examples=200, deadline=None)
@given(mu=mus, alpha=st.floats(1e-3, 1e3))
def test_kappa_range_and_minimiser(mu, alpha):
    mu1, mu2, mu3 = mu
    k = float(kappa(alpha, mu1, mu2, mu3))
    assert 1 - mu2 - 1e-12 <= k <= 1.0 + 1e-12
    if mu2 < 1:  # strictly below 1 for finite alpha, up to rounding of the exponential
        assert k < 1.0 or np.exp(4 * mu1 * mu3 - (mu3 * alpha + mu1 / alpha) ** 2) * mu2 < 1e-15
    best = np.sqrt(mu1 / mu3)
    assert float(kappa(best, mu1, mu2, mu3)) == pytest.approx(1 - mu2, abs=1e-12)
    assert float(kappa(best, mu1, mu2, mu3)) <= k + 1e-12


def test_cost_validation():
    with pytest.raises(ConfigError, match=r"`mu1` must be > 0, got 0"):
        TacticalCost(0, 0.5, 1)
    with pytest.raises(ConfigError, match=r"`mu2` must be in \[0, 1\], got 1.5"):
        TacticalCost(1, 1.5, 1)
    with pytest.raises(ConfigError, match=r"`mu3` must be > 0"):
        TacticalCost(1, 0.5, -1)
    with pytest.raises(ConfigError, match=r"`planner.mu2` must be in \[0, 1\]"):
        config_from_dict({"planner": {"mu2": -0.1}})


def test_mu2_one_warns(caplog):
    import logging

    with caplog.at_level(logging.WARNING):
        c = TacticalCost(1, 1.0, 1)
    assert "heuristic vanishes" in caplog.text
    assert c.kappa_min == 0.0


def _random_layer(rng, size_m=50.0, cell_m=1.0):
    """A traversability layer with random relief and a random d2 field, every cell valid."""
    from ompl_tactical.terrain import Grid, TraversabilityMap

    n = int(size_m / cell_m)
    grid = Grid((0.0, 0.0), cell_m, (n, n))
    ground = np.cumsum(rng.normal(0, 0.05, (n, n)), axis=0)
    layer = TraversabilityMap.open_field(grid, ground, 89.0, 20.0)
    layer.known[:] = True
    layer.d2[:] = rng.uniform(0.2, 20, (n, n))
    return layer


def _random_graph(rng, n, p_edge):
    """A random Delaunay graph over a random layer, its nodes on the layer's ground."""
    from scipy.spatial import Delaunay

    layer = _random_layer(rng)
    xy = rng.uniform(0.5, 49.5, (n, 2))
    pos = np.column_stack([xy, layer.height(xy)])
    tri = Delaunay(xy).simplices
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e.sort(axis=1)
    e = np.unique(e, axis=0)
    e = e[rng.random(len(e)) < p_edge]
    return SearchGraph.from_edges(pos, e, layer=layer)


def _with_prior(g, rng, mu4):
    """The graph's layer with a random visibility prior when mu4 > 0 (the covert term)."""
    if mu4 > 0:
        g.layer.set_visibility(rng.uniform(0.0, 1.0, g.layer.grid.shape))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), mu=mus, n=st.integers(5, 300), p=st.floats(0.5, 1.0),
       radius=st.floats(0.5, 15), mu4=st.sampled_from([0.0, 0.5, 10.0]))
def test_astar_cost_equals_dijkstra(seed, mu, n, p, radius, mu4):
    """On the planner's own edge costs (eq. 3 along each motion, with mu4 x the visibility prior
    added), A* finds Dijkstra's optimum: the eq. (4) heuristic stays admissible."""
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(seed)
    g = _random_graph(rng, n, p)
    _with_prior(g, rng, mu4)
    cost = TacticalCost(*mu, mu4=mu4)
    goal = GoalDisk(tuple(rng.uniform(0, 50, 2)), radius)
    is_goal = goal.contains(g.positions)
    w = g.edge_costs(cost)
    h = cost.heuristic(g.positions, goal)
    start = int(rng.integers(0, n))
    res = astar_csr(g.indptr, g.indices, w, np.ones(g.n_nodes), h, is_goal, start)
    ref = dijkstra(g.to_scipy(w.astype(np.float64)), indices=start)
    best = ref[is_goal].min() if is_goal.any() else np.inf
    if np.isinf(best):
        assert res.goal == -1
    else:
        assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-9)
        # eq. (3) along the path in float64 is the search's sum, up to the float32 rounding up
        exact = cost.path_cost(g.layer, g.positions[res.path])
        assert exact <= res.cost + 1e-9 and exact == pytest.approx(res.cost, rel=2e-7, abs=1e-9)
        # admissible: h(start) <= true cost to the goal set
        assert h[start] <= best + 1e-9


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), mu=mus, radius=st.floats(0.5, 15), mu4=st.sampled_from([0.0, 0.5, 10.0]))
def test_heuristic_is_consistent(seed, mu, radius, mu4):
    """h(u) <= c(u, v) + h(v) on every edge, with the stored (float32) costs; h = 0 in the goal;
    the covert term (mu4 x the visibility prior, >= 0) keeps it so."""
    rng = np.random.default_rng(seed)
    g = _random_graph(rng, 200, 1.0)
    _with_prior(g, rng, mu4)
    cost = TacticalCost(*mu, mu4=mu4)
    goal = GoalDisk(tuple(rng.uniform(0, 50, 2)), radius)
    h = cost.heuristic(g.positions, goal)
    src = g.edge_sources()
    w = g.edge_costs(cost).astype(np.float64)
    assert np.all(h[src] <= w + h[g.indices] + 1e-9)
    assert np.all(h[goal.contains(g.positions)] == 0)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 10_000), mu=mus, span=st.floats(0.01, 12.0), angle=st.floats(0, 2 * np.pi))
def test_segment_cost_against_fine_sampling(seed, mu, span, angle):
    """The exact cell-by-cell eq. (3) kernel against an independent fine Riemann sum of
    kappa(d2 of the cell under each sample) times the 3-D length."""
    rng = np.random.default_rng(seed)
    layer = _random_layer(rng)
    cost = TacticalCost(*mu)
    a = rng.uniform(13, 37, 2)
    b = a + span * np.array([np.cos(angle), np.sin(angle)])
    dz = float(layer.height(b[None])[0] - layer.height(a[None])[0])
    length = np.hypot(span, dz)
    t = (np.arange(20000) + 0.5) / 20000
    ref = float(cost.kappa(layer.obstacle_distance(a + (b - a) * t[:, None])).mean()) * length
    got = cost.path_cost(layer, np.vstack([a, b]))
    assert got == pytest.approx(ref, rel=2e-3, abs=1e-9)  # the sum's error: a few cells x 1/20000
    assert got >= cost.kappa_min * span - 1e-12
    # on flat ground the integral is additive: splitting the motion does not change its cost
    layer.ground[:] = 0.0
    mid = a + (b - a) * rng.uniform(0.1, 0.9)
    whole = cost.path_cost(layer, np.vstack([a, b]))
    split = cost.path_cost(layer, np.vstack([a, mid])) + cost.path_cost(layer, np.vstack([mid, b]))
    assert split == pytest.approx(whole, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), r=st.floats(0.01, 50.0), cx=st.floats(-1e6, 1e6), cy=st.floats(-1e6, 1e6))
def test_goal_disk_contains_is_the_norm_rule(seed, r, cx, cy):
    """GoalDisk.contains (distances only inside the bounding square) is |p - c| <= r exactly,
    for points on and around the rim, far ones and non-finite ones."""
    from ompl_tactical.planning.cost import GoalDisk

    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, 400)
    rim = r * rng.choice([1.0, np.nextafter(1.0, 2.0), np.nextafter(1.0, 0.0), 0.5, 1.5], 400)
    xy = np.column_stack([cx + rim * np.cos(angle), cy + rim * np.sin(angle)])
    xy = np.vstack([xy, rng.uniform(-3 * r, 3 * r, (200, 2)) + (cx, cy), [[np.nan, cy], [cx, np.inf], [cx, cy]]])
    goal = GoalDisk((cx, cy), r)
    with np.errstate(invalid="ignore"):
        expected = np.linalg.norm(xy - (cx, cy), axis=1) <= r
    assert np.array_equal(goal.contains(xy), expected)


def test_mission_files_match_table_i():
    for name, mu in {**TABLE_I, **PRESETS}.items():
        cfg = mission_config(ROOT / "configs" / "missions" / f"{name}.yaml")
        assert (cfg.planner.mu1, cfg.planner.mu2, cfg.planner.mu3) == mu
        assert cfg.name == name
        assert mission_config(name).planner == cfg.planner
    for name, mu in COVERT.items():
        cfg = mission_config(ROOT / "configs" / "missions" / f"{name}.yaml")
        assert (cfg.planner.mu1, cfg.planner.mu2, cfg.planner.mu3, cfg.planner.mu4) == mu and cfg.name == name
        assert mission_config(name).planner == cfg.planner
    # a Table I name is the paper's cost whatever the base says: mu4 = 0
    from dataclasses import replace

    from ompl_tactical.config import TacticalConfig

    base = TacticalConfig()
    base = replace(base, planner=replace(base.planner, mu4=5.0))
    assert mission_config("mission5", base).planner.mu4 == 0.0
    lo, hi = PRESETS["reckless"], PRESETS["tactical"]
    assert lo[0] > 1 and 0 <= lo[1] <= 0.5 and lo[2] > 0.7
    assert 0 < hi[0] < 1 and 0.5 < hi[1] <= 1 and 0 < hi[2] < 0.7


def test_mission_file_errors(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("planner:\n  mu1: 1\n  mu2: 0.5\n  mu3: 1\n  speed: 3\n")
    with pytest.raises(ConfigError, match=r"unknown field `planner.speed`"):
        mission_config(bad)
    missing = tmp_path / "n.yaml"
    missing.write_text("planner:\n  mu1: 1\n  mu3: 1\n")
    with pytest.raises(ConfigError, match=r"n\.yaml: mission files must set planner.mu2"):
        mission_config(missing)
    with pytest.raises(ConfigError, match=r"`mission` must be a YAML file or one of"):
        mission_config("mission9")


@pytest.fixture(scope="module")
def small_map(wall_and_box_field):
    return wall_and_box_field


@pytest.mark.parametrize("kinematics", ["none", "dubins"])
def test_planner_goes_round_the_wall(small_map, kinematics):
    planner = TacticalPlanner(small_map, VehicleConfig())
    res = planner.plan((10, 10), (45, 10), 3.0, TacticalCost(2, 0, 2), kinematics=kinematics).raise_for_status()
    assert res.status is PlanStatus.EXACT_SOLUTION
    assert res.waypoints[:, 1].max() > 28  # through the gap
    assert np.hypot(*(res.waypoints[-1, :2] - (45, 10))) <= 3.0
    d = small_map.distance(res.waypoints)
    assert d.min() >= 1.0 - 0.5  # half the vehicle width, within a cell
    # a tactical mission hugs the wall more than the reckless one
    tac = planner.plan((10, 10), (45, 10), 3.0, TacticalCost(1, 0.9, 0.7), kinematics=kinematics).raise_for_status()
    if kinematics == "none":  # exact search: the tactical path hugs the wall more, the reckless is the shortest
        assert tac.metrics.mean_obstacle_distance_m < res.metrics.mean_obstacle_distance_m
        assert tac.metrics.path_length_m >= res.metrics.path_length_m - 1e-6
    else:  # the 4.6 m radius leaves one way through the gap: never farther from the wall
        assert tac.metrics.mean_obstacle_distance_m <= res.metrics.mean_obstacle_distance_m + 1e-9
    # the kinematic planner reads the kappa field only; the graph's edge costs wait for the graph A*
    assert (len(planner.graph._costs) == 0) == (kinematics != "none")


def test_planner_errors(small_map):
    planner = TacticalPlanner(small_map, VehicleConfig(), PlannerConfig(snap_radius_m=1.0))
    r = planner.plan((-20, 10), (45, 10))
    assert r.status is PlanStatus.INVALID_START and "outside the map" in r.message
    with pytest.raises(PlanningError, match=r"start \(30.00, 10.00\) m is in an obstacle"):
        planner.plan((30, 10), (45, 10)).raise_for_status()
    snapping = TacticalPlanner(small_map, VehicleConfig(), PlannerConfig(snap_radius_m=5.0))
    ok = snapping.plan((30, 10), (45, 10))
    assert ok and 1.0 <= ok.start_snapped_m <= 5.0
    r = planner.plan((10, 10), (54, 6), 2.0)
    assert r.status is PlanStatus.INVALID_GOAL and "blocked: it lies in an obstacle" in r.message
    strict = TacticalPlanner(small_map, VehicleConfig(), PlannerConfig(snap_radius_m=0.0))
    r = strict.plan((10, 10), (49.5, 6.5), 0.5)
    assert r.status is PlanStatus.INVALID_GOAL and "too close to obstacles" in r.message
    assert "no valid node lies within snap_radius_m = 0 m" in r.message
    r = planner.plan((10, 10), (45, 200))
    assert r.status is PlanStatus.INVALID_GOAL and "outside the map" in r.message


def test_goal_on_a_roof_is_recentred(small_map):
    """A goal in the middle of the box (a roof) moves to the nearest valid node, within
    its radius plus snap_radius_m; beyond that it is an error that says so."""
    snapping = TacticalPlanner(small_map, VehicleConfig(), PlannerConfig(snap_radius_m=5.0))
    r = snapping.plan((10, 10), (54, 6), 2.0).raise_for_status()
    assert 4.0 <= r.goal_snapped_m <= 7.0
    assert np.hypot(*(r.waypoints[-1, :2] - np.asarray(r.goal_xy))) <= 2.0
    small = TacticalPlanner(small_map, VehicleConfig(), PlannerConfig(snap_radius_m=1.0))
    with pytest.raises(PlanningError, match=r"goal disk .* is blocked: it lies in an obstacle .* no valid node "
                                            r"lies within snap_radius_m = 1 m"):
        small.plan((10, 10), (54, 6), 2.0).raise_for_status()


def test_goal_cut_off(cut_off_field):
    tmap = cut_off_field
    r = TacticalPlanner(tmap, VehicleConfig()).plan((10, 20), (50, 20), 3.0)
    assert r.status is PlanStatus.INFEASIBLE
    assert re.search(r"goal disk is cut off from the start: the search expanded all [\d,]+ reachable nodes "
                     r"and got within 1\d\.\d m of the goal disk", r.message), r.message
    with pytest.raises(PlanningError, match="cut off"):
        r.raise_for_status()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=1e-6, max_value=1e6, allow_nan=False), min_size=1, max_size=50))
def test_kernel_lengths_round_up(values):
    """float32 lengths never fall below the true ones (so consistency survives) and stay close."""
    from ompl_tactical.planning.astar import csr_lengths

    x = np.array(values + [np.inf])
    y = csr_lengths(x)
    assert y.dtype == np.float32
    assert (y.astype(np.float64) >= x).all()
    finite = np.isfinite(x)
    assert (y[finite] - x[finite] <= 1.2e-7 * x[finite]).all()
    assert np.isinf(y[-1])


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 60), st.lists(st.tuples(st.integers(0, 59), st.integers(0, 59)), min_size=1, max_size=300))
def test_edge_key_order_is_the_stable_argsort(n_v, pairs):
    """The graph's counting sort of edge keys gives numpy's stable argsort exactly (repeated
    keys, as every edge shared by two triangles has, keep their order)."""
    from ompl_tactical.planning._graph_kernels import stable_key_order

    lo = np.array([min(a, b) % n_v for a, b in pairs], np.int64)
    hi = np.array([max(a, b) % n_v for a, b in pairs], np.int64)
    keys = np.minimum(lo, hi) * (n_v + 1) + np.maximum(lo, hi)
    assert np.array_equal(stable_key_order(keys, n_v), np.argsort(keys, kind="stable"))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 200), st.integers(0, 2 ** 31), st.integers(2, 5))
def test_csr_filled_on_every_core_is_the_serial_csr(n, m, seed, cores):
    """The CSR slots written by one chunk of sources per core are those one core writes, array
    for array (sources with no edge, a chunk with none, and repeated pairs included), and
    numpy's stable sort by source."""
    from unittest import mock

    from ompl_tactical import _parallel
    from ompl_tactical.planning._graph_kernels import csr_from_pairs, kept_rows

    def csr_of_kept(edges, keep, n, pos):
        pairs = kept_rows(edges, keep)
        return (pairs, *csr_from_pairs(pairs, n, pos))

    rng = np.random.default_rng(seed)
    edges = rng.integers(0, n, (m, 2)).astype(np.int32)
    keep = rng.random(m) < 0.8
    pos = rng.normal(0, 10, (n, 3))
    with mock.patch.object(_parallel, "core_count", lambda: 1):
        serial = csr_of_kept(edges, keep, n, pos)
    with mock.patch.object(_parallel, "core_count", lambda: cores):
        got = csr_of_kept(edges, keep, n, pos)
    for a, b in zip(got, serial):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    pairs = got[0]
    assert np.array_equal(pairs, edges[keep])
    # numpy's answer: both directions, a stable sort by source (first-node pairs, then second-node)
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(src, kind="stable")
    assert np.array_equal(got[1], np.searchsorted(src[order], np.arange(n + 1)))
    assert np.array_equal(got[2], dst[order])
    assert np.array_equal(got[4], np.tile(np.arange(len(pairs)), 2)[order])
    assert (got[3].astype(np.float64) >= np.linalg.norm(pos[src[order]] - pos[dst[order]], axis=1)).all()
    lean = csr_from_pairs(pairs, n, pos, pair_of_edge=False)  # the same CSR, without the pair of each edge
    assert all(np.array_equal(a, b) for a, b in zip(lean[:3], got[1:4])) and lean[3] is None
    # the lengths filled later from the CSR alone (the pairs freed first) are the same bits, and
    # the first-edge counts are numpy's bincount
    from ompl_tactical.planning._graph_kernels import fill_lengths, first_counts

    bare = csr_from_pairs(pairs, n, pos, pair_of_edge=False, lengths=False)
    assert bare[2] is None and bare[3] is None and all(np.array_equal(a, b) for a, b in zip(bare[:2], got[1:3]))
    with mock.patch.object(_parallel, "core_count", lambda: cores):
        later = fill_lengths(bare[0], bare[1], pos)
    assert later.dtype == np.float32 and np.array_equal(later.view(np.uint32), got[3].view(np.uint32))
    first = first_counts(pairs, n)
    assert first.dtype == np.int32 and np.array_equal(first, np.bincount(pairs[:, 0], minlength=n))


def _motion_rule(valid, valid3, ground, known, ox, oy, cell, max_grade, x1, y1, x2, y2):
    """The layer's motion rule written out with its primitives (the reference for the kernels)."""
    from ompl_tactical.terrain._traversability_kernels import (
        _fits,
        cell_valid,
        heading_bin,
        motion_dz,
    )

    if not (cell_valid(valid, ox, oy, cell, x1, y1) and cell_valid(valid, ox, oy, cell, x2, y2)):
        return False
    dx, dy = x2 - x1, y2 - y1
    horiz = math.sqrt(dx * dx + dy * dy)
    if horiz <= 1e-12:
        return True
    b = heading_bin(dx, dy, valid3.shape[2])
    if not (_fits(valid3, ox, oy, cell, x1, y1, b) and _fits(valid3, ox, oy, cell, x2, y2, b)):
        return False
    if abs(motion_dz(ground, known, ox, oy, cell, x1, y1, x2, y2)) > max_grade * horiz:
        return False
    n = int(horiz / (0.5 * cell))
    return all(_fits(valid3, ox, oy, cell, x1 + dx * k / (n + 1), y1 + dy * k / (n + 1), b) for k in range(1, n + 1))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 60), m=st.integers(0, 300), cores=st.integers(1, 3))
def test_edge_validity_from_the_nodes_cells_is_the_motion_rule(seed, n, m, cores):
    """The graph's edges checked from each node's cell and ground (read once a node) keep what
    the layer's motion rule keeps, edge by edge: nodes off the grid and on invalid cells, unknown
    and NaN ground, zero-length and long edges, boxes that fit at some headings only."""
    from unittest import mock

    from ompl_tactical import _parallel
    from ompl_tactical.planning import graph as graph_module
    from ompl_tactical.planning._graph_kernels import valid_edges, valid_edges_of_nodes
    from ompl_tactical.terrain._traversability_kernels import motion_valid
    from ompl_tactical.terrain.grid import Grid
    from ompl_tactical.terrain.traversability import TraversabilityMap

    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(2, 12)), int(rng.integers(2, 12)))
    grid = Grid(np.array([-3.0, 2.0]), 1.5, shape)
    ground = rng.normal(0, 1, shape)
    ground[rng.random(shape) < 0.1] = np.nan
    known = rng.random(shape) < 0.8
    valid3 = rng.random((*shape, 8)) < 0.85
    layer = TraversabilityMap(grid, ground, known, valid3.any(axis=2) & (rng.random(shape) < 0.95),
                              np.full(shape, np.inf), valid3, np.zeros(shape), 0.6)
    lo, hi = grid.origin_xy - 2.0, grid.origin_xy + np.array(shape[::-1]) * 1.5 + 2.0
    px, py = rng.uniform(lo[0], hi[0], n), rng.uniform(lo[1], hi[1], n)
    px[: n // 4] = px[n // 2: n // 2 + n // 4]  # some edges of zero length
    py[: n // 4] = py[n // 2: n // 2 + n // 4]
    edges = rng.integers(0, n, (m, 2)).astype(np.int32)
    node_valid = rng.random(n) < 0.9
    args = layer.kernel_args
    want = np.array([node_valid[a] and node_valid[b] and _motion_rule(*args, px[a], py[a], px[b], py[b])
                     for a, b in edges], bool)
    per_edge = np.empty(m, bool)
    valid_edges(edges, 0, m, node_valid, px, py, *args, per_edge)
    with mock.patch.object(_parallel, "core_count", lambda: cores):
        cells, ends = graph_module._node_cells(layer, px, py)
    got = np.empty(m, bool)
    valid_edges_of_nodes(edges, 0, m, node_valid, *cells, px, py, *ends, got)
    assert np.array_equal(per_edge, want) and np.array_equal(got, want)
    assert all(motion_valid(*args, px[a], py[a], px[b], py[b]) == _motion_rule(*args, px[a], py[a], px[b], py[b])
               for a, b in edges[:50])


@pytest.mark.slow
def test_start_and_goal_in_trees_on_autzen_snap():
    """A start in a tree crown and a goal disk inside another crown move to the nearest
    valid terrain node (within planner.snap_radius_m); deep inside the river they fail."""
    from ompl_tactical.errors import PlanningError
    from ompl_tactical.terrain import segment_cloud

    cloud = read_cloud(shared_file("autzen_trim.las"))
    tmap = build_terrain_map(cloud, segment_cloud(cloud))
    planner = TacticalPlanner(tmap, VehicleConfig())
    v = tmap.voxels
    centres = v.grid.centres()
    park = (centres[..., 1] < -20) & (centres[..., 0] > -60)  # the park, south of the trees
    usable_nodes = np.flatnonzero(planner._usable)
    usable = planner.graph.positions[usable_nodes, :2]
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    g = planner.graph
    n = len(g.positions)
    _, comp = connected_components(csr_matrix((np.ones(len(g.indices)), g.indices, g.indptr), shape=(n, n)))
    main = np.bincount(comp[planner._usable]).argmax()  # the park's component
    near, which = cKDTree(usable).query(centres[v.occupied & park])
    ok = (near > 1.5) & (near < 3.0) & (comp[usable_nodes[which]] == main)
    trees = centres[v.occupied & park][ok]
    assert len(trees) >= 2
    start, goal = trees[0], trees[-1]
    res = planner.plan(start, goal, 1.0, TacticalCost(2, 0, 2), kinematics="none").raise_for_status()
    assert 1.5 < res.start_snapped_m < 3.0
    assert res.goal_snapped_m > 0.5
    river = centres[v.void][np.argmax(cKDTree(usable).query(centres[v.void])[0])]
    with pytest.raises(PlanningError, match=r"in a seen area without returns \(water, a roof\), and no valid node "
                                            r"lies within snap_radius_m = 5 m"):
        planner.plan(river, goal, 1.0).raise_for_status()


def test_nearest_usable_node_is_the_kd_trees(small_map):
    """Snapping scans the nodes in doubling windows instead of building a KD-tree over every
    node (4 s on a 2 km map for the two queries of a plan): the same nearest node and
    distance as a KD-tree over the usable nodes, inside, at the edges of and far outside the map."""
    from scipy.spatial import cKDTree

    planner = TacticalPlanner(small_map, VehicleConfig())
    nodes = np.flatnonzero(planner._usable)
    assert 0 < len(nodes) < planner.graph.n_nodes
    tree = cKDTree(planner.graph.positions[nodes, :2])
    x0, x1, y0, y1 = small_map.voxels.grid.extent
    rng = np.random.default_rng(4)
    queries = np.vstack([rng.uniform([x0, y0], [x1, y1], (300, 2)), rng.uniform([x0 - 500, y0 - 500], [x1 + 500, y1 + 500], (50, 2)),
                         [[x0, y0], [x1, y1], [x0 - 1e4, y1 + 1e4]]])
    for q in queries:
        d, node = planner._nearest_usable(q)
        dt, it = tree.query(q)
        assert np.isclose(d, dt, rtol=0, atol=1e-9) and (node == nodes[it] or np.isclose(
            np.hypot(*(planner.graph.positions[node, :2] - q)), dt)), (q, d, dt)


def test_simplify_keeps_shape_and_spacing():
    t = np.linspace(0, 100, 400)
    pts = np.column_stack([t, 5 * np.sin(t / 10) + 0.05 * (-1) ** np.arange(400), np.zeros(400)])
    idx = simplify_path(pts, 0.3, 8.0)
    assert idx[0] == 0 and idx[-1] == 399 and len(idx) < 100
    kept = pts[idx]
    from ompl_tactical.planning.simplify import _point_segment_distance

    for a, b, i, j in zip(kept[:-1], kept[1:], idx[:-1], idx[1:]):
        assert _point_segment_distance(pts[i:j + 1], a, b).max() <= 0.3 + 1e-9
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    assert np.diff(s[idx]).max() <= 8.0 + 0.5


def test_plan_in_one_call(tmp_path):
    """ompl_tactical.plan: a cloud (or its file) to a PlanResult, with the mission laid over the config."""
    import ompl_tactical as ot

    rng = np.random.default_rng(3)
    g = rng.uniform([0, 0], [50, 30], (20000, 2))
    ground = np.column_stack([g, np.zeros(len(g))])
    wall = np.column_stack([rng.uniform(24.5, 25.5, 2000), rng.uniform(0, 20, 2000), rng.uniform(0.3, 1.5, 2000)])
    np.save(tmp_path / "c.npy", np.vstack([ground, wall]))
    res = ot.plan(tmp_path / "c.npy", (5, 5), (45, 5), mission="mission5", goal_radius_m=3.0)
    assert res and res.status is ot.PlanStatus.EXACT_SOLUTION
    assert res.waypoints[:, 1].max() > 19  # round the wall's end
    cloud = ot.read_cloud(tmp_path / "c.npy")
    again = ot.plan(cloud, (5, 5), (45, 5), mission="mission5", goal_radius_m=3.0)
    np.testing.assert_array_equal(again.waypoints, res.waypoints)  # deterministic
    # the configuration is used: a 24 m wide vehicle cannot pass the 10 m gap at the wall's end
    wide = ot.plan(cloud, (5, 5), (45, 5), mission="mission1", goal_radius_m=3.0,
                   config=config_from_dict({"vehicle": {"width_m": 24.0, "length_m": 25.0},
                                            "terrain": {"cell_size_m": 1.0}}))
    assert wide.status is ot.PlanStatus.INFEASIBLE, wide.message


def test_misuse_gives_the_library_errors():
    from ompl_tactical.errors import PlanningError

    with pytest.raises(ConfigError, match=r"`mission` must be a mission name or a YAML file path, got None"):
        mission_config(None)
    g = SearchGraph.from_edges(np.zeros((2, 3)), np.array([[0, 1]]))
    with pytest.raises(PlanningError, match=r"edge costs need the traversability layer"):
        g.edge_costs(TacticalCost(1, 0.5, 1))



def test_mu4_zero_is_the_papers_cost_and_mu4_needs_a_prior(rng):
    """mu4 = 0: the field is kappa of d2 bit for bit (Table I unchanged); mu4 > 0 adds mu4 x the
    prior and refuses a layer without one; a replaced prior is not served from the graph's cache."""
    layer = _random_layer(rng)
    plain = TacticalCost(1.0, 0.9, 0.7)
    assert np.array_equal(TacticalCost(1.0, 0.9, 0.7, mu4=0.0).field(layer), plain.kappa(layer.d2))
    covert = TacticalCost(1.0, 0.9, 0.7, mu4=4.0)
    with pytest.raises(ConfigError, match=r"`mu4` = 4 weighs the visibility prior, which this traversability layer"):
        covert.field(layer)
    prior = rng.uniform(0, 1, layer.grid.shape)
    layer.set_visibility(prior)
    assert np.allclose(covert.field(layer), plain.kappa(layer.d2) + 4.0 * prior)
    assert covert.field(layer).min() >= covert.kappa_min
    with pytest.raises(ConfigError, match=r"`mu4` must be a finite number >= 0"):
        TacticalCost(1.0, 0.9, 0.7, mu4=-1.0)
    with pytest.raises(ConfigError, match=r"`planner.mu4` must be a finite number >= 0"):
        config_from_dict({"planner": {"mu4": -0.5}})
    from ompl_tactical.errors import TerrainError

    with pytest.raises(TerrainError, match=r"the visibility prior must be a \(50, 50\) grid of probabilities"):
        layer.set_visibility(np.full((3, 3), 0.5))
    g = _random_graph(rng, 50, 1.0)
    g.layer.set_visibility(np.zeros(g.layer.grid.shape))
    before = g.edge_costs(covert).copy()
    g.layer.set_visibility(np.ones(g.layer.grid.shape))
    assert (g.edge_costs(covert) > before).all()  # recomputed, not the cached costs


def test_a_mesh_of_2_31_nodes_or_more_is_refused_before_its_edges():
    """The search graph's node indices are int32: a larger mesh is a clear error, not an overflow."""
    import types

    from ompl_tactical.errors import PlanningError
    from ompl_tactical.planning.graph import _mesh_edges

    huge = types.SimpleNamespace(mesh=types.SimpleNamespace(vertices=range(2 ** 31 - 5), triangles=range(5)))
    with pytest.raises(PlanningError, match=r"below 2\*\*31 nodes, got 2147483648"):
        _mesh_edges(huge)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 200), mu4=st.sampled_from([0.0, 3.0]))
def test_pairs_numbered_from_the_csr_give_the_same_edge_costs(seed, n, mu4):
    """A graph kept without its undirected edges (``first`` only, as build_search_graph and a
    saved map keep it) numbers them from the CSR when costs are asked for: every directed edge
    gets its pair back with the orientation it had (edges given in both orientations here), so
    the eq. (3) edge costs are the same bit for bit."""
    rng = np.random.default_rng(seed)
    g = _random_graph(rng, n, 0.9)
    flip = rng.random(len(g.pairs)) < 0.5
    g = SearchGraph.from_edges(g.positions, np.where(flip[:, None], g.pairs[:, ::-1], g.pairs), layer=g.layer)
    _with_prior(g, rng, mu4)
    lean = SearchGraph(positions=g.positions, indptr=g.indptr, indices=g.indices, lengths=g.lengths,
                       node_valid=g.node_valid, layer=g.layer, first=g.first_counts())
    cost = TacticalCost(1.0, 0.6, 0.7, mu4=mu4)
    assert np.array_equal(lean.edge_costs(cost), g.edge_costs(cost))
    pairs, of = lean.pair_arrays()
    assert np.array_equal(pairs[of], np.asarray(g.pairs)[g.pair_of_edge])  # each edge's pair, oriented alike


def test_a_graph_whose_edges_do_not_pair_up_is_refused():
    rng = np.random.default_rng(3)
    g = _random_graph(rng, 30, 1.0)
    first = g.first_counts().copy()
    i = int(np.flatnonzero(first)[0])
    first[i] -= 1  # one edge moved from "begins" to "ends" its pair
    j = int(np.flatnonzero(first < np.diff(g.indptr))[-1])
    first[j] += 1
    bad = SearchGraph(positions=g.positions, indptr=g.indptr, indices=g.indices, lengths=g.lengths,
                      node_valid=g.node_valid, layer=g.layer, first=first)
    with pytest.raises(PlanningError, match="do not pair up"):
        bad.edge_costs(TacticalCost(1.0, 0.5, 1.0))
    none = SearchGraph(positions=g.positions, indptr=g.indptr, indices=g.indices, lengths=g.lengths,
                       node_valid=g.node_valid, layer=g.layer)
    with pytest.raises(PlanningError, match="neither its undirected edges nor `first`"):
        none.edge_costs(TacticalCost(1.0, 0.5, 1.0))
