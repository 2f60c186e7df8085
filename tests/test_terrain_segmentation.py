import numpy as np
import pytest
from conftest import shared_file
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import SegmentationConfig
from ompl_tactical.errors import SegmentationError
from ompl_tactical.pointcloud import prepare_cloud, read_cloud
from ompl_tactical.pointcloud.cloud import PointCloud
from ompl_tactical.terrain import segment_cloud, segmentation_scores
from ompl_tactical.world.airborne import AIRBORNE_KINDS, airborne_scene


def test_builtin_world_whole_map_f1(builtin, builtin_segmented):
    _, cloud = builtin
    s = segmentation_scores(builtin_segmented, cloud.labels)
    assert s["terrain"]["f1"] >= 0.99, s
    assert s["obstacle"]["f1"] >= 0.98, s


def test_whole_map_beats_single_plane_on_the_world(builtin, builtin_segmented):
    _, cloud = builtin
    single = segment_cloud(cloud, mode="single-plane")
    s1 = segmentation_scores(single, cloud.labels)
    s2 = segmentation_scores(builtin_segmented, cloud.labels)
    assert s2["terrain"]["f1"] > s1["terrain"]["f1"] + 0.3


def test_per_scan_mode_runs_in_sensor_frames(builtin):
    _, cloud = builtin
    few = cloud.subset(cloud.scan_ids < 20)
    labels = segment_cloud(few, mode="per-scan")
    s = segmentation_scores(labels, few.labels)
    # one plane per 100 m scan: precise where it keeps a point, but misses hillsides
    assert s["terrain"]["precision"] > 0.95
    assert 0.2 < s["terrain"]["recall"] < 1.0


def test_per_scan_needs_poses():
    cloud = prepare_cloud(np.random.default_rng(0).uniform(0, 10, (100, 3)))
    with pytest.raises(SegmentationError, match=r"per-scan segmentation needs scan ids and sensor poses"):
        segment_cloud(cloud, mode="per-scan")


def test_segmentation_is_deterministic(builtin):
    _, cloud = builtin
    part = cloud.subset(cloud.scan_ids < 10)
    a = segment_cloud(part, seed=3)
    b = segment_cloud(part, seed=3)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("cores", [2, 3, 5])
def test_tile_planes_on_several_cores_are_the_one_core_planes(monkeypatch, cores):
    """The RANSAC draws are made in order before the tiles are fitted on every core: the planes
    and the flattest tilt are those of one core, bit for bit."""
    from ompl_tactical import _parallel
    from ompl_tactical.config import SegmentationConfig
    from ompl_tactical.terrain.grid import Grid
    from ompl_tactical.terrain.segmentation import WholeMapSegmenter

    pts = airborne_scene("hills", seed=4).points
    seg = WholeMapSegmenter(SegmentationConfig(), hypotheses_chunk=16)  # many chunks on a small tile
    tiles = Grid.covering(pts[:, :2], 8.0)
    tid = tiles.flat_index(pts[:, :2])
    monkeypatch.setattr(_parallel, "core_count", lambda: 1)
    one = seg._tile_planes(pts, tiles, tid, np.random.default_rng(9))
    monkeypatch.setattr(_parallel, "core_count", lambda: cores)
    many = seg._tile_planes(pts, tiles, tid, np.random.default_rng(9))
    assert np.array_equal(one[0], many[0], equal_nan=True) and one[1] == many[1]
    assert np.isfinite(one[0][:, 2]).sum() > 100


def _tile_planes_both_routes(pts, tile_m, seed, **seg_kw):
    from ompl_tactical.terrain.grid import Grid
    from ompl_tactical.terrain.segmentation import WholeMapSegmenter

    seg = WholeMapSegmenter(SegmentationConfig(), **seg_kw)
    tiles = Grid.covering(pts[:, :2], tile_m)
    tid = tiles.flat_index(pts[:, :2])
    return [seg._tile_planes(pts, tiles, tid, np.random.default_rng(seed), route=r) for r in ("fused", "scores")]


def test_the_fused_ransac_kernel_gives_the_numpy_hypotheses_planes():
    """The one-pass kernel (clouds of 200 k returns or more) draws, shapes, scores and picks the
    hypotheses as the NumPy route does: the same planes and flattest tilt, bit for bit."""
    pts = airborne_scene("hills", seed=4).points
    fused, scores = _tile_planes_both_routes(pts, 8.0, 9, hypotheses_chunk=16)
    assert np.array_equal(fused[0], scores[0], equal_nan=True) and fused[1] == scores[1]
    assert np.isfinite(fused[0][:, 2]).sum() > 100


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(30, 3000), wall=st.floats(0.0, 1.0),
       tilt=st.floats(0.0, 3.0), collinear=st.booleans())
