"""Real airborne files: units and scales, the airborne 'unseen' rule, planning on autzen_trim.las."""

import json
import resource
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import shared_file
from ompl_tactical.config import TacticalConfig, VehicleConfig, config_from_dict
from ompl_tactical.errors import CloudFormatError
from ompl_tactical.planning import TacticalCost, TacticalPlanner
from ompl_tactical.pointcloud import prepare_cloud, read_cloud, write_cloud
from ompl_tactical.terrain import build_terrain_map

CLI = [sys.executable, "-m", "ompl_tactical.cli.main"]
FT = 0.3048
AUTZEN_OFFSET = np.array([636590.0, 849217.0])


def _cli(*args, cwd=None):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def _native(xy_m):
    """autzen_trim.las local metres -> the file's own frame (international feet)."""
    return np.asarray(xy_m) / FT + AUTZEN_OFFSET


@pytest.fixture(scope="module")
def autzen_plans(tmp_path_factory):
    """Missions 1 and 5 across the park, ~270 m apart, from the command line."""
    path = shared_file("autzen_trim.las")
    out = tmp_path_factory.mktemp("autzen")
    start, goal = _native((-120, -40)), _native((140, -70))
    runs = {}
    for mission in ("mission1", "mission5"):
        p = _cli("plan", path, "--start", *start, "--goal", *goal, "--mission", mission, "--out", out / mission)
        assert p.returncode == 0, p.stderr
        runs[mission] = (out / mission, p.stdout + p.stderr)
    return runs


def test_plan_on_autzen_end_to_end(autzen_plans):
    for mission, (out, log) in autzen_plans.items():
        assert 'units from the file (WKT UNIT["foot",0.3048])' in log
        for name in ("path.csv", "trajectory.csv", "summary.json", "path_top.png", "path_3d.png", "attitude.png"):
            assert (out / name).stat().st_size > 0, (mission, name)
        s = json.loads((out / "summary.json").read_text())
        assert s["reached_goal"] and s["unseen_rule"] == "airborne"
        assert 250 < s["path_length_m"] < 400, s["path_length_m"]
        for key in ("segmentation_s", "terrain_build_s", "graph_build_s", "planning_time_s", "duration_s"):
            assert s[key] > 0, key
        path = np.loadtxt(out / "path.csv", delimiter=",", skiprows=1)
        # in the file's frame and units (feet), starting near the requested start
        assert np.hypot(*(path[0, :2] - _native((-120, -40)))) < 5 / FT
        assert np.hypot(*(path[-1, :2] - _native((140, -70)))) <= 5 / FT + 1e-6
    s1 = json.loads((autzen_plans["mission1"][0] / "summary.json").read_text())
    s5 = json.loads((autzen_plans["mission5"][0] / "summary.json").read_text())
    assert s1["path_length_m"] < s5["path_length_m"]
    assert s5["share_within_3m"] > s1["share_within_3m"]


def test_autzen_paths_avoid_blocked_cells(autzen_plans):
    """No waypoint on an occupied cell or on a seen cell without returns (the river)."""
    cloud = read_cloud(shared_file("autzen_trim.las"))
    from ompl_tactical.terrain import segment_cloud

    tmap = build_terrain_map(cloud, segment_cloud(cloud))
    assert tmap.voxels.void.sum() > 5000  # the river: seen from the air, few or no returns
    for out, _ in autzen_plans.values():
        native = np.loadtxt(out / "path.csv", delimiter=",", skiprows=1)
        local = (native[:, :2] - AUTZEN_OFFSET) * FT
        r, c, inside = tmap.voxels.grid.index(local)
        assert inside.all()
        assert not tmap.voxels.blocked[r, c].any()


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


def _las_with_wkt_unit(tmp_path, name, value):
    import laspy

    pts = np.random.default_rng(0).uniform(0, 50, (500, 3))
    cloud = prepare_cloud(pts, np.zeros(500, np.int8))
    path = write_cloud(tmp_path / f"{name}.las", cloud)
    las = laspy.read(str(path))
    wkt = f'PROJCS["test",GEOGCS["g",UNIT["degree",0.0174532925199433]],UNIT["{name}",{value}]]'
    las.header.vlrs.append(laspy.vlrs.known.WktCoordinateSystemVlr(wkt))
    las.write(str(path))
    return path


