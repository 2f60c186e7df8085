import json

import numpy as np
import pytest

from conftest import shared_file
from ompl_tactical.cli.main import main
from ompl_tactical.pointcloud import prepare_cloud, read_cloud, write_cloud


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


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


def test_segment_ply_output(tmp_path, capsys):
    r = np.random.default_rng(0)
    xyz = np.column_stack([r.uniform(0, 30, 3000), r.uniform(0, 30, 3000), r.normal(0, 0.02, 3000)])
    xyz[:300, 2] += 2.0
    np.save(tmp_path / "c.npy", xyz)
    code, _, _ = _run(capsys, "segment", str(tmp_path / "c.npy"), "--out", str(tmp_path / "s.ply"))
    assert code == 0
    lab = read_cloud(tmp_path / "s.ply").labels
    assert (lab[:300] == 1).mean() > 0.95 and (lab[300:] == 0).mean() > 0.95


@pytest.mark.parametrize(
    "argv, message",
    [
        (["segment", "{tmp}/missing.las", "--out", "{tmp}/o.las"], r"missing\.las: no such file"),
        (["segment", "{tmp}/c.npy", "--out", "{tmp}/o.xyz"], r"cannot write extension '\.xyz'"),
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
    assert names == ["terrain.json", "terrain.png", "terrain_map.npz", "terrain_mesh.ply"]
    meta = json.loads((tmp_path / "t" / "terrain.json").read_text())
    assert meta["occupied_cells"] >= 4
    with np.load(tmp_path / "t" / "terrain_map.npz") as z:
        assert z["occupied"][10:12, 10:12].all()


def test_demo(builtin, tmp_path, capsys):
    code, out, _ = _run(capsys, "demo", "--out", str(tmp_path / "demo"))
    assert code == 0
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    assert summary["segmentation"]["scores"]["terrain"]["f1"] >= 0.97
    assert summary["segmentation"]["scores"]["obstacle"]["f1"] >= 0.97
    assert (tmp_path / "demo" / "terrain.png").stat().st_size > 10_000


def test_help_for_every_command(capsys):
    for cmd in ("world", "segment", "terrain", "demo"):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        assert "--verbose" in capsys.readouterr().out