def test_the_fused_ransac_kernel_is_the_numpy_route_on_any_cloud(seed, n, wall, tilt, collinear):
    """Planes, walls (inadmissible tiles), steep slopes outside the cone, collinear returns
    (badly shaped triangles) and sparse tiles: both routes agree bit for bit."""
    r = np.random.default_rng(seed)
    xy = r.uniform(0, 40, (n, 2))
    if collinear:
        xy[: n // 2, 1] = 7.0  # returns along a line: many degenerate triangles
    z = tilt * xy[:, 0] + r.normal(0, 0.05, n)
    walls = r.random(n) < wall
    z[walls] = r.uniform(0, 10, walls.sum())
    xy[walls, 0] = 20.0 + r.normal(0, 0.01, walls.sum())
    fused, scores = _tile_planes_both_routes(np.column_stack([xy, z]), 6.0, seed % 1000, hypotheses_chunk=7)
    assert np.array_equal(fused[0], scores[0], equal_nan=True) and fused[1] == scores[1]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("kind", [k for k in AIRBORNE_KINDS if k != "hillside"])
def test_defaults_hold_on_other_reliefs(kind, seed):
    """The same defaults on relief and obstacle mixes they were not tuned on: breaklines,
    steep slopes, low outliers, sparse surveys, roofs wider than any window."""
    cloud = airborne_scene(kind, seed=seed)
    s = segmentation_scores(segment_cloud(cloud), cloud.labels)
    assert s["terrain"]["f1"] >= 0.98, s
    assert s["obstacle"]["f1"] >= 0.97, s


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("steeper", [0.0, 0.5])
def test_a_sparse_hillside_keeps_its_ground(seed, steeper):
    """Regression: houses on a 27 deg slope (45 deg with ``steeper`` 0.5 added to the grade) at
    0.3 points/m^2. Through the gaps of a sparse survey the slope alone steps more than
    ``max_step_m`` between known cells, so the plateau rule broke the hillside into pieces and
    took half of it for roofs (Type I 40-65 %). Steps measured from the tiles' planes, a
    component's size by the survey's density and no breaks counted inside a component keep it
    whole. Low returns by walls and under crowns on the slope are ambiguous at this density
    (obstacle F1 ~0.94 at 27 deg, ~0.8 at 45 deg)."""
    from ompl_tactical.pointcloud import PointCloud
    from ompl_tactical.terrain import filter_test_errors

    cloud = airborne_scene("hillside", seed=seed)
    pts = cloud.points.copy()
    pts[:, 2] += steeper * pts[:, 0]  # a shear: walls stay vertical, everything keeps its label
    predicted = segment_cloud(PointCloud(points=pts, labels=cloud.labels, source="hillside"))
    e = filter_test_errors(predicted, cloud.labels)
    s = segmentation_scores(predicted, cloud.labels)
    assert e["type_i"] <= (1.0 if steeper == 0 else 3.0), e
    assert s["terrain"]["f1"] >= (0.98 if steeper == 0 else 0.94), s
    if steeper == 0:
        assert s["obstacle"]["f1"] >= 0.92, s


def test_a_break_inside_one_component_does_not_make_it_a_plateau():
    """Regression: a step between two cells of the same component (joined some other way
    round) was counted both above and below it; once the stray cells around were judged, the
    wide ground had more 'above' than 'below' and was rejected whole (a sparse hillside)."""
    from ompl_tactical.terrain.ground_surface import raised_components

    n = 100
    chain = np.column_stack([np.arange(n - 1), np.arange(1, n)])  # one component of 100 nodes
    inner = np.column_stack([np.arange(0, 96, 8), np.arange(4, 100, 8)])  # 12 breaks inside it
    stray = np.array([[50, n]])  # one stray low node beside it
    pairs = np.vstack([chain, inner, stray])
    steps = np.concatenate([np.zeros(n - 1), np.full(len(inner), 2.0), [2.0]])
    raised = raised_components(pairs, steps, 1.5, n + 1, 10_000)
    assert not raised.any()
    # a real plateau is still found: the same 100 nodes standing above 12 low nodes of the ground
    # (joined into one component beside it: a plateau stands above more than pits)
    low = np.column_stack([np.arange(0, 96, 8), n + 1 + np.arange(12)])
    ground = np.column_stack([n + 1 + np.arange(11), n + 2 + np.arange(11)])
    raised = raised_components(np.vstack([chain, low, ground]),
                               np.concatenate([np.zeros(n - 1), np.full(12, 2.0), np.zeros(11)]), 1.5, n + 13, 10_000)
    assert raised[:n].all() and not raised[n:].any()


def test_a_component_standing_above_pits_only_is_no_plateau():
    """The wide ground of a map smaller than the largest building, with patches of low returns
    in it, stands above them all round: counted, those breaks made it a plateau (an ISPRS sample
    with 20 clusters of low returns: 94 % of its ground rejected). A plateau must stand above
    something PLATEAU_BASE of its size or more (the ground beside a roof); the same breaks into
    one low component that large still make it one."""
    from ompl_tactical.terrain.ground_surface import PLATEAU_BASE, raised_components

    n = 1200
    chain = np.column_stack([np.arange(n - 1), np.arange(1, n)])  # the ground: one component
    low = np.column_stack([np.arange(0, 1200, 25), n + np.arange(48)])  # 48 lone low nodes (pits) in it
    steps = np.concatenate([np.zeros(n - 1), np.full(48, 2.0)])
    assert not raised_components(np.vstack([chain, low]), steps, 1.5, n + 48, 10_000).any()
    # the 48 low nodes joined into one component of 60 (the ground beside a roof): a plateau
    extra = int(np.ceil(PLATEAU_BASE * n)) - 48
    base = np.column_stack([n + np.arange(47 + extra), n + 1 + np.arange(47 + extra)])
    pairs = np.vstack([chain, low, base])
    raised = raised_components(pairs, np.concatenate([steps, np.zeros(len(base))]), 1.5, n + 48 + extra, 10_000)
    assert raised[:n].all() and not raised[n:].any()


def test_a_small_maps_ground_with_low_clusters_stays_ground():
    """A flat 90 m map (smaller than the largest building) with clusters of low returns in its
    ground, whole-map segmentation: the clusters are objects, the ground is ground."""
    from ompl_tactical.terrain import filter_test_errors
    from ompl_tactical.world.airborne import with_low_clusters

    cloud = with_low_clusters(airborne_scene("flat", seed=2, size_m=90.0), 12, seed=3, returns=20)
    labels = segment_cloud(cloud)
    e = filter_test_errors(labels, cloud.labels)
    lows = slice(len(cloud) - 12 * 20, None)
    assert e["type_i"] <= 1.0 and np.mean(labels[lows] == 1) >= 0.9, e


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), ny=st.integers(2, 40), nx=st.integers(2, 40), empty=st.floats(0.0, 0.8),
       gap_m=st.sampled_from([1.0, 3.0, 7.5]), sloped=st.booleans())
def test_plateau_kernel_equals_the_numpy_pairs(seed, ny, nx, empty, gap_m, sloped):
    """reject_plateaus on large grids (one numba pass: pairs along rows and columns, union-find)
    clears the same cells as the NumPy pairs and scipy's components: boxes of 1-5 m on a
    rough, sloped, gappy surface, with and without the tiles' gradient."""
    import ompl_tactical.terrain.ground_surface as GS

    rng = np.random.default_rng(seed)
    z = np.cumsum(rng.normal(0, 0.2, (ny, nx)), axis=1) + (0.3 * np.arange(ny)[:, None] if sloped else 0.0)
    for _ in range(rng.integers(0, 6)):
        r, c = rng.integers(0, ny), rng.integers(0, nx)
        z[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] += rng.uniform(1, 5)
    z[rng.random((ny, nx)) < empty] = np.nan
    gradient = (rng.normal(0, 0.1, (ny, nx)), np.full((ny, nx), 0.3)) if sloped else None
    out = []
    default = GS.PLATEAU_KERNEL_CELLS
    try:
        for cells in (10**12, 1):
            GS.PLATEAU_KERNEL_CELLS = cells
            s = GS.GroundSurface(np.zeros(2), 1.0, z.copy())
            s.reject_plateaus(0.5, 12.0, gap_m, gradient=gradient, known_share=0.9)
            out.append(np.isnan(s.z))
    finally:
        GS.PLATEAU_KERNEL_CELLS = default
    assert np.array_equal(out[0], out[1])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 3000), cell=st.sampled_from([0.25, 0.5, 1.0]),
       min_points=st.integers(1, 3))
