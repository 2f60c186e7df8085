"""Exposure of a path to observers: how much of it can be seen, and by how many.

Path length and distance to obstacles are proxies for "tactical". Exposure measures
the thing itself on the true world (issue 7): ``K`` observers stand at seeded random
open positions (away from obstacles, on the ground, eyes at ``eye_height_m``); a
point of the path (the vehicle, ``target_height_m`` above the ground) is *seen* by an
observer within ``range_m`` when the segment between them crosses no triangle of the
world's mesh (terrain or obstacle), by Open3D ray casting. Of a path sampled every
``sample_step_m`` along its 3-D length:

* ``share`` - the fraction of its length seen by at least one observer;
* ``mean_observers`` - the mean number of observers that see it.

Trees are solid here (crowns block the line of sight as they block the LiDAR).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._polyline import resample_polyline
from ..config import ExposureConfig
from .builtin import BuiltinWorld

__all__ = ["Exposure", "place_observers", "path_exposure", "ExposureMeter", "true_surface", "path_samples",
           "exposure_of_counts"]


@dataclass(frozen=True)
class Exposure:
    """Share of a path seen by at least one observer, mean observers per sample, sample count."""

    share: float
    mean_observers: float
    samples: int

    def as_dict(self) -> dict:
        return {"exposure_share": round(self.share, 4), "exposure_mean_observers": round(self.mean_observers, 3)}


def _open_spots(world: BuiltinWorld, count: int, clearance_m: float, rng: np.random.Generator) -> np.ndarray:
    """(count, 2) random spots at least ``clearance_m`` from every obstacle's footprint."""
    size = world.config.size_m
    centres = np.array([ob.center[:2] for ob in world.obstacles]) if world.obstacles else np.zeros((0, 2))
    radii = np.array([ob.footprint_radius() for ob in world.obstacles]) if world.obstacles else np.zeros(0)
    out: list[np.ndarray] = []
    while len(out) < count:
        xy = rng.uniform(0.0, size, (4 * count, 2))
        if len(centres):
            gap = np.linalg.norm(xy[:, None, :] - centres[None], axis=-1) - radii[None]
            xy = xy[(gap >= clearance_m).all(axis=1)]
        out.extend(xy[: count - len(out)])
    return np.asarray(out)


def true_surface(world: BuiltinWorld, cell_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The true world's 2.5-D surface on a ``cell_m`` grid from (0, 0): (highest point of terrain
    and obstacles over each cell centre, by vertical ray casting; the terrain's height there)."""
    import open3d as o3d

    n = int(np.ceil(world.config.size_m / cell_m))
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")
    x, y = ((ix + 0.5) * cell_m).ravel(), ((iy + 0.5) * cell_m).ravel()
    top = float(world.obstacle_vertices[:, 2].max() if len(world.obstacle_vertices) else 0.0)
    top = max(top, float(world.terrain_vertices[:, 2].max())) + 10.0
    rays = np.column_stack([x, y, np.full(x.size, top), np.zeros(x.size), np.zeros(x.size), -np.ones(x.size)])
    hit = world.raycasting_scene().cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    ground = world.relief.height(x, y)
    surface = np.where(np.isfinite(hit), top - hit, ground)
    return np.maximum(surface, ground).reshape(n, n), ground.reshape(n, n)


def place_observers(world: BuiltinWorld, config: ExposureConfig) -> np.ndarray:
    """(K, 3) observer eye positions at open spots of ``world``, deterministic in ``config.seed``.

    ``threat: uniform``: ``observers`` open spots. ``vantage``: ``candidates`` open spots, of
    which ``observers`` are drawn (with replacement) with probability proportional to the
    square of each one's viewshed on the true world (:func:`true_surface`, range and heights
    of ``config``): observation posts on key terrain.
    """
    rng = np.random.default_rng([config.seed, 0x0B5E7E])
    if config.threat == "uniform":
        xy = _open_spots(world, config.observers, config.min_clearance_m, rng)
    else:
        from .._viewshed import draw_observers, viewsheds

        cell = 1.0
        spots = _open_spots(world, config.candidates, config.min_clearance_m, rng)
        surface, ground = true_surface(world, cell)
        n = surface.shape[0]
        rc = np.clip(np.floor(spots[:, ::-1] / cell).astype(np.int64), 0, n - 1)
        _, sizes = viewsheds(surface, ground, cell, rc[:, 0], rc[:, 1], config.eye_height_m,
                             config.target_height_m, config.range_m)
        xy = spots[draw_observers(rc, sizes, "vantage", config.observers, rng)]
    z = world.relief.height(xy[:, 0], xy[:, 1]) + config.eye_height_m
    return np.column_stack([xy, z])


class ExposureMeter:
    """Observers and the world's ray-casting scene, built once, for many paths."""

    def __init__(self, world: BuiltinWorld, config: ExposureConfig | None = None):
        self.world = world
        self.config = config or ExposureConfig()
        self.observers = place_observers(world, self.config)
        self._scene = world.raycasting_scene()

    def seen_by(self, targets: np.ndarray) -> np.ndarray:
        """(N,) number of observers that see each target point (already at target height)."""
        import open3d as o3d

        c = self.config
        d = targets[None, :, :] - self.observers[:, None, :]  # (K, N, 3)
        dist = np.linalg.norm(d, axis=-1)
        near = (dist <= c.range_m) & (dist > 1e-6)
        ki, ni = np.nonzero(near)
        if len(ki) == 0:
            return np.zeros(len(targets), dtype=np.int64)
        dirs = d[ki, ni] / dist[ki, ni, None]
        rays = np.hstack([self.observers[ki], dirs]).astype(np.float32)
        hit = self._scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        clear = hit >= dist[ki, ni] - 0.05  # nothing between the eye and the target (inf: no hit at all)
        return np.bincount(ni[clear], minlength=len(targets))

    def __call__(self, path_xyz: np.ndarray) -> Exposure:
        """Exposure of a path of ground points (K, 3) in the world frame (metres)."""
        pts = path_samples(path_xyz, self.config.sample_step_m)
        ground = self.world.relief.height(pts[:, 0], pts[:, 1])
        targets = np.column_stack([pts[:, :2], ground + self.config.target_height_m])
        return exposure_of_counts(self.seen_by(targets))


def path_samples(path_xyz: np.ndarray, step_m: float) -> np.ndarray:
    """The path resampled every ``step_m`` of its 3-D length (the exposure's samples)."""
    return resample_polyline(np.asarray(path_xyz, dtype=np.float64), step_m)


def exposure_of_counts(count: np.ndarray) -> Exposure:
    """:class:`Exposure` from the number of observers that see each of a path's equally spaced
    samples (trapezoid weights: half at the ends)."""
    count = np.asarray(count, np.float64)
    w = np.ones(len(count))
    if len(w) > 1:
        w[[0, -1]] = 0.5
    return Exposure(share=float(np.sum(w * (count > 0)) / np.sum(w)),
                    mean_observers=float(np.sum(w * count) / np.sum(w)), samples=len(count))


def path_exposure(world: BuiltinWorld, path_xyz: np.ndarray, config: ExposureConfig | None = None) -> Exposure:
    """One-off :class:`ExposureMeter` call (build the meter once for many paths)."""
    return ExposureMeter(world, config)(path_xyz)
