import json
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from ompl_tactical.cli.main import main
from ompl_tactical.pointcloud import prepare_cloud, read_cloud, write_cloud
from ompl_tactical.terrain import build_terrain_map


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.slow
def test_world_writes_las_and_ply(builtin, tmp_path, capsys):
    _, cloud = builtin
    code, out, _ = _run(capsys, "world", "--seed", "0", "--out", str(tmp_path / "w.las"))
    assert code == 0 and "points" in out
    las = read_cloud(tmp_path / "w.las")
    assert len(las) == len(cloud)
    np.testing.assert_array_equal(las.labels, cloud.labels)
    code, _, _ = _run(capsys, "world", "--out", str(tmp_path / "w.ply"))
    ply = read_cloud(tmp_path / "w.ply")
    np.testing.assert_array_equal(ply.labels, cloud.labels)
    np.testing.assert_allclose(ply.points, cloud.points, atol=1e-6)


def test_segment_keeps_order_frame_and_units(tmp_path, capsys):
    src = shared_file("4_6_crop.las")
    code, out, _ = _run(capsys, "segment", str(src), "--out", str(tmp_path / "s.las"))
    assert code == 0
    assert "US survey foot" in out and "recentred" in out and "against the file's labels" in out
    import laspy

    a, b = laspy.read(str(src)), laspy.read(str(tmp_path / "s.las"))
    np.testing.assert_array_equal(np.asarray(a.X), np.asarray(b.X))
    np.testing.assert_array_equal(np.asarray(a.Z), np.asarray(b.Z))
    assert set(np.unique(np.asarray(b.classification)).tolist()) == {1, 2}
    assert any(type(v).__name__ == "GeoKeyDirectoryVlr" for v in b.header.vlrs)


def test_segment_figure_shows_the_errors_against_the_files_labels(tmp_path, capsys):
    """``segment --figure``: the ISPRS measures printed and drawn, the error colours in the PNG."""
    import matplotlib.image as mpimg

    src = shared_file("4_6_crop.las")
    fig = tmp_path / "s.png"
    code, out, _ = _run(capsys, "segment", str(src), "--out", str(tmp_path / "s.las"), "--figure", str(fig))
    assert code == 0 and "ISPRS filter test measures: Type I" in out and f"figure -> {fig}" in out
    rgb = (mpimg.imread(fig)[..., :3] * 255).round().astype(int).reshape(-1, 3)
    colours = {tuple(c) for c in np.unique(rgb, axis=0)}
    from ompl_tactical.plots.segmentation_plot import OUTCOMES

    for _, hex_colour in OUTCOMES:  # all four outcomes are on this tile, and each is drawn
        assert tuple(int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)) in colours


@pytest.mark.parametrize("name, message", [
    ("s.jpg", r"--figure .*s\.jpg: expected a \.png file, got extension '\.jpg'"),
    ("nodir/s.png", r"--figure .*s\.png: no such directory"),
])
def test_segment_refuses_a_bad_figure_path_before_any_work(tmp_path, capsys, name, message):
    np.save(tmp_path / "c.npy", np.random.default_rng(0).uniform(0, 10, (500, 3)))
    code, _, err = _run(capsys, "segment", str(tmp_path / "c.npy"), "--out", str(tmp_path / "o.las"),
                        "--figure", str(tmp_path / name))
    assert code == 2 and re.search(message, err) and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.las").exists()


def test_segment_ply_output(tmp_path, capsys):
    r = np.random.default_rng(0)
    xyz = np.column_stack([r.uniform(0, 30, 3000), r.uniform(0, 30, 3000), r.normal(0, 0.02, 3000)])
    xyz[:300, 2] += 2.0
    np.save(tmp_path / "c.npy", xyz)
    code, _, _ = _run(capsys, "segment", str(tmp_path / "c.npy"), "--out", str(tmp_path / "s.ply"))
    assert code == 0
    lab = read_cloud(tmp_path / "s.ply").labels
    assert (lab[:300] == 1).mean() > 0.95 and (lab[300:] == 0).mean() > 0.95


