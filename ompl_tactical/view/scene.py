"""``scene.npz``: what the viewer needs of a run beyond its CSVs, written by ``plan``, ``demo``
and ``simulate``.

Plain arrays and one JSON string (no pickles: ``np.load(..., allow_pickle=False)``), in the
local metric frame, with the frame to go back to the input's coordinates:

=================== ================ ===============================================
array               shape, type      content
=================== ================ ===============================================
meta                str (JSON)       version, kind, source, crs, missions (name and
                                     CSV files), start, goal, goal radius
offset, unit_scale  (3,), ()         native = local / unit_scale + offset
ground_origin       (2,)             lower-left corner of the ground grid, metres
ground_cell_m       ()               its cell size
ground_z            (h, w) float32   ground height, metres (NaN: none known)
obstacles           (M, 3) float32   obstacle points (at most :data:`MAX_SCENE_POINTS`)
snap_cycle          (F,) int32       simulate only: the cycle of each snapshot
snap_map            (F, h', w') u8   0 unseen, 1 seen ground, 2 seen obstacle
snap_cell_m         ()               the snapshot grid's cell size (origin 0, 0)
snap_vehicle        (F, 2)           the vehicle at each snapshot
snap_plan, snap_plan_ptr (P, 2), (F+1,) the plan at each snapshot (CSR rows)
=================== ================ ===============================================
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import OutputError

__all__ = ["Scene", "write_scene", "read_scene", "sample_mesh_surface", "SCENE_FILE", "SCENE_VERSION", "MAX_SCENE_POINTS"]

SCENE_FILE = "scene.npz"
SCENE_VERSION = 1
#: The most obstacle points a scene keeps (the viewer draws at most 2 M points in all).
MAX_SCENE_POINTS = 1_000_000
#: The largest side of the stored ground grid, cells.
MAX_GROUND_SIDE = 1000


@dataclass(eq=False)
class Scene:
    """A run's scene (see the module docstring); arrays in local metres."""

    kind: str
    source: str
    ground_origin: np.ndarray
    ground_cell_m: float
    ground_z: np.ndarray
    obstacles: np.ndarray
    missions: list[dict]
    start: np.ndarray
    goal: np.ndarray
    goal_radius_m: float
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    unit_scale: float = 1.0
    crs: str | None = None
    snapshots: dict | None = None


def _ground(grid, ground: np.ndarray, known: np.ndarray | None):
    z = np.where(known, ground, np.nan) if known is not None else np.asarray(ground, float)
    k = max(1, int(np.ceil(max(z.shape) / MAX_GROUND_SIDE)))
    return np.asarray(grid.origin, float), grid.cell_m * k, z[::k, ::k].astype(np.float32)


def write_scene(directory: str | Path, kind: str, frame, grid, ground: np.ndarray, known: np.ndarray | None,
                obstacles: np.ndarray, missions: list[dict], start, goal, goal_radius_m: float,
                snapshots: list | None = None, snapshot_cell_m: float | None = None, seed: int = 0) -> Path:
    """Write ``directory/scene.npz``. ``missions``: ``{"name", "path", "trajectory"}`` with the CSV
    files relative to ``directory``; ``snapshots``: the guidance loop's (cycle, seen, occupied,
    plan xy, vehicle xy) tuples (simulate), on a grid of ``snapshot_cell_m`` cells from (0, 0)."""
    origin, cell, z = _ground(grid, ground, known)
    obs = np.asarray(obstacles, np.float64).reshape(-1, 3)
    if len(obs) > MAX_SCENE_POINTS:
        obs = obs[np.sort(np.random.default_rng(seed).choice(len(obs), MAX_SCENE_POINTS, replace=False))]
    meta = {"version": SCENE_VERSION, "kind": kind, "source": frame.source, "crs": frame.crs,
            "missions": missions, "start": [float(v) for v in np.asarray(start, float).ravel()],
            "goal": [float(v) for v in np.asarray(goal, float).ravel()], "goal_radius_m": float(goal_radius_m)}
    arrays = dict(meta=np.array(json.dumps(meta)), offset=frame.offset, unit_scale=np.float64(frame.unit_scale),
                  ground_origin=origin, ground_cell_m=np.float64(cell), ground_z=z, obstacles=obs.astype(np.float32))
    if snapshots:
        maps = np.stack([(s[1].astype(np.uint8) + (s[1] & s[2])).astype(np.uint8) for s in snapshots])
        plans = [np.asarray(s[3], float).reshape(-1, 2) for s in snapshots]
        arrays.update(snap_cycle=np.array([s[0] for s in snapshots], np.int32), snap_map=maps,
                      snap_vehicle=np.array([s[4][:2] for s in snapshots], float),
                      snap_plan=np.concatenate(plans) if plans else np.zeros((0, 2)),
                      snap_plan_ptr=np.r_[0, np.cumsum([len(p) for p in plans])].astype(np.int64))
        if not (snapshot_cell_m and snapshot_cell_m > 0):
            raise OutputError(f"snapshots need their grid's cell size, got {snapshot_cell_m!r}")
        arrays["snap_cell_m"] = np.float64(snapshot_cell_m)
    path = Path(directory) / SCENE_FILE
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)
    return path


def read_scene(directory: str | Path) -> Scene:
    """Read ``directory/scene.npz``; :class:`OutputError` naming the file when it is missing,
    not a scene, from another version, or damaged."""
    path = Path(directory) / SCENE_FILE
    if not path.is_file():
        raise OutputError(f"{path}: not found: RUN_DIR must be a directory written by `ompl-tactical plan`, "
                          "`demo` or `simulate`")
    try:
        with path.open("rb") as fh, np.load(fh, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
        meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, AttributeError, TypeError) as exc:
        raise OutputError(f"{path}: not a readable scene file ({type(exc).__name__}: {exc})") from None
    if meta.get("version") != SCENE_VERSION:
        raise OutputError(f"{path}: scene version {meta.get('version')!r}, this viewer reads version {SCENE_VERSION}")
    try:
        snaps = None
        if "snap_map" in data:
            snaps = {k[5:]: data[k] for k in data if k.startswith("snap_")}
        return Scene(kind=meta["kind"], source=meta["source"], ground_origin=data["ground_origin"],
                     ground_cell_m=float(data["ground_cell_m"]), ground_z=data["ground_z"],
                     obstacles=data["obstacles"], missions=meta["missions"], start=np.array(meta["start"]),
                     goal=np.array(meta["goal"]), goal_radius_m=meta["goal_radius_m"], offset=data["offset"],
                     unit_scale=float(data["unit_scale"]), crs=meta.get("crs"), snapshots=snaps)
    except KeyError as exc:
        raise OutputError(f"{path}: the scene lacks {exc}") from None


def sample_mesh_surface(vertices: np.ndarray, triangles: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) points spread over a triangle mesh's surface, uniformly by area (seeded): the
    obstacles of the built-in world as points, for a run with no cloud of its own."""
    v = np.asarray(vertices, float)
    tri = v[np.asarray(triangles, np.int64)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if len(tri) == 0 or area.sum() <= 0 or n <= 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(tri), n, p=area / area.sum())
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    t = tri[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0])
