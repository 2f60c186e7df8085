r"""Timing along the spline: the paper's constant speed per segment, or toppra.

Paper timing (eqs. 12-17). On segment i, starting at knot :math:`\bar\xi_i`, the speed is
:math:`V_i = \mathrm{sat}(\eta\, d_2(r(\bar\xi_i), \mathcal{O}), V_{min}, V_{max})` (eq. 17);
the segment takes :math:`L_i / V_i`; within it :math:`L(\xi(t)) = L(\bar\xi_i) + V_i (t - t_i)`,
which is eq. (16) integrated, and :math:`\xi(t)` follows by inverting the arc length.
The speed jumps at the joints, which asks for an unbounded acceleration.

toppra timing. The same eq. (17) speed becomes a path-dependent bound on the speed along
the arc length s, tightened by the lateral limit :math:`v^2 \kappa(s) \le a_{lat}`
(:math:`v \le \sqrt{a_{lat}/\kappa}`); the longitudinal acceleration :math:`\ddot s` is
bounded by :math:`a_{long}`. toppra (time-optimal path parametrisation by reachability
analysis) solves this one-degree-of-freedom problem, the "joint" being s itself.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config import SpeedConfig
from ..errors import TrajectoryError
from .spline import WaypointSpline

__all__ = ["ArcTiming", "segment_speeds", "paper_timing", "toppra_timing"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArcTiming:
    """Arc length, speed and tangential acceleration sampled in time."""

    method: str
    t: np.ndarray  # (n,) s
    s: np.ndarray  # (n,) m
    v: np.ndarray  # (n,) m/s, along the path
    a_tangential: np.ndarray  # (n,) m/s^2 (0 inside a paper-timing segment)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])


def segment_speeds(spline: WaypointSpline, distance: Callable[[np.ndarray], np.ndarray],
                   cfg: SpeedConfig) -> np.ndarray:
    """Eq. (17) per segment: sat(eta * d2(r(xi_i), O), Vmin, Vmax), (K-1,) m/s."""
    d = distance(spline(spline.knots[:-1]))
    return np.clip(cfg.eta_per_s * d, cfg.v_min_mps, cfg.v_max_mps)


def paper_timing(spline: WaypointSpline, speeds: np.ndarray, dt: float) -> ArcTiming:
    """Constant speed ``speeds[i]`` on segment i, sampled every ``dt`` seconds (and at the end)."""
    speeds = np.asarray(speeds, float)
    if speeds.shape != spline.segment_lengths.shape or not (speeds > 0).all():
        raise TrajectoryError(f"`speeds` must be {len(spline.segment_lengths)} positive values")
    seg_t = spline.segment_lengths / speeds
    t_knot = np.r_[0.0, np.cumsum(seg_t)]
    t = np.arange(0.0, t_knot[-1], dt)
    t = np.r_[t, t_knot[-1]] if t_knot[-1] - t[-1] > 1e-9 else t
    seg = np.clip(np.searchsorted(t_knot, t, side="right") - 1, 0, len(speeds) - 1)
    s = spline.cumulative[seg] + speeds[seg] * (t - t_knot[seg])
    return ArcTiming("paper", t, np.minimum(s, spline.length), speeds[seg], np.zeros_like(t))


def _curvature_at(spline: WaypointSpline, xi: np.ndarray) -> np.ndarray:
    d1, d2 = spline(xi, 1), spline(xi, 2)
    return np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(np.linalg.norm(d1, axis=1), 1e-12) ** 3


def _interval_max(values_fine: np.ndarray, s_fine: np.ndarray, ss: np.ndarray) -> np.ndarray:
    """(len(ss),) the largest of ``values_fine`` on the grid intervals next to each grid point."""
    seg = np.clip(np.searchsorted(ss, s_fine, side="right") - 1, 0, len(ss) - 2)
    per = np.zeros(len(ss) - 1)
    np.maximum.at(per, seg, values_fine)
    out = np.empty(len(ss))
    out[0] = per[0]
    out[-1] = per[-1]
    out[1:-1] = np.maximum(per[:-1], per[1:])
    return out


def toppra_timing(spline: WaypointSpline, speeds: np.ndarray, cfg: SpeedConfig, dt: float,
                  grid_step_m: float = 0.5, distance: Callable[[np.ndarray], np.ndarray] | None = None,
                  v_start_mps: float = 0.0) -> ArcTiming:
    r"""Time-optimal timing under the eq. (17) speed bound and acceleration limits (toppra).

    The speed bound at each toppra grid point (at most ``grid_step_m`` apart, every knot and
    segment midpoint included) is the smallest of: the segment's eq. (17) speed ``speeds``;
    eq. (17) at the point itself when ``distance`` (d2 of (N, 3) points) is given; and
    :math:`\sqrt{a_{lat}/\kappa}` with the largest curvature of the two grid intervals
    beside the point (sampled four times finer), so that between grid points, where
    toppra's speed is monotone, :math:`v^2\kappa \le a_{lat}` still holds. The drive
    starts at ``v_start_mps`` and ends at rest; where a cap near the start is below what
    braking at ``a_long_max_mps2`` from the start speed reaches (an online replan on a map
    that has just shown a closer obstacle), the braking curve replaces the cap there: speed
    stays continuous and the deceleration within the limit; a path shorter than the braking
    distance ends at the speed braking reaches (the online loop replans before then).
    """
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    length = spline.length
    n_grid = max(int(np.ceil(length / grid_step_m)), 2) + 1
    mids = 0.5 * (spline.cumulative[:-1] + spline.cumulative[1:])
    ss = np.unique(np.r_[np.linspace(0.0, length, n_grid), spline.cumulative, mids])
    ss = ss[np.r_[True, np.diff(ss) > 1e-6]]
    xi = spline.xi_at(ss)
    s_fine = np.linspace(0.0, length, 4 * len(ss))
    kappa = _interval_max(_curvature_at(spline, spline.xi_at(s_fine)), s_fine, ss)
    seg = spline.segment_of(xi)
    cap = np.asarray(speeds, float)[seg]
    if distance is not None:
        cap = np.minimum(cap, np.clip(cfg.eta_per_s * distance(spline(xi)), cfg.v_min_mps, cfg.v_max_mps))
    v_bound = np.minimum(cap, np.sqrt(cfg.a_lat_max_mps2 / np.maximum(kappa, 1e-9)))
    v_bound = np.maximum(v_bound, 1e-3)
    v_start = float(max(v_start_mps, 0.0))
    if v_start > 0.0:  # no vehicle sheds speed faster than a_long: the braking curve lifts the caps it cannot meet
        # (a tenth gentler than the limit: toppra needs room to follow it)
        v_bound = np.maximum(v_bound, np.sqrt(np.maximum(v_start ** 2 - 1.8 * cfg.a_long_max_mps2 * ss, 0.0)))

    def vlim(s):
        v = float(np.interp(s, ss, v_bound))
        return np.array([[-v, v]])

    path = ta.SplineInterpolator(ss, ss.reshape(-1, 1))
    cons = [constraint.JointVelocityConstraintVarying(vlim),
            constraint.JointAccelerationConstraint(np.array([[-cfg.a_long_max_mps2, cfg.a_long_max_mps2]]))]
    instance = algo.TOPPRA(cons, path, gridpoints=ss, parametrizer="ParametrizeConstAccel")
    traj = instance.compute_trajectory(v_start, 0.0)
    if traj is None and v_start > 0.0:  # a path shorter than the braking distance: end where braking gets to
        traj = instance.compute_trajectory(v_start, float(np.sqrt(max(v_start ** 2 - 1.8 * cfg.a_long_max_mps2
                                                                      * length, 0.0))) + 1e-3)
    while traj is None and v_start > 0.05:  # too fast to brake for what is ahead: start slower
        v_start *= 0.5
        traj = instance.compute_trajectory(v_start, 0.0)
    if traj is None:
        raise TrajectoryError("toppra found no feasible timing for the speed and acceleration limits "
                              f"(start speed {v_start:.2f} m/s, path {length:.1f} m)")
    duration = float(traj.duration)
    t = np.arange(0.0, duration, dt)
    t = np.r_[t, duration] if duration - t[-1] > 1e-9 else t
    s = np.clip(traj(t).reshape(-1), 0.0, length)
    v = np.maximum(traj(t, 1).reshape(-1), 0.0)
    a = traj(t, 2).reshape(-1)
    return ArcTiming("toppra", t, s, v, a)
