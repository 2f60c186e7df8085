
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ompl_tactical.config import TacticalConfig, VehicleConfig, config_from_dict
from ompl_tactical.errors import TerrainError
from ompl_tactical.planning import TacticalCost, TacticalPlanner
from ompl_tactical.pointcloud import prepare_cloud, read_cloud, write_cloud
from ompl_tactical.terrain import (
    ObstacleDistance,
    TerrainMesh,
    VoxelMap,
    build_terrain_map,
    incenters,
)
from ompl_tactical.terrain.terrain_map import (
    NODE_INCENTER,
    NODE_TERRAIN,
    NODE_UNEXPLORED,
)

VEHICLE = VehicleConfig()


def _scene():
    """Flat ground 0..20 m with a 1 m rock, a canopy and a roof-only patch, and a hole."""
    rng = np.random.default_rng(0)
    g = rng.uniform(0, 20, (20000, 2))
    hole = (g[:, 0] > 14) & (g[:, 0] < 17) & (g[:, 1] > 14) & (g[:, 1] < 17)
    roof_area = (g[:, 0] > 2) & (g[:, 0] < 5) & (g[:, 1] > 14) & (g[:, 1] < 17)
    g = g[~hole & ~roof_area]
    ground = np.column_stack([g, np.zeros(len(g))])
    rock = np.column_stack([rng.uniform(5, 6, (300, 2)), rng.uniform(0.3, 1.0, 300)])
    canopy = np.column_stack([rng.uniform(10, 12, (300, 2)), rng.uniform(3.0, 4.0, 300)])
    roof = np.column_stack([rng.uniform([2, 14], [5, 17], (300, 2)), np.full(300, 4.0)])
    pts = np.vstack([ground, rock, canopy, roof])
    labels = np.r_[np.zeros(len(ground)), np.ones(900)].astype(np.int8)
    return pts, labels


def test_voxel_flags():
    pts, labels = _scene()
    vox = VoxelMap.build(pts, labels, 1.0, VEHICLE, origin=np.zeros(2), shape=(20, 20))
    assert vox.occupied[5, 5]  # the rock, inside the band the vehicle sweeps
    assert not vox.occupied[10, 10] and not vox.occupied[11, 11]  # canopy above seen ground
    assert vox.occupied[15, 3]  # roof over unseen ground
    assert vox.unexplored[15, 15] and vox.unexplored[15, 16]
    assert not vox.unexplored[0, 0]
    assert np.nanmax(np.abs(vox.height)) < 0.05
    assert np.isfinite(vox.ground).all()
    assert vox.terrain_cells[0, 0] and not vox.terrain_cells[5, 5] and not vox.terrain_cells[15, 15]


def test_voxel_map_needs_terrain():
    with pytest.raises(TerrainError, match="no terrain points"):
        VoxelMap.build(np.zeros((5, 3)), np.ones(5), 1.0, VEHICLE)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (3, 3), elements=st.floats(-50, 50)))
def test_incenter_is_equidistant_from_the_three_edges(tri):
    a, b, c = tri
    area2 = np.linalg.norm(np.cross(b - a, c - a))
    edges = [np.linalg.norm(b - c), np.linalg.norm(c - a), np.linalg.norm(a - b)]
    if max(edges) == 0 or area2 < 1e-3 * max(edges) ** 2:  # skip near-degenerate slivers
        return
    i = incenters(tri, np.array([[0, 1, 2]]))[0]

    def dist_to_line(p, q, r):
        return np.linalg.norm(np.cross(r - q, p - q)) / np.linalg.norm(r - q)

    d = [dist_to_line(i, b, c), dist_to_line(i, c, a), dist_to_line(i, a, b)]
    inradius = area2 / sum(edges)
    np.testing.assert_allclose(d, inradius, rtol=1e-6, atol=1e-9)
    # inside the triangle: barycentric weights are the edge lengths, all positive
    assert np.allclose(i, (edges[0] * a + edges[1] * b + edges[2] * c) / sum(edges))