def test_feet_kernel_equals_the_numpy_rule(seed, n, cell, min_points):
    """The feet-of-obstacles rule in two numba passes (large clouds) marks the same returns as
    the bincount rule, heights on and around the band's limits included."""
    import ompl_tactical.terrain.segmentation as S

    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 20, (n, 2)) + [300.0, -40.0]
    height = rng.choice([-0.5, 0.0, 0.3, 0.31, 0.8, 1.2, 1.21, 3.0], n) + rng.choice([0.0, 0.01], n)
    origin = xy.min(axis=0) - 0.2
    default = S.KERNEL_MIN_POINTS
    try:
        got = []
        for k in (10**12, 1):
            S.KERNEL_MIN_POINTS = k
            got.append(S._feet_of_obstacles(xy, height, origin, cell, 0.3, 1.2, min_points))
    finally:
        S.KERNEL_MIN_POINTS = default
    assert np.array_equal(got[0], got[1]) and got[0].dtype == bool


# total error % per ISPRS sample (Sithole & Vosselman 2004), with a margin over what the
# defaults reach (README: 2.87 / 1.31 / 2.55 / 1.44 / 4.11 / 0.90, mean 2.20; with RANSAC seeds
# 1, 2, 3 and 7 up to 2.90 / 1.41 / 2.88 / 1.52 / 4.11 / 0.96)
ISPRS_BOUNDS = {"samp12": 3.4, "samp21": 1.8, "samp31": 3.2, "samp42": 3.0, "samp53": 4.6, "samp61": 1.4}


@pytest.mark.slow
def test_isprs_filter_test_samples():
    """The benchmark's own labels (class 2 ground, anything else an object)."""
    from ompl_tactical.terrain import filter_test_errors

    totals = {}
    for name, bound in ISPRS_BOUNDS.items():
        cloud = read_cloud(shared_file(f"isprs/{name}.las"))
        e = filter_test_errors(segment_cloud(cloud), cloud.labels)
        totals[name] = e["total"]
        assert e["total"] <= bound, (name, e)
        # Type II reaches 13.0 % on samp53: the vegetation on its quarry faces is taken with them
        assert e["type_i"] <= 5.0 and e["type_ii"] <= 15.0, (name, e)
    assert np.mean(list(totals.values())) <= 3.0, totals


@pytest.mark.slow
def test_isprs_embankments_do_not_turn_on_the_ransac_seed():
    """samp61's road embankments: the second pass (the steeper, slope-adaptive openings) takes
    their flanks for ground and leaves their crests raised in pieces, which on their own fail
    the landform rule or pass it by a few cells, as the RANSAC planes' draw falls: 1.36-1.99 %
    total error over seeds 0-7 before the first pass's landforms were kept where the second
    confirms them, 1.03-1.12 % now."""
    from ompl_tactical.terrain import filter_test_errors

    cloud = read_cloud(shared_file("isprs/samp61.las"))
    totals = [filter_test_errors(segment_cloud(cloud, seed=seed), cloud.labels)["total"] for seed in (0, 2, 7)]
    assert max(totals) <= 1.25 and max(totals) - min(totals) <= 0.15, totals


@pytest.mark.slow
def test_isprs_samples_at_half_their_density():
    """A sparser survey of the same terrain (a seeded half of each sample's returns, as
    `benchmarks/ground_filters.py --keep 0.5`): the urban samples go to ~1.4 m spacing, samp53
    and samp61 to ~3.3 m, the sparse end of the benchmark's other samples. Measured: mean 3.42 %,
    worst samp53 7.24 % (SMRF: 4.24 %, worst 11.39 %). Guards against rules that only hold at the
    shared samples' own densities."""
    from ompl_tactical.terrain import filter_test_errors

    totals = {}
    for name in ISPRS_BOUNDS:
        half = _thinned(name, 0.5, 1)
        totals[name] = filter_test_errors(segment_cloud(half), half.labels)["total"]
    assert max(totals.values()) <= 8.0 and np.mean(list(totals.values())) <= 4.0, totals


def _thinned(name: str, keep: float, seed: int):
    """The ISPRS sample ``name`` with a seeded random share ``keep`` of its returns, in their
    order (seed 1: what `benchmarks/ground_filters.py --keep` keeps)."""
    cloud = read_cloud(shared_file(f"isprs/{name}.las"))
    kept = np.random.default_rng(seed).choice(len(cloud), int(round(len(cloud) * keep)), replace=False)
    return cloud.subset(np.sort(kept))


@pytest.mark.slow
@pytest.mark.parametrize("name, keep, thinning, ransac, bound", [("samp31", 0.5, 2, 2, 4.0),
                                                                  ("samp42", 0.25, 2, 0, 5.0)])
def test_a_sparse_surveys_roof_is_no_landform(name, keep, thinning, ransac, bound):
    """In a sparse survey the cells of a roof without a return take their heights from the fill,
    which blends the roof into the ground across its walls; the landform rule's rim steps,
    measured from those cells, joined 0.19-0.20 of a 1,700 m^2 roof's rim to the ground (the
    threshold is 0.2) and took it for an embankment: samp31 at half its returns 10.51 % total
    error, samp42 at a quarter 14.55 %. Measured from the roof's known cells: 2.65 % and 3.64 %."""
    from ompl_tactical.terrain import filter_test_errors

    cloud = _thinned(name, keep, thinning)
    e = filter_test_errors(segment_cloud(cloud, seed=ransac), cloud.labels)
    assert e["total"] <= bound, e


@pytest.mark.parametrize("clusters, bound", [(8, 3.2), (20, 4.0)])
def test_isprs_samples_with_clusters_of_low_returns(clusters, bound):
    """Multipath in patches (`benchmarks/ground_filters.py --low-clusters N`: clusters of 30 low
    returns, 3-15 m down, seed 1) on the six samples. Before the cluster rule and the holes rule,
    the mean went from 2.20 % to 14.28 % (8 clusters) and 18.91 % (20), samp21 to 69-74 %: its
    ground, smaller than the largest building, stood above the clusters all round and came out a
    plateau. Measured now: 2.61 % and 3.23 %, worst 4.70 % and 5.44 % (samp53); SMRF 4.54 %
    and 9.99 %."""
    from ompl_tactical.terrain import filter_test_errors
    from ompl_tactical.world.airborne import with_low_clusters

    totals = {}
    for name in ISPRS_BOUNDS:
        cloud = with_low_clusters(read_cloud(shared_file(f"isprs/{name}.las")), clusters, seed=1)
        totals[name] = filter_test_errors(segment_cloud(cloud), cloud.labels)["total"]
    assert max(totals.values()) <= 7.0 and np.mean(list(totals.values())) <= bound, totals