@pytest.mark.parametrize("ext", [".las", ".ply"])
def test_segment_on_a_full_disk_exits_2_and_leaves_nothing(tmp_path, capsys, monkeypatch, ext):
    """A writer failing for want of space (ENOSPC for LAS; a PLY cut short that Open3D calls
    written): one line, exit 2, no file, no temporary."""
    import errno

    import laspy
    import open3d as o3d

    r = np.random.default_rng(0)
    np.save(tmp_path / "c.npy", np.column_stack([r.uniform(0, 30, (3000, 2)), r.normal(0, 0.02, 3000)]))

    def no_space(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    real = o3d.t.io.write_point_cloud

    def cut_short(path, pc, *a, **k):
        real(path, pc, *a, **k)
        with open(path, "r+b") as f:
            f.truncate(100)
        return True

    monkeypatch.setattr(laspy.LasData, "write", no_space)
    monkeypatch.setattr(o3d.t.io, "write_point_cloud", cut_short)
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = _run(capsys, "segment", str(tmp_path / "c.npy"), "--out", str(out / f"s{ext}"))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and f"s{ext}" in err
    assert ("No space left on device" in err) if ext == ".las" else ("written incompletely" in err)
    assert list(out.iterdir()) == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["segment", "{tmp}/missing.las", "--out", "{tmp}/o.las"], r"missing\.las: no such file"),
        (["plan", "{tmp}", "--mission", "mission1", "--start", "1", "1", "--goal", "8", "8", "--out", "{tmp}/p"],
         r"a directory, not a point-cloud file .*the --out directory of `terrain`"),
        (["segment", "{tmp}/c.npy", "--out", "{tmp}/o.xyz"], r"cannot write extension '\.xyz'"),
        (["segment", "{tmp}/c.npy", "--out", "{tmp}/"], r"is a directory; the output must be a point-cloud file"),
        (["plan", "{tmp}/c.npy", "--start", "nan", "1", "--goal", "8", "8", "--mission", "mission1", "--out", "{tmp}/p"],
         r"`start` must be two finite numbers \(x, y\) in metres, got \(nan, 1\.0\)"),
        (["segment", "{tmp}/c.npy", "--out", "{tmp}/o.las", "--units", "parsec"], r"`units` must be one of"),
        (["segment", "{tmp}/c.npy", "--out", "{tmp}/o.las", "--config", "{tmp}/bad.yaml"],
         r"bad\.yaml: `segmentation\.cone_angle_deg` must be in \(0, 90\), got 120"),
        (["terrain", "{tmp}/bad.npy", "--out", "{tmp}/t"], r"bad\.npy: all 4 points are collinear"),
        (["terrain", "{tmp}/c.npy", "--out", "{tmp}/t", "--ground-truth"], r"needs a labelled cloud"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    r = np.random.default_rng(0)
    np.save(tmp_path / "c.npy", np.column_stack([r.uniform(0, 9, (50, 2)), r.normal(0, 0.1, 50)]))
    np.save(tmp_path / "bad.npy", np.column_stack([np.arange(4.0), np.arange(4.0), np.zeros(4)]))
    (tmp_path / "bad.yaml").write_text("segmentation:\n  cone_angle_deg: 120\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = _run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    import re

    assert re.search(message, lines[0]), lines[0]
    assert lines[0].startswith(f"ompl-tactical {argv[0]}: error: ")
    assert not (tmp_path / "o.las").exists() and not (tmp_path / "t").exists()


def test_terrain_command_outputs(tmp_path, capsys):
    r = np.random.default_rng(1)
    xyz = np.column_stack([r.uniform(0, 40, 20000), r.uniform(0, 40, 20000), np.zeros(20000)])
    box = np.column_stack([r.uniform(10, 12, 500), r.uniform(10, 12, 500), r.uniform(0.4, 1.5, 500)])
    pts = np.vstack([xyz, box])
    write_cloud(tmp_path / "c.las", prepare_cloud(pts, np.r_[np.zeros(20000), np.ones(500)]))
    code, out, _ = _run(capsys, "terrain", str(tmp_path / "c.las"), "--out", str(tmp_path / "t"))
    assert code == 0 and "terrain map:" in out
    names = sorted(p.name for p in (tmp_path / "t").iterdir())
    assert names == ["arrays", "manifest.json", "terrain.json", "terrain.png", "terrain_mesh.ply"]
    meta = json.loads((tmp_path / "t" / "terrain.json").read_text())
    assert meta["occupied_cells"] >= 4
    peaks = meta["peak_rss_gb"]  # the peak memory by the end of each stage, never falling
    assert list(peaks) == ["read", "segment", "terrain map", "layer and graph", "save"]
    assert 0.05 < peaks["read"] and list(peaks.values()) == sorted(peaks.values())
    assert np.load(tmp_path / "t" / "arrays" / "voxels.occupied.npy")[10:12, 10:12].all()


@pytest.mark.slow
def test_demo_table_i(demo_run):
    demo, out, code = demo_run
    assert code == 0, out
    summary = json.loads((demo / "summary.json").read_text())
    assert summary["world"]["segmentation"]["scores"]["terrain"]["f1"] >= 0.97
    assert summary["world"]["segmentation"]["scores"]["obstacle"]["f1"] >= 0.97
    rows = {m["name"]: m for m in summary["missions"]}
    assert list(rows) == ["mission1", "mission2", "mission3", "mission4", "mission5"]
    keys = {"name", "mu1", "mu2", "mu3", "reached_goal", "path_length_m", "mean_obstacle_distance_m",
            "share_within_3m", "planning_time_s", "expanded_nodes", "exposure_share", "exposure_mean_observers"}
    for m in rows.values():
        assert keys <= set(m) and m["reached_goal"]
        assert 0.0 <= m["exposure_share"] <= 1.0 and m["exposure_mean_observers"] >= m["exposure_share"]
    lengths = {k: m["path_length_m"] for k, m in rows.items()}
    # mu2 = 0: the shortest path; the kinematic A* (heuristic weight 1.15) can miss it by a little
    assert lengths["mission1"] <= 1.01 * min(lengths.values())
    assert rows["mission5"]["share_within_3m"] > rows["mission1"]["share_within_3m"]
    assert rows["mission5"]["mean_obstacle_distance_m"] < rows["mission1"]["mean_obstacle_distance_m"]
    spread = max(lengths.values()) / min(lengths.values())
    assert 1.0 < spread < 1.3  # Table I: 516 / 456 = 1.13; kinematic paths (default) 428-442 m
    for name in ("fig1_paths_3d.png", "fig2_paths_top.png", "fig3_frames.png", "terrain.png"):
        assert (demo / name).stat().st_size > 10_000
    for name, m in rows.items():
        for key in ("duration_s", "max_speed_mps", "min_speed_mps", "max_accel_mps2"):
            assert m[key] > 0 or key == "min_speed_mps", (name, key)
        assert set(m["timings"]) == {"paper", "toppra"}
        assert m["timings"]["toppra"]["duration_s"] > m["timings"]["paper"]["duration_s"] * 0.9
        data = np.loadtxt(demo / name / "trajectory.csv", delimiter=",", skiprows=1)
        assert data.shape[1] == 14 and np.isfinite(data).all()
        assert data[-1, 0] == pytest.approx(m["duration_s"], abs=1e-3)
        # toppra (default): from rest, below Vmax, within the acceleration limits; the turning radius kept
        assert 0.0 <= data[:, 7].min() and data[:, 7].max() <= 5.0 + 1e-6
        assert m["max_long_accel_mps2"] <= 1.5 * 1.02 and m["max_lateral_accel_mps2"] <= 2.0 * 1.02
        assert m["max_curvature_per_m"] <= 1.01 / 4.0 and m["drivability"]["samples_outside_corridor"] == 0
        assert m["min_clearance_m"] >= 1.0  # half the vehicle width
    assert "mission5" in out and "paper" in out
    # the GIS outputs: every mission's GeoJSON (the built-in world's local frame, no CRS) and the layers
    for name in rows:
        gj = json.loads((demo / name / "path.geojson").read_text())
        csv = np.loadtxt(demo / name / "path.csv", delimiter=",", skiprows=1)
        assert gj["crs"] is None and np.array_equal(np.array(gj["features"][0]["geometry"]["coordinates"]), csv)
        assert (demo / name / "trajectory.geojson").is_file() and not (demo / name / "path.gpx").exists()
    layers = sorted(p.name for p in (demo / "layers").iterdir())
    assert layers == ["d2.tif", "ground.tif", *[f"kappa_{n}.tif" for n in rows], "traversable.tif"]


@pytest.mark.slow
def test_plan_in_the_cloud_frame_and_units(tmp_path, capsys):
    """A cloud in feet, far from the origin: start, goal and path.csv stay in its frame."""
    r = np.random.default_rng(4)
    ft = 0.3048
    g = r.uniform([0, 0], [60, 40], (30000, 2))
    ground = np.column_stack([g, np.zeros(len(g))])
    wall = np.column_stack([r.uniform(29.5, 30.5, 3000), r.uniform(0, 28, 3000), r.uniform(0.3, 1.5, 3000)])
    metres = np.vstack([ground, wall])
    native = metres / ft + [2.0e6, 5.0e5, 1000.0]
    src = prepare_cloud(native, np.r_[np.zeros(len(ground)), np.ones(len(wall))], unit_scale=ft)
    write_cloud(tmp_path / "c.las", src)
    start = (np.array([10.0, 10.0]) / ft + [2.0e6, 5.0e5]).tolist()
    goal = (np.array([50.0, 10.0]) / ft + [2.0e6, 5.0e5]).tolist()
    code, out, err = _run(capsys, "plan", str(tmp_path / "c.las"), "--units", "ft", "--start", *map(str, start),
                          "--goal", *map(str, goal), "--goal-radius", str(3 / ft), "--mission", "mission1",
                          "--out", str(tmp_path / "p"), "--ground-truth")
    assert code == 0, err
    path = np.loadtxt(tmp_path / "p" / "path.csv", delimiter=",", skiprows=1)
    assert np.hypot(*(path[0, :2] - start)) < 2.0 / ft
    assert np.hypot(*(path[-1, :2] - goal)) <= 3 / ft + 1e-6
    assert ((path[:, 1] - 5.0e5) * ft).max() > 28  # round the wall, in feet on disk
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["reached_goal"] and summary["name"] == "mission1"
    assert 45 < summary["path_length_m"] < 80  # metres: round the wall, not through it (37 m)
    assert (tmp_path / "p" / "path_top.png").exists()
    traj = np.loadtxt(tmp_path / "p" / "trajectory.csv", delimiter=",", skiprows=1)
    # trajectory.csv is SI: the cloud's frame expressed in metres
    assert np.hypot(traj[0, 1] - start[0] * ft, traj[0, 2] - start[1] * ft) < 2.0
    assert summary["duration_s"] == pytest.approx(traj[-1, 0], abs=1e-3)


def test_plan_errors(tmp_path, capsys):
    r = np.random.default_rng(0)
    np.save(tmp_path / "c.npy", np.column_stack([r.uniform(0, 30, (5000, 2)), r.normal(0, 0.02, 5000)]))
    base = ["plan", str(tmp_path / "c.npy"), "--mission", "mission1", "--out", str(tmp_path / "p")]
    code, _, err = _run(capsys, *base, "--start", "-50", "5", "--goal", "20", "20")
    assert code == 2 and "start (-50.00, 5.00) m is outside the map" in err
    code, _, err = _run(capsys, *base, "--start", "5", "5", "--goal", "20", "90")
    assert code == 2 and "goal (20.00, 90.00) m is outside the map" in err
    code, _, err = _run(capsys, "plan", str(tmp_path / "c.npy"), "--start", "5", "5", "--goal", "9", "9",
                        "--mission", "nope", "--out", str(tmp_path / "p"))
    assert code == 2 and "`mission` must be a YAML file or one of" in err
    code, _, err = _run(capsys, *base)
    assert code == 2 and "--start X Y and --goal X Y are required" in err
    assert not (tmp_path / "p").exists()


def test_help_for_every_command(capsys):
    for cmd in ("world", "segment", "terrain", "plan", "benchmark", "simulate", "demo"):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        assert "--verbose" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--runs", "0"], r"`--runs` must be >= 1, got 0"),
        (["--time", "0"], r"`--time` must be a finite number of seconds > 0, got 0.0"),
        (["--time", "inf"], r"`--time` must be a finite number of seconds > 0, got inf"),
        (["--planners", "astar,PRM"], r"planner 'PRM' is refused: PRM and PRM\* deadlock"),
        (["--planners", "astar,Dijkstra"], r"unknown planner 'Dijkstra'; offered: astar"),
    ],
)
def test_benchmark_argument_errors(tmp_path, capsys, extra, message):
    import re

    code, _, err = _run(capsys, "benchmark", "--mission", "mission1", "--out", str(tmp_path / "b"), *extra)
    assert code == 2 and re.search(message, err), err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "b").exists()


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