def test_triangulation_is_delaunay_and_queries_are_exact():
    """Against the definition, not another call of Qhull: the triangles tile the convex hull,
    no point lies inside any triangle's circumcircle, and queries on a plane are exact."""
    from scipy.spatial import ConvexHull, cKDTree

    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 30, (400, 2))
    z = 0.3 * xy[:, 0] - 0.1 * xy[:, 1] + 2.0  # a plane
    mesh = TerrainMesh.triangulate(np.column_stack([xy, z]))
    p = xy[mesh.triangles]  # (T, 3, 2)
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    assert np.abs(cross).sum() / 2 == pytest.approx(ConvexHull(xy).volume, rel=1e-9)  # tiles the hull
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
    sq = [np.sum(v ** 2, axis=1) for v in (a, b, c)]
    ux = (sq[0] * (b[:, 1] - c[:, 1]) + sq[1] * (c[:, 1] - a[:, 1]) + sq[2] * (a[:, 1] - b[:, 1])) / d
    uy = (sq[0] * (c[:, 0] - b[:, 0]) + sq[1] * (a[:, 0] - c[:, 0]) + sq[2] * (b[:, 0] - a[:, 0])) / d
    centre = np.column_stack([ux, uy])
    radius = np.linalg.norm(a - centre, axis=1)
    inside = cKDTree(xy).query_ball_point(centre, radius * (1 - 1e-9))
    assert all(len(set(ids) - set(tri)) == 0 for ids, tri in zip(inside, mesh.triangles.tolist()))
    q = rng.uniform(5, 25, (1000, 2))
    np.testing.assert_allclose(mesh.height_at(q), 0.3 * q[:, 0] - 0.1 * q[:, 1] + 2.0, atol=1e-9)
    n = mesh.normal_at(q)
    expected = np.array([-0.3, 0.1, 1.0]) / np.linalg.norm([-0.3, 0.1, 1.0])
    np.testing.assert_allclose(n, np.broadcast_to(expected, n.shape), atol=1e-9)
    np.testing.assert_allclose(mesh.slope_deg_at(q[:3]), np.rad2deg(np.arccos(expected[2])), atol=1e-6)
    assert np.isnan(mesh.height_at(np.array([[100.0, 100.0]]))).all()


