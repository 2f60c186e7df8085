r"""The terrain map :math:`\mathcal{M}_\mathcal{T}`: voxel map, Delaunay mesh, incenters and
obstacle distances, built from a segmented cloud in one call.

Nodes of the map, in this order: terrain cells (kind 0), unexplored cells (kind 1),
triangle incenters (kind 2). Every node has a 3-D position on the terrain; its distance to
the obstacle set, :math:`d_2(\cdot, \mathcal{O})`, is computed when first asked for
(``TerrainMap.obstacle_distance``): the planners' kappa (eq. 5) weighs the traversability
layer's d2 per cell, which :class:`ObstacleDistance` gives anywhere.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .._memory import release_freed_memory
from ..config import TacticalConfig
from ..errors import MapSizeError, TerrainError
from ..pointcloud.cloud import OBSTACLE, PointCloud
from .mesh import TerrainMesh
from .obstacle_distance import ObstacleDistance
from .voxel_map import VoxelMap

__all__ = ["TerrainMap", "MapInputs", "build_terrain_map", "map_inputs", "terrain_map_from_inputs", "NODE_TERRAIN", "NODE_UNEXPLORED", "NODE_INCENTER"]

NODE_TERRAIN = 0
NODE_UNEXPLORED = 1
NODE_INCENTER = 2

#: Triangles with an edge longer than this many cells bridge a hole and are dropped.
MAX_EDGE_CELLS = 2.5
#: The mesh file :meth:`TerrainMap.save` writes beside the map.
MESH_FILE = "terrain_mesh.ply"


@dataclass(eq=False)
class TerrainMap:
    """Everything the planner needs about the terrain, in the cloud's local metric frame.

    Attributes
    ----------
    voxels : VoxelMap
    mesh : TerrainMesh
    nodes : (K, 3) float64, metres — terrain cells, unexplored cells, then incenters
    node_kind : (K,) int8 — NODE_TERRAIN, NODE_UNEXPLORED or NODE_INCENTER
    obstacle_distance : (K,) float64, metres — :math:`d_2(node, \\mathcal{O})`, capped; computed
        when first read and kept (``node_distance``): the planners read the layer's d2 per cell,
        not this, so building a map does not query its millions of nodes (11 s on a 2 km map)
    distance : ObstacleDistance — for queries anywhere
    offset, unit_scale — to go back to the input's frame (see :class:`PointCloud`)
    timings_s : dict — seconds per build stage
    peak_rss_gb : dict — the process's peak resident memory by the end of each stage (set by
        the command line; empty otherwise)
    """

    voxels: VoxelMap
    mesh: TerrainMesh
    nodes: np.ndarray
    node_kind: np.ndarray
    distance: ObstacleDistance
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    unit_scale: float = 1.0
    timings_s: dict = field(default_factory=dict)
    peak_rss_gb: dict = field(default_factory=dict)
    obstacle_voxel_m: float = 0.25
    unseen_rule: str = "traversable"
    obstacle_distance_mode: str = "points"
    node_distance: np.ndarray | None = field(default=None, repr=False)

    @property
    def obstacle_distance(self) -> np.ndarray:
        """(K,) d2(node, O) of every node, capped (computed on first use, then kept)."""
        if self.node_distance is None:
            self.node_distance = self.distance(self.nodes)
        return self.node_distance

    def surface_points(self) -> np.ndarray:
        """(K + M, 3) the map's nodes and its obstacle points: what a visibility surface is built
        from when the cloud itself is not at hand (a saved map, an OMPL problem)."""
        return np.vstack([self.nodes[:, :3], self.distance.points])

    def summary(self) -> dict:
        v = self.voxels
        ny, nx = v.shape
        return {
            "cell_size_m": v.cell_m,
            "grid": [nx, ny],
            "extent_m": [round(e, 3) for e in v.grid.extent],
            "terrain_cells": int(v.terrain_cells.sum()),
            "occupied_cells": int(v.occupied.sum()),
            "unexplored_cells": int(v.unexplored.sum()),
            "void_cells": int(v.void.sum()),
            "unseen_rule": self.unseen_rule,
            "mesh_vertices": int(len(self.mesh.vertices)),
            "mesh_triangles": int(len(self.mesh.triangles)),
            "incenters": int((self.node_kind == NODE_INCENTER).sum()),
            "nodes": int(len(self.nodes)),
            "obstacle_points": int(len(self.distance.points)),
            "timings_s": {k: round(t, 4) for k, t in self.timings_s.items()},
            **({"peak_rss_gb": {k: round(g, 3) for k, g in self.peak_rss_gb.items()}} if self.peak_rss_gb else {}),
        }

    def save(self, directory: str | Path, npz: bool = True, mesh: bool = True) -> dict[str, Path]:
        """Write ``terrain_map.npz`` (grid and nodes; not with ``npz=False``, when a saved map
        (:mod:`ompl_tactical.saved_map`) holds them), ``terrain_mesh.ply`` (not with
        ``mesh=False``, when :meth:`save_mesh` wrote it) and ``terrain.json``.

        Coordinates are in the local metric frame; ``offset`` and ``unit_scale`` in the
        files give the input frame back: native = local / unit_scale + offset.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        out = {"map": directory / "terrain_map.npz", "mesh": directory / MESH_FILE,
               "summary": directory / "terrain.json"}
        v = self.voxels
        if not npz:
            del out["map"]
        else:
            with atomic_path(out["map"]) as tmp:
                np.savez_compressed(
                    tmp, origin=v.origin, cell_m=v.cell_m, height=v.height, ground=v.ground,
                    occupied=v.occupied, unexplored=v.unexplored, void=v.void, terrain_count=v.terrain_count,
                    nodes=self.nodes, node_kind=self.node_kind, obstacle_distance=self.obstacle_distance,
                    triangles=self.mesh.triangles, offset=self.offset, unit_scale=self.unit_scale)
        if mesh:
            self.save_mesh(out["mesh"])
        meta = dict(self.summary(), offset_native=self.offset.tolist(), unit_scale=self.unit_scale,
                    frame="local metres; native = local / unit_scale + offset_native")
        with atomic_path(out["summary"]) as tmp:
            tmp.write_text(json.dumps(meta, indent=2))
        return out

    def save_mesh(self, path: str | Path) -> Path:
        """Write the mesh with vertex normals as PLY (Open3D's writer; it releases the GIL, so
        ``terrain`` writes it beside the map's arrays and figure), atomically."""
        import open3d as o3d

        path = Path(path)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.mesh.vertices),
                                      o3d.utility.Vector3iVector(self.mesh.triangles.astype(np.int32)))
        m.compute_vertex_normals()
        with atomic_path(path) as tmp:
            if not o3d.io.write_triangle_mesh(str(tmp), m):
                raise OSError(f"Open3D failed to write {path}")
        return path


