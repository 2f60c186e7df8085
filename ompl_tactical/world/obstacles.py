"""The built-in world's obstacles: tree lines, tree clusters, rocks, buildings and walls.

Placement is seeded and leaves cover (tree lines roughly parallel to the start-goal
direction, clusters beside it) so a tactical path can coast obstacles on the way.
Meshes are instanced from a few unit templates in NumPy, which is much faster than
building hundreds of Open3D meshes one by one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .relief import Relief

__all__ = ["Obstacle", "place_obstacles", "obstacle_mesh"]


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: ``kind`` in {trunk, crown, rock, building, wall}, a box or ellipsoid."""

    kind: str
    center: tuple[float, float, float]  # metres
    half_extent: tuple[float, float, float]  # metres (radii for round shapes)
    yaw: float = 0.0  # radians

    @property
    def round(self) -> bool:
        return self.kind in ("trunk", "crown", "rock")

    def footprint_radius(self) -> float:
        hx, hy, _ = self.half_extent
        return float(np.hypot(hx, hy)) if not self.round else float(max(hx, hy))


def _tree(rng: np.random.Generator, relief: Relief, x: float, y: float) -> list[Obstacle]:
    ground = float(relief.height(x, y))
    trunk_h = rng.uniform(2.6, 4.0)
    r = rng.uniform(0.18, 0.35)
    crown_r = rng.uniform(1.6, 2.8)
    return [
        Obstacle("trunk", (x, y, ground + trunk_h / 2 - 0.3), (r, r, trunk_h / 2 + 0.3)),
        Obstacle("crown", (x, y, ground + trunk_h + 0.6 * crown_r),
                 (crown_r, crown_r, crown_r * rng.uniform(0.8, 1.2))),
    ]


def place_obstacles(relief: Relief, start_xy, goal_xy, rng: np.random.Generator) -> list[Obstacle]:
    """Seeded obstacle layout over the relief, keeping the start and goal clear."""
    size = relief.size_m
    start, goal = np.asarray(start_xy, float), np.asarray(goal_xy, float)
    d = (goal - start) / np.linalg.norm(goal - start)
    n = np.array([-d[1], d[0]])
    length = float(np.linalg.norm(goal - start))
    candidates: list[tuple[str, float, float]] = []

    # Tree lines parallel to the start-goal direction, broken into stretches with gaps.
    for offset in (-55.0, -22.0, 18.0, 48.0):
        s = rng.uniform(10.0, 40.0)
        while s < length - 10.0:
            stretch = rng.uniform(40.0, 110.0)
            end = min(s + stretch, length - 10.0)
            t = s
            while t < end:
                p = start + d * t + n * (offset + rng.normal(0, 1.2))
                candidates.append(("tree", p[0], p[1]))
                t += rng.uniform(5.0, 9.0)
            s = end + rng.uniform(15.0, 45.0)
    # Clusters of trees scattered over the map.
    for _ in range(9):
        c = rng.uniform(0.08, 0.92, 2) * size
        radius = rng.uniform(10.0, 22.0)
        for _ in range(rng.integers(10, 26)):
            p = c + rng.normal(0, radius / 2, 2)
            candidates.append(("tree", p[0], p[1]))
    # Rocks.
    for _ in range(90):
        p = rng.uniform(0.02, 0.98, 2) * size
        candidates.append(("rock", p[0], p[1]))
    # Buildings, two near the route as cover, the rest anywhere.
    for k in range(6):
        if k < 2:
            p = start + d * rng.uniform(0.3, 0.7) * length + n * rng.choice([-1, 1]) * rng.uniform(30, 45)
        else:
            p = rng.uniform(0.1, 0.9, 2) * size
        candidates.append(("building", p[0], p[1]))
    # Walls.
    for _ in range(5):
        p = rng.uniform(0.1, 0.9, 2) * size
        candidates.append(("wall", p[0], p[1]))

    out: list[Obstacle] = []
    for kind, x, y in candidates:
        if not (3.0 <= x <= size - 3.0 and 3.0 <= y <= size - 3.0):
            continue
        p = np.array([x, y])
        if min(np.linalg.norm(p - start), np.linalg.norm(p - goal)) < 14.0:
            continue
        ground = float(relief.height(x, y))
        if kind == "tree":
            out.extend(_tree(rng, relief, x, y))
        elif kind == "rock":
            r = rng.uniform(0.5, 1.8)
            out.append(Obstacle("rock", (x, y, ground + 0.2 * r),
                                (r * rng.uniform(0.8, 1.3), r * rng.uniform(0.8, 1.3), r * rng.uniform(0.6, 1.0)),
                                rng.uniform(0, np.pi)))
        elif kind == "building":
            hx, hy, hz = rng.uniform(5, 10), rng.uniform(4, 7), rng.uniform(2.0, 4.0)
            corners = _box_corners_xy(x, y, hx, hy, yaw := rng.uniform(0, np.pi))
            base = float(relief.height(corners[:, 0], corners[:, 1]).min()) - 0.5
            out.append(Obstacle("building", (x, y, base + hz), (hx, hy, hz), yaw))
        else:  # wall
            hx, hy, hz = rng.uniform(10, 20), 0.25, rng.uniform(1.1, 1.5)
            yaw = rng.uniform(0, np.pi)
            corners = _box_corners_xy(x, y, hx, hy, yaw)
            base = float(relief.height(corners[:, 0], corners[:, 1]).min()) - 0.5
            top = float(relief.height(corners[:, 0], corners[:, 1]).max()) + 2.2
            out.append(Obstacle("wall", (x, y, (base + top) / 2), (hx, hy, (top - base) / 2), yaw))
    return out


def _box_corners_xy(x, y, hx, hy, yaw) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy], [0, 0]])
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def _unit_templates():
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(2.0, 2.0, 2.0)
    box.translate((-1.0, -1.0, -1.0))
    sphere = o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=6)
    cyl = o3d.geometry.TriangleMesh.create_cylinder(1.0, 2.0, resolution=10, split=1)
    return {
        "box": (np.asarray(box.vertices), np.asarray(box.triangles)),
        "sphere": (np.asarray(sphere.vertices), np.asarray(sphere.triangles)),
        "cylinder": (np.asarray(cyl.vertices), np.asarray(cyl.triangles)),
    }


_TEMPLATE_OF = {"trunk": "cylinder", "crown": "sphere", "rock": "sphere", "building": "box", "wall": "box"}


def obstacle_mesh(obstacles: list[Obstacle]) -> tuple[np.ndarray, np.ndarray]:
    """All obstacles as one triangle soup: vertices (V, 3), triangles (T, 3)."""
    templates = _unit_templates()
    verts, tris, base = [], [], 0
    for ob in obstacles:
        tv, tt = templates[_TEMPLATE_OF[ob.kind]]
        c, s = np.cos(ob.yaw), np.sin(ob.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        v = (tv * np.asarray(ob.half_extent)) @ rot.T + np.asarray(ob.center)
        verts.append(v)
        tris.append(tt + base)
        base += len(tv)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    return np.concatenate(verts), np.concatenate(tris).astype(np.int32)