def _contains(mesh, tri, xy, tol=1e-9):
    a, b, c = (mesh.vertices[mesh.triangles[tri, k], :2] for k in range(3))

    def side(p, q):
        return (q[:, 0] - p[:, 0]) * (xy[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (xy[:, 0] - p[:, 0])
    return (side(a, b) >= -tol) & (side(b, c) >= -tol) & (side(c, a) >= -tol)


@pytest.mark.parametrize("lattice", [False, True])
def test_locate_cells_finds_every_centre_in_its_triangle(lattice):
    """Cell centres located by scanning each triangle's box: the triangle holds the centre, the
    centres inside the mesh are all found (none falls between two triangles, also when every
    centre is a vertex or on an edge: a lattice mesh), none outside, the height is the
    triangle's plane and agrees with Open3D's ray casting (found wherever a ray hits); kept for the next call."""
    from scipy.spatial import ConvexHull, Delaunay

    from ompl_tactical.terrain.grid import Grid

    rng = np.random.default_rng(5)
    grid = Grid(origin=np.array([10.0, -4.0]), cell_m=0.5, shape=(40, 50))
    if lattice:  # vertices on the centres of a coarser lattice: centres on vertices and edges
        gx, gy = np.meshgrid(np.arange(3, 47, 2), np.arange(3, 37, 2))
        xy = grid.origin + (np.column_stack([gx.ravel(), gy.ravel()]) + 0.5) * grid.cell_m
    else:
        xy = rng.uniform([12.0, -2.0], [33.0, 14.0], (300, 2))
    verts = np.column_stack([xy, 0.3 * xy[:, 0] - 0.1 * xy[:, 1] + rng.normal(0, 0.2, len(xy))])
    mesh = TerrainMesh.triangulate(verts)
    prim, z = mesh.locate_cells(grid)
    centres = grid.flat_centres()
    found = prim >= 0
    assert _contains(mesh, prim[found], centres[found]).all()
    in_hull = Delaunay(xy).find_simplex(centres) >= 0
    eq = ConvexHull(xy).equations
    strictly = (centres @ eq[:, :2].T + eq[:, 2] < -1e-9).all(axis=1)  # not on the hull's boundary
    assert found[strictly].all() and not found[~in_hull].any()
    o3d_prim, o3d_z = mesh.locate(centres)
    both = found & (o3d_prim >= 0)
    assert not (o3d_prim >= 0)[~found].any()  # a ray can miss on an edge or vertex; this cannot
    np.testing.assert_allclose(z[both], o3d_z[both], atol=1e-5)
    assert mesh.locate_cells(grid)[0] is prim
    # found in one range of triangles per core: the answer of one range holding them all
    # (on the lattice, centres on shared edges and vertices: the lowest-numbered triangle)
    from ompl_tactical.terrain._grid_kernels import triangles_at_centres

    whole = np.full(grid.size, -1, np.int64)
    triangles_at_centres(np.ascontiguousarray(mesh.vertices[:, :2]), mesh.triangles.astype(np.int64),
                         *grid.origin, grid.cell_m, *grid.shape, 0, len(mesh.triangles), whole)
    np.testing.assert_array_equal(prim, whole)


def test_obstacle_distance_matches_brute_force():
    rng = np.random.default_rng(3)
    obs = rng.uniform(0, 50, (2000, 3))
    q = rng.uniform(-10, 60, (300, 3))
    dist = ObstacleDistance.from_points(obs, voxel_m=0.0, cap_m=1e9)
    brute = np.linalg.norm(q[:, None] - obs[None], axis=2).min(axis=1)
    np.testing.assert_allclose(dist(q), brute, rtol=1e-12)
    capped = ObstacleDistance.from_points(obs, voxel_m=0.0, cap_m=3.0)
    np.testing.assert_allclose(capped(q), np.minimum(brute, 3.0))
    assert (ObstacleDistance.from_points(np.zeros((0, 3)), cap_m=7.0)(q) == 7.0).all()


def test_obstacle_distance_equals_the_balanced_kd_tree_bit_for_bit():
    """The unbalanced k-d tree (capped search, one worker for small batches) gives the balanced
    cKDTree's uncapped distances exactly below the cap, on clumped obstacles (trees, walls) with
    queries on and far from them, float32 input, an empty batch, and queries from several threads
    at once (the index built by the first)."""
    from concurrent.futures import ThreadPoolExecutor

    from scipy.spatial import cKDTree

    rng = np.random.default_rng(11)
    clumps = rng.uniform(0, 200, (40, 3))
    obs = (clumps[rng.integers(0, 40, 20000)] + rng.normal(0, 2.0, (20000, 3))).astype(np.float32)
    q = np.vstack([rng.uniform(-50, 250, (5000, 3)), obs[:500].astype(np.float64) + 1e-3])
    dist = ObstacleDistance.from_points(obs, voxel_m=0.0, cap_m=30.0)
    ref, _ = cKDTree(obs.astype(np.float64)).query(q, k=1)
    expected = np.minimum(ref, 30.0)
    assert np.array_equal(dist(q), expected)
    assert np.array_equal(dist(q.astype(np.float32)), np.minimum(cKDTree(obs.astype(np.float64)).query(
        q.astype(np.float32).astype(np.float64), k=1)[0], 30.0))
    assert dist(np.zeros((0, 3))).shape == (0,)
    with ThreadPoolExecutor(4) as pool:
        parts = list(pool.map(dist, np.array_split(q, 16)))
    assert np.array_equal(np.concatenate(parts), expected)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 3000), layout=st.sampled_from(
    ["clumps", "wall", "on column edges", "utm", "stray far point", "duplicates"]), cap=st.sampled_from([0.5, 7.0, 50.0]))
