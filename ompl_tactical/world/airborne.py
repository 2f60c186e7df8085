"""Synthetic airborne LiDAR tiles with ground truth, for testing and benchmarking segmenters.

The built-in world is scanned by a ground vehicle; real tiles (``../shared/data``) are
scanned from above. :func:`airborne_scene` makes seeded tiles of the second kind with
other relief and obstacle mixes than either, so a segmenter's defaults can be checked
on terrain they were not tuned on.

The sensor looks straight down: every sample returns from the highest surface over its
XY, except that a canopy lets ``canopy_gap`` of its samples through to the ground (the
ground under a crown is often sampled, the ground under a roof never is). A small share
of returns fall on walls (off-nadir beams). Labels: 0 ground, 1 everything else.

Kinds (relief, then obstacle mix):

``flat``     flat noisy ground, boxes (rocks, sheds);
``ridge``    a 12 m tanh ridge, boxes;
``bowl``     a bowl, boxes;
``hills``    steep hills (slopes up to ~36 deg), trees and rocks;
``city``     gentle slope, large flat and gabled roofs (20-70 m), walls, a few trees;
``park``     rolling ground, dense trees, low shrubs (0.5-1.5 m);
``bridge``   a 5 m deep ditch crossed by two bridge decks, trees on its banks;
``patchy``   the city mix with point density varying 20x across the tile;
``terraces`` 2.5 m steps (breaklines) every 25 m across a slope, boxes and trees;
``steep``    a 35 deg slope with gullies, trees and shrubs;
``outliers`` the city mix with isolated low returns (multipath, 2-20 m below ground);
``sparse``   the city mix at 0.3 points/m^2 (a 1.8 m point spacing);
``mall``     one flat roof over 54 % of the tile (115 m x 120 m, far wider than any opening
             window), reaching two of its edges, streets and a few trees around it;
``hillside`` a town on a 27 deg slope surveyed at 0.3 points/m^2: houses of 8-28 m, flat and
             gabled, and trees (across the gaps of a survey this sparse the slope alone rises
             up to 4.5 m from one known cell to the next, as much as a wall).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..errors import ConfigError
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud

__all__ = ["AIRBORNE_KINDS", "airborne_scene", "with_data_gaps", "with_low_clusters"]

AIRBORNE_KINDS = ("flat", "ridge", "bowl", "hills", "city", "park", "bridge", "patchy", "terraces", "steep",
                  "outliers", "sparse", "mall", "hillside")

HeightField = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _relief(kind: str, size: float) -> HeightField:
    c = size / 2
    if kind == "ridge":
        return lambda x, y: 6 * np.tanh((x - c) / 12) + 0.5 * np.sin(y / 9)
    if kind == "bowl":
        return lambda x, y: 0.004 * ((x - c) ** 2 + (y - c) ** 2)
    if kind == "hills":
        return lambda x, y: (6 * np.sin(x / 17) * np.cos(y / 23) + 2.5 * np.sin((x + y) / 11)
                             + 0.05 * x)
    if kind in ("city", "patchy", "outliers", "sparse", "mall"):
        return lambda x, y: 0.03 * x + 0.01 * y
    if kind == "terraces":  # smooth steps 2.5 m high, about 1.5 m wide, every 25 m
        return lambda x, y: 2.5 * np.floor(x / 25) + 2.5 / (1 + np.exp(-(x % 25 - 24) / 0.3)) + 0.02 * y
    if kind == "steep":
        return lambda x, y: 0.7 * x + 2.0 * np.sin(y / 9) * np.cos(x / 13)
    if kind == "park":
        return lambda x, y: 1.5 * np.sin(x / 25) + 1.0 * np.cos(y / 19)
    if kind == "bridge":
        return lambda x, y: -5.0 * np.exp(-(((x - c) / 6.0) ** 2)) + 0.01 * y
    if kind == "hillside":
        return lambda x, y: 0.5 * x + 3.0 * np.sin(y / 21) * np.cos(x / 17)
    return lambda x, y: np.zeros_like(x)


class _Scene:
    """Top surfaces over XY: each sample keeps the highest one that covers it.

    Samples are kept sorted by x, so an object only looks at the samples in its
    bounding box (a 1 km tile of 10 M points with thousands of objects stays fast).
    """

    def __init__(self, xy: np.ndarray, ground: HeightField, rng: np.random.Generator):
        order = np.argsort(xy[:, 0], kind="stable")
        self.xy = xy[order]
        self.ground = ground
        self.z = ground(self.xy[:, 0], self.xy[:, 1])
        self.label = np.full(len(xy), TERRAIN, np.int8)
        self.rng = rng

    def window(self, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
        """Indices of the samples in the box [x0, x1] x [y0, y1]."""
        lo, hi = np.searchsorted(self.xy[:, 0], [x0, x1])
        y = self.xy[lo:hi, 1]
        return lo + np.flatnonzero((y >= y0) & (y <= y1))

    def add(self, idx: np.ndarray, top: np.ndarray, gap: float = 0.0) -> None:
        hit = top > self.z[idx]
        if gap > 0:
            hit &= self.rng.random(len(idx)) >= gap
        self.z[idx[hit]] = top[hit]
        self.label[idx[hit]] = OBSTACLE

    def ground_at(self, x: float, y: float) -> float:
        return float(self.ground(np.array([x]), np.array([y]))[0])


def _box(scene: _Scene, cx: float, cy: float, hx: float, hy: float, yaw: float, height: float,
         gabled: bool) -> np.ndarray:
    """Add a box (flat or gabled roof); returns wall points (a few off-nadir returns)."""
    rng = scene.rng
    c, s = np.cos(yaw), np.sin(yaw)
    r = float(np.hypot(hx, hy))
    idx = scene.window(cx - r, cx + r, cy - r, cy + r)
    d = scene.xy[idx] - (cx, cy)
    u = d[:, 0] * c + d[:, 1] * s
    v = -d[:, 0] * s + d[:, 1] * c
    inside = (np.abs(u) <= hx) & (np.abs(v) <= hy)
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
    base = float(scene.ground(cx + corners[:, 0], cy + corners[:, 1]).max())  # level, above every corner
    top = base + height + (np.tan(np.deg2rad(25)) * (hy - np.abs(v[inside])) if gabled else 0.0)
    scene.add(idx[inside], np.broadcast_to(top, (int(inside.sum()),)).astype(float))
    n_wall = int(2 * (hx + hy) * height * 0.3)
    t = rng.uniform(-1, 1, n_wall)
    side = rng.integers(0, 4, n_wall)
    uu = np.where(side < 2, t * hx, np.where(side == 2, -hx, hx))
    vv = np.where(side < 2, np.where(side == 0, -hy, hy), t * hy)
    wx, wy = cx + uu * c - vv * s, cy + uu * s + vv * c
    wz = scene.ground(wx, wy) + rng.uniform(0.4, height, n_wall)
    return np.column_stack([wx, wy, wz])


def _tree(scene: _Scene, cx: float, cy: float, radius: float, trunk: float, gap: float) -> None:
    idx = scene.window(cx - radius, cx + radius, cy - radius, cy + radius)
    r2 = ((scene.xy[idx] - (cx, cy)) ** 2).sum(1)
    inside = r2 <= radius ** 2
    dome = np.sqrt(radius ** 2 - r2[inside])
    scene.add(idx[inside], scene.ground_at(cx, cy) + trunk + dome, gap=gap)


def _trees(scene: _Scene, place: Callable[[], tuple[float, float]], n: int, radius: tuple[float, float],
           trunk: tuple[float, float], gap: float) -> None:
    """``n`` trees (:func:`_tree`) at ``place()``, radius and trunk height drawn uniformly, in
    that order for each tree (the scenes stay the same for a seed)."""
    for _ in range(n):
        cx, cy = place()
        _tree(scene, cx, cy, scene.rng.uniform(*radius), scene.rng.uniform(*trunk), gap)


def airborne_scene(kind: str = "city", seed: int = 0, size_m: float = 160.0,
                   density_per_m2: float = 4.0, noise_m: float = 0.03) -> PointCloud:
    """A labelled synthetic airborne tile of ``size_m`` x ``size_m`` metres (see module doc)."""
    if kind not in AIRBORNE_KINDS:
        raise ConfigError(f"`kind` must be one of {AIRBORNE_KINDS}, got {kind!r}")
    rng = np.random.default_rng(seed)
    ground = _relief(kind, size_m)
    if kind in ("sparse", "hillside"):
        density_per_m2 *= 0.075
    n = int(density_per_m2 * size_m * size_m)
    xy = rng.uniform(0, size_m, (n, 2))
    if kind == "patchy":  # density falls 20x from one corner region to the rest
        keep = rng.random(n) < np.where((xy[:, 0] < size_m / 2) & (xy[:, 1] < size_m / 2), 1.0, 0.05)
        keep |= rng.random(n) < 0.2 * (xy[:, 0] > 0.75 * size_m)
        xy = xy[keep]
    scene = _Scene(xy, ground, rng)
    walls: list[np.ndarray] = []
    per_tile = (size_m / 160.0) ** 2  # object counts are per 160 m x 160 m

    def count(n_160: int) -> int:
        return max(1, int(round(n_160 * per_tile)))

    def spot(margin: float) -> tuple[float, float]:
        return tuple(rng.uniform(margin, size_m - margin, 2))

    if kind in ("flat", "ridge", "bowl"):
        for _ in range(count(25)):
            cx, cy = spot(10)
            hx, hy = rng.uniform(0.5, 6, 2)
            walls.append(_box(scene, cx, cy, hx, hy, rng.uniform(0, np.pi), rng.uniform(1, 8), False))
    elif kind == "hills":
        _trees(scene, lambda: spot(3), count(60), (2, 5), (2, 5), 0.3)
        for _ in range(count(20)):
            cx, cy = spot(3)
            hx, hy = rng.uniform(0.5, 2, 2)
            walls.append(_box(scene, cx, cy, hx, hy, rng.uniform(0, np.pi), rng.uniform(0.8, 2.5), False))
    elif kind in ("city", "patchy", "outliers", "sparse"):
        sizes = [(35, 25), (20, 12), (15, 30), (10, 8), (12, 6), (8, 8)]
        for i in range(count(len(sizes))):
            hx, hy = sizes[i % len(sizes)]
            cx, cy = spot(max(hx, hy) + 2)
            walls.append(_box(scene, cx, cy, hx, hy, rng.uniform(0, np.pi / 6), rng.uniform(4, 15),
                              gabled=i % 2 == 1))
        _trees(scene, lambda: spot(3), count(20), (2, 4), (3, 5), 0.3)
    elif kind == "mall":
        x0, y0 = 0.28 * size_m, 0.25 * size_m
        idx = scene.window(x0, size_m, y0, size_m)
        scene.add(idx, np.full(len(idx), scene.ground_at(size_m, size_m) + rng.uniform(6, 12)))
        _trees(scene, lambda: (rng.uniform(3, x0 - 3), rng.uniform(3, size_m - 3)), count(8), (2, 4), (3, 5), 0.3)
    elif kind == "terraces":
        for _ in range(count(15)):
            cx, cy = spot(8)
            hx, hy = rng.uniform(1, 6, 2)
            walls.append(_box(scene, cx, cy, hx, hy, rng.uniform(0, np.pi), rng.uniform(2, 8), False))
        _trees(scene, lambda: spot(3), count(25), (2, 4), (2, 4), 0.3)
    elif kind == "steep":
        _trees(scene, lambda: spot(3), count(60), (2, 5), (2, 5), 0.3)
        _trees(scene, lambda: spot(2), count(60), (0.7, 1.5), (0.5, 1.0), 0.1)  # shrubs
    elif kind == "park":
        _trees(scene, lambda: spot(3), count(90), (2, 6), (2, 6), 0.35)
        _trees(scene, lambda: spot(2), count(150), (0.5, 1.5), (0.0, 0.5), 0.1)  # shrubs: low, dense, round
    elif kind == "bridge":
        c = size_m / 2
        for y0 in (0.3 * size_m, 0.7 * size_m):
            idx = scene.window(c - 15, c + 15, y0 - 3, y0 + 3)
            scene.add(idx, np.full(len(idx), scene.ground_at(c - 18.0, y0) + 1.0))
        _trees(scene, lambda: (c + rng.choice([-1, 1]) * rng.uniform(18, c - 4), rng.uniform(4, size_m - 4)),
               count(40), (2, 5), (2, 5), 0.3)
    elif kind == "hillside":
        for i in range(count(9)):
            hx, hy = rng.uniform(4, 14), rng.uniform(4, 10)
            cx, cy = spot(max(hx, hy) + 2)
            walls.append(_box(scene, cx, cy, hx, hy, rng.uniform(0, np.pi), rng.uniform(3, 10), gabled=i % 2 == 1))
        _trees(scene, lambda: spot(3), count(25), (2, 5), (2, 5), 0.3)
    pts = np.column_stack([scene.xy, scene.z])
    labels = scene.label
    if walls:
        w = np.vstack(walls)
        w = w[(w[:, :2] >= 0).all(1) & (w[:, :2] <= size_m).all(1)]
        pts = np.vstack([pts, w])
        labels = np.concatenate([labels, np.full(len(w), OBSTACLE, np.int8)])
    if kind == "outliers":  # isolated low returns, a few hundred per 160 m tile
        k = count(300)
        sel = rng.choice(len(pts), k, replace=False)
        low = pts[sel].copy()
        low[:, :2] += rng.normal(0, 0.3, (k, 2))
        low[:, 2] = ground(low[:, 0], low[:, 1]) - rng.uniform(2, 20, k)
        pts = np.vstack([pts, low])
        labels = np.concatenate([labels, np.full(k, OBSTACLE, np.int8)])
    pts[:, 2] += rng.normal(0, noise_m, len(pts))
    return PointCloud(points=pts, labels=labels, source=f"airborne:{kind}:{seed}")


def with_low_clusters(cloud: PointCloud, count: int, seed: int = 1, returns: int = 30,
                      depth_m: tuple[float, float] = (3.0, 15.0)) -> PointCloud:
    """``cloud`` with ``count`` clusters of low returns added, labelled objects: multipath under
    glass or over water, which comes in patches rather than alone. Each cluster is ``returns``
    returns spread uniformly over a disc of radius 1.5-4 m around a ground return drawn at
    random, each ``depth_m`` (one draw per cluster, then 0.3 m of noise) below the ground return
    nearest it. ``cloud`` needs labels and ground (0) returns; the same ``seed``, the same
    clusters."""
    from scipy.spatial import cKDTree

    if cloud.labels is None or not np.any(cloud.labels == TERRAIN):
        raise ConfigError(f"{cloud.source}: low clusters go below ground returns; the cloud has no labelled ground")
    if cloud.scan_ids is not None:
        raise ConfigError(f"{cloud.source}: low clusters are added to airborne clouds; this one has scans")
    if count < 0 or returns < 1:
        raise ConfigError(f"`count` must be >= 0 and `returns` >= 1, got {count} and {returns}")
    rng = np.random.default_rng(seed)
    ground = cloud.points[cloud.labels == TERRAIN]
    tree = cKDTree(ground[:, :2])
    added = []
    for _ in range(count):
        centre = ground[rng.integers(len(ground)), :2]
        radius = rng.uniform(1.5, 4.0)
        angle = rng.uniform(0.0, 2.0 * np.pi, returns)
        r = radius * np.sqrt(rng.uniform(0.0, 1.0, returns))
        xy = centre + np.column_stack([r * np.cos(angle), r * np.sin(angle)])
        _, nearest = tree.query(xy)
        z = ground[nearest, 2] - rng.uniform(*depth_m) + rng.normal(0.0, 0.3, returns)
        added.append(np.column_stack([xy, z]))
    low = np.vstack(added) if added else np.empty((0, 3))
    return dataclasses.replace(cloud, points=np.vstack([cloud.points, low]),
                               labels=np.concatenate([cloud.labels, np.full(len(low), OBSTACLE, cloud.labels.dtype)]),
                               source=f"{cloud.source}+{count} low clusters")


def with_data_gaps(cloud: PointCloud, count: int, seed: int = 1,
                   radius_m: tuple[float, float] = (5.0, 12.0)) -> PointCloud:
    """``cloud`` with ``count`` data gaps cut into it: discs with no returns, as water, wet or
    dark roofs and shadows leave in a survey. Each is centred on a return drawn at random, its
    radius drawn from ``radius_m``; every return inside goes, whatever it is. The same ``seed``,
    the same gaps."""
    if count < 0 or not 0 < radius_m[0] <= radius_m[1]:
        raise ConfigError(f"`count` must be >= 0 and `radius_m` 0 < low <= high, got {count} and {radius_m}")
    rng = np.random.default_rng(seed)
    xy = cloud.points[:, :2]
    keep = np.ones(len(cloud), bool)
    for _ in range(count):
        centre = xy[rng.integers(len(cloud))]
        keep &= np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]) > rng.uniform(*radius_m)
    out = cloud.subset(np.flatnonzero(keep))
    return dataclasses.replace(out, source=f"{cloud.source}+{count} gaps")
