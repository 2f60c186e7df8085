"""Attitude along a trajectory: frames (Frenet-Serret, RMF, terrain-aligned), Euler angles."""

import numpy as np
import pytest
from conftest import check_frames as _check_frames
from conftest import distinct_waypoints as _distinct
from conftest import s_curve as _s_curve
from conftest import waypoint_sets
from hypothesis import given, settings

from ompl_tactical.attitude import (
    euler_321,
    frame_roll_rate,
    frenet_serret,
    rotation_minimizing,
    terrain_aligned,
)
from ompl_tactical.config import AttitudeConfig
from ompl_tactical.trajectory import (
    WaypointSpline,
    build_trajectory,
)


@settings(max_examples=40, deadline=None)
@given(wp=waypoint_sets)
def test_frames_orthonormal_right_handed(wp):
    if not _distinct(wp):
        return
    sp = WaypointSpline.through(wp)
    xi = np.linspace(0, sp.knots[-1], 400)
    d1, d2, d3 = sp(xi, 1), sp(xi, 2), sp(xi, 3)
    fs, curv, tors = frenet_serret(d1, d2, d3)
    _check_frames(fs)
    rmf = rotation_minimizing(sp(xi), d1 / np.linalg.norm(d1, axis=1, keepdims=True))
    _check_frames(rmf)
    normals = np.column_stack([np.sin(xi / 7) * 0.2, np.zeros_like(xi), np.ones_like(xi)])
    _check_frames(terrain_aligned(d1, normals))
    assert np.isfinite(curv).all() and np.isfinite(tors).all()


def test_rmf_does_not_roll_where_frenet_flips():
    wp = _s_curve()
    traj = build_trajectory(wp, lambda p: np.full(len(p), 2.0), attitude=AttitudeConfig(frame="rmf"))
    sp = traj.spline
    d1, d2, d3 = sp(traj.xi, 1), sp(traj.xi, 2), sp(traj.xi, 3)
    fs, _, _ = frenet_serret(d1, d2, d3)
    fs_roll = frame_roll_rate(fs, traj.s)
    rmf_roll = frame_roll_rate(traj.frames, traj.s)
    assert np.abs(rmf_roll).max() < 1e-3
    assert np.abs(fs_roll).max() > 1.0  # the normal flips at the inflection: a jump of pi in roll
    # the flip is at the inflection, half way along
    assert abs(traj.s[np.argmax(np.abs(fs_roll))] - traj.s[-1] / 2) < 3.0
    # a level S: the RMF keeps the vehicle level and its yaw follows the tangent
    yaw, pitch, roll = traj.euler_ypr.T
    assert np.abs(roll).max() < 1e-6 and np.abs(pitch).max() < 1e-6
    tang = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    np.testing.assert_allclose(np.cos(yaw), tang[:, 0], atol=1e-9)
    # steering: left on the first arc (kappa_z = +1/20), right on the second
    n = len(traj.t)
    assert traj.steering[n // 8] == pytest.approx(np.arctan(2.0 / 20.0), rel=0.05)
    assert traj.steering[7 * n // 8] == pytest.approx(-np.arctan(2.0 / 20.0), rel=0.05)


def test_euler_321_round_trip():
    from scipy.spatial.transform import Rotation

    ypr = np.array([[0.3, -0.2, 0.1], [-2.0, 0.4, -0.5]])
    frames = Rotation.from_euler("ZYX", ypr).as_matrix()
    np.testing.assert_allclose(euler_321(frames), ypr, atol=1e-12)