def test_the_column_search_is_the_kd_trees_distance_bit_for_bit(seed, n, layout, cap):
    """The ring search over columns of obstacle points returns cKDTree's nearest distance,
    capped, bit for bit: clumped trees, a wall, points exactly on the columns' edges (multiples
    of the 4 m side), coordinates far from the origin, a stray point 50 km away (the columns grow
    to stay fewer than the points), repeated points; queries inside, on, and far outside the
    obstacles' extent."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    if layout == "clumps":
        c = rng.uniform(0, 120, (8, 3))
        obs = c[rng.integers(0, 8, n)] + rng.normal(0, 1.5, (n, 3))
    elif layout == "wall":
        obs = np.column_stack([rng.uniform(0, 60, n), np.full(n, 20.0) + rng.normal(0, 0.1, n), rng.uniform(0, 3, n)])
    elif layout == "on column edges":
        obs = np.column_stack([4.0 * rng.integers(0, 20, n), 4.0 * rng.integers(0, 20, n), rng.uniform(0, 5, n)])
    elif layout == "utm":
        obs = rng.uniform(0, 80, (n, 3)) + [512_345.0, 4_321_987.0, 120.0]
    elif layout == "stray far point":
        obs = np.vstack([rng.uniform(0, 80, (n, 3)), [[50_000.0, -3.0, 1.0]]])
    else:
        obs = np.repeat(rng.uniform(0, 40, (max(1, n // 10), 3)), 10, axis=0)
    lo, hi = obs.min(axis=0) - 30, obs.max(axis=0) + 30
    q = np.vstack([rng.uniform(lo, np.minimum(hi, lo + 300), (400, 3)), obs[rng.integers(0, len(obs), 50)],
                   obs[:5] + [[1e5, 0, 0]]])
    dist = ObstacleDistance.from_points(obs, voxel_m=0.0, cap_m=cap)
    assert np.array_equal(dist(q), np.minimum(cKDTree(obs).query(q, k=1)[0], cap))


def test_a_large_batch_on_every_core_is_the_one_core_answer():
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(5)
    obs = rng.uniform(0, 300, (30_000, 3)) * [1, 1, 0.05]
    q = rng.uniform(-20, 320, (60_000, 3)) * [1, 1, 0.02]
    dist = ObstacleDistance.from_points(obs, voxel_m=0.25, cap_m=20.0)
    assert np.array_equal(dist(q), np.minimum(cKDTree(dist.points).query(q, k=1)[0], 20.0))


def _by_rows(a):
    return a[np.lexsort(a.T[::-1])]


def _open3d_thinned(points, voxel_m):
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(pc.voxel_down_sample(voxel_m).points)


@pytest.mark.parametrize("case", ["uniform", "clumped far from the origin", "on the voxel faces", "one voxel"])
def test_voxel_down_sample_gives_open3ds_points_bit_for_bit(case):
    """The obstacle thinning's numba kernel gives the points of Open3D's voxel_down_sample exactly (only their order differs): uniform points with
    duplicates, trees and walls at UTM-like offsets, points on the voxels' faces (exact multiples
    of the voxel side, where the floor decides), and all the points in one voxel."""
    import ompl_tactical.terrain.obstacle_distance as od

    rng = np.random.default_rng(7)
    if case == "uniform":
        pts = rng.uniform([-30, -40, -3], [70, 60, 9], (40_000, 3))
        pts[:2000] = pts[2000:4000]
    elif case == "clumped far from the origin":
        centres = rng.uniform(0, 300, (50, 3)) + [512_345.0, 4_321_987.0, 120.0]
        pts = centres[rng.integers(0, 50, 60_000)] + rng.normal(0, 1.5, (60_000, 3))
    elif case == "on the voxel faces":
        pts = rng.integers(-80, 80, (30_000, 3)) * 0.25 + rng.choice([0.0, 0.125], (30_000, 3))
    else:
        pts = 3.0 + rng.uniform(0, 0.2, (500, 3))
    for voxel in (0.25, 0.4):
        ours = od.voxel_down_sample(pts, voxel)
        assert ours.shape[1] == 3 and np.array_equal(_by_rows(ours), _by_rows(_open3d_thinned(pts, voxel))), voxel
    with pytest.raises(TerrainError, match="voxel_m"):
        od.voxel_down_sample(pts, 0.0)
    with pytest.raises(TerrainError, match="must be finite, got 1 with NaN"):
        od.voxel_down_sample(np.vstack([pts, [[np.nan, 0, 0]]]), 0.25)
    with pytest.raises(TerrainError, match="more than 2..62"):
        od.voxel_down_sample(np.array([[0.0, 0, 0], [1e12, 1e12, 1e12]]), 0.25)
    assert od.voxel_down_sample(np.zeros((0, 3)), 0.25).shape == (0, 3)


def test_build_terrain_map_nodes():
    pts, labels = _scene()
    cloud = prepare_cloud(pts, labels)
    tmap = build_terrain_map(cloud, labels, TacticalConfig())
    kinds = set(np.unique(tmap.node_kind).tolist())
    assert kinds == {NODE_TERRAIN, NODE_UNEXPLORED, NODE_INCENTER}
    assert tmap.node_distance is None  # not queried while building: nothing downstream reads it
    assert len(tmap.nodes) == len(tmap.obstacle_distance)
    assert np.array_equal(tmap.obstacle_distance, tmap.distance(tmap.nodes))
    assert (tmap.obstacle_distance >= 0).all()
    # no node stands on an occupied cell
    r, c, _ = tmap.voxels.grid.index(tmap.nodes[tmap.node_kind != NODE_INCENTER, :2])
    assert not tmap.voxels.occupied[r, c].any()
    # incenters lie on the mesh
    inc = tmap.nodes[tmap.node_kind == NODE_INCENTER]
    np.testing.assert_allclose(tmap.mesh.height_at(inc[:, :2]), inc[:, 2], atol=1e-6)


def test_terrain_map_save(tmp_path):
    pts, labels = _scene()
    cloud = prepare_cloud(pts, labels)
    tmap = build_terrain_map(cloud, labels)
    files = tmap.save(tmp_path / "out")
    with np.load(files["map"]) as z:
        assert z["occupied"].shape == tmap.voxels.shape
        assert len(z["nodes"]) == len(tmap.nodes)
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(files["mesh"]))
    assert len(m.triangles) == len(tmap.mesh.triangles)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["terrain.json", "terrain_map.npz",
                                                                    "terrain_mesh.ply"]


def test_builtin_terrain_map(builtin, builtin_segmented):
    _, cloud = builtin
    tmap = build_terrain_map(cloud, builtin_segmented)
    s = tmap.summary()
    assert s["grid"] == [500, 500]
    assert s["occupied_cells"] > 1000 and s["unexplored_cells"] > 1000
    assert s["incenters"] == s["mesh_triangles"]


def _field_with_house(tmp_path, roof_returns: bool):
    """A 60 m x 40 m field, sampled from the air, with a 16 m x 20 m house in the middle."""
    rng = np.random.default_rng(5)
    xy = rng.uniform([0, 0], [60, 40], (12000, 2))
    house = (np.abs(xy[:, 0] - 30) < 8) & (np.abs(xy[:, 1] - 20) < 10)
    z = np.where(house, 6.0, 0.0) + rng.normal(0, 0.02, len(xy))
    pts = np.column_stack([xy, z])
    labels = house.astype(np.int8)
    if not roof_returns:  # a glass roof: nothing came back from it
        pts, labels = pts[~house], labels[~house]
    return write_cloud(tmp_path / f"house_{roof_returns}.las", prepare_cloud(pts + [5e5, 4e6, 100], labels))


@pytest.mark.parametrize("roof_returns", [True, False])
def test_no_path_through_a_house(tmp_path, roof_returns):
    """Airborne rule: a house is blocked whether its roof returned points (occupied) or not
    (void); the paper's rule for vehicle maps would let the glass-roofed one through."""
    cloud = read_cloud(_field_with_house(tmp_path, roof_returns))
    tmap = build_terrain_map(cloud, cloud.labels)
    assert tmap.unseen_rule == "airborne"
    def local(x, y):  # native metres (the house's field sits at 5e5, 4e6) -> the recentred frame
        return np.array([x + 5e5, y + 4e6]) - cloud.offset[:2]

    start, goal, house_c = local(10, 20), local(50, 20), local(30, 20)
    res = TacticalPlanner(tmap, VehicleConfig()).plan(start, goal, 2.0, TacticalCost(2, 0, 2)).raise_for_status()
    inside = (np.abs(res.waypoints[:, 0] - house_c[0]) < 8) & (np.abs(res.waypoints[:, 1] - house_c[1]) < 10)
    assert not inside.any()
    assert res.metrics.path_length_m > 45  # round the house, not straight through (40 m)
    if not roof_returns:
        paper = build_terrain_map(cloud, cloud.labels, config_from_dict({"terrain": {"unseen": "traversable"}}))
        through = TacticalPlanner(paper, VehicleConfig()).plan(start, goal, 2.0, TacticalCost(2, 0, 2))
        assert through.metrics.path_length_m < 42  # unexplored = traversable: straight across


