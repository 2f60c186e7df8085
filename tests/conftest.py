"""Shared fixtures: the built-in world (generated once per session, into a private cache)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

# CI and `make test` draw the same examples every run (a failure reproduces); set
# HYPOTHESIS_PROFILE=explore to search with fresh random examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True, max_examples=400)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Keep the tests' world cache apart from the user's, so generation is exercised."""
    old = os.environ.get("OMPL_TACTICAL_CACHE")
    os.environ["OMPL_TACTICAL_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("OMPL_TACTICAL_CACHE", None)
    else:
        os.environ["OMPL_TACTICAL_CACHE"] = old


@pytest.fixture(scope="session")
def builtin(_private_cache):
    """(world, cloud) of the default built-in world."""
    from ompl_tactical.world import builtin_cloud

    return builtin_cloud()


@pytest.fixture(scope="session")
def demo_run(builtin, tmp_path_factory):
    """(directory, stdout, exit status) of one `ompl-tactical demo` run, shared by the tests of
    its outputs (Table I, the GIS layers, the viewer)."""
    import contextlib
    import io

    from ompl_tactical.cli.main import main

    out = tmp_path_factory.mktemp("demo") / "demo"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["demo", "--out", str(out)])
    return out, buf.getvalue(), code


@pytest.fixture(scope="session")
def builtin_segmented(builtin):
    from ompl_tactical.terrain import segment_cloud

    world, cloud = builtin
    return segment_cloud(cloud, seed=0)


def flat_field(size_xy, walls, n_ground: int, seed: int):
    """A labelled terrain map of flat ground with box obstacles (the tests' small scenes).

    ``walls``: (x0, x1, y0, y1, n_points) boxes of obstacle points 0.3-1.5 m high.
    """
    from ompl_tactical.pointcloud import prepare_cloud
    from ompl_tactical.terrain import build_terrain_map

    rng = np.random.default_rng(seed)
    g = rng.uniform([0, 0], size_xy, (n_ground, 2))
    parts = [np.column_stack([g, np.zeros(len(g))])]
    for x0, x1, y0, y1, n in walls:
        parts.append(np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(0.3, 1.5, n)]))
    labels = np.r_[np.zeros(n_ground), np.ones(sum(w[4] for w in walls))].astype(np.int8)
    return build_terrain_map(prepare_cloud(np.vstack(parts), labels), labels)


@pytest.fixture(scope="session")
def wall_field():
    """60 m x 40 m flat field, a wall across x = 30 that leaves a gap at y in [28, 40]."""
    return flat_field([60, 40], [(29.5, 30.5, 0, 28, 3000)], 40000, 0)


@pytest.fixture(scope="session")
def wall_and_box_field():
    """``wall_field``'s layout plus an 8 m box (a house) at x in [50, 58], y in [2, 10]."""
    return flat_field([60, 40], [(29.5, 30.5, 0, 28, 3000), (50, 58, 2, 10, 3000)], 40000, 0)


@pytest.fixture(scope="session")
def cut_off_field():
    """60 m x 40 m flat field split by a wall across x = 30 from edge to edge."""
    return flat_field([60, 40], [(29.5, 30.5, -1, 41, 4000)], 30000, 1)


#: Hypothesis strategy: random 3-D waypoint sequences (3-25 points, steps up to 50 m).
waypoint_sets = arrays(np.float64, st.tuples(st.integers(3, 25), st.just(3)),
                       elements=st.floats(-50, 50, allow_nan=False)).map(lambda a: np.cumsum(a, axis=0))


def distinct_waypoints(wp) -> bool:
    """No two consecutive waypoints closer than 1 mm (a spline needs distinct knots)."""
    return bool(np.linalg.norm(np.diff(wp, axis=0), axis=1).min() > 1e-3)


def check_frames(frames, tol=1e-9):
    """Every (3, 3) frame is orthonormal and right-handed, to ``tol``."""
    eye = np.einsum("nji,njk->nik", frames, frames)
    assert np.abs(eye - np.eye(3)).max() < tol
    assert np.abs(np.linalg.det(frames) - 1.0).max() < tol  # right-handed


def s_curve():
    """An S: two opposite arcs of radius 20 m joined at an inflection."""
    a = np.linspace(0, np.pi / 2, 40)
    first = np.column_stack([20 * np.sin(a), 20 - 20 * np.cos(a), np.zeros_like(a)])
    second = np.column_stack([40 - 20 * np.cos(a[1:]), 20 + 20 * np.sin(a[1:]), np.zeros_like(a[1:])])
    return np.vstack([first, second])


def shared_file(name: str) -> Path:
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared data folder is not beside the repository)")
    return path


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