@pytest.mark.slow
def test_isprs_bridge_deck_is_ground_on_request():
    """samp21's footbridge (1-1.5 m spacing; one end on the ground, the other off the map's edge,
    trees beside it): ``bridges: ground`` takes its deck, a strip ~85 m long; on the other five
    samples the option changes nothing (samp42's trains and platform roofs run off the map too,
    but no end of theirs meets the ground at large)."""
    for name in ISPRS_BOUNDS:
        cloud = read_cloud(shared_file(f"isprs/{name}.las"))
        by_default = segment_cloud(cloud)
        drivable = segment_cloud(cloud, SegmentationConfig(bridges="ground"))
        changed = by_default != drivable
        if name != "samp21":
            assert not changed.any(), (name, int(changed.sum()))
            continue
        deck = changed & (drivable == 0)
        assert deck.sum() >= 450 and (cloud.labels[deck] == 1).mean() > 0.98
        assert (changed & (drivable == 1)).sum() <= 20  # the ground around it barely moves
        xy = cloud.points[deck, :2] - cloud.points[deck, :2].mean(axis=0)
        spread, axes = np.linalg.eigh(np.cov(xy.T))
        assert np.ptp(xy @ axes[:, 1]) > 70 and np.sqrt(spread[0]) < 5, np.sqrt(spread)  # long and narrow


def _dike_tile(seed: int, density: float, through: bool, bushes: int = 0) -> tuple[PointCloud, np.ndarray, np.ndarray]:
    """200 m x 200 m of gently sloping ground with a dike across it (6 m high, a 6 m crest,
    1:1.5 flanks; edge to edge, or 160 m long with ramps at its ends), a flat roof of 30 m x
    40 m standing 8 m high, trees, and ``bushes`` bushes on the dike (1-3 m high, 1-2 m in
    radius, on its crest and flanks); returns the cloud, which returns lie on the dike and which on
    a bush."""
    rng = np.random.default_rng(seed)
    n = int(density * 200 * 200)
    xy = rng.uniform(0, 200, (n, 2))
    a = np.pi / 6
    across = np.abs((xy[:, 0] - 100) * np.sin(a) - (xy[:, 1] - 100) * np.cos(a))
    along = (xy[:, 0] - 100) * np.cos(a) + (xy[:, 1] - 100) * np.sin(a)
    dike = np.clip(6.0 - np.maximum(across - 3.0, 0) / 1.5, 0, None)
    if not through:
        dike *= np.clip((80 - np.abs(along)) / 9.0, 0, 1)
    z = 0.02 * xy[:, 0] + dike + rng.normal(0, 0.03, n)
    labels = np.zeros(n, np.int8)
    on_bush = np.zeros(n, bool)
    roof = (np.abs(xy[:, 0] - 40) < 15) & (np.abs(xy[:, 1] - 160) < 20)
    z[roof] = 0.8 + 8.0 + rng.normal(0, 0.03, int(roof.sum()))
    labels[roof] = 1
    for cx, cy in rng.uniform(20, 180, (12, 2)):
        crown = (np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < 4) & ~roof & (rng.random(n) < 0.7)
        z[crown] += rng.uniform(4, 12, int(crown.sum()))
        labels[crown] = 1
    for _ in range(bushes):
        along_b, across_b = rng.uniform(-70, 70), rng.uniform(-9, 9)  # on the crest or a flank
        cx = 100 + along_b * np.cos(a) + across_b * np.sin(a)
        cy = 100 + along_b * np.sin(a) - across_b * np.cos(a)
        bush = (np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < rng.uniform(1, 2)) & (labels == 0) & (rng.random(n) < 0.8)
        z[bush] += rng.uniform(1, 3)
        labels[bush] = 1
        on_bush |= bush
    cloud = PointCloud(points=np.column_stack([xy, z]), labels=labels, source="dike")
    return cloud, (dike > 0.5) & (labels == 0), on_bush


@pytest.mark.parametrize("through", [True, False])
@pytest.mark.parametrize("density, share", [(1.0, 0.99), (0.2, 0.75)])
def test_an_embankment_is_ground(through, density, share):
    """A dike's crest is narrower than the openings' windows, so they remove it as they would a
    row of houses (before the landform rule 51-75 % of its returns stayed ground): it meets the
    ground in small steps along its flanks (and ramps), a roof through walls. At samp61's
    density (0.2 points/m^2, 2.2 m apart) its flanks look steeper and part of it stays lost."""
    cloud, on_dike, _ = _dike_tile(1, density, through)
    labels = segment_cloud(cloud)
    assert (labels[on_dike] == 0).mean() >= share
    assert (labels[cloud.labels == 1] == 1).mean() > 0.99  # the roof and the trees stay objects


@pytest.mark.parametrize("density, share", [(1.0, 0.88), (0.5, 0.7)])
def test_the_bushes_on_an_embankment_stay_objects(density, share):
    """The landform rule brings an embankment back to the ground, but not what stands on it: a
    cell of it that a 3 x 3 opening lowers by more than the slope allows is a bush (before that
    rule, 2026-12-24: ISPRS samp61's Type II 19.3 %, its embankments' vegetation; 9.5 % now; on
    this dike 77 % and 41 % of the bushes' returns stayed objects, 92 % and 75 % now)."""
    cloud, on_dike, bush = _dike_tile(3, density, through=True, bushes=100)
    labels = segment_cloud(cloud)
    assert bush.sum() > 200 and (labels[bush] == 1).mean() >= share, (labels[bush] == 1).mean()
    assert (labels[on_dike] == 0).mean() >= 0.97


def test_a_roof_reaching_the_tile_edges_is_not_ground():
    """One flat roof over 54 % of the tile, far wider than the openings' windows, touching two
    edges (no rim of ground around it): found by its inner rim and its height above the
    building-wide lowest surface."""
    cloud = airborne_scene("mall", seed=2)
    labels = segment_cloud(cloud)
    roof = (cloud.labels == 1) & (cloud.points[:, 2] > 5.0)
    assert roof.sum() > 40000
    assert (labels[roof] == 1).mean() > 0.99
    assert segmentation_scores(labels, cloud.labels)["terrain"]["f1"] >= 0.99
    # without stage 3 (no roof counts as a building) the roof becomes ground
    flat = segment_cloud(cloud, SegmentationConfig(max_building_m=1e-3))
    assert (flat[roof] == 1).mean() < 0.1



def _bench_tile(seed: int) -> tuple[PointCloud, np.ndarray]:
    """200 m x 200 m at ISPRS samp53's half density (0.09 returns/m^2, ~3.3 m spacing): a bench
    12 m high whose winding crest falls to the floor at a 0.8 grade (39 deg), a flat roof 8 m
    high, 30 bushes (1-3 m high) on the slope; returns the cloud and which returns lie within
    3 m of the crest (ground)."""
    rng = np.random.default_rng(seed)
    n = int(0.09 * 200 * 200)
    xy = rng.uniform(0, 200, (n, 2))
    x = xy[:, 0] + 6 * np.sin(xy[:, 1] / 25)  # the crest winds about x = 110
    foot = 110 - 12.0 / 0.8
    z = np.where(x >= 110, 12.0 + 0.01 * (x - 110), np.where(x > foot, 12.0 - 0.8 * (110 - x), 0.02 * (x - foot)))
    z += rng.normal(0, 0.05, n)
    labels = np.zeros(n, np.int8)
    roof = (np.abs(xy[:, 0] - 40) < 15) & (np.abs(xy[:, 1] - 160) < 20)
    z[roof] += 8.0
    labels[roof] = 1
    for _ in range(30):
        cy = rng.uniform(10, 190)
        cx = rng.uniform(foot + 2, 108) - 6 * np.sin(cy / 25)
        bush = (np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < rng.uniform(1.5, 3)) & (labels == 0) & (rng.random(n) < 0.8)
        z[bush] += rng.uniform(1, 3)
        labels[bush] = 1
    cloud = PointCloud(points=np.column_stack([xy, z]), labels=labels, source="bench")
    return cloud, (np.abs(x - 110) < 3) & (labels == 0)


