import numpy as np
import pytest
from conftest import check_frames as _check_frames
from conftest import distinct_waypoints as _distinct
from conftest import s_curve as _s_curve
from conftest import waypoint_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import AttitudeConfig, SpeedConfig
from ompl_tactical.errors import TrajectoryError
from ompl_tactical.trajectory import (
    CSV_COLUMNS,
    WaypointSpline,
    build_trajectory,
    segment_speeds,
)


@settings(max_examples=40, deadline=None)
@given(wp=waypoint_sets)
def test_spline_is_c2_at_knots(wp):
    """Through the public evaluation only: at every interior knot the value, first and second
    derivatives agree from both sides (up to what the bounded third derivative allows
    over the probe distance); the third derivative may jump; natural ends: r'' = 0."""
    if not _distinct(wp):
        return
    sp = WaypointSpline.through(wp)
    k = sp.knots[1:-1]
    delta = 1e-6 * max(1.0, sp.knots[-1])
    scale = 1.0 + np.abs(wp).max()
    # r''' is constant on each segment: bound the r'' change over [k - d, k + d] by the third
    # derivative on both sides of each knot (a sampled maximum misses short segments)
    jerk = np.maximum(np.abs(sp(k - delta, 3)).max(), np.abs(sp(k + delta, 3)).max()) + 1.0
    for order, bound in ((0, 1e-9 * scale), (1, 1e-7 * scale), (2, 4 * jerk * delta)):
        lo, hi = sp(k - delta, order), sp(k + delta, order)
        if order < 2:  # value and slope: first-order Taylor terms over 2 delta
            bound += 2 * delta * (np.abs(sp(k, order + 1)).max() + 1.0)
        assert np.abs(lo - hi).max() <= bound, (order, np.abs(lo - hi).max(), bound)
    np.testing.assert_allclose(sp(sp.knots), sp.waypoints, atol=1e-9 * scale)
    if len(sp.knots) > 2:
        np.testing.assert_allclose(sp(sp.knots[[0, -1]], 2), 0.0, atol=1e-7 * scale)


def _natural_spline_reference(knots, y, x):
    """The natural cubic spline by its second-derivative moments (an independent oracle):
    h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (slope_i - slope_{i-1}), M_0 = M_K = 0."""
    h = np.diff(knots)
    n = len(knots)
    A = np.zeros((n, n))
    b = np.zeros((n, y.shape[1]))
    A[0, 0] = A[-1, -1] = 1.0
    slope = np.diff(y, axis=0) / h[:, None]
    for i in range(1, n - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        b[i] = 6 * (slope[i] - slope[i - 1])
    M = np.linalg.solve(A, b)
    j = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, n - 2)
    hj, a, c = h[j][:, None], (knots[j + 1] - x)[:, None], (x - knots[j])[:, None]
    return (M[j] * a ** 3 + M[j + 1] * c ** 3) / (6 * hj) + (y[j] / hj - M[j] * hj / 6) * a \
        + (y[j + 1] / hj - M[j + 1] * hj / 6) * c


def test_spline_matches_the_moment_equations_and_arc_length_inverts():
    rng = np.random.default_rng(0)
    wp = np.cumsum(rng.normal(0, 3, (30, 3)), axis=0)
    sp = WaypointSpline.through(wp)
    xi = np.linspace(0, sp.knots[-1], 1000)
    np.testing.assert_allclose(sp(xi), _natural_spline_reference(sp.knots, wp, xi), atol=1e-9)
    # arc length against the length of a dense polyline on the curve
    dense = sp(np.linspace(0, sp.knots[-1], 200001))
    assert sp.length == pytest.approx(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum(), rel=1e-6)
    s = np.linspace(0, sp.length, 777)
    np.testing.assert_allclose(sp.arc_length(sp.xi_at(s)), s, atol=1e-8)
    # a straight line is reproduced exactly, at unit speed in xi
    line = np.outer(np.linspace(0, 10, 7) ** 1.5, [1.0, 2.0, -0.5])
    sl = WaypointSpline.through(line)
    t = np.linspace(0, sl.knots[-1], 300)
    np.testing.assert_allclose(sl(t), np.outer(t, [1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5]), atol=1e-9)