def test_sampling_gaps_stay_traversable():
    """A sparse but uniform survey (1 point per m^2, so ~37 % of 1 m cells are empty) has no void."""
    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 80, (6400, 2))
    cloud = prepare_cloud(np.column_stack([xy, np.zeros(len(xy))]), np.zeros(len(xy), np.int8))
    cfg = config_from_dict({"terrain": {"unseen": "airborne"}})
    tmap = build_terrain_map(cloud, cloud.labels, cfg)
    assert tmap.voxels.unexplored.sum() > 1000
    assert tmap.voxels.void.sum() <= 5  # of 6400 cells


def test_unseen_rule_is_validated():
    from ompl_tactical.errors import ConfigError

    with pytest.raises(ConfigError, match=r"`terrain\.unseen` must be one of \('auto', 'traversable', 'airborne'\)"):
        config_from_dict({"terrain": {"unseen": "maybe"}})
    with pytest.raises(ConfigError, match=r"`terrain\.min_return_share` must be in \[0, 1\], got 1\.5"):
        config_from_dict({"terrain": {"min_return_share": 1.5}})
    with pytest.raises(ConfigError, match=r"`terrain\.gap_fill_m` must be >= 0, got -1"):
        config_from_dict({"terrain": {"gap_fill_m": -1}})
    assert TacticalConfig().terrain.unseen == "auto"


