"""Benchmark: a 500-waypoint path to trajectory and attitude, sampled every 0.05 s.

Times ``build_trajectory`` (spline, eq. 17 speeds, timing, xi(t), kinematics,
rotation-minimizing frames, Euler angles, steering) for the paper timing and for the
toppra timing, and, as an anchor in the same process, scipy's ``CubicSpline`` fit and
evaluation at the same number of samples alone. Target (issue 4): <= 0.2 s.

    python benchmarks/trajectory.py [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import median_time  # benchmarks/ is on sys.path when run as a script

from ompl_tactical.config import AttitudeConfig, SpeedConfig
from ompl_tactical.trajectory import build_trajectory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(0)
    steps = np.column_stack([rng.uniform(0.5, 1.5, 500), rng.normal(0, 0.3, 500), rng.normal(0, 0.03, 500)])
    wp = np.cumsum(steps, axis=0)
    dist = lambda p: 1.5 + 4 * np.abs(np.sin(p[:, 0] / 25))  # noqa: E731
    speed, att = SpeedConfig(), AttitudeConfig(sample_dt_s=0.05)
    for timing in ("paper", "toppra"):  # load the numba RMF kernel and import toppra, untimed
        build_trajectory(wp, dist, speed, att, timing=timing)
    for timing in ("paper", "toppra"):
        t, traj = median_time(lambda: build_trajectory(wp, dist, speed, att, timing=timing), args.repeats)
        n = len(traj.t)
        chord = np.r_[0, np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))]
        ts, _ = median_time(lambda: CubicSpline(chord, wp, bc_type="natural")(np.linspace(0, chord[-1], n), 1),
                            args.repeats)
        print(f"{timing:7s}: {t:.3f} s for {len(wp)} waypoints -> {n:,} samples ({traj.timing.duration_s:.0f} s "
              f"of driving); target <= 0.2 s; scipy CubicSpline fit + eval alone {ts:.4f} s (x{t / ts:.0f})")


if __name__ == "__main__":
    main()