def test_repeated_waypoints_and_straight_lines_give_no_nan():
    wp = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [3, 0, 0.0]])
    traj = build_trajectory(wp, lambda p: np.full(len(p), 4.0))
    assert np.isfinite(traj.table()).all()
    _check_frames(traj.frames)
    assert np.allclose(traj.euler_ypr, 0.0, atol=1e-9)
    with pytest.raises(TrajectoryError, match="at least 2 distinct waypoints"):
        build_trajectory(np.zeros((4, 3)), lambda p: np.ones(len(p)))
    with pytest.raises(TrajectoryError, match=r"shape \(K, 3\)"):
        WaypointSpline.through(np.zeros((4, 2)))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), eta=st.floats(0.1, 2.0))
def test_paper_timing_speed_and_duration(seed, eta):
    rng = np.random.default_rng(seed)
    wp = np.cumsum(np.column_stack([rng.uniform(2, 8, 12), rng.normal(0, 2, 12), rng.normal(0, 0.3, 12)]), axis=0)
    cfg = SpeedConfig(eta_per_s=eta, v_min_mps=0.8, v_max_mps=4.0)
    dist = lambda p: 1.0 + np.abs(p[:, 1])
    traj = build_trajectory(wp, dist, cfg, AttitudeConfig(sample_dt_s=0.01), timing="paper")
    sp = traj.spline
    v = segment_speeds(sp, dist, cfg)
    np.testing.assert_allclose(v, np.clip(eta * dist(sp(sp.knots[:-1])), 0.8, 4.0))  # eq. (17)
    assert traj.timing.duration_s == pytest.approx(float(np.sum(sp.segment_lengths / v)), rel=1e-9)
    # |dr/dt| within 1 % of the commanded V away from the joints
    t_knot = np.r_[0.0, np.cumsum(sp.segment_lengths / v)]
    away = np.min(np.abs(traj.t[:, None] - t_knot[None, :]), axis=1) > 0.05
    seg = np.clip(np.searchsorted(t_knot, traj.t, side="right") - 1, 0, len(v) - 1)
    pos = traj.position
    num_speed = np.linalg.norm(np.gradient(pos, traj.t, axis=0), axis=1)
    ok = away & (np.arange(len(traj.t)) > 0) & (np.arange(len(traj.t)) < len(traj.t) - 1)
    assert np.all(np.abs(num_speed[ok] / v[seg[ok]] - 1) < 0.01)
    assert np.all(np.abs(traj.speed / v[seg] - 1) < 1e-6)


def test_toppra_respects_limits():
    wp = _s_curve()
    cfg = SpeedConfig(eta_per_s=1.0, v_min_mps=1.0, v_max_mps=6.0, a_long_max_mps2=1.0, a_lat_max_mps2=1.0)
    dist = lambda p: np.full(len(p), 5.0)
    paper = build_trajectory(wp, dist, cfg, timing="paper")
    top = build_trajectory(wp, dist, cfg, timing="toppra")
    assert top.timing.duration_s > paper.timing.duration_s  # starts and stops at rest, slows in turns
    assert top.speed.max() <= 5.0 * 1.01  # eq. (17): eta * d2 = 5 m/s
    a_lat = top.speed ** 2 * top.curvature
    assert a_lat.max() <= 1.0 * 1.05
    assert np.abs(top.timing.a_tangential).max() <= 1.0 * 1.01
    assert top.speed[0] < 0.1 and top.speed[-1] < 0.1


def test_csv_columns_and_terrain_frame(tmp_path):
    wp = np.column_stack([np.linspace(0, 30, 10), np.zeros(10), np.linspace(0, 3, 10)])
    normal = lambda xy: np.tile([-0.1, 0.0, 1.0], (len(xy), 1)) / np.sqrt(1.01)
    traj = build_trajectory(wp, lambda p: np.full(len(p), 3.0), attitude=AttitudeConfig(frame="terrain"),
                            terrain_normal=normal)
    _check_frames(traj.frames)
    yaw, pitch, roll = traj.euler_ypr.T
    assert np.allclose(pitch, -np.arctan(0.1), atol=1e-6)  # nose up on a 0.1 grade
    path = traj.to_csv(tmp_path / "trajectory.csv", offset_m=np.array([1000.0, 0, 0]))
    header = path.read_text().splitlines()[0]
    assert header == ",".join(CSV_COLUMNS)
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data[0, 1] == pytest.approx(1000.0)
    with pytest.raises(TrajectoryError, match="needs the terrain mesh"):
        build_trajectory(wp, lambda p: np.ones(len(p)), attitude=AttitudeConfig(frame="terrain"))




