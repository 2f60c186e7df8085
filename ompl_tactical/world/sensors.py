"""Simulated onboard sensors: a spinning multi-beam LiDAR and a depth camera.

Both cast rays against an Open3D ``RaycastingScene`` from a sensor pose, so point
density falls with range and obstacles cast occlusion shadows. Each returned point
keeps the id of the geometry it hit (the ground-truth label). Noise is along the ray:
constant for the LiDAR, growing as range squared for the stereo depth camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import DepthCameraConfig, LidarConfig

__all__ = ["SensorHits", "lidar_rays", "camera_rays", "cast"]


@dataclass(frozen=True)
class SensorHits:
    """Points returned by one sensor sweep, in the world frame I."""

    points: np.ndarray  # (N, 3) float64, metres
    geometry_ids: np.ndarray  # (N,) uint32, which mesh was hit
    ranges: np.ndarray  # (N,) float64, metres (noisy)


def lidar_rays(cfg: LidarConfig, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins (R, 3) and unit directions (R, 3) of one LiDAR revolution.

    ``pose`` is the 4x4 vehicle pose in I; the sensor sits ``mount_height_m`` above
    the vehicle origin along body z, its beams fanned about body z.
    """
    el = np.deg2rad(np.linspace(cfg.vertical_fov_deg[0], cfg.vertical_fov_deg[1], cfg.channels))
    az = np.deg2rad(np.arange(0.0, 360.0, cfg.horizontal_resolution_deg))
    ee, aa = np.meshgrid(el, az, indexing="ij")
    dirs_body = np.stack([np.cos(ee) * np.cos(aa), np.cos(ee) * np.sin(aa), np.sin(ee)], -1).reshape(-1, 3)
    return _to_world(pose, dirs_body, cfg.mount_height_m)


def camera_rays(cfg: DepthCameraConfig, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins and unit directions of one depth image (pinhole, forward along body x)."""
    hx = np.tan(np.deg2rad(cfg.horizontal_fov_deg) / 2)
    hy = np.tan(np.deg2rad(cfg.vertical_fov_deg) / 2)
    u = np.linspace(-hx, hx, cfg.width_px)
    v = np.linspace(-hy, hy, cfg.height_px)
    uu, vv = np.meshgrid(u, v, indexing="xy")
    d = np.stack([np.ones_like(uu), -uu, -vv], -1).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = np.deg2rad(cfg.pitch_down_deg)
    pitch = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    return _to_world(pose, d @ pitch.T, cfg.mount_height_m)


def _to_world(pose: np.ndarray, dirs_body: np.ndarray, mount_height: float):
    rot, t = pose[:3, :3], pose[:3, 3]
    origin = t + rot[:, 2] * mount_height
    dirs = dirs_body @ rot.T
    return np.broadcast_to(origin, dirs.shape).copy(), dirs


def cast(scene, origins: np.ndarray, dirs: np.ndarray, min_range: float, max_range: float,
         noise_sigma: np.ndarray | float, rng: np.random.Generator,
         noise_quadratic: float = 0.0) -> SensorHits:
    """Cast rays in ``scene``; keep hits within range; add range noise.

    ``noise_sigma`` is the constant term (m) and ``noise_quadratic`` the coefficient
    (1/m) of a range-squared term: sigma(r) = noise_sigma + noise_quadratic * r^2.
    """
    import open3d as o3d

    rays = o3d.core.Tensor(np.hstack([origins, dirs]).astype(np.float32))
    ans = scene.cast_rays(rays)
    t = ans["t_hit"].numpy().astype(np.float64)
    gid = ans["geometry_ids"].numpy()
    keep = np.isfinite(t) & (t >= min_range) & (t <= max_range)
    t, gid, o, d = t[keep], gid[keep], origins[keep], dirs[keep]
    sigma = noise_sigma + noise_quadratic * t * t
    r = t + rng.normal(0.0, 1.0, t.shape) * sigma
    return SensorHits(points=o + d * r[:, None], geometry_ids=gid.astype(np.uint32), ranges=r)
