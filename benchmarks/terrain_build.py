"""Benchmark: segmentation, voxel map, Delaunay with incenters, obstacle distance.

Runs on the default built-in world (about 2 M points), on 1 M points drawn from it
(the <= 1.5 s segmentation target) and on a synthetic 2 M point cloud of other relief
(a ridge with box obstacles), and prints seconds and points per second per stage,
each the median of ``--repeats`` runs. Targets (issue 2): 1 M points segmented in
<= 1.5 s; the whole terrain build (voxel map + Delaunay + incenters + distances) for
500 m x 500 m at 1 m cells in <= 5 s.

    python benchmarks/terrain_build.py [--repeats 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from _common import median_time  # benchmarks/ is on sys.path when run as a script

from ompl_tactical.config import TacticalConfig
from ompl_tactical.pointcloud.cloud import PointCloud
from ompl_tactical.terrain import segment_cloud, segmentation_scores
from ompl_tactical.terrain.mesh import TerrainMesh
from ompl_tactical.terrain.obstacle_distance import ObstacleDistance
from ompl_tactical.terrain.terrain_map import build_terrain_map
from ompl_tactical.terrain.voxel_map import VoxelMap
from ompl_tactical.world import builtin_cloud


def synthetic_cloud(n: int = 2_000_000, size: float = 500.0, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    n_obs = n // 10
    xy = rng.uniform(0, size, (n - n_obs, 2))

    def h(x, y):
        return 8 * np.tanh((x - size / 2) / 40) + 2 * np.sin(y / 35) + 0.5 * np.sin(x / 13)

    ground = np.column_stack([xy, h(xy[:, 0], xy[:, 1]) + rng.normal(0, 0.03, len(xy))])
    centres = rng.uniform(10, size - 10, (400, 2))
    half = rng.uniform(0.5, 5, (400, 3))
    k = rng.integers(0, 400, n_obs)
    p = rng.uniform(-1, 1, (n_obs, 3)) * half[k] + np.column_stack([centres[k], half[k, 2]])
    p[:, 2] += h(p[:, 0], p[:, 1]) + 0.35
    pts = np.vstack([ground, p])
    labels = np.r_[np.zeros(len(ground)), np.ones(n_obs)].astype(np.int8)
    return PointCloud(points=pts, labels=labels, source="synthetic ridge + boxes")


def run_case(name, cloud, config, repeats, rows):
    n = len(cloud)
    t_seg, labels = median_time(lambda: segment_cloud(cloud, config.segmentation, seed=0), repeats)
    s = segmentation_scores(labels, cloud.labels) if cloud.has_labels else None
    t_vox, vox = median_time(lambda: VoxelMap.build(cloud.points, labels, config.cell_size_m, config.vehicle),
                       repeats)
    t_build, tmap = median_time(lambda: build_terrain_map(cloud, labels, config), repeats)
    tm = tmap.timings_s
    nodes = tmap.mesh.vertices
    t_del, mesh = median_time(lambda: TerrainMesh.triangulate(nodes, max_edge_m=2.5 * config.cell_size_m), repeats)
    obs = cloud.points[labels == 1]
    t_dist, _ = median_time(lambda: ObstacleDistance.from_points(obs)(tmap.nodes), repeats)
    stages = [
        ("segmentation (whole-map)", t_seg, n),
        ("voxel map (eq. 1)", t_vox, n),
        ("Delaunay + incenters", t_del, len(nodes)),
        ("obstacle distance (KD-tree)", t_dist, len(tmap.nodes)),
        ("terrain build total", t_build, n),
    ]
    print(f"\n== {name}: {n:,} points, grid {vox.shape[1]} x {vox.shape[0]} at {config.cell_size_m:g} m")
    for stage, t, k in stages:
        print(f"  {stage:30s} {t:7.3f} s  {k / t / 1e6:7.2f} M items/s  ({k:,} items)")
        rows.append({"case": name, "stage": stage, "seconds": t, "items": k})
    if s:
        print(f"  scores: terrain F1 {s['terrain']['f1']:.3f}, obstacle F1 {s['obstacle']['f1']:.3f}")
    print("  build stages: " + ", ".join(f"{k} {v:.3f} s" for k, v in tm.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="also write the measurements to this JSON file")
    args = ap.parse_args()
    config = TacticalConfig()
    rows: list[dict] = []
    _, world = builtin_cloud(config.world)
    run_case("built-in world", world, config, args.repeats, rows)
    idx = np.random.default_rng(0).choice(len(world), 1_000_000, replace=False)
    sub = world.subset(np.sort(idx))
    t, _ = median_time(lambda: segment_cloud(sub, config.segmentation), args.repeats)
    print(f"\n== 1,000,000 points of the built-in world: segmentation {t:.3f} s (target <= 1.5 s)")
    rows.append({"case": "built-in world, 1 M subset", "stage": "segmentation (whole-map)", "seconds": t,
                 "items": 1_000_000})
    run_case("synthetic 2 M (ridge + boxes)", synthetic_cloud(), config, args.repeats, rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