def test_a_benchs_crest_is_ground():
    """The crest rule (stage 4): in a sparse survey the filled surface rounds a bench's crest
    off (the openings take it with the slope below, the band misses it by a metre or more).
    Measured over seeds 0-3: 0.84-0.90 of the crest's returns were ground without the rule,
    0.92-0.97 with it; it takes no return of the roof (sheer walls) or of the bushes on the
    slope (they stand above the plane of the terrain beside them)."""
    shares = []
    for seed in range(4):
        cloud, crest = _bench_tile(seed)
        labels = segment_cloud(cloud)
        without = segment_cloud(cloud, SegmentationConfig(crest_grade=0.0))
        shares.append((labels[crest] == 0).mean())
        taken = (without == 1) & (labels == 0)
        assert taken.any() and not (taken & (cloud.labels == 1)).any(), seed
    assert min(shares) >= 0.91 and np.mean(shares) >= 0.93, shares


@pytest.mark.parametrize("seed", [0, 2])
def test_the_crest_kernels_give_the_numpy_crests(monkeypatch, seed):
    """Large clouds run the crest rule in numba passes (the candidates, the terrain in their
    windows bucketed by cell, the plane fits), small ones in NumPy with a k-d tree: the same
    labels, on a tile where the rule takes returns."""
    from ompl_tactical.terrain import grid, ground_surface, lowest_surface, segmentation

    cloud, _ = _bench_tile(seed)

    def labels(threshold, **kw):
        for module in (grid, ground_surface, lowest_surface, segmentation):
            monkeypatch.setattr(module, "KERNEL_MIN_POINTS", threshold)
        return segment_cloud(cloud, SegmentationConfig(**kw))

    numpy_labels = labels(10 ** 12)
    assert np.array_equal(numpy_labels, labels(1))
    assert (numpy_labels != labels(10 ** 12, crest_grade=0.0)).sum() >= 5  # the rule took returns here


def test_large_roofs_inside_the_tile_are_not_ground():
    cloud = airborne_scene("city", seed=1)
    labels = segment_cloud(cloud)
    roof = (cloud.labels == 1) & (cloud.points[:, 2] > 3.0 + 0.03 * cloud.points[:, 0] + 0.01 * cloud.points[:, 1])
    assert roof.sum() > 10000
    assert (labels[roof] == 1).mean() > 0.98


@pytest.mark.parametrize("seed", [0, 1])
def test_a_lower_roof_inside_a_higher_one_is_not_ground_a_courtyard_is(seed):
    """A recessed section of a large hall (a lower roof enclosed by a higher one, wider than the
    openings' windows) stands below its rim, so the plateau rule passes it; it stands a storey
    above the ground around the hall, so it is a roof. A courtyard inside another building, at
    street level, stays ground (ISPRS samp42's train shed: 2.43 -> 1.44 % total error). Without
    the rule the whole recess was ground on both seeds; now 90 % (seed 0) and 100 % of it are not."""
    r = np.random.default_rng(seed)
    xy = r.uniform(0, 200, (40_000, 2))
    x, y = xy[:, 0], xy[:, 1]
    z = 0.02 * x + r.normal(0, 0.03, len(xy))  # a gentle slope
    hall = (np.abs(x - 60) < 40) & (np.abs(y - 100) < 40)  # 80 m x 80 m, roof 10 m up
    recess = (np.abs(x - 60) < 15) & (np.abs(y - 100) < 15)  # its middle 30 m x 30 m, 3 m lower
    block = (np.abs(x - 150) < 30) & (np.abs(y - 100) < 30)  # a block of 60 m x 60 m, 12 m up ...
    yard = (np.abs(x - 150) < 12) & (np.abs(y - 100) < 12)  # ... round a courtyard at street level
    z = z + np.where(hall, np.where(recess, 7.0, 10.0), 0.0) + np.where(block & ~yard, 12.0, 0.0)
    labels = np.where((hall | block) & ~yard, 1, 0).astype(np.int8)
    cloud = PointCloud(points=np.column_stack([xy, z]), labels=labels, source="hall")
    predicted = segment_cloud(cloud, seed=seed)
    assert (predicted[recess] == 1).mean() > 0.85
    assert (predicted[hall & ~recess] == 1).mean() > 0.97
    assert (predicted[yard] == 0).mean() > 0.95
    assert (predicted[labels == 0] == 0).mean() > 0.98


def test_raised_pits_leave_steep_sparse_ground_alone():
    """On a steep, sparse hillside town whose canopies hide the ground (the ground returns inside
    60 disks of 4-12 m removed), the steps between ground returns break the ground into pieces and
    the ground filled in under one from the others can miss it by a storey: the raised-pit rule is
    kept to ground no steeper than PIT_MAX_GRADE (without that limit, Type I 0.35 -> 3.23 %)."""
    from ompl_tactical.terrain import filter_test_errors

    cloud = airborne_scene("hillside", seed=1, size_m=160.0)
    p, ground = cloud.points, cloud.labels == 0
    r = np.random.default_rng(1)
    centres, radius = r.uniform(0, 160, (60, 2)), r.uniform(4, 12, 60)
    inside = np.min(np.hypot(p[:, 0, None] - centres[:, 0], p[:, 1, None] - centres[:, 1]) - radius, axis=1) < 0
    hidden = cloud.subset(np.flatnonzero(~(ground & inside)))
    assert filter_test_errors(segment_cloud(hidden), hidden.labels)["type_i"] < 1.0

def test_bridge_decks_are_objects_by_default_and_ground_on_request():
    """The benchmarks count a deck as an object; a vehicle can drive onto one
    (``bridges: ground``): smooth, raised along its sides, joined to the ground at both ends."""
    cloud = airborne_scene("bridge", seed=1)
    p = cloud.points
    deck = (cloud.labels == 1) & (np.abs(p[:, 0] - 80) < 15) & ((np.abs(p[:, 1] - 48) < 3) | (np.abs(p[:, 1] - 112) < 3))
    assert deck.sum() > 1000
    assert (segment_cloud(cloud)[deck] == 1).mean() > 0.99
    assert (segment_cloud(cloud, SegmentationConfig(bridges="ground"))[deck] == 0).mean() > 0.9
    # boxes with wall returns and roofs are no decks: nothing else changes
    for kind in ("flat", "city"):
        other = airborne_scene(kind, seed=1)
        a = segment_cloud(other)
        b = segment_cloud(other, SegmentationConfig(bridges="ground"))
        assert (a != b).mean() < 1e-3, kind