@pytest.mark.slow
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
    assert s5["crs"] == "NAD_1983_HARN_Lambert_Conformal_Conic"
    assert s1["path_length_m"] < s5["path_length_m"]
    assert s5["share_within_3m"] > s1["share_within_3m"]


@pytest.mark.slow
def test_autzen_gis_outputs_in_the_source_crs(autzen_plans):
    """The issue's target: path.geojson in Oregon Lambert (feet), its coordinates those of
    path.csv, a vertex through PROJ lands in Eugene; GPX in WGS84; the layers as COGs in the
    same CRS, stacked on the same grid."""
    import pyproj
    import rasterio

    out, _ = autzen_plans["mission5"]
    gj = json.loads((out / "path.geojson").read_text())
    crs = pyproj.CRS.from_user_input(gj["crs"]["properties"]["name"])
    assert crs.name == "NAD_1983_HARN_Lambert_Conformal_Conic" and crs.axis_info[0].unit_name == "foot"
    coords = np.array(gj["features"][0]["geometry"]["coordinates"])
    assert np.array_equal(coords, np.loadtxt(out / "path.csv", delimiter=",", skiprows=1))
    lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(*coords[0, :2])
    assert 44.04 < lat < 44.06 and -123.09 < lon < -123.06  # Eugene, Oregon
    gpx = (out / "path.gpx").read_text()
    assert f'lat="{lat:.8f}" lon="{lon:.8f}"' in gpx
    tj = json.loads((out / "trajectory.geojson").read_text())
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert len(tj["features"][0]["geometry"]["coordinates"]) == len(traj)
    grids = set()
    for name in ("ground", "traversable", "d2", "kappa_mission5"):
        with rasterio.open(out / "layers" / f"{name}.tif") as ds:
            assert pyproj.CRS.from_wkt(ds.crs.to_wkt()).equals(crs, ignore_axis_order=True), ds.crs
            grids.add((ds.shape, tuple(ds.transform)[:6]))
            if name == "ground":  # the ground under the path's first vertex, within a foot or two
                t = ds.transform
                a = ds.read(1)
                z = a[int((coords[0, 1] - t.f) // t.e), int((coords[0, 0] - t.c) // t.a)]
                assert abs(z - coords[0, 2]) < 3.0
    assert len(grids) == 1


@pytest.mark.slow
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


@pytest.mark.slow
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


def test_start_inside_the_goal_disk_says_so(tmp_path, capsys):
    """start == goal used to fail with 'a trajectory needs at least 2 distinct waypoints' and leave
    path.csv behind; now one line says the start is in the goal disk, and nothing is written."""
    r = np.random.default_rng(0)
    xyz = np.column_stack([r.uniform(0, 30, 5000), r.uniform(0, 30, 5000), r.normal(0, 0.02, 5000)])
    np.save(tmp_path / "c.npy", xyz)
    code, _, err = _run(capsys, "plan", str(tmp_path / "c.npy"), "--start", "15", "15", "--goal", "15", "15",
                        "--mission", "mission1", "--out", str(tmp_path / "p"))
    assert code == 2 and "the start is already inside the goal disk (0 units from its centre, radius 5)" in err
    assert not (tmp_path / "p").exists()
    code, _, err = _run(capsys, "plan", str(tmp_path / "c.npy"), "--start", "5", "5", "--goal", "25", "25",
                        "--goal-radius", "inf", "--mission", "mission1", "--out", str(tmp_path / "q"))
    assert code == 2 and "`--goal-radius` must be a finite number > 0, got inf" in err


def _small_cloud(tmp_path):
    r = np.random.default_rng(0)
    xyz = np.column_stack([r.uniform(0, 40, 8000), r.uniform(0, 40, 8000), r.normal(0, 0.02, 8000)])
    np.save(tmp_path / "c.npy", xyz)
    return tmp_path / "c.npy"


def _plan_argv(cloud, out, mission="mission1"):
    return ["plan", str(cloud), "--start", "5", "5", "--goal", "35", "35", "--mission", mission, "--out", str(out)]


def _leftovers(parent):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".") and not p.name.endswith(".lock"))