def test_obstacle_distance_refuses_nan():
    from ompl_tactical.errors import TerrainError
    from ompl_tactical.terrain import ObstacleDistance

    d = ObstacleDistance.from_points(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), voxel_m=0)
    assert d(np.array([[0.0, 2.0, 0.0]]))[0] == pytest.approx(2.0)
    with pytest.raises(TerrainError, match=r"`query` must hold finite \(x, y, z\) points, got 1 with NaN or inf"):
        d(np.array([[np.nan, 0.0, 0.0], [1.0, 1.0, 1.0]]))
    with pytest.raises(TerrainError, match=r"`query` must be \(N, 3\) points \(x, y, z\) in metres, got shape \(1, 2\)"):
        d(np.array([[np.nan, 1.0]]))
    with pytest.raises(TerrainError, match=r"`query` must be numbers"):
        d([["a", "b", "c"]])
    assert d(np.array([0.0, 2.0, 0.0]))[0] == pytest.approx(2.0)  # one point, (3,)


@pytest.mark.parametrize("extent", ["covering", "given"])
@pytest.mark.parametrize("unseen", ["traversable", "airborne"])
def test_voxel_map_kernels_give_the_numpy_map(monkeypatch, extent, unseen):
    """From KERNEL_MIN_POINTS points on, the voxel map's sums and occupancy are numba passes:
    every array the same as numpy's bincounts give (a grid smaller than the cloud too)."""
    from ompl_tactical.terrain import segment_cloud
    from ompl_tactical.terrain import voxel_map as V
    from ompl_tactical.world.airborne import airborne_scene

    cloud = airborne_scene("city", seed=3, size_m=110.0, density_per_m2=3.0)
    labels = segment_cloud(cloud, seed=0)
    kw = {} if extent == "covering" else {"origin": np.array([10.0, 20.0]), "shape": (60, 70)}
    maps = []
    for threshold in (10 ** 12, 1):
        monkeypatch.setattr(V, "KERNEL_MIN_POINTS", threshold)
        maps.append(V.VoxelMap.build(cloud.points, labels, 1.0, VEHICLE, unseen=unseen, **kw))
    a, b = maps
    assert a.occupied.any() and a.void.any() == b.void.any()
    for name in ("height", "ground", "occupied", "unexplored", "void", "terrain_count", "terrain_xy"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


@pytest.mark.parametrize("shape", ["disc", "square grid", "line"])
def test_the_hull_filter_keeps_the_hull(monkeypatch, shape):
    """The Akl-Toussaint filter of large clouds (points strictly inside the extreme points'
    octagon dropped) leaves the convex hull and the cells inside it unchanged, degenerate
    octagons (a square grid's coinciding extremes, a line) included."""
    from ompl_tactical.terrain import voxel_map as V
    from ompl_tactical.terrain.grid import Grid

    rng = np.random.default_rng(1)
    if shape == "disc":
        a, r = rng.uniform(0, 2 * np.pi, 20000), 40 * np.sqrt(rng.random(20000))
        xy = np.column_stack([r * np.cos(a), r * np.sin(a)]) + 50
    elif shape == "square grid":
        xy = np.stack(np.meshgrid(np.arange(0, 100.0), np.arange(0, 100.0)), -1).reshape(-1, 2)
    else:
        xy = np.column_stack([np.linspace(0, 100, 5000), np.linspace(0, 30, 5000)])
    q = Grid.covering(xy, 1.0).centres()
    monkeypatch.setattr(V, "KERNEL_MIN_POINTS", 10 ** 12)
    whole = V._inside_hull(xy, q)
    monkeypatch.setattr(V, "KERNEL_MIN_POINTS", 1)
    assert np.array_equal(V._inside_hull(xy, q), whole)
    kept = V._hull_candidates(xy)
    assert len(kept) < 0.2 * len(xy) if shape == "disc" else len(kept) <= len(xy)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 400), ties=st.booleans())