def test_single_plane_fails_where_whole_map_holds():
    cloud = airborne_scene("hills", seed=1)
    single = segmentation_scores(segment_cloud(cloud, mode="single-plane"), cloud.labels)
    whole = segmentation_scores(segment_cloud(cloud), cloud.labels)
    assert single["terrain"]["f1"] < 0.5 < 0.97 < whole["terrain"]["f1"]


def test_no_ground_plane_in_the_cone_names_the_best_tilt():
    """A cliff face of 63 deg, steeper than the 40 deg cone: no admissible plane anywhere."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 40, (20000, 2))
    pts = np.column_stack([xy, 2.0 * xy[:, 0] + rng.normal(0, 0.02, len(xy))])
    cliff = PointCloud(points=pts, source="cliff.ply")
    with pytest.raises(SegmentationError, match=r"cliff\.ply: no tile .* tilted [5-6]\d\.\d deg from Z, "
                                                 r"above cone_angle_deg = 40"):
        segment_cloud(cliff)
    with pytest.raises(SegmentationError, match=r"cliff\.ply: .* tilted [5-6]\d\.\d deg .* cone_angle_deg = 40"):
        segment_cloud(cliff, mode="single-plane")


def test_real_tile_scores_are_reported():
    cloud = read_cloud(shared_file("4_6_crop.las"))
    whole = segmentation_scores(segment_cloud(cloud), cloud.labels)
    single = segmentation_scores(segment_cloud(cloud, mode="single-plane"), cloud.labels)
    assert whole["terrain"]["f1"] > single["terrain"]["f1"]
    assert whole["obstacle"]["f1"] > single["obstacle"]["f1"]
    # no regression from the tiled-plane segmenter this filter replaced (0.966 / 0.979)
    assert whole["terrain"]["f1"] >= 0.966, whole
    assert whole["obstacle"]["f1"] >= 0.979, whole


def test_unknown_mode():
    cloud = prepare_cloud(np.random.default_rng(0).uniform(0, 10, (100, 3)))
    with pytest.raises(SegmentationError, match=r"`mode` must be one of"):
        segment_cloud(cloud, SegmentationConfig(), mode="magic")


def test_scores_ignore_unlabelled():
    s = segmentation_scores(np.array([0, 0, 1, 1]), np.array([0, -1, 1, 0]))
    # known points: (pred 0, true 0), (1, 1), (1, 0)
    assert s["terrain"]["precision"] == 1.0 and s["terrain"]["recall"] == 0.5
    assert s["obstacle"]["precision"] == 0.5 and s["obstacle"]["recall"] == 1.0
    assert s["terrain"]["support"] == 2


def _grid_points(x0, x1, y0, y1, z, step=1.0):
    xs, ys = np.meshgrid(np.arange(x0, x1, step) + 0.25, np.arange(y0, y1, step) + 0.25)
    return np.column_stack([xs.ravel(), ys.ravel(), np.broadcast_to(z, xs.size) if np.isscalar(z) else z(xs.ravel())])


@pytest.fixture(params=["numpy", "kernel"])
def face_route(request, monkeypatch):
    """The face rule's rounds in NumPy (small clouds) or in :func:`face_candidates` (large)."""
    from ompl_tactical.terrain import segmentation

    monkeypatch.setattr(segmentation, "KERNEL_MIN_POINTS", 10 ** 12 if request.param == "numpy" else 1)
    return request.param


def test_a_cliff_face_between_terrain_is_terrain_a_wall_under_a_roof_is_not(face_route):
    """Stage 4's face rule: returns on a 10 m quarry wall, with terrain above and below it, join
    the terrain; a building's wall, whose top is a roof (not terrain), stays an obstacle."""
    from ompl_tactical.terrain.grid import Grid
    from ompl_tactical.terrain.segmentation import _terrain_faces

    low, high = _grid_points(0, 20, 0, 20, 0.0), _grid_points(22, 40, 0, 20, 10.0)
    ys = np.arange(0, 20, 1.0) + 0.25
    face = np.array([[x, y, 10.0 * (x - 20) / 2] for x in (20.3, 20.8, 21.3, 21.8) for y in ys])
    for roof_is_terrain, expected in ((True, True), (False, False)):
        pts = np.vstack([low, high, face])
        terrain = np.r_[np.ones(len(low), bool), np.full(len(high), roof_is_terrain), np.zeros(len(face), bool)]
        grid = Grid.covering(pts[:, :2], 1.0, origin=pts[:, :2].min(0))
        got = _terrain_faces(pts, terrain, grid, grid.flat_index(pts[:, :2]), 1.0, SegmentationConfig().face_grade)
        on_face = got[len(low) + len(high):]
        assert on_face.mean() > 0.9 if expected else not on_face.any(), (roof_is_terrain, on_face.mean())
        assert not got[:len(low)].any()  # terrain already is not re-labelled


@pytest.mark.parametrize("direction", ["axis", "diagonal"])
def test_bushes_on_a_steep_hillside_are_not_faces(direction, face_route):
    """The face rule takes returns between terrain above and below only where that terrain is a
    face: bushes 0.8-2 m above a 45 deg hillside (1 m spacing) stay objects for the openings to
    judge, along a grid axis and along a diagonal (the corners of the square window make a
    diagonal slope look sqrt(2) steeper: the earlier test took these), while the same bushes on a
    65 deg face are taken."""
    from ompl_tactical.terrain.grid import Grid
    from ompl_tactical.terrain.segmentation import _terrain_faces

    rng = np.random.default_rng(3)
    xs, ys = np.meshgrid(np.arange(0, 40, 1.0) + 0.5, np.arange(0, 40, 1.0) + 0.5)
    xy = np.column_stack([xs.ravel(), ys.ravel()])
    along = (lambda p: p[:, 0]) if direction == "axis" else (lambda p: p.sum(1) / np.sqrt(2))
    bush_xy = rng.uniform(8, 32, (200, 2))
    for deg, taken in ((45, False), (65, True)):
        grade = np.tan(np.deg2rad(deg))
        ground = np.column_stack([xy, grade * along(xy)])
        bushes = np.column_stack([bush_xy, grade * along(bush_xy) + rng.uniform(0.8, 2.0, len(bush_xy))])
        pts = np.vstack([ground, bushes])
        terrain = np.r_[np.ones(len(ground), bool), np.zeros(len(bushes), bool)]
        grid = Grid.covering(pts[:, :2], 1.0, origin=pts[:, :2].min(0))
        got = _terrain_faces(pts, terrain, grid, grid.flat_index(pts[:, :2]), 1.0, SegmentationConfig().face_grade)
        share = got[len(ground):].mean()
        assert share > 0.95 if taken else share == 0.0, (deg, direction, share)