def unseen_rule(cloud: PointCloud, rule: str) -> str:
    """Resolve ``TerrainConfig.unseen``: ``auto`` is ``airborne`` for LAS/LAZ input."""
    if rule == "auto":
        return "airborne" if cloud.las_header is not None else "traversable"
    return rule


@dataclass(eq=False)
class MapInputs:
    """What the terrain map takes of a labelled cloud: its voxel map (eq. 1), the obstacle
    distance index (the thinned obstacle points) and the frame, with no per-point array
    (:func:`map_inputs`), so that a caller holding the only reference to a large cloud can free
    it before the mesh is built (:func:`terrain_map_from_inputs`; 2.6 GB for 100 M points)."""

    voxels: VoxelMap
    distance: ObstacleDistance
    offset: np.ndarray
    unit_scale: float
    unseen_rule: str
    timings_s: dict


def map_inputs(cloud: PointCloud, labels: np.ndarray, config: TacticalConfig | None = None) -> MapInputs:
    """The voxel map (eq. 1) of ``cloud`` labelled ``labels`` (0 terrain, 1 obstacle), its obstacle
    points and its frame: the part of :func:`build_terrain_map` that reads the points."""
    config = config or TacticalConfig()
    labels = np.asarray(labels)
    if labels.shape != (len(cloud),):
        raise TerrainError(f"`labels` must have {len(cloud)} entries, got {labels.shape}")
    t0 = time.perf_counter()
    rule = unseen_rule(cloud, config.terrain.unseen)
    points = cloud.points

    def obstacle_index() -> tuple[ObstacleDistance, float]:
        # the thinning and the columns are numba passes that release the GIL: in a thread,
        # beside the voxel map's grid work (a 10 M point city tile: 0.5 s of 1.7 s)
        t = time.perf_counter()
        return obstacle_index_of(points[labels == OBSTACLE], config), time.perf_counter() - t

    with ThreadPoolExecutor(max_workers=1) as pool:  # joined on leaving, by an error or a Ctrl-C too
        index = pool.submit(obstacle_index)
        try:
            vox = VoxelMap.build(points, labels, config.cell_size_m, config.vehicle,
                                 unseen=rule, gap_fill_m=config.terrain.gap_fill_m,
                                 min_return_share=config.terrain.min_return_share)
        except MapSizeError as exc:
            from ..pointcloud.outliers import map_size_error

            index.cancel()
            raise map_size_error(cloud, exc) from None
        t1 = time.perf_counter()
        distance, distance_s = index.result()
    release_freed_memory()  # the voxel map's and the thinning's temporaries
    return MapInputs(voxels=vox, distance=distance, offset=cloud.offset, unit_scale=cloud.unit_scale,
                     unseen_rule=rule, timings_s={"voxel_map": t1 - t0, "obstacle_distance": distance_s})