def test_extreme_rows_are_numpys_argmin_argmax(seed, n, ties):
    """The hull filter's eight extremes in one pass: the first rows np.argmin / np.argmax pick
    for x, y, x + y and x - y, ties included (points on a coarse lattice repeat values)."""
    from ompl_tactical.terrain._grid_kernels import extreme_rows

    rng = np.random.default_rng(seed)
    xy = rng.integers(0, 4, (n, 2)).astype(float) if ties else rng.normal(0, 100, (n, 2))
    x, y = xy[:, 0], xy[:, 1]
    expected = []
    for d in (x, y, x + y, x - y):
        expected += [int(np.argmin(d)), int(np.argmax(d))]
    assert extreme_rows(xy).tolist() == expected
    assert extreme_rows(np.column_stack([xy, -xy[:, :1]])[:, :2]).tolist() == expected  # a strided view


def test_a_voxel_map_of_too_many_cells_is_refused_before_its_grids_are_made():
    from ompl_tactical.errors import TerrainError
    from ompl_tactical.terrain import Grid
    from ompl_tactical.terrain.voxel_map import MAX_MAP_CELLS, check_map_size

    check_map_size(Grid((0.0, 0.0), 1.0, (5000, 10000)))  # exactly the limit: accepted
    assert 5000 * 10000 == MAX_MAP_CELLS
    with pytest.raises(TerrainError, match=r"a 10001 x 5000 map at 0.5 m cells is too large; raise `cell_size_m`"):
        check_map_size(Grid((0.0, 0.0), 0.5, (5000, 10001)))