def test_a_low_raised_bench_is_not_a_roof_a_storey_is():
    """The plateau rule's gate: raised cells less than a storey (roof_height_m) above the ground
    next to them are terrain (a terrace bench, a bump), higher ones stay roofs; a roof with no
    ground near it (a wide roof's middle) stays a roof."""
    from ompl_tactical.terrain.segmentation import _low_rimmed

    zmin = np.zeros((40, 40))
    zmin[10:30, 10:16] = 1.5   # a bench
    zmin[10:30, 24:30] = 4.0   # a storey
    roof = zmin > 0
    ground = np.where(roof, np.nan, zmin)
    low = _low_rimmed(roof, ground, zmin, 2.0, 3)
    assert low[10:30, 10:16].all() and not low[10:30, 24:30].any() and not low[~roof].any()
    wide = np.ones((40, 40), bool)  # no ground anywhere near: kept as a roof
    assert not _low_rimmed(wide, np.full((40, 40), np.nan), np.full((40, 40), 1.0), 2.0, 3).any()


@pytest.mark.parametrize("kind", ["hills", "city"])
def test_the_large_cloud_kernels_give_the_numpy_labels(monkeypatch, kind):
    """From KERNEL_MIN_POINTS returns on, the whole-map segmenter runs numba passes (counting
    sort, plane scores, centred heights, the band and the refit sums and the feet with the heights
    computed where they are used, the bilinear ground, the cell
    minima and maxima, the flat cell index): the labels are the NumPy expressions' exactly."""
    from ompl_tactical.terrain import grid, ground_surface, lowest_surface, segmentation

    cloud = airborne_scene(kind, seed=5, size_m=110.0, density_per_m2=3.0)

    def labels(threshold):
        for module in (grid, ground_surface, lowest_surface, segmentation):
            monkeypatch.setattr(module, "KERNEL_MIN_POINTS", threshold)
        return segment_cloud(cloud, seed=2)

    numpy_labels = labels(10 ** 12)
    kernel_labels = labels(1)
    assert np.array_equal(numpy_labels, kernel_labels)
    assert 0.2 < (numpy_labels == 0).mean() < 0.98  # both classes present: the test has teeth


def test_the_bilinear_ground_kernel_extrapolates_like_map_coordinates(monkeypatch):
    from ompl_tactical.terrain import ground_surface
    from ompl_tactical.terrain.ground_surface import GroundSurface

    rng = np.random.default_rng(0)
    surface = GroundSurface(np.array([2.5, -4.0]), 0.5, rng.normal(0, 1, (30, 40)))
    xy = rng.uniform([0, -7], [25, 14], (4000, 2))  # beyond the grid on every side too
    monkeypatch.setattr(ground_surface, "KERNEL_MIN_POINTS", 10 ** 12)
    reference = surface.height_at(xy)
    monkeypatch.setattr(ground_surface, "KERNEL_MIN_POINTS", 1)
    np.testing.assert_allclose(surface.height_at(xy), reference, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("density", [0.3, 1.0])
def test_a_survey_with_many_multipath_returns_keeps_its_ground(seed, density):
    """Regression: with 4 % of the returns 2-20 m below the ground (multipath, scattered), the
    low returns vouched for each other in the outlier test's 2 % rule, none was dropped, and
    the lowest surface followed them: 17-99 % of the ground rejected. Lone returns now vouch
    only within the depth of each other's height, and the test runs again on what a round
    left (three lows in one 5 x 5 cells hid each other)."""
    from ompl_tactical.pointcloud import PointCloud
    from ompl_tactical.terrain import filter_test_errors

    cloud = airborne_scene("city", seed=seed, density_per_m2=density)
    rng = np.random.default_rng(seed + 100)
    k = int(0.04 * len(cloud.points))
    low = cloud.points[rng.choice(len(cloud.points), k, replace=False)].copy()
    low[:, :2] += rng.normal(0, 0.3, (k, 2))
    low[:, 2] = 0.03 * low[:, 0] + 0.01 * low[:, 1] - rng.uniform(2, 20, k)  # the city's ground, minus
    labels = np.r_[cloud.labels, np.ones(k, np.int8)]
    predicted = segment_cloud(PointCloud(points=np.vstack([cloud.points, low]), labels=labels, source="multipath"))
    e = filter_test_errors(predicted, labels)
    # measured 1.0-3.0 % (1.0-2.5 % when written); the regression it guards against was 17-99 %
    assert e["type_i"] <= 3.5 and e["type_ii"] <= 6.0, e



def _step_components_by_search(cells, z, step):
    """A breadth-first search from each unlabelled cell in row-major order (the reference)."""
    ny, nx = cells.shape
    out = np.zeros((ny, nx), np.int64)
    n = 0
    for r0 in range(ny):
        for c0 in range(nx):
            if not cells[r0, c0] or out[r0, c0]:
                continue
            n += 1
            out[r0, c0] = n
            todo = [(r0, c0)]
            while todo:
                r, c = todo.pop()
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        r2, c2 = r + dr, c + dc
                        if (0 <= r2 < ny and 0 <= c2 < nx and cells[r2, c2] and not out[r2, c2]
                                and abs(z[r, c] - z[r2, c2]) <= step):  # False for a NaN
                            out[r2, c2] = n
                            todo.append((r2, c2))
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12), st.integers(1, 12), st.floats(0.0, 2.0))
def test_step_components(seed, ny, nx, step):
    """Cells 8-connected through steps <= max_step, numbered by their first cell in row-major
    order: a breadth-first search's answer, and with no limit ``ndimage.label``'s; scipy's
    connected components (small grids) and the numba union-find (large ones) alike."""
    from scipy import ndimage

    from ompl_tactical.terrain import segmentation

    rng = np.random.default_rng(seed)
    cells = rng.random((ny, nx)) < 0.6
    z = rng.normal(0, 1, (ny, nx))
    z[rng.random((ny, nx)) < 0.05] = np.nan  # a NaN step joins nothing, on both routes
    want, _ = ndimage.label(cells, structure=np.ones((3, 3), bool))
    by_search = _step_components_by_search(cells, z, step)
    original = segmentation.STEP_KERNEL_CELLS
    for kernel_from in (10**9, 0):
        segmentation.STEP_KERNEL_CELLS = kernel_from
        try:
            np.testing.assert_array_equal(segmentation._step_components(cells, np.nan_to_num(z), np.inf), want)
            np.testing.assert_array_equal(segmentation._step_components(cells, z, step), by_search)
        finally:
            segmentation.STEP_KERNEL_CELLS = original


