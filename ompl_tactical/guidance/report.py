"""What an online drive is worth: simulate.json, drive.csv, drive.png and drive.gif."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic_write import atomic_path
from ..trajectory.reference import CSV_COLUMNS
from ..world.exposure import ExposureMeter
from .loop import STAGES, DriveResult, GuidanceLoop

__all__ = ["drive_summary", "write_drive", "stage_percentiles"]


def stage_percentiles(result: DriveResult) -> dict:
    """p50, p95 and max seconds per stage and for the whole cycle."""
    if not result.cycles:
        return {}
    sec = np.array([[c.seconds.get(k, 0.0) for k in STAGES] for c in result.cycles])
    out = {}
    for name, col in [*zip(STAGES, sec.T), ("cycle", sec.sum(axis=1))]:
        out[name] = {"p50": round(float(np.percentile(col, 50)), 4), "p95": round(float(np.percentile(col, 95)), 4),
                     "max": round(float(col.max()), 4)}
    return out


def _length(xyz: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()) if len(xyz) > 1 else 0.0


def drive_summary(result: DriveResult, loop: GuidanceLoop, full_map_path: np.ndarray | None,
                  exposure: ExposureMeter | None = None) -> dict:
    """The fields of ``simulate.json`` (see the README)."""
    xyz = result.driven_xyz()
    pct = stage_percentiles(result)
    out = {
        "mission": loop.config.name,
        "status": result.status,
        "message": result.message,
        "reached_goal": result.reached_goal,
        "collisions": result.collisions,
        "cycles": len(result.cycles),
        "replans": int(sum(c.planned for c in result.cycles)),
        "driven_length_m": round(_length(xyz), 3),
        "driven_time_s": round(float(result.driven_table()[-1, 0]), 3) if len(xyz) else 0.0,
        "planned_length_full_map_m": None if full_map_path is None else round(_length(full_map_path), 3),
        "cycle_time_p50_s": pct.get("cycle", {}).get("p50"),
        "cycle_time_p95_s": pct.get("cycle", {}).get("p95"),
        "stage_seconds": pct,
        "map_points_final": int(loop.map.points_total),
        "mean_obstacle_distance_m": round(loop.true_obstacle_distance(xyz), 3) if len(xyz) > 1 else None,
        "exposure_share": None,
        "exposure_mean_observers": None,
    }
    if exposure is not None and len(xyz) > 1:
        out.update(exposure(xyz).as_dict())
    return out


def write_drive(out: Path, result: DriveResult, loop: GuidanceLoop, summary: dict,
                full_map_path: np.ndarray | None, gif: bool = True) -> list[Path]:
    """Write simulate.json, drive.csv, drive.png and (unless ``gif`` is False) drive.gif."""
    from ..plots.drive_plot import animate_drive, plot_drive

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w = loop.world.config
    written = []
    with atomic_path(out / "drive.csv") as tmp:
        np.savetxt(tmp, result.driven_table(), delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                   fmt="%.6f")
    written.append(out / "drive.csv")
    title = f"{loop.config.name or 'mission'}: online drive ({result.status.replace('_', ' ')})"
    written.append(plot_drive(loop.map.seen, loop.map.occupied, w.size_m, result.driven_xyz()[:, :2],
                              full_map_path, w.start_xy_m, w.goal_xy_m, w.goal_radius_m, out / "drive.png",
                              title=title))
    if gif and result.snapshots:
        written.append(animate_drive(result.snapshots, w.size_m, w.goal_xy_m, w.goal_radius_m, out / "drive.gif",
                                     title=loop.config.name or "online drive"))
    with atomic_path(out / "simulate.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2))
    written.append(out / "simulate.json")
    return written