def obstacle_index_of(obstacle_points: np.ndarray, config: TacticalConfig) -> ObstacleDistance:
    """The obstacle-distance index of a map's obstacle returns (thinned to ``obstacle_voxel_m``,
    capped at ``obstacle_distance_cap_m``), built now: the layer's d2 queries it first."""
    return ObstacleDistance.from_points(obstacle_points, voxel_m=config.terrain.obstacle_voxel_m,
                                        cap_m=config.terrain.obstacle_distance_cap_m).prepare()


def terrain_map_from_inputs(inputs: MapInputs, config: TacticalConfig | None = None) -> TerrainMap:
    """Delaunay mesh with incenters -> obstacle distances, from :func:`map_inputs` (the rest of
    :func:`build_terrain_map`; the same map)."""
    config = config or TacticalConfig()
    vox = inputs.voxels
    timings = dict(inputs.timings_s)
    t0 = time.perf_counter()
    terrain_cells = vox.terrain_cells
    unexplored = vox.unexplored & ~vox.occupied
    # Unexplored cells sit at their centres, jittered by up to a quarter cell (fixed
    # seed): a regular grid is co-circular everywhere, which slows Qhull down ~2x.
    jitter = np.random.default_rng(0).uniform(-0.25, 0.25, (int(unexplored.sum()), 2)) * vox.cell_m
    cell_nodes = np.concatenate([
        np.column_stack([vox.terrain_xy[terrain_cells], vox.height[terrain_cells]]),
        np.column_stack([vox.terrain_xy[unexplored] + jitter, vox.ground[unexplored]]),
    ])
    cell_kind = np.concatenate([np.full(int(terrain_cells.sum()), NODE_TERRAIN, np.int8),
                                np.full(int(unexplored.sum()), NODE_UNEXPLORED, np.int8)])
    # one node per cell: the lattice route certifies most triangles without Qhull
    mesh = TerrainMesh.triangulate(cell_nodes, max_edge_m=MAX_EDGE_CELLS * vox.cell_m,
                                   lattice=(vox.origin, vox.cell_m))
    timings["delaunay_incenters"] = time.perf_counter() - t0

    nodes = np.concatenate([cell_nodes, mesh.incenters])
    # the mesh's vertices and incenters are the nodes' two parts: views, not a second copy
    mesh.vertices, mesh.incenters = nodes[:len(cell_nodes)], nodes[len(cell_nodes):]
    del cell_nodes
    n_tri = len(mesh.incenters)
    return TerrainMap(
        voxels=vox, mesh=mesh, nodes=nodes,
        node_kind=np.concatenate([cell_kind, np.full(n_tri, NODE_INCENTER, np.int8)]),
        distance=inputs.distance, offset=inputs.offset,
        unit_scale=inputs.unit_scale, timings_s=timings, obstacle_voxel_m=config.terrain.obstacle_voxel_m,
        unseen_rule=inputs.unseen_rule, obstacle_distance_mode=config.terrain.obstacle_distance,
    )


def build_terrain_map(cloud: PointCloud, labels: np.ndarray, config: TacticalConfig | None = None
                      ) -> TerrainMap:
    """Voxel map (eq. 1) -> Delaunay mesh with incenters -> obstacle distances
    (:func:`map_inputs`, then :func:`terrain_map_from_inputs`).

    Parameters
    ----------
    cloud : PointCloud
        The points, in metres.
    labels : (N,) int8
        0 terrain, 1 obstacle (a segmentation result or ground truth).
    """
    return terrain_map_from_inputs(map_inputs(cloud, labels, config), config)