def _corner_roof_grids(ramp: bool):
    """A 50 m roof 8 m high in the corner of a 100 m grid, parted from the ground around it by a
    5 m band with no returns (the survey's outline cut at an angle leaves such gaps), with a 3 x 3
    island of its own top that no rule rejected; with ``ramp``, a ramp of ground (0.2 m a cell)
    joins the island to the ground beyond the band."""
    from ompl_tactical.terrain.lowest_surface import fill_push_pull

    n = 100
    zmin = np.zeros((n, n))
    block = np.zeros((n, n), bool)
    block[:50, :50] = True
    zmin[block] = 8.0
    band = np.zeros((n, n), bool)
    band[:55, :55] = True
    band &= ~block
    zmin[band] = np.nan
    island = np.zeros((n, n), bool)
    island[44:47, 20:23] = True
    if ramp:  # from the island's edge down to the ground, 40 cells long, across the band
        for k in range(47, 87):
            zmin[k, 20:23] = 8.0 - 0.2 * (k - 46)
            island[k, 20:23] = True
    ground_cells = np.where(block & ~island, np.nan, zmin)
    raised = block & ~island
    return zmin, fill_push_pull(zmin), raised, ground_cells


@pytest.mark.parametrize("ramp", [False, True])
def test_a_roof_joined_only_to_its_own_top_is_no_landform(ramp):
    """The landform rule's rim share counts the ground cells a raised area meets within a step;
    a roof whose rim meets no ground but an island of its own top (ISPRS samp42 turned 15-75 deg:
    a roof in a corner the survey's outline cuts, 5 of 5 or 20 of 20 joined) passed it and came
    in as ground. The ground it meets must be the map's ground: a piece of it at least a
    landform's size. Joined to the ground by a ramp, the same raised area is a landform."""
    import ompl_tactical.terrain.segmentation as S

    zmin, filled, raised, ground_cells = _corner_roof_grids(ramp)
    landform = S._landforms(filled, np.isfinite(zmin), raised, ground_cells, SegmentationConfig(), 2.0, 1.0, 1.0)
    assert landform[raised].mean() > 0.99 if ramp else not landform.any()


@pytest.mark.slow
def test_isprs_samples_turned_off_the_grid_axes():
    """The survey's axes are not the buildings' or the grid's: each sample turned 15, 45 and
    60 deg (its outline then cuts the grid's cells at an angle and leaves empty corners that the
    fill gives the heights of what lies beside them). Measured: the six's mean 2.23 / 2.56 /
    2.39 %, samp42 1.32 / 2.42 / 2.10 % (3.79 / 2.46 / 3.48 % when the landform rule counted a
    roof's own top as the ground it meets, and the building-wide floor took its windows over
    the empty corners)."""
    from ompl_tactical.terrain import filter_test_errors

    for degrees in (15, 45, 60):
        totals = {}
        for name in ISPRS_BOUNDS:
            cloud = read_cloud(shared_file(f"isprs/{name}.las")).turned(degrees)
            totals[name] = filter_test_errors(segment_cloud(cloud), cloud.labels)["total"]
        assert np.mean(list(totals.values())) <= 2.8 and max(totals.values()) <= 5.0, (degrees, totals)
        assert totals["samp42"] <= 2.7, (degrees, totals)


def test_the_survey_footprint_holds_its_gaps_not_its_corners():
    """The cells inside a survey's outline: a gap inside it (a pond) is inside; the empty corners
    of a survey turned to the grid's axes are not; a sparse survey's cells join up."""
    import ompl_tactical.terrain.segmentation as S

    n = 80
    r, q = np.mgrid[:n, :n]
    diamond = np.abs(r - 39.5) + np.abs(q - 39.5) <= 40  # a square survey turned 45 deg
    known = diamond & (np.random.default_rng(0).random((n, n)) < 0.3)  # ~1.8 m spacing on 1 m cells
    pond = np.hypot(r - 40, q - 40) < 8
    known &= ~pond
    footprint = S._survey_footprint(known, spacing=1.8, cell_m=1.0)
    assert footprint[pond].all()
    assert not footprint[:8, :8].any() and not footprint[-8:, -8:].any()
    assert footprint[diamond].mean() > 0.93 and footprint[~diamond].mean() < 0.05


def test_a_survey_narrower_than_the_largest_building_still_has_a_floor():
    """The building-wide floor is the lowest surface over windows as wide as the largest
    building (120 m) that lie inside the survey; a strip 80 m wide holds none, and with no floor
    every raised area passed the roof rules' floor test (ISPRS samp42's southern half alone,
    230 m x 100 m: the tracks between its trains taken for lower roofs, 18.9 % total error).
    The widest window that fits is taken instead; a survey wider than 120 m keeps 120 m."""
    import ompl_tactical.terrain.segmentation as S

    seg = S.WholeMapSegmenter(SegmentationConfig())
    for rows in (80, 200):
        z = np.zeros((rows, 400))
        z[20:50, 100:130] = 8.0  # a roof
        z[:, 250:] += 3.0  # a terrace 150 m wide
        floor = seg._building_floor(z, 1.0, np.ones(z.shape, bool))
        assert np.isfinite(floor).all()
        assert np.allclose(floor[20:50, 100:130], 0.0)  # the roof stands 8 m above its floor
        assert (floor[:, 250:] == 3.0).all()  # a terrace wider than the windows is its own floor


@pytest.mark.slow
def test_isprs_halves_segmented_alone():
    """A smaller survey whose edge cuts through buildings, quarries and embankments, as the
    benchmark's other samples are cut from their sites (several smaller than 120 m across):
    each half of each sample (west, east, south, north of its median) segmented alone, as
    `benchmarks/ground_filters.py --part halves`. Measured: mean 2.57 % (SMRF 3.35 %); samp42's
    southern half 2.80 % (18.9 % when a survey narrower than the largest building had no
    building-wide floor); samp53's western half 10.3 % (SMRF 9.8 %: an upper terrace the cut
    leaves 30 m wide beside the quarry's face, taken for a roof)."""
    from ompl_tactical.terrain import filter_test_errors

    totals = {}
    for name in ISPRS_BOUNDS:
        cloud = read_cloud(shared_file(f"isprs/{name}.las"))
        x, y = cloud.points[:, 0], cloud.points[:, 1]
        for part, mask in (("W", x < np.median(x)), ("E", x >= np.median(x)), ("S", y < np.median(y)),
                           ("N", y >= np.median(y))):
            half = cloud.subset(np.flatnonzero(mask))
            totals[f"{name}-{part}"] = filter_test_errors(segment_cloud(half), half.labels)["total"]
    assert np.mean(list(totals.values())) <= 2.9, totals
    assert totals["samp42-S"] <= 4.0, totals
