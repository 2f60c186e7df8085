import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.errors import SegmentationError
from ompl_tactical.terrain.ransac import fit_plane_ransac, plane_tilt_deg


def _plane_points(rng, n, normal, d, noise=0.02, span=20.0):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.cross(normal, [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    a, b = rng.uniform(-span, span, (2, n))
    return (a[:, None] * u + b[:, None] * v) - d * normal + rng.normal(0, noise, (n, 1)) * normal


@settings(max_examples=25, deadline=None)
@given(tilt=st.floats(0, 20), az=st.floats(0, 6.28), seed=st.integers(0, 10_000))
def test_recovers_a_tilted_ground_plane(tilt, az, seed):
    rng = np.random.default_rng(seed)
    t = np.deg2rad(tilt)
    n = np.array([np.sin(t) * np.cos(az), np.sin(t) * np.sin(az), np.cos(t)])
    ground = _plane_points(rng, 2000, n, 1.0)
    clutter = rng.uniform([-20, -20, 0], [20, 20, 10], (500, 3))
    plane, inliers = fit_plane_ransac(np.vstack([ground, clutter]), 0.1, 30.0, 100, rng)
    assert plane_tilt_deg(plane.normal, n) < 1.0
    assert inliers[:2000].mean() > 0.99


def test_cone_rejects_a_larger_wall():
    rng = np.random.default_rng(0)
    ground = _plane_points(rng, 1000, [0, 0, 1], 0.0)
    wall = _plane_points(rng, 3000, [1, 0, 0], -5.0)  # x = 5, three times the ground's points
    pts = np.vstack([ground, wall])
    plane, inliers = fit_plane_ransac(pts, 0.1, 20.0, 200, rng)
    assert plane.normal[2] > 0.99
    assert inliers[:1000].all() and inliers[1000:].mean() < 0.05


def test_no_plane_in_cone_reports_best_tilt():
    rng = np.random.default_rng(0)
    wall = _plane_points(rng, 500, [1, 0, 0.2], 0.0, noise=0.0)
    with pytest.raises(SegmentationError, match=r"flattest of 50 RANSAC planes is tilted 78\.\d deg"):
        fit_plane_ransac(wall, 0.1, 15.0, 50, rng)


def test_deterministic_with_seed():
    rng = np.random.default_rng(5)
    pts = np.vstack([_plane_points(rng, 1000, [0, 0.1, 1], 0.0), rng.uniform(-10, 10, (300, 3))])
    a = fit_plane_ransac(pts, 0.1, 30, 50, np.random.default_rng(7))
    b = fit_plane_ransac(pts, 0.1, 30, 50, np.random.default_rng(7))
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[0].normal, b[0].normal)
