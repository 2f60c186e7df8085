"""What an online drive is worth: the fields of simulate.json (the CLI writes the files)."""

from __future__ import annotations

import numpy as np

from .._polyline import polyline_length
from ..trajectory.drivability import limit_measures
from ..world.exposure import ExposureMeter
from .loop import STAGES, DriveResult, GuidanceLoop

__all__ = ["drive_summary", "stage_percentiles"]


def stage_percentiles(result: DriveResult) -> dict:
    """p50, p95 and max seconds per stage and for the whole cycle (the stages the drive had: the
    prior's only for a covert mission)."""
    if not result.cycles:
        return {}
    stages = [k for k in STAGES if any(k in c.seconds for c in result.cycles)]
    sec = np.array([[c.seconds.get(k, 0.0) for k in stages] for c in result.cycles])
    out = {}
    for name, col in [*zip(stages, sec.T), ("cycle", sec.sum(axis=1))]:
        out[name] = {"p50": round(float(np.percentile(col, 50)), 4), "p95": round(float(np.percentile(col, 95)), 4),
                     "max": round(float(col.max()), 4)}
    return out


def driven_drivability(table: np.ndarray, config) -> dict:
    """What the drive asked of the vehicle, from the driven rows (trajectory.csv columns), measured
    as a trajectory is (:func:`~ompl_tactical.trajectory.drivability.limit_measures`; replanning
    joints included); the turn curvature is tan(steering) / wheelbase."""
    t, v, steer = table[:, 0], table[:, 7], table[:, 11]
    return limit_measures(t, v, np.tan(steer) / config.attitude.wheelbase_m, steer)


def drive_summary(result: DriveResult, loop: GuidanceLoop, full_map_path: np.ndarray | None,
                  exposure: ExposureMeter | None = None) -> dict:
    """The fields of ``simulate.json`` (see the README)."""
    xyz = result.driven_xyz()
    pct = stage_percentiles(result)
    out = {
        "mission": loop.config.name,
        "status": result.status.value,
        "message": result.message,
        "reached_goal": result.reached_goal,
        "collisions": result.collisions,
        "cycles": len(result.cycles),
        "replans": int(sum(c.planned for c in result.cycles)),
        "driven_length_m": round(polyline_length(xyz), 3),
        "driven_time_s": round(float(result.driven_table()[-1, 0]), 3) if len(xyz) else 0.0,
        "planned_length_full_map_m": None if full_map_path is None else round(polyline_length(full_map_path), 3),
        "cycle_time_p50_s": pct.get("cycle", {}).get("p50"),
        "cycle_time_p95_s": pct.get("cycle", {}).get("p95"),
        "stage_seconds": pct,
        "map_points_final": int(loop.map.points_total),
        "mean_obstacle_distance_m": round(loop.true_obstacle_distance(xyz), 3) if len(xyz) > 1 else None,
        "exposure_share": None,
        "exposure_mean_observers": None,
        "kinematics": loop.config.planner.kinematics,
        "kinematic_fallbacks": loop.kinematic_fallbacks,
        "reference_samples_failing": loop.trajectory_failures,
        "drivability": driven_drivability(result.driven_table(), loop.config) if len(xyz) > 1 else None,
    }
    if exposure is not None and len(xyz) > 1:
        out.update(exposure(xyz).as_dict())
    return out
