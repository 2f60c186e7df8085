"""The built-in world: our procedural equivalent of the paper's 500 m x 500 m Blender map.

:func:`build_world` makes the ground truth (relief and obstacle meshes) from a seed;
:func:`sense_world` drives a vehicle along survey lines and the start-goal line and
records what its LiDAR and depth camera see, as a labelled :class:`PointCloud` with a
scan id and a sensor pose per scan; :func:`builtin_cloud` caches that cloud on disk.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..config import WorldConfig
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud
from .obstacles import Obstacle, obstacle_mesh, place_obstacles
from .relief import Relief
from .sensors import camera_rays, cast, lidar_rays

__all__ = ["BuiltinWorld", "build_world", "sense_world", "builtin_cloud", "survey_poses",
           "WORLD_FORMAT_VERSION"]

log = logging.getLogger(__name__)

#: Bump when the generator changes, so cached clouds are rebuilt.
WORLD_FORMAT_VERSION = 1

TERRAIN_GEOMETRY = 0
OBSTACLE_GEOMETRY = 1


@dataclass
class BuiltinWorld:
    """Ground truth of the built-in world (metres, frame I with Z up)."""

    config: WorldConfig
    relief: Relief
    obstacles: list[Obstacle]
    terrain_vertices: np.ndarray
    terrain_triangles: np.ndarray
    obstacle_vertices: np.ndarray
    obstacle_triangles: np.ndarray

    @property
    def start_xyz(self) -> np.ndarray:
        x, y = self.config.start_xy_m
        return np.array([x, y, float(self.relief.height(x, y))])

    @property
    def goal_xyz(self) -> np.ndarray:
        x, y = self.config.goal_xy_m
        return np.array([x, y, float(self.relief.height(x, y))])

    def raycasting_scene(self, obstacles_only: bool = False):
        """An Open3D RaycastingScene: geometry 0 the terrain, 1 the obstacles."""
        import open3d as o3d

        scene = o3d.t.geometry.RaycastingScene()
        if not obstacles_only:
            gid = scene.add_triangles(o3d.core.Tensor(self.terrain_vertices.astype(np.float32)),
                                      o3d.core.Tensor(self.terrain_triangles.astype(np.uint32)))
            assert gid == TERRAIN_GEOMETRY
        scene.add_triangles(o3d.core.Tensor(self.obstacle_vertices.astype(np.float32)),
                            o3d.core.Tensor(self.obstacle_triangles.astype(np.uint32)))
        return scene

    def summary(self) -> dict:
        kinds: dict[str, int] = {}
        for ob in self.obstacles:
            kinds[ob.kind] = kinds.get(ob.kind, 0) + 1
        return {
            "seed": self.config.seed,
            "size_m": self.config.size_m,
            "start_xyz_m": [round(float(v), 3) for v in self.start_xyz],
            "goal_xyz_m": [round(float(v), 3) for v in self.goal_xyz],
            "goal_radius_m": self.config.goal_radius_m,
            "obstacles": kinds,
        }


def build_world(config: WorldConfig | None = None) -> BuiltinWorld:
    """The ground-truth world for ``config`` (deterministic in ``config.seed``)."""
    config = config or WorldConfig()
    rng = np.random.default_rng([config.seed, 0x7AC71CA1])
    relief = Relief.generate(config.size_m, rng)
    obstacles = place_obstacles(relief, config.start_xy_m, config.goal_xy_m, rng)
    tv, tt = relief.mesh(resolution_m=1.0)
    ov, ot = obstacle_mesh(obstacles)
    return BuiltinWorld(config, relief, obstacles, tv, tt, ov, ot)


def pose_on_ground(relief: Relief, x: float, y: float, heading: float) -> np.ndarray:
    """Vehicle pose (4x4) on the ground: body z along the normal, x along the heading."""
    z_axis = relief.normal(np.array(x), np.array(y)).reshape(3)
    fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
    x_axis = fwd - z_axis * (fwd @ z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x_axis, y_axis, z_axis])
    pose[:3, 3] = (x, y, float(relief.height(x, y)))
    return pose


def survey_poses(world: BuiltinWorld) -> np.ndarray:
    """Sensor poses (S, 4, 4): the start-goal line, then serpentine survey lines.

    Poses closer than 3 m to an obstacle (where no vehicle could stand) are skipped.
    """
    cfg = world.config
    size, step = cfg.size_m, cfg.scan_spacing_m
    lines: list[tuple[np.ndarray, np.ndarray]] = [(np.array(cfg.start_xy_m), np.array(cfg.goal_xy_m))]
    ys = np.arange(cfg.drive_line_spacing_m / 2, size, cfg.drive_line_spacing_m)
    for k, y in enumerate(ys):
        a, b = np.array([10.0, y]), np.array([size - 10.0, y])
        lines.append((a, b) if k % 2 == 0 else (b, a))
    import open3d as o3d

    obstacle_scene = world.raycasting_scene(obstacles_only=True)
    poses = []
    for a, b in lines:
        length = float(np.linalg.norm(b - a))
        heading = float(np.arctan2(*(b - a)[::-1]))
        for t in np.arange(0.0, length + 1e-9, step):
            x, y = a + (b - a) * (t / length)
            poses.append(pose_on_ground(world.relief, float(x), float(y), heading))
    poses_arr = np.array(poses)
    probe = poses_arr[:, :3, 3] + poses_arr[:, :3, 2] * 1.0
    dist = obstacle_scene.compute_distance(o3d.core.Tensor(probe.astype(np.float32))).numpy()
    return poses_arr[dist > 3.0]


def sense_world(world: BuiltinWorld, poses: np.ndarray | None = None, progress: bool = False) -> PointCloud:
    """Scan ``world`` from each pose with the LiDAR and the depth camera.

    Returns a labelled cloud (0 terrain, 1 obstacle) with ``scan_ids`` and ``scan_poses``.
    """
    cfg = world.config
    rng = np.random.default_rng([cfg.seed, 0x5E4503])
    scene = world.raycasting_scene()
    poses = survey_poses(world) if poses is None else poses
    pts, gids, sids = [], [], []
    it = range(len(poses))
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="sensing world", unit="scan", leave=False)
    for i in it:
        pose = poses[i]
        o, d = lidar_rays(cfg.lidar, pose)
        lid = cast(scene, o, d, cfg.lidar.min_range_m, cfg.lidar.max_range_m, cfg.lidar.range_noise_m, rng)
        o, d = camera_rays(cfg.camera, pose)
        cam = cast(scene, o, d, cfg.camera.min_range_m, cfg.camera.max_range_m, 0.0, rng,
                   noise_quadratic=cfg.camera.noise_coefficient_per_m)
        for hits in (lid, cam):
            pts.append(hits.points)
            gids.append(hits.geometry_ids)
            sids.append(np.full(len(hits.points), i, dtype=np.int32))
    points = np.concatenate(pts)
    labels = np.where(np.concatenate(gids) == TERRAIN_GEOMETRY, TERRAIN, OBSTACLE).astype(np.int8)
    scan_ids = np.concatenate(sids)
    inside = ((points[:, :2] >= 0.0) & (points[:, :2] <= cfg.size_m)).all(axis=1)
    points, labels, scan_ids = points[inside], labels[inside], scan_ids[inside]
    return PointCloud(points=points, labels=labels, scan_ids=scan_ids, scan_poses=poses,
                      source=f"builtin world seed {cfg.seed}",
                      notes=(f"built-in world, seed {cfg.seed}: {len(poses)} scans",))


def _cache_dir() -> Path:
    base = os.environ.get("OMPL_TACTICAL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "ompl_tactical")
    return Path(base)


def _cache_key(cfg: WorldConfig) -> str:
    blob = json.dumps({"v": WORLD_FORMAT_VERSION, "cfg": asdict(cfg)}, sort_keys=True, default=list)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def builtin_cloud(config: WorldConfig | None = None, use_cache: bool = True,
                  progress: bool = False) -> tuple[BuiltinWorld, PointCloud]:
    """The world and its sensed cloud, loading the cloud from the cache when present."""
    config = config or WorldConfig()
    world = build_world(config)
    path = _cache_dir() / f"world-{_cache_key(config)}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path) as z:
                cloud = PointCloud(points=z["points"], labels=z["labels"], scan_ids=z["scan_ids"],
                                   scan_poses=z["scan_poses"], source=f"builtin world seed {config.seed}",
                                   notes=(f"built-in world, seed {config.seed}: {len(z['scan_poses'])} scans"
                                          " (cached)",))
            return world, cloud
        except Exception:  # a damaged cache is rebuilt
            log.warning("ignoring unreadable world cache %s", path)
    cloud = sense_world(world, progress=progress)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.npz")
            np.savez(tmp, points=cloud.points, labels=cloud.labels, scan_ids=cloud.scan_ids,
                     scan_poses=cloud.scan_poses)
            os.replace(tmp, path)
        except OSError as exc:
            log.warning("could not cache the world cloud at %s: %s", path, exc)
    return world, cloud