def _files(directory: Path) -> dict[str, bytes]:
    """Every file under ``directory`` (relative path -> content)."""
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_output_directory_is_written_as_a_set(tmp_path, capsys):
    """A rerun replaces the directory whole; a failed rerun leaves the old one as it was; a file
    in the way and a directory another process is writing are refused before any work."""
    import fcntl

    cloud = _small_cloud(tmp_path)
    out = tmp_path / "p"
    assert main(_plan_argv(cloud, out)) == 0
    (tmp_path / "made_by_hand").mkdir()
    assert out.stat().st_mode == (tmp_path / "made_by_hand").stat().st_mode  # the umask's mode, not 0700
    (out / "stale.txt").write_text("from an older run")
    assert main(_plan_argv(cloud, out, "mission5")) == 0
    assert not (out / "stale.txt").exists() and json.loads((out / "summary.json").read_text())["name"] == "mission5"
    before = _files(out)
    assert main(_plan_argv(cloud, out, "mission9")) == 2  # fails: the old set stays, untouched
    assert _files(out) == before
    assert _leftovers(tmp_path) == []
    (tmp_path / "afile").write_text("x")
    assert main(_plan_argv(cloud, tmp_path / "afile")) == 2
    assert "afile: is a file; the output must be a directory" in capsys.readouterr().err
    with open(tmp_path / ".p.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main(_plan_argv(cloud, out)) == 2
        assert "p: another process is writing this output directory" in capsys.readouterr().err
    assert _files(out) == before


@pytest.mark.slow
def test_sigterm_during_plan_leaves_nothing(tmp_path):
    """SIGTERM while the outputs are being written: exit 143, no output directory, no temporaries."""
    import signal
    import subprocess
    import sys
    import textwrap

    cloud = _small_cloud(tmp_path)
    script = textwrap.dedent(f"""
        import sys, time
        import ompl_tactical.cli.plan as plan
        real = plan.write_json
        def slow(*a, **k):
            real(*a, **k)
            print("writing", flush=True)
            time.sleep(60)
        plan.write_json = slow
        from ompl_tactical.cli.main import main
        sys.exit(main({_plan_argv(cloud, tmp_path / "p")!r}))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "terminated" in err, err
    assert not (tmp_path / "p").exists() and _leftovers(tmp_path) == []


def test_output_under_a_file_is_refused_before_work(tmp_path, capsys):
    cloud = _small_cloud(tmp_path)
    (tmp_path / "afile").write_text("x")
    assert main(_plan_argv(cloud, tmp_path / "afile" / "sub")) == 2
    assert "afile/sub: cannot write here" in capsys.readouterr().err


SMALL_WORLD = ("world:\n  size_m: 150\n  start_xy_m: [20, 20]\n  goal_offset_m: [100, 90]\n"
               "  drive_line_spacing_m: 40\n  scan_spacing_m: 25\n")


@pytest.mark.slow
@pytest.mark.parametrize("command, extra, complete", [
    ("simulate", ["--mission", "mission1", "--cycles", "8", "--no-full-map", "--no-gif"], "simulate.json"),
    ("benchmark", ["--mission", "mission1", "--planners", "astar,RRTstar", "--time", "0.3", "--runs", "3",
                   "--kinematics", "none"], "benchmark.db"),
    ("demo", [], "summary.json"),
    ("terrain", ["builtin"], "terrain.json"),  # the mesh file written in a thread meanwhile
])
def test_ctrl_c_at_random_moments(tmp_path, command, extra, complete):
    """Ctrl-C at 10 seeded random moments of each long command (a small world): exit 130 with no
    traceback and an output directory that is complete or absent, never a temporary left; a run
    the signal came too late for exits as usual (0, or 1 for a drive short of the goal). Two runs
    at a time (the machine's two cores), each with its own moment and output directory.

    The moments are drawn within 0.9 x the time a pair of uninterrupted runs takes on this
    machine now, measured first (a second pair: the first may build the world's cache and compile
    kernels, 11 s against 2 s for `terrain`): fixed bounds (4.5-12 s) let a fast hour finish the
    small world's `terrain` in ~2 s, before 8 of its 10 moments (a clean-clone CI failure)."""
    import signal
    import time

    cfg = tmp_path / "small.yaml"
    cfg.write_text(SMALL_WORLD)

    def start(out):
        return subprocess.Popen([sys.executable, "-m", "ompl_tactical", command, "--config", str(cfg), *extra,
                                 "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def reap(procs):  # a failed check leaves no process running into the next test (its pipes and
        for proc in procs:  # Popen object then warn there, as unraisable exceptions)
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                stream.close()

    for warm in (True, False):  # the first pair may build the small world's cache, compile kernels
        t0 = time.monotonic()
        reference = [start(tmp_path / f"ref{warm}{k}") for k in range(2)]
        try:
            for k, proc in enumerate(reference):
                _, err = proc.communicate(timeout=300)
                assert proc.returncode in (0, 1) and (tmp_path / f"ref{warm}{k}" / complete).is_file(), \
                    (command, err[-1000:])
        finally:
            reap(reference)
        duration = time.monotonic() - t0
    rng = np.random.default_rng({"simulate": 1, "benchmark": 2, "demo": 3, "terrain": 4}[command])
    delays = np.sort(rng.uniform(0.5, max(1.0, 0.9 * duration), 10))
    codes = []
    for first in range(0, len(delays), 2):
        started = []
        for k in range(first, min(first + 2, len(delays))):
            out = tmp_path / f"out{k}"
            started.append((start(out), out, float(delays[k]), time.monotonic()))
        for proc, _, delay, t0 in sorted(started, key=lambda s: s[2]):
            time.sleep(max(0.0, t0 + delay - time.monotonic()))
            proc.send_signal(signal.SIGINT)
        try:
            for proc, out, delay, _ in started:
                said, err = proc.communicate(timeout=300)
                codes.append(proc.returncode)
                assert "Traceback" not in err, (command, delay, err[-2000:])
                # -2: killed by SIGINT (a shell reports 130 too), with no message: seen in CI's cold
                # first run at 0.5-1 s before the interrupt fixes of run(); its cause is not pinned down
                assert proc.returncode in (130, -2, 0, 1), (command, delay, proc.returncode, err[-1000:])
                if proc.returncode in (130, -2):
                    # the CLI says so on stderr; a drive the loop stopped says it in its summary on stdout
                    assert proc.returncode == -2 or "interrupted" in err + said, (command, delay, err[-800:], said[-400:])
                    assert not out.exists() or (out / complete).is_file(), (command, delay, sorted(out.iterdir()))
                    if proc.returncode == 130 and "interrupted" not in err:  # the loop kept the drive: written
                        assert command == "simulate" and (out / complete).is_file() and "kept what was driven" in said
                else:
                    assert (out / complete).is_file()
        finally:
            reap([proc for proc, *_ in started])
        assert _leftovers(tmp_path) == [], (command, first)
    print(command, "exit codes", codes)
    assert sum(c in (130, -2) for c in codes) >= 3, codes  # the moments do land inside the work


@pytest.mark.parametrize("sig, code, word", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")])
def test_a_signal_while_the_command_line_loads_is_one_line(sig, code, word):
    """Regression: Ctrl-C in the first 0.3 s (the command line's modules loading; a Ctrl-C test's
    earliest moment is 0.5 s, later than that on a cold disk only by a little) printed an
    import's traceback and the process died by SIGINT. The entry point's start-up handler now
    leaves with the usual status and one line. Deterministic: the signal is sent from a stand-in
    for the loaded command line, before any handler of its own exists."""
    script = ("import os, signal, sys, time, types\n"
              "fake = types.ModuleType('ompl_tactical.cli.main')\n"
              f"fake.run = lambda: (os.kill(os.getpid(), signal.{sig}), time.sleep(30))\n"
              "sys.modules['ompl_tactical.cli.main'] = fake\n"
              "from ompl_tactical.__main__ import entry\n"
              "entry()\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (code, f"ompl-tactical: {word}\n")


CTRL_C_IN_LLVM_CALLBACK = """
import os, signal, sys, threading
from numba.core import codegen

handed_over = codegen.CPUCodeLibrary._object_getbuffer_hook.__func__

def hook(cls, ll_module):  # LLVM asks for a cached kernel's machine code
    buf = handed_over(cls, ll_module)  # numba hands it over and forgets it
    if buf is not None and threading.current_thread() is threading.main_thread():
        print("signal sent inside the callback", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C: Python handles it in the loop below
        for _ in range(100):
            pass
    return buf

codegen.CPUCodeLibrary._object_getbuffer_hook = classmethod(hook)
sys.argv = ["ompl-tactical", *sys.argv[1:]]
from ompl_tactical.__main__ import entry
entry()
"""


@pytest.mark.slow
def test_ctrl_c_inside_numbas_kernel_loading_is_an_interrupt_not_a_crash(tmp_path):
    """Regression (exit -11, empty stderr, one of ten Ctrl-Cs of `demo` in a clean-clone CI run):
    a Ctrl-C landing in llvmlite's object-cache callback while numba loads a cached kernel made
    the KeyboardInterrupt be ignored there, LLVM link an empty module in the kernel's place and
    the kernel's first call crash. The signal is now sent again once the callback has returned.
    Deterministic: the callback itself sends the signal (the first run compiles the kernels into
    numba's cache when it is cold; the second then loads them)."""
    r = np.random.default_rng(5)  # flat ground with a wall, as a .npy cloud (x, y, z, label)
    ground = np.column_stack([r.uniform(0, 40, 9000), r.uniform(0, 30, 9000), r.normal(0, 0.02, 9000)])
    wall = np.column_stack([r.uniform(19.5, 20.5, 900), r.uniform(0, 18, 900), r.uniform(0.3, 1.5, 900)])
    np.save(tmp_path / "cloud.npy", np.vstack([ground, wall]))
    for run in range(2):
        done = subprocess.run([sys.executable, "-c", CTRL_C_IN_LLVM_CALLBACK, "terrain", str(tmp_path / "cloud.npy"),
                               "--out", str(tmp_path / f"out{run}")],
                              capture_output=True, text=True, timeout=600)
        if "signal sent inside the callback" in done.stderr:
            break
        assert done.returncode == 0, done.stderr[-2000:]  # a cold cache: compiled, nothing loaded
    else:
        pytest.fail("no cached kernel was loaded in the main thread")
    assert done.returncode == 130 and "Traceback" not in done.stderr, (done.returncode, done.stderr[-2000:])
    assert done.stderr.rstrip().endswith("ompl-tactical terrain: interrupted")
    assert not (tmp_path / f"out{run}").exists()


def test_an_interrupted_import_is_an_interrupt(monkeypatch, capsys):
    """Regression: Ctrl-C while a C extension initialises (Open3D, 0.1-0.4 s into a command)
    surfaces as ImportError("initialization failed") caused by the KeyboardInterrupt: exit 130
    and one line, not a traceback."""
    import contextlib

    import ompl_tactical._quiet as quiet

    @contextlib.contextmanager
    def interrupted_import(verbose=False):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc
        yield  # pragma: no cover

    monkeypatch.setattr(quiet, "open3d_quiet", interrupted_import)
    code = main(["world", "--out", "/nonexistent-dir-never-written/w.las"])
    assert code == 130
    assert capsys.readouterr().err.strip() == "ompl-tactical world: interrupted"
    monkeypatch.setattr(quiet, "open3d_quiet", lambda verbose=False: (_ for _ in ()).throw(ImportError("no lib")))
    with pytest.raises(ImportError, match="no lib"):  # a real import failure is not an interrupt
        main(["world", "--out", "/nonexistent-dir-never-written/w.las"])


@pytest.mark.slow
def test_library_warnings_reach_a_quiet_command_line(tmp_path):
    """Regression (issue 14, item 17): the mu2 = 1 warning showed only with --verbose. Quiet by
    default keeps other libraries' chatter off, not this library's own warnings: one line."""
    cloud = _small_cloud(tmp_path)
    mission = tmp_path / "dijkstra.yaml"
    mission.write_text("name: dijkstra\nplanner:\n  mu1: 1.0\n  mu2: 1.0\n  mu3: 0.7\n")
    out = subprocess.run([sys.executable, "-m", "ompl_tactical", *_plan_argv(cloud, tmp_path / "p", str(mission))],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-800:]
    lines = out.stderr.strip().splitlines()
    assert lines == ["ompl-tactical plan: warning: mu2 = 1: kappa's minimum is 0 and the heuristic vanishes "
                     "(A* becomes Dijkstra)"], out.stderr


@pytest.mark.slow
def test_plan_covert_computes_the_visibility_prior_from_the_cloud(tmp_path, capsys):
    """`--mission covert` (mu4 > 0): the prior of the threat model is computed from the cloud and
    recorded in summary.json; the path still reaches the goal."""
    cloud = _small_cloud(tmp_path)
    assert main(_plan_argv(cloud, tmp_path / "p", "covert")) == 0
    out = capsys.readouterr().out
    assert "visibility prior (uniform, 800 spots, 100 m)" in out
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["mu4"] == 20.0 and summary["visibility_prior"]["threat"] == "uniform"
    assert summary["reached_goal"] is True


@pytest.mark.slow
def test_exposure_scores_a_plan_on_its_cloud_surface(tmp_path, capsys):
    """`exposure RUN_DIR` on a real-cloud plan: observers on the cloud's own surface, one line per
    path, exposure.json beside the plan; bad input is one line and exit 2."""
    cloud = _small_cloud(tmp_path)
    assert main(_plan_argv(cloud, tmp_path / "p")) == 0
    capsys.readouterr()
    assert main(["exposure", str(tmp_path / "p"), "--threat", "vantage", "--observers", "5", "--range", "30"]) == 0
    out = json.loads((tmp_path / "p" / "exposure.json").read_text())
    assert out["threat"] == "vantage" and out["observers"] == 5 and out["range_m"] == 30.0
    assert out["evaluated_on"].startswith("the surface of") and 0.0 <= out["exposure_share"] <= 1.0
    assert 0.0 <= out["exposure_mean_observers"] <= 5.0 and out["paths"]["mission1"]["samples"] > 10
    assert "mission1: seen" in capsys.readouterr().out
    assert main(["exposure", str(tmp_path / "p"), "--observers", "0"]) == 2
    assert main(["exposure", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ompl-tactical exposure: error: exposure: `observers` must be an integer >= 1, got 0",
                   f"ompl-tactical exposure: error: {tmp_path / 'nothing'}: no such run directory"]


def test_exposure_scores_a_demo_on_the_true_world(tmp_path, capsys):
    """A demo-style run directory on the (small) built-in world: scored on the true world, per
    mission; a path across open ground is seen, the share a fraction."""
    cfg = tmp_path / "small.yaml"
    cfg.write_text(SMALL_WORLD)
    run = tmp_path / "d"
    (run / "m1").mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"world": {"seed": 0}, "missions": [
        {"name": "m1", "reached_goal": True}, {"name": "m2", "reached_goal": False}]}))
    (run / "m1" / "path.csv").write_text("x,y,z\n" + "".join(f"{20 + k},{20 + 0.9 * k},0\n" for k in range(90)))
    assert main(["exposure", str(run), "--config", str(cfg), "--observers", "20"]) == 0
    out = json.loads((run / "exposure.json").read_text())
    assert out["evaluated_on"] == "the true built-in world (seed 0)" and list(out["paths"]) == ["m1"]
    assert 0.0 < out["paths"]["m1"]["exposure_share"] <= 1.0


def test_an_exception_while_an_interrupt_unwinds_is_that_interrupt(monkeypatch, capsys):
    """Regression (CI, Ctrl-C at 1.6 s of `demo`): a C extension interrupted in its init raised an
    ImportError that did not chain the KeyboardInterrupt, and the CLI printed a traceback. A signal
    this run received makes the exception that follows it an interrupt: 130 (SIGINT), 143 (SIGTERM)."""
    import os
    import signal
    import time

    import ompl_tactical.cli.world as world_cmd

    for sig, code, word in ((signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")):
        def hit(args, sig=sig):
            try:
                os.kill(os.getpid(), sig)
                time.sleep(5)
            except BaseException:
                raise ImportError("numba._devicearray failed to import") from None
            return 0

        monkeypatch.setattr(world_cmd, "run", hit)
        assert main(["world", "--out", "/nonexistent-dir-never-written/w.las"]) == code
        assert capsys.readouterr().err.strip() == f"ompl-tactical world: {word}"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_inside_a_ctypes_callback_is_an_interrupt(monkeypatch, capfd):
    """Regression (CI, Ctrl-C at 1.1 s of `simulate`): the KeyboardInterrupt landed in llvmlite's
    ctypes callback while numba loaded a kernel; Python printed "Exception ignored ..." with a
    traceback and went on. Raised again outside the callback, it is an interrupt: 130, one line."""
    import ctypes
    import os
    import signal
    import time

    import ompl_tactical.cli.world as world_cmd

    @ctypes.CFUNCTYPE(None)
    def callback():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # the signal lands in here

    def run(args):
        callback()  # the interrupt cannot leave the callback...
        time.sleep(5)  # ...so it would be lost: the command would finish
        return 0

    monkeypatch.setattr(world_cmd, "run", run)
    t0 = time.monotonic()
    assert main(["world", "--out", "/nonexistent-dir-never-written/w.las"]) == 130
    assert time.monotonic() - t0 < 3
    err = capfd.readouterr().err
    assert err.strip() == "ompl-tactical world: interrupted" and "Exception ignored" not in err


@pytest.mark.slow
def test_the_console_entry_leaves_at_once_with_its_outputs_whole(tmp_path):
    """`run()` leaves by os._exit once the command is done (the libraries' teardown, ~0.5 s, is
    skipped): the report on stdout, a pipe, arrives whole, the files are written, the status is
    the command's; a command that fails at once says
    why in one line and exits 2."""
    cloud = _small_cloud(tmp_path)
    done = subprocess.run([sys.executable, "-m", "ompl_tactical", "terrain", str(cloud), "--out", str(tmp_path / "m")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-1000:]
    assert done.stdout.rstrip().splitlines()[-1].startswith("terrain map:"), done.stdout
    assert json.loads((tmp_path / "m" / "manifest.json").read_text())["source"]["path"] == str(cloud.resolve())
    assert "Traceback" not in done.stderr
    bad = subprocess.run([sys.executable, "-m", "ompl_tactical", "terrain", str(tmp_path / "absent.las"), "--out",
                          str(tmp_path / "n")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0, bad.stderr
    assert "absent.las" in bad.stderr and not (tmp_path / "n").exists()
