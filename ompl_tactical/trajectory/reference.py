r"""The reference trajectory: position, velocity, attitude and steering sampled in time.

Waypoints -> C2 spline (eqs. 6-9) -> timing (eq. 17, paper or toppra) -> :math:`\xi(t)`
(eq. 16) -> kinematics -> frames (Algorithm 2 by default) -> Euler angles and steering.

With :math:`\dot\xi = v / \|r'\|` (eq. 15) and
:math:`\ddot\xi = (a_t - \langle r', r''\rangle \dot\xi^2 / \|r'\|) / \|r'\|`, the velocity
is :math:`r' \dot\xi` and the acceleration :math:`r'' \dot\xi^2 + r' \ddot\xi`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..attitude import (
    body_z_curvature,
    euler_321,
    frame_roll_rate,
    frenet_serret,
    rotation_minimizing,
    steering_angle,
    terrain_aligned,
)
from ..config import AttitudeConfig, SpeedConfig
from ..errors import TrajectoryError
from .spline import WaypointSpline
from .timing import ArcTiming, paper_timing, segment_speeds, toppra_timing

__all__ = ["Trajectory", "build_trajectory", "CSV_COLUMNS", "timing_summary"]

#: Columns of trajectory.csv (SI units: s, m, m/s, rad, 1/m, rad/m).
CSV_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "speed", "roll", "pitch", "yaw", "steering",
               "curvature", "frame_roll_rate")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled reference trajectory (local metres; ``frames`` columns are body x, y, z in I).

    ``curvature`` is the space curve's (eq. 20, bumps of the ground included);
    ``turn_curvature`` the signed curvature about the body z axis (left > 0), what the
    steering realises (``steering = atan(wheelbase x turn_curvature)``) and what a turning
    radius bounds.
    """

    t: np.ndarray
    s: np.ndarray
    xi: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    frames: np.ndarray
    euler_ypr: np.ndarray
    steering: np.ndarray
    yaw_rate: np.ndarray
    curvature: np.ndarray
    turn_curvature: np.ndarray
    torsion: np.ndarray
    frame_roll_rate: np.ndarray
    timing: ArcTiming
    frame: str
    spline: WaypointSpline

    @property
    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity, axis=1)

    def summary(self) -> dict:
        return timing_summary(self)

    def table(self, offset_m: np.ndarray | None = None) -> np.ndarray:
        """(n, 14) array in :data:`CSV_COLUMNS` order; positions shifted by ``offset_m``."""
        pos = self.position + (0.0 if offset_m is None else np.asarray(offset_m))
        yaw, pitch, roll = self.euler_ypr.T
        return np.column_stack([self.t, pos, self.velocity, self.speed, roll, pitch, yaw, self.steering,
                                self.curvature, self.frame_roll_rate])

    def to_csv(self, path: str | Path, offset_m: np.ndarray | None = None) -> Path:
        """Write trajectory.csv atomically (SI units; positions + ``offset_m``)."""
        path = Path(path)
        with atomic_path(path) as tmp:
            np.savetxt(tmp, self.table(offset_m), delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                       fmt="%.6f")
        return path


def timing_summary(traj: Trajectory) -> dict:
    """Duration, speeds and accelerations of a trajectory, for ``summary.json``."""
    a = np.linalg.norm(traj.acceleration, axis=1)
    sp = traj.speed
    out = {"timing": traj.timing.method, "duration_s": round(traj.timing.duration_s, 3),
           "max_speed_mps": round(float(sp.max()), 4), "min_speed_mps": round(float(sp.min()), 4),
           "max_accel_mps2": round(float(a.max()), 4)}
    if traj.timing.method == "paper" and len(traj.t) > 1:
        jumps = np.abs(np.diff(traj.timing.v))
        out["max_speed_jump_mps"] = round(float(jumps.max()), 4)
    return out


def build_trajectory(waypoints: np.ndarray, distance: Callable[[np.ndarray], np.ndarray],
                     speed: SpeedConfig | None = None, attitude: AttitudeConfig | None = None,
                     terrain_normal: Callable[[np.ndarray], np.ndarray] | None = None,
                     timing: str | None = None, v_start_mps: float = 0.0,
                     end_headings: tuple[float, float] | None = None) -> Trajectory:
    """Trajectory through ``waypoints`` (K, 3); ``distance`` is d2(., O) for eq. (17).

    ``timing`` ('toppra' | 'paper') defaults to ``speed.timing``; ``attitude.frame``
    'terrain' needs ``terrain_normal`` (xy -> unit normals). toppra timing caps the speed by
    eq. (17) at every point (``distance``) and starts at ``v_start_mps``; ``end_headings``
    (radians) clamps the spline's end tangents (a kinematic plan's headings).
    """
    speed = speed or SpeedConfig()
    attitude = attitude or AttitudeConfig()
    spline = WaypointSpline.through(waypoints, *(end_headings or (None, None)))
    v_seg = segment_speeds(spline, distance, speed)
    method = timing or speed.timing
    if method == "paper":
        arc = paper_timing(spline, v_seg, attitude.sample_dt_s)
    elif method == "toppra":
        arc = toppra_timing(spline, v_seg, speed, attitude.sample_dt_s, distance=distance, v_start_mps=v_start_mps)
    else:
        raise TrajectoryError(f"`timing` must be 'paper' or 'toppra', got {method!r}")
    xi = spline.xi_at(arc.s)
    d1, d2, d3 = spline(xi, 1), spline(xi, 2), spline(xi, 3)
    sp = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
    xid = arc.v / sp
    tang = d1 / sp[:, None]
    xidd = (arc.a_tangential - np.einsum("ij,ij->i", d1, d2) / sp * xid ** 2) / sp
    vel = d1 * xid[:, None]
    acc = d2 * (xid ** 2)[:, None] + d1 * xidd[:, None]
    fs_frames, curvature, torsion = frenet_serret(d1, d2, d3)
    pos = spline(xi)
    if attitude.frame == "rmf":
        frames = rotation_minimizing(pos, tang)
    elif attitude.frame == "frenet":
        frames = fs_frames
    else:
        if terrain_normal is None:
            raise TrajectoryError("attitude frame 'terrain' needs the terrain mesh's normals")
        frames = terrain_aligned(tang, terrain_normal(pos[:, :2]))
    kvec = (d2 - tang * np.einsum("ij,ij->i", d2, tang)[:, None]) / (sp ** 2)[:, None]  # dT/ds
    kz = body_z_curvature(kvec, frames)
    return Trajectory(t=arc.t, s=arc.s, xi=xi, position=pos, velocity=vel, acceleration=acc, frames=frames,
                      euler_ypr=euler_321(frames), steering=steering_angle(kz, attitude.wheelbase_m),
                      yaw_rate=kz * arc.v, curvature=curvature, turn_curvature=kz, torsion=torsion,
                      frame_roll_rate=frame_roll_rate(frames, arc.s), timing=arc, frame=attitude.frame,
                      spline=spline)
