"""The interactive viewer: scene.npz, the plotly page, `ompl-tactical view`, and the page in a
real browser (headless Chromium)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ompl_tactical.cli._common import write_path_csv
from ompl_tactical.cli.main import main
from ompl_tactical.errors import ConfigError, OutputError
from ompl_tactical.geo import OutputFrame
from ompl_tactical.terrain.grid import Grid
from ompl_tactical.trajectory.reference import CSV_COLUMNS
from ompl_tactical.view import (
    build_figure,
    read_scene,
    sample_mesh_surface,
    write_page,
    write_scene,
)

FT = 0.3048


def _run_dir(tmp_path: Path, frame: OutputFrame, n_obs: int = 5000, snapshots=None) -> Path:
    """A plan-like run directory: scene.npz, path.csv (native) and trajectory.csv (SI + offset)."""
    d = tmp_path / "run"
    d.mkdir()
    g = Grid((0.0, 0.0), 1.0, (80, 120))
    c = g.centres()
    ground = 0.05 * c[..., 0] + np.sin(c[..., 1] / 10)
    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.uniform(0, 120, n_obs), rng.uniform(0, 80, n_obs), rng.uniform(0, 3, n_obs)])
    s = np.linspace(0, 1, 200)
    pos = np.column_stack([10 + 90 * s, 20 + 40 * s, np.zeros(200)])
    t = 60 * s
    yaw = np.full(200, np.arctan2(40, 90))
    rows = np.column_stack([t, pos + frame.offset * frame.unit_scale, np.zeros((200, 3)), 2 + np.sin(6 * s),
                            np.zeros(200), np.zeros(200), yaw, np.zeros((200, 3))])
    assert rows.shape[1] == len(CSV_COLUMNS)
    np.savetxt(d / "trajectory.csv", rows, delimiter=",", header=",".join(CSV_COLUMNS), comments="")
    write_path_csv(d / "path.csv", frame.to_native(pos[::10]))
    write_scene(d, "plan", frame, g, ground, None, obs, [{"name": "mission5", "path": "path.csv",
                                                            "trajectory": "trajectory.csv"}],
                pos[0], pos[-1], 5.0, snapshots, None if snapshots is None else 2.0)
    return d


def test_scene_round_trip_without_pickles(tmp_path):
    frame = OutputFrame([1000.0, 2000.0, 10.0], FT, "EPSG:2992", "x.las")
    d = _run_dir(tmp_path, frame)
    with np.load(d / "scene.npz", allow_pickle=False) as f:  # plain arrays only
        assert f["ground_z"].dtype == np.float32 and f["obstacles"].shape == (5000, 3)
    sc = read_scene(d)
    assert sc.kind == "plan" and sc.crs == "EPSG:2992" and sc.unit_scale == FT
    assert np.allclose(sc.offset, [1000, 2000, 10]) and sc.missions[0]["name"] == "mission5"


def test_bad_scenes_are_named(tmp_path):
    with pytest.raises(OutputError, match=r"scene.npz: not found: RUN_DIR must be a directory written by"):
        read_scene(tmp_path)
    (tmp_path / "scene.npz").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(OutputError, match=r"scene.npz: not a readable scene file"):
        read_scene(tmp_path)
    np.savez(tmp_path / "scene.npz", meta=np.array(json.dumps({"version": 99})))
    with pytest.raises(OutputError, match="scene version 99, this viewer reads version 1"):
        read_scene(tmp_path)


def test_figure_in_the_input_frame_within_the_point_budget(tmp_path):
    frame = OutputFrame([636590.0, 849217.0, 463.0], FT, None, "autzen-like.las")
    d = _run_dir(tmp_path, frame, n_obs=50_000)
    fig = build_figure(d, max_points=10_000)
    surface, obstacles = fig.data[0], fig.data[1]
    drawn = np.asarray(surface.z).size + len(obstacles.x)
    assert drawn <= 10_000 and len(obstacles.x) > 1000
    # the path drawn where path.csv says, back in local metres
    path = next(t for t in fig.data if t.name == "path")
    native = np.loadtxt(d / "path.csv", delimiter=",", skiprows=1)
    assert np.allclose(np.column_stack([path.x, path.y]), (native[:, :2] - frame.offset[:2]) * FT, atol=1e-3)
    # the trajectory coloured by speed, frames along it, one legend group per mission
    traj = next(t for t in fig.data if t.name == "trajectory (speed)")
    assert np.allclose(traj.line.color, 2 + np.sin(6 * np.linspace(0, 1, 200)), atol=1e-4)
    frames = [t for t in fig.data if t.name == "attitude frames (x, y, z)"]
    assert len(frames) == 3 and {t.legendgroup for t in frames} == {"mission5"}
    # body x along the heading (yaw = atan2(40, 90)): the red segment's direction
    fx = np.array([frames[0].x[1] - frames[0].x[0], frames[0].y[1] - frames[0].y[0]])
    assert np.allclose(fx / np.linalg.norm(fx), np.array([90, 40]) / np.hypot(90, 40), atol=1e-6)
    # axis ticks: round numbers of the input's frame (feet), placed in local metres
    xt = fig.layout.scene.xaxis
    assert xt.title.text == "x [ft], input frame"
    assert all(float(t) % 50 == 0 for t in xt.ticktext)
    assert np.allclose(np.array(xt.tickvals) / FT + frame.offset[0], [float(t) for t in xt.ticktext])


def test_max_points_is_checked(tmp_path):
    d = _run_dir(tmp_path, OutputFrame())
    with pytest.raises(ConfigError, match=r"`max_points` must be an integer in \[1000, 2,000,000\], got 3000000"):
        build_figure(d, max_points=3_000_000)


def test_view_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["view", str(tmp_path / "nope"), "--html", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope: not a directory" in err[0]
    assert main(["view", str(tmp_path), "--html", str(tmp_path / "v.html")]) == 2
    assert "scene.npz: not found" in capsys.readouterr().err
    assert not (tmp_path / "v.html").exists()


def test_mesh_surface_sampling_is_uniform_by_area_and_seeded():
    # two triangles: a 1 x 1 and a 3 x 3 right triangle (area 0.5 and 4.5)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [10, 0, 0], [13, 0, 0], [10, 3, 0]], float)
    t = np.array([[0, 1, 2], [3, 4, 5]])
    p = sample_mesh_surface(v, t, 20_000, seed=1)
    big = p[:, 0] >= 10
    assert abs(big.mean() - 0.9) < 0.01
    assert np.all(p[~big, 0] + p[~big, 1] <= 1 + 1e-9) and np.all((p[big, 0] - 10) + p[big, 1] <= 3 + 1e-9)
    assert np.array_equal(p, sample_mesh_surface(v, t, 20_000, seed=1))


def test_view_serves_on_loopback_only(tmp_path):
    d = _run_dir(tmp_path, OutputFrame(), n_obs=2000)
    proc = subprocess.Popen([sys.executable, "-m", "ompl_tactical.cli.main", "view", str(d), "--port", "0",
                             "--no-browser"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("serving the view at http://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[4]
        import urllib.request

        with urllib.request.urlopen(url, timeout=10) as r:
            body = r.read()
        assert b"plotly" in body and len(body) > 1_000_000
        with urllib.request.urlopen(url + "favicon.ico", timeout=10) as r:
            assert r.status == 204
    finally:
        proc.send_signal(2)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "stopped" in out and "Traceback" not in err


# -- in a real browser -----------------------------------------------------------------------

def _browser():
    from ompl_tactical.view.browser import HeadlessPage, browser_missing

    reason = browser_missing()
    if reason:
        pytest.skip(reason)
    return HeadlessPage


def _changed(a: bytes, b: bytes) -> float:
    """Share of pixels that differ between two PNG screenshots."""
    import io

    from PIL import Image

    x = np.asarray(Image.open(io.BytesIO(a)).convert("RGB"), int)
    y = np.asarray(Image.open(io.BytesIO(b)).convert("RGB"), int)
    return float((np.abs(x - y).sum(axis=2) > 30).mean())


@pytest.mark.slow
@pytest.mark.browser
def test_demo_page_in_chromium(demo_run, tmp_path):
    """The demo's page renders (WebGL, no console error), and hiding a mission from the legend
    changes the picture; the page is self-contained and at most 30 MB."""
    HeadlessPage = _browser()
    demo, _, code = demo_run
    assert code == 0
    html = write_page(demo, tmp_path / "demo.html")
    assert html.stat().st_size <= 30e6
    assert "cdn.plot.ly" not in html.read_text()[:200_000] and "<script src=\"http" not in html.read_text()
    with HeadlessPage(html) as page:
        before = page.shot(tmp_path / "demo_view.png")
        missions = page.js("document.getElementById('view').layout.meta.missions")
        assert missions == ["mission1", "mission2", "mission3", "mission4", "mission5"]
        # click mission 5's legend group title entry: every trace of its group is hidden
        page.page.locator("g.legend g.traces", has_text="path").nth(4).click()
        page.page.wait_for_timeout(800)
        hidden = page.js("document.getElementById('view').data.filter(t => t.legendgroup === 'mission5')"
                         ".map(t => t.visible)")
        assert hidden and all(v == "legendonly" for v in hidden), hidden
        shown = page.js("document.getElementById('view').data.filter(t => t.legendgroup === 'mission1')"
                        ".map(t => t.visible === undefined || t.visible === true)")
        assert all(shown)
        after = page.shot()
        assert _changed(before, after) > 0.002
        assert not page.errors, page.errors
    keep = os.environ.get("OMPL_TACTICAL_SCREENSHOTS")  # the README's screenshots
    if keep:
        shutil.copy(tmp_path / "demo_view.png", Path(keep) / "viewer_demo.png")


@pytest.mark.slow
@pytest.mark.browser
def test_simulate_page_slider_replays_the_drive(tmp_path, capsys):
    """A simulate run's page: moving the time slider moves the vehicle and grows the map."""
    HeadlessPage = _browser()
    code = main(["simulate", "--mission", "mission5", "--cycles", "24", "--no-full-map", "--no-gif",
                 "--out", str(tmp_path / "sim")])
    capsys.readouterr()
    assert code in (0, 1)
    html = write_page(tmp_path / "sim", tmp_path / "sim.html")
    with HeadlessPage(html) as page:
        before = page.shot()
        n_steps = page.js("document.getElementById('view').layout.sliders[0].steps.length")
        assert n_steps >= 5
        vehicle = "(() => { const g = document.getElementById('view'); " \
                  "const t = g._fullData.find(t => t.name === 'vehicle'); return [t.x[0], t.y[0]]; })()"
        trail = "document.getElementById('view')._fullData.find(t => t.name === 'driven so far').x.length"
        seen = "(() => { const g = document.getElementById('view'); let n = 0; " \
               "for (const row of g._fullData[0].surfacecolor) for (const v of row) n += v > 0; return n; })()"
        v0, n0, s0 = page.js(vehicle), page.js(trail), page.js(seen)
        rail = page.page.locator("g.slider-container rect.slider-rail-rect").bounding_box()
        page.page.mouse.click(rail["x"] + 0.9 * rail["width"], rail["y"] + rail["height"] / 2)
        page.page.wait_for_timeout(1500)
        active = page.js("document.getElementById('view').layout.sliders[0].active")
        assert active >= 0.7 * (n_steps - 1), active
        v1, n1, s1 = page.js(vehicle), page.js(trail), page.js(seen)
        assert np.hypot(v1[0] - v0[0], v1[1] - v0[1]) > 10.0 and n1 > n0 and s1 > s0
        assert _changed(before, page.shot(tmp_path / "sim_view.png")) > 0.002
        assert not page.errors, page.errors
    keep = os.environ.get("OMPL_TACTICAL_SCREENSHOTS")
    if keep:
        shutil.copy(tmp_path / "sim_view.png", Path(keep) / "viewer_simulate.png")
