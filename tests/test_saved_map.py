"""Build once, plan many: `terrain --out DIR` saves the map, `plan DIR` and `benchmark --cloud DIR`
load it; stale, tampered and foreign directories are refused with why."""

import json

import numpy as np
import pytest

from ompl_tactical.cli.main import main
from ompl_tactical.config import load_config
from ompl_tactical.errors import TacticalError
from ompl_tactical.pointcloud import prepare_cloud, write_cloud
from ompl_tactical.saved_map import (
    FORMAT_VERSION,
    StaleMapError,
    is_saved_map,
    load_saved_map,
)

FT = 0.3048
OFFSET = np.array([5.0e5, 4.0e6, 100.0])


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A LAS cloud in feet far from the origin (a wall across it), and its saved map."""
    d = tmp_path_factory.mktemp("saved")
    r = np.random.default_rng(2)
    g = r.uniform([0, 0], [50, 40], (25000, 2))
    wall = np.column_stack([r.uniform(24.5, 25.5, 2500), r.uniform(0, 30, 2500), r.uniform(0.3, 1.6, 2500)])
    metres = np.vstack([np.column_stack([g, 0.02 * g[:, 0]]), wall])
    cloud = prepare_cloud(metres / FT + OFFSET, np.r_[np.zeros(len(g)), np.ones(len(wall))], unit_scale=FT)
    las = write_cloud(d / "c.las", cloud)
    assert main(["terrain", str(las), "--units", "ft", "--ground-truth", "--out", str(d / "map")]) == 0
    return d, las, d / "map"


def _native(xy_m):
    return (np.asarray(xy_m, float) / FT + OFFSET[:2]).tolist()


def _plan(cloud, out, *extra):
    return main(["plan", str(cloud), "--start", *map(str, _native((5, 36))), "--goal", *map(str, _native((45, 30))),
                 "--mission", "mission5", "--out", str(out), *extra])


def test_saved_map_is_plain_arrays_with_checksums(saved):
    _, las, d = saved
    assert is_saved_map(d) and not is_saved_map(las)
    manifest = json.loads((d / "manifest.json").read_text())
    assert manifest["version"] == FORMAT_VERSION and manifest["source"]["path"] == str(las.resolve())
    assert manifest["read"]["units"] == "ft" and manifest["read"]["ground_truth"] is True
    assert manifest["frame"]["unit_scale"] == FT and np.allclose(manifest["frame"]["offset"][:2], OFFSET[:2], atol=200)
    assert {"graph.indptr", "graph.indices", "layer.footprint", "mesh.triangles", "voxels.ground"} <= set(
        manifest["arrays"])
    for meta in manifest["arrays"].values():
        a = np.load(d / meta["file"], allow_pickle=False, mmap_mode="r")
        assert a.dtype.str == meta["dtype"] and list(a.shape) == meta["shape"]
    # the source's record, taken in a thread while `terrain` read it, is the file's
    import hashlib

    assert manifest["source"]["sha256"] == hashlib.sha256(las.read_bytes()).hexdigest()
    assert manifest["source"]["size"] == las.stat().st_size


def test_the_source_hash_is_hashlib_s_and_stops_when_asked(tmp_path):
    import hashlib
    import threading

    from ompl_tactical.saved_map import source_record

    f = tmp_path / "cloud.bin"
    data = np.random.default_rng(0).bytes(3 * (1 << 20) + 12345)  # blocks of 1 MB and a remainder
    f.write_bytes(data)
    rec = source_record(str(f))
    assert rec["sha256"] == hashlib.sha256(data).hexdigest() and rec["size"] == len(data)
    stop = threading.Event()
    stop.set()
    assert source_record(str(f), stop) is None  # asked to stop: no record, not a wrong one
    assert source_record(str(tmp_path / "absent.las")) == {"path": str(tmp_path / "absent.las")}


@pytest.mark.slow
def test_plan_on_the_saved_map_equals_plan_on_the_cloud(saved, tmp_path, capsys):
    _, las, d = saved
    assert _plan(las, tmp_path / "from_cloud", "--units", "ft", "--ground-truth") == 0
    assert _plan(d, tmp_path / "from_map") == 0
    out = capsys.readouterr().out
    assert "saved terrain map of" in out
    a = np.loadtxt(tmp_path / "from_cloud" / "path.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "from_map" / "path.csv", delimiter=",", skiprows=1)
    assert np.array_equal(a, b)
    s = json.loads((tmp_path / "from_map" / "summary.json").read_text())
    assert s["saved_map"] == str(d) and s["segmentation_s"] == 0.0
    ga = json.loads((tmp_path / "from_map" / "path.geojson").read_text())  # the frame comes back with the map
    assert np.array_equal(np.array(ga["features"][0]["geometry"]["coordinates"]), b)
    # the graph A* on edge costs whose pairs the saved map numbers again from its CSR: the same path
    graph = tmp_path / "graph.yaml"
    graph.write_text("planner:\n  kinematics: none\n")
    assert _plan(las, tmp_path / "graph_cloud", "--units", "ft", "--ground-truth", "--config", str(graph)) == 0
    assert _plan(d, tmp_path / "graph_map", "--config", str(graph)) == 0
    a, b = (np.loadtxt(tmp_path / k / "path.csv", delimiter=",", skiprows=1) for k in ("graph_cloud", "graph_map"))
    assert np.array_equal(a, b) and len(a) > 2


def test_a_map_built_with_another_configuration_is_refused(saved, tmp_path, capsys):
    _, _, d = saved
    cfg = tmp_path / "wide.yaml"
    cfg.write_text("vehicle:\n  width_m: 2.4\n")
    assert _plan(d, tmp_path / "p", "--config", str(cfg)) == 2
    err = capsys.readouterr().err
    assert "built with another configuration (vehicle.width_m = 2.0 in the map, 2.4 now)" in err
    assert "rebuild it with `ompl-tactical terrain`" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(StaleMapError):
        load_saved_map(d, load_config(cfg))


def test_options_that_shape_a_map_do_not_apply_to_a_saved_one(saved, tmp_path, capsys):
    _, _, d = saved
    assert _plan(d, tmp_path / "p", "--mode", "csf") == 2
    assert "is a saved terrain map, built with its own reading and segmentation options" in capsys.readouterr().err


def _copy(d, tmp_path):
    import shutil

    c = tmp_path / "copy"
    shutil.copytree(d, c)
    return c


def test_tampered_truncated_and_pickled_arrays_are_refused(saved, tmp_path):
    _, _, d = saved
    c = _copy(d, tmp_path)
    f = c / "arrays" / "graph.indices.npy"
    data = bytearray(f.read_bytes())
    data[-3] ^= 0xFF
    f.write_bytes(bytes(data))
    with pytest.raises(TacticalError, match=r"graph.indices.npy: checksum mismatch"):
        load_saved_map(c)
    f.write_bytes(bytes(data[: len(data) // 2]))
    with pytest.raises(TacticalError, match=r"graph.indices.npy: checksum mismatch \(the file was changed or truncated"):
        load_saved_map(c)
    # an object array (opening it would unpickle) with a matching checksum: refused, not loaded
    import hashlib

    np.save(f, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    m = json.loads((c / "manifest.json").read_text())
    m["arrays"]["graph.indices"]["sha256"] = hashlib.sha256(f.read_bytes()).hexdigest()
    (c / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(TacticalError, match=r"graph.indices.npy: not a readable array \(.*(objects|Object arrays)"):
        load_saved_map(c)
    (c / "arrays" / "mesh.normals.npy").unlink()
    del m["arrays"]["graph.indices"]
    (c / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(TacticalError, match=r"mesh.normals.npy: missing from the saved map"):
        load_saved_map(c)


def test_another_version_and_a_foreign_manifest_are_refused(saved, tmp_path):
    _, _, d = saved
    c = _copy(d, tmp_path)
    m = json.loads((c / "manifest.json").read_text())
    m["version"] = 99
    (c / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(TacticalError, match=r"format version 99; this ompl_tactical reads versions 1, 2, 3, 4"):
        load_saved_map(c)
    (c / "manifest.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(TacticalError, match=r"not a saved terrain map's manifest \(format 'something else'\)"):
        load_saved_map(c)
    with pytest.raises(TacticalError, match=r"not a saved terrain map \(no manifest.json\)"):
        load_saved_map(tmp_path)


def test_a_version_1_map_loads_with_its_node_distances(saved, tmp_path):
    """Version 1 also kept every node's obstacle distance; such a map still loads and gives them
    back, and a version 2 map (none kept) computes the same ones when they are asked for."""
    import hashlib

    _, _, d = saved
    fresh = load_saved_map(d).tmap
    assert fresh.node_distance is None and "nodes.obstacle_distance" not in json.loads(
        (d / "manifest.json").read_text())["arrays"]
    dist = fresh.obstacle_distance  # computed now
    assert dist.shape == (len(fresh.nodes),) and fresh.node_distance is dist
    c = _copy(d, tmp_path)
    m = json.loads((c / "manifest.json").read_text())
    stored = np.round(dist, 3)  # not what a query gives, to see which one is used
    np.save(c / "arrays/nodes.obstacle_distance.npy", stored, allow_pickle=False)
    m["version"] = 1
    m["arrays"]["nodes.obstacle_distance"] = {
        "file": "arrays/nodes.obstacle_distance.npy", "dtype": stored.dtype.str, "shape": list(stored.shape),
        "sha256": hashlib.sha256((c / "arrays/nodes.obstacle_distance.npy").read_bytes()).hexdigest()}
    (c / "manifest.json").write_text(json.dumps(m))
    old = load_saved_map(c).tmap
    assert np.array_equal(old.obstacle_distance, stored)


def _add_array(c, m, key, a):
    import hashlib

    rel = f"arrays/{key}.npy"
    np.save(c / rel, a, allow_pickle=False)
    m["arrays"][key] = {"file": rel, "dtype": a.dtype.str, "shape": list(a.shape),
                        "sha256": hashlib.sha256((c / rel).read_bytes()).hexdigest()}


def test_version_3_stores_the_nodes_once_and_version_2_maps_still_load(saved, tmp_path):
    """Version 3 keeps the nodes, not also the mesh's vertices and incenters (their two parts:
    285 MB of a 2 km map); loaded, the mesh's arrays are views of the nodes. A version 2 map,
    which held them too, loads as before; a vertex count that does not fit the nodes is refused."""
    _, _, d = saved
    manifest = json.loads((d / "manifest.json").read_text())
    assert "mesh.vertices" not in manifest["arrays"] and "mesh.incenters" not in manifest["arrays"]
    tmap = load_saved_map(d).tmap
    nv = manifest["scalars"]["mesh_vertices"]
    assert np.shares_memory(tmap.mesh.vertices, tmap.nodes) and np.shares_memory(tmap.mesh.incenters, tmap.nodes)
    assert np.array_equal(np.vstack([tmap.mesh.vertices, tmap.mesh.incenters]), tmap.nodes)
    assert len(tmap.mesh.vertices) == nv and len(tmap.mesh.incenters) == len(tmap.mesh.triangles)
    c = _copy(d, tmp_path / "v2")
    m = json.loads((c / "manifest.json").read_text())
    v2_vertices = np.array(tmap.mesh.vertices) + 0.0
    _add_array(c, m, "mesh.vertices", v2_vertices)
    _add_array(c, m, "mesh.incenters", np.array(tmap.mesh.incenters))
    m["version"] = 2
    del m["scalars"]["mesh_vertices"]
    (c / "manifest.json").write_text(json.dumps(m))
    old = load_saved_map(c).tmap
    assert np.array_equal(old.mesh.vertices, v2_vertices) and not np.shares_memory(old.mesh.vertices, old.nodes)
    c = _copy(d, tmp_path / "bad")
    m = json.loads((c / "manifest.json").read_text())
    m["scalars"]["mesh_vertices"] = nv + 1
    (c / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(TacticalError, match=rf"{nv + 1} mesh vertices and {len(tmap.mesh.triangles)} triangles do "
                                            rf"not make its {len(tmap.nodes)} nodes"):
        load_saved_map(c)


def test_version_4_leaves_the_edge_lengths_out_and_version_3_maps_still_load(saved, tmp_path):
    """No planner reads the graph's edge lengths: version 4 does not store them (4 bytes a
    directed edge), and asked for, they are computed from the nodes and the CSR: the float32
    lengths, rounded up, that the CSR builder gives. A version 3 map, which held them, loads them."""
    from ompl_tactical.planning._graph_kernels import csr_from_pairs

    _, _, d = saved
    assert "graph.lengths" not in json.loads((d / "manifest.json").read_text())["arrays"]
    graph = load_saved_map(d).planner.graph
    assert graph.lengths is None
    lengths = graph.edge_lengths()
    pairs, _ = graph.pair_arrays()
    by_builder = csr_from_pairs(np.ascontiguousarray(pairs), graph.n_nodes, np.asarray(graph.positions))
    order = np.lexsort((by_builder[1], np.repeat(np.arange(graph.n_nodes), np.diff(by_builder[0]))))
    mine = np.lexsort((graph.indices, np.repeat(np.arange(graph.n_nodes), np.diff(graph.indptr))))
    assert lengths.dtype == np.float32 and np.array_equal(lengths[mine], by_builder[2][order])
    c = _copy(d, tmp_path / "v3")
    m = json.loads((c / "manifest.json").read_text())
    stored = np.round(lengths, 1).astype(np.float32)  # not what is computed, to see which one is used
    _add_array(c, m, "graph.lengths", stored)
    m["version"] = 3
    (c / "manifest.json").write_text(json.dumps(m))
    assert np.array_equal(load_saved_map(c).planner.graph.edge_lengths(), stored)


def test_the_parts_saved_before_the_graph_make_the_same_map(saved, tmp_path):
    """`terrain` writes the voxel map and the normals before it builds the graph and maps them
    back from the files (not held while the graph is built): the library's save_map of the same
    map, all at once, writes the same arrays and the same manifest entries."""
    from ompl_tactical.saved_map import save_map, save_map_early

    _, las, d = saved
    loaded = load_saved_map(d)
    config, frame = load_config(None), loaded.frame
    at_once = tmp_path / "at_once"
    save_map(at_once, loaded.tmap, loaded.planner, config, frame, str(las))
    early = tmp_path / "early"
    written = save_map_early(early, loaded.tmap)
    assert set(written) == {"mesh.normals"} | {k for k in json.loads((d / "manifest.json").read_text())["arrays"]
                                               if k.startswith("voxels.") and k != "voxels.origin"}
    for a in (loaded.tmap.mesh.normals, loaded.tmap.voxels.height, loaded.tmap.voxels.terrain_xy):
        assert isinstance(a, np.memmap) and str(a.filename).startswith(str(early))  # mapped from what was written
    save_map(early, loaded.tmap, loaded.planner, config, frame, str(las), written=written)
    a, b = (json.loads((x / "manifest.json").read_text())["arrays"] for x in (at_once, early))
    assert list(a) == list(b) and a == b  # the same files, dtypes, shapes and checksums
    assert load_saved_map(early, config).planner.graph.n_edges == loaded.planner.graph.n_edges


def test_a_changed_source_cloud_makes_the_map_stale(saved, tmp_path):
    import shutil

    src_dir, las, d = saved
    moved = tmp_path / "c.las"
    shutil.copy(las, moved)
    c = _copy(d, tmp_path)
    m = json.loads((c / "manifest.json").read_text())
    m["source"]["path"] = str(moved)
    (c / "manifest.json").write_text(json.dumps(m))
    load_saved_map(c)  # unchanged content (another mtime): still fresh
    data = bytearray(moved.read_bytes())
    data[-5] ^= 0x01
    moved.write_bytes(bytes(data))
    with pytest.raises(StaleMapError, match=r"its source .*c.las has changed since the map was built"):
        load_saved_map(c)
    load_saved_map(c, check_source=False)


def test_benchmark_on_a_saved_map(saved, tmp_path, capsys):
    _, _, d = saved
    code = main(["benchmark", "--cloud", str(d), "--start", *map(str, _native((5, 5))), "--goal",
                 *map(str, _native((45, 5))), "--mission", "mission1", "--planners", "astar,RRTConnect",
                 "--kinematics", "none", "--time", "0.3", "--runs", "2", "--out", str(tmp_path / "b")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "saved terrain map of" in out and (tmp_path / "b" / "benchmark.db").stat().st_size > 0


def test_library_plan_takes_a_saved_map(saved):
    import ompl_tactical

    _, _, d = saved
    m = ompl_tactical.load_saved_map(d)
    start, goal = m.frame.to_local(np.array(_native((5, 36)))), m.frame.to_local(np.array(_native((45, 30))))
    res = ompl_tactical.plan(d, start, goal, "mission5").raise_for_status()
    assert res.reached_goal and np.hypot(*(res.waypoints[0, :2] - start)) < 1.5


@pytest.mark.slow
def test_the_visibility_prior_is_cached_beside_the_saved_map(saved, tmp_path, capsys):
    """`plan DIR --mission covert` sweeps the threat model's prior once and keeps it in
    DIR/visibility/ (one entry per threat model); the next plan reads it back, with the same path.
    A damaged entry is swept again and rewritten."""
    _, _, d = saved
    c = _copy(d, tmp_path)
    assert _plan(c, tmp_path / "a", "--mission", "covert") == 0
    first = capsys.readouterr().out
    assert "visibility prior (uniform" in first and "from the saved map's cache" not in first
    entries = sorted(p.name for p in (c / "visibility").iterdir())
    assert len(entries) == 2 and entries[0].endswith(".json") and entries[1].endswith(".npy")
    assert _plan(c, tmp_path / "b", "--mission", "covert") == 0
    assert "from the saved map's cache" in capsys.readouterr().out
    a = (tmp_path / "a" / "path.csv").read_bytes()
    assert a == (tmp_path / "b" / "path.csv").read_bytes()
    cfg = tmp_path / "vantage.yaml"
    cfg.write_text("exposure:\n  threat: vantage\n")
    assert _plan(c, tmp_path / "v", "--mission", "covert", "--config", str(cfg)) == 0
    assert "from the saved map's cache" not in capsys.readouterr().out
    assert len(list((c / "visibility").glob("*.npy"))) == 2  # one per threat model
    npy = next(p for p in (c / "visibility").glob("*.npy") if p.stem == entries[1][:-4])
    npy.write_bytes(b"not an array")
    assert _plan(c, tmp_path / "d", "--mission", "covert") == 0
    assert "from the saved map's cache" not in capsys.readouterr().out
    assert (tmp_path / "d" / "path.csv").read_bytes() == a
    assert np.load(npy, allow_pickle=False).ndim == 2  # rewritten


@pytest.mark.slow
def test_plan_on_a_saved_map_does_not_import_open3d(saved, tmp_path):
    """``plan`` on a saved map needs no Open3D: the CLI's quieting no longer imports it (~1 s)."""
    import subprocess
    import sys

    _, _, d = saved
    code = ("import sys\nfrom ompl_tactical.cli.main import main\n"
            f"code = main(['plan', {str(d)!r}, '--start', *map(str, {_native((5, 36))!r}), '--goal', "
            f"*map(str, {_native((45, 30))!r}), '--mission', 'mission1', '--out', {str(tmp_path / 'p')!r}])\n"
            "print(code, 'open3d' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.stdout.strip().splitlines()[-1] == "0 False", (out.stdout, out.stderr[-500:])