def test_odd_declared_units(tmp_path):
    furlong = read_cloud(_las_with_wkt_unit(tmp_path, "furlong", 201.168))  # odd, but a length
    assert furlong.unit_scale == pytest.approx(201.168)
    assert any("furlong" in n for n in furlong.notes)
    bad = _las_with_wkt_unit(tmp_path, "nothing", 0.0)
    with pytest.raises(CloudFormatError, match=r"nothing\.las: the file declares a linear unit of 0 m .* pass --units"):
        read_cloud(bad)
    fixed = read_cloud(bad, units="ft")  # the override wins
    assert fixed.unit_scale == pytest.approx(0.3048)


def test_odd_las_scales(tmp_path):
    pts = np.random.default_rng(0).uniform(0, 50, (500, 3))
    path = write_cloud(tmp_path / "s.las", prepare_cloud(pts, np.zeros(500, np.int8)))
    raw = bytearray(path.read_bytes())
    # LAS 1.2 header: x, y, z scale factors are doubles at byte offsets 131, 139, 147
    coarse = raw.copy()
    for off in (131, 139, 147):
        coarse[off:off + 8] = struct.pack("<d", 0.5)
    (tmp_path / "coarse.las").write_bytes(bytes(coarse))
    cloud = read_cloud(tmp_path / "coarse.las")
    assert any("quantise coordinates to 0.5 m" in n for n in cloud.notes)
    zero = raw.copy()
    zero[131:139] = struct.pack("<d", 0.0)
    (tmp_path / "zero.las").write_bytes(bytes(zero))
    with pytest.raises(CloudFormatError, match=r"zero\.las: the LAS header's scale factors \[0\.0, .* must be finite and > 0"):
        read_cloud(tmp_path / "zero.las")


def test_truncated_laz(tmp_path):
    pts = np.random.default_rng(0).uniform(0, 50, (3000, 3))
    path = write_cloud(tmp_path / "c.laz", prepare_cloud(pts, np.zeros(3000, np.int8)))
    data = path.read_bytes()
    (tmp_path / "cut.laz").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(CloudFormatError, match=r"cut\.laz: cannot read as LAS/LAZ"):
        read_cloud(tmp_path / "cut.laz")
    garbage = bytearray(data)
    garbage[len(data) // 2:] = bytes(len(data) - len(data) // 2)  # zeroed chunks
    (tmp_path / "zeroed.laz").write_bytes(bytes(garbage))
    with pytest.raises(CloudFormatError, match=r"zeroed\.laz: cannot read as LAS/LAZ"):
        read_cloud(tmp_path / "zeroed.laz")


def test_ten_million_points_stay_under_4_gb(tmp_path):
    """`ompl-tactical terrain` on a 10 M point LAS file: it completes, and its peak memory
    (resident set of the child process) stays under 4 GB."""
    from ompl_tactical.world.airborne import airborne_scene

    cloud = airborne_scene("flat", seed=4, size_m=1000.0, density_per_m2=10.0)
    assert len(cloud) >= 10_000_000
    path = write_cloud(tmp_path / "big.las", cloud)
    del cloud
    p = _cli("terrain", path, "--out", tmp_path / "t")
    peak_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e6  # the largest child so far
    assert p.returncode == 0, p.stderr
    assert peak_gb < 4.0, peak_gb
    meta = json.loads((tmp_path / "t" / "terrain.json").read_text())
    assert meta["terrain_cells"] > 900_000
    assert Path(tmp_path / "t" / "terrain.png").stat().st_size > 0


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
    usable = planner.graph.positions[planner._usable, :2]
    from scipy.spatial import cKDTree

    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    g = planner.graph
    n = len(g.positions)
    _, comp = connected_components(csr_matrix((np.ones(len(g.indices)), g.indices, g.indptr), shape=(n, n)))
    main = np.bincount(comp[planner._usable]).argmax()  # the park's component
    near, which = cKDTree(usable).query(centres[v.occupied & park])
    ok = (near > 1.5) & (near < 3.0) & (comp[planner._usable[which]] == main)
    trees = centres[v.occupied & park][ok]
    assert len(trees) >= 2
    start, goal = trees[0], trees[-1]
    res = planner.plan(start, goal, 1.0, TacticalCost(2, 0, 2)).raise_for_status()
    assert 1.5 < res.start_snapped_m < 3.0
    assert res.goal_snapped_m > 0.5
    river = centres[v.void][np.argmax(cKDTree(usable).query(centres[v.void])[0])]
    with pytest.raises(PlanningError, match=r"in a seen area without returns \(water, a roof\), and no valid node "
                                            r"lies within snap_radius_m = 5 m"):
        planner.plan(river, goal, 1.0).raise_for_status()