def test_drivability_measures(wall_field):
    """Known answers: a straight line 5 m from the wall's cells keeps exactly 5 m of clearance, no
    curvature or steering, and stays in the corridor; a line through the wall leaves it."""
    from ompl_tactical.config import VehicleConfig
    from ompl_tactical.terrain import TraversabilityMap
    from ompl_tactical.trajectory.drivability import drivability

    layer = TraversabilityMap.from_terrain_map(wall_field, VehicleConfig())
    blocked = wall_field.voxels.blocked
    wall_x = wall_field.voxels.grid.centres()[blocked][:, 0].min() - 0.5 * wall_field.voxels.cell_m
    line = np.column_stack([np.full(30, wall_x - 5.0), np.linspace(5, 20, 30), np.zeros(30)])
    d = drivability(build_trajectory(line, lambda p: np.full(len(p), 5.0)), layer, blocked)
    assert d["samples_outside_corridor"] == 0 and d["min_clearance_m"] == pytest.approx(5.0, abs=1e-6)
    assert d["max_curvature_per_m"] < 1e-6 and d["max_steering_deg"] < 1e-3 and d["max_lateral_accel_mps2"] < 1e-6
    across = np.column_stack([np.linspace(20, 40, 30), np.full(30, 10.0), np.zeros(30)])
    d = drivability(build_trajectory(across, lambda p: np.full(len(p), 5.0)), layer, blocked)
    assert d["samples_outside_corridor"] > 0 and d["min_clearance_m"] == 0.0


def test_spline_is_c2_next_to_a_short_segment():
    """Regression (CI, hypothesis): a 4 mm segment between unit ones has a large r''' that a
    sampled maximum missed; the knot-wise bound holds."""
    steps = np.array([[1, 1, 1], [0, 1, 1], [1, 1, 1], [1, 1, 1], [0, 0.00390625, 0],
                      [1, 1, 1], [1, 1, 1], [1, 1, 1]], dtype=float)
    test_spline_is_c2_at_knots.hypothesis.inner_test(wp=np.cumsum(steps, axis=0))


def test_toppra_brakes_from_the_start_speed_when_the_caps_drop():
    """An online replan at 5 m/s onto a path whose eq. (17) cap is 1.5 m/s: the speed starts at
    5 m/s and falls at a_long (no jump), then keeps the cap; a path shorter than the braking
    distance ends at the speed braking reaches."""
    from ompl_tactical.trajectory.spline import WaypointSpline
    from ompl_tactical.trajectory.timing import toppra_timing

    cfg = SpeedConfig()
    sp = WaypointSpline.through(np.column_stack([np.linspace(0, 50, 26), np.zeros(26), np.zeros(26)]))
    a = toppra_timing(sp, np.full(25, 1.5), cfg, 0.05, v_start_mps=5.0)
    assert a.v[0] == pytest.approx(5.0)
    assert (np.abs(np.diff(a.v)) / np.diff(a.t)).max() <= cfg.a_long_max_mps2 * (1 + 1e-6)
    braked = a.s > (5.0 ** 2 - 1.5 ** 2) / (2 * 0.9 * cfg.a_long_max_mps2) + 0.5
    assert a.v[braked].max() <= 1.5 + 1e-6
    short = WaypointSpline.through(np.column_stack([np.linspace(0, 1.5, 4), np.zeros(4), np.zeros(4)]))
    b = toppra_timing(short, np.full(3, 5.0), cfg, 0.05, v_start_mps=2.5)
    assert b.v[0] == pytest.approx(2.5) and b.v[-1] > 1.0
    assert (np.abs(np.diff(b.v)) / np.diff(b.t)).max() <= cfg.a_long_max_mps2 * (1 + 1e-6)
