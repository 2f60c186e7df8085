"""Benchmark: the viewer page of a demo and of a simulate run in headless Chromium.

For each run directory: the page's size (target <= 30 MB), the seconds to build it, and the
seconds from navigation to a rendered 3-D scene in headless Chromium without a GPU (WebGL on
SwiftShader; target <= 5 s for the demo), median of ``--repeats`` fresh browsers, beside the
floor: the same browser loading a page with plotly.js and an empty 3-D scene. Without run
directories, it makes them (``demo``, and a 60-cycle ``simulate`` of mission 5).

    python benchmarks/viewer.py [RUN_DIR ...] [--repeats 3] [--max-points N]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from ompl_tactical.cli.main import main
from ompl_tactical.view import DEFAULT_MAX_POINTS, write_page
from ompl_tactical.view.browser import HeadlessPage


def _load_seconds(html: Path, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        with HeadlessPage(html) as page:
            if page.errors:
                raise SystemExit(f"{html}: console errors: {page.errors}")
            times.append(page.load_s)
    return statistics.median(times)


def _floor_page(directory: Path) -> Path:
    import plotly.graph_objects as go

    html = directory / "floor.html"
    go.Figure([go.Scatter3d(x=[0, 1], y=[0, 1], z=[0, 1], mode="lines")]).write_html(
        html, include_plotlyjs=True, full_html=True, div_id="view")
    return html


def main_(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="*", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = list(args.run_dirs)
        if not runs:
            with contextlib.redirect_stdout(io.StringIO()):
                main(["demo", "--out", str(tmp / "demo")])
                main(["simulate", "--mission", "mission5", "--cycles", "60", "--no-gif", "--no-full-map",
                      "--out", str(tmp / "simulate")])
            runs = [tmp / "demo", tmp / "simulate"]
        floor = _load_seconds(_floor_page(tmp), args.repeats)
        print(f"{'run':<28} {'MB':>6} {'build s':>8} {'load s':>7} {'floor s':>8}")
        for run in runs:
            t0 = time.perf_counter()
            html = write_page(run, tmp / f"{run.name}.html", args.max_points)
            build = time.perf_counter() - t0
            load = _load_seconds(html, args.repeats)
            print(f"{run.name:<28} {html.stat().st_size / 1e6:6.1f} {build:8.2f} {load:7.2f} {floor:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
