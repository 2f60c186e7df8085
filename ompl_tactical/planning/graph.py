r"""The search graph over the terrain map :math:`\mathcal{M}_\mathcal{T}`, in CSR form.

Nodes are the terrain map's nodes (terrain cells, unexplored cells, incenters). Edges
come from the Delaunay mesh: vertex-vertex (mesh edges), incenter-vertex (each
incenter to its triangle's three corners) and incenter-incenter (triangles that share
an edge). Lengths are 3-D, along the terrain.

Validity (the same rule the OMPL motion validator uses):

- a node is valid when its clearance (horizontal distance to the nearest occupied
  cell, from a Euclidean distance transform of the voxel map, minus half a cell) is at
  least half the vehicle's width plus ``footprint_margin_m``, and the terrain slope
  under it is within ``max_slope_deg``;
- an edge is valid when both ends are valid, its grade is within ``max_slope_deg``,
  and the clearance at points every half cell along it is also enough: the vehicle's
  footprint, swept along the edge, stays clear of obstacles.

Unexplored cells are nodes like any other: unexplored space is traversable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import PlannerConfig, VehicleConfig
from ..terrain.terrain_map import TerrainMap
from .astar import csr_indptr, csr_lengths

__all__ = ["SearchGraph", "build_search_graph", "clearance_grid"]


@dataclass(eq=False)
class SearchGraph:
    """A directed graph in CSR arrays (both directions of each valid undirected edge).

    Attributes
    ----------
    positions : (N, 3) float64, metres
    indptr : (N + 1,) int32 ; indices : (E,) int32 ; lengths : (E,) float32, metres, rounded up
    (the A* kernel's layout, see :func:`~ompl_tactical.planning.astar.csr_lengths`)
    obstacle_distance : (N,) float64, metres — d2(node, O), for kappa
    node_valid : (N,) bool
    clearance : (N,) float64, metres — horizontal clearance of each node
    footprint : FootprintGrid or None — the FCL table the validity came from
    """

    positions: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    lengths: np.ndarray
    obstacle_distance: np.ndarray
    node_valid: np.ndarray
    clearance: np.ndarray
    footprint: object = None

    @property
    def n_nodes(self) -> int:
        return int(len(self.positions))

    @property
    def n_edges(self) -> int:
        return int(len(self.indices))

    @classmethod
    def from_edges(cls, positions: np.ndarray, edges: np.ndarray, obstacle_distance: np.ndarray,
                   node_valid: np.ndarray | None = None, clearance: np.ndarray | None = None,
                   lengths: np.ndarray | None = None, footprint=None) -> SearchGraph:
        """CSR graph from undirected (M, 2) edges (each becomes two directed edges)."""
        positions = np.asarray(positions, dtype=np.float64)
        n = len(positions)
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if lengths is None:
            lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
        src = np.concatenate([edges[:, 0], edges[:, 1]])
        dst = np.concatenate([edges[:, 1], edges[:, 0]])
        ln = np.concatenate([lengths, lengths])
        order = np.argsort(src, kind="stable")
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        return cls(positions=positions, indptr=csr_indptr(indptr), indices=dst[order].astype(np.int32),
                   lengths=csr_lengths(ln[order]),
                   obstacle_distance=np.asarray(obstacle_distance, dtype=np.float64),
                   node_valid=np.ones(n, bool) if node_valid is None else np.asarray(node_valid, bool),
                   clearance=np.full(n, np.inf) if clearance is None else np.asarray(clearance, float),
                   footprint=footprint)

    def to_scipy(self, weights: np.ndarray):
        """The graph as a scipy CSR matrix with the given per-edge weights."""
        from scipy.sparse import csr_matrix

        return csr_matrix((weights, self.indices, self.indptr), shape=(self.n_nodes, self.n_nodes))

    def edge_sources(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_nodes), np.diff(self.indptr))


def clearance_grid(tmap: TerrainMap) -> np.ndarray:
    """(ny, nx) metres from each cell centre to the nearest blocked (occupied or void) cell's edge."""
    from scipy import ndimage

    occ = tmap.voxels.blocked
    if not occ.any():
        return np.full(occ.shape, np.inf)
    edt = ndimage.distance_transform_edt(~occ) * tmap.voxels.cell_m
    return np.maximum(edt - 0.5 * tmap.voxels.cell_m, 0.0)


def _sample_clearance(tmap: TerrainMap, grid: np.ndarray, xy: np.ndarray) -> np.ndarray:
    r, c, inside = tmap.voxels.cell_index(xy)
    out = grid[r, c]
    return np.where(inside, out, np.inf)


def _box_fits(tmap: TerrainMap, table: np.ndarray, xy: np.ndarray, bins: np.ndarray) -> np.ndarray:
    """The FCL table at points (N, 2) and heading bins (N,); points off the map fit."""
    r, c, inside = tmap.voxels.cell_index(xy)
    return ~inside | table[r, c, bins]


def _mesh_edges(tmap: TerrainMap) -> np.ndarray:
    """Undirected node-index edges: vertex-vertex, incenter-vertex, incenter-incenter."""
    tri = tmap.mesh.triangles
    n_v = len(tmap.mesh.vertices)
    t_ids = np.arange(len(tri))
    inc = n_v + t_ids  # node index of each triangle's incenter (nodes: vertices then incenters)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    owner = np.concatenate([t_ids, t_ids, t_ids])
    e.sort(axis=1)
    key = e[:, 0] * (n_v + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    inc_inc = np.column_stack([inc[owner[order[same]]], inc[owner[order[same + 1]]]])
    vv = np.column_stack(np.divmod(ks[np.r_[True, ks[1:] != ks[:-1]]], n_v + 1))
    iv = np.column_stack([np.repeat(inc, 3), tri.reshape(-1)])
    return np.concatenate([vv, iv, inc_inc])


def build_search_graph(tmap: TerrainMap, vehicle: VehicleConfig, planner: PlannerConfig | None = None,
                       footprint=None) -> SearchGraph:
    """The valid-edge CSR graph of ``tmap`` for ``vehicle`` (see the module docstring)."""
    from ..terrain.footprint import FootprintGrid, heading_bin

    planner = planner or PlannerConfig()
    if footprint is None:
        footprint = FootprintGrid.build(tmap, vehicle, planner.footprint_margin_m)
    table = footprint.valid
    max_tan = np.tan(np.deg2rad(vehicle.max_slope_deg))
    pos = tmap.nodes
    n_v = len(tmap.mesh.vertices)
    clear = _sample_clearance(tmap, footprint.clearance, pos[:, :2])
    # slope under each node: its triangle (incenters) or the mean of incident triangles (vertices)
    tri_slope_cos = tmap.mesh.normals[:, 2]
    corners = tmap.mesh.triangles.reshape(-1)
    tri_n = np.repeat(tmap.mesh.normals, 3, axis=0)
    vert_normal = np.column_stack([np.bincount(corners, tri_n[:, k], minlength=n_v) for k in range(3)])
    ln = np.linalg.norm(vert_normal, axis=1)
    vert_cos = np.where(ln > 0, vert_normal[:, 2] / np.where(ln > 0, ln, 1.0), 1.0)
    node_cos = np.concatenate([vert_cos, tri_slope_cos])
    cos_max = np.cos(np.deg2rad(vehicle.max_slope_deg))
    r, c, inside = tmap.voxels.cell_index(pos[:, :2])
    valid = inside & footprint.any_heading[r, c] & (node_cos >= cos_max)

    edges = _mesh_edges(tmap)
    a, b = pos[edges[:, 0]], pos[edges[:, 1]]
    keep = valid[edges[:, 0]] & valid[edges[:, 1]]
    horiz = np.linalg.norm(b[:, :2] - a[:, :2], axis=1)
    keep &= np.abs(b[:, 2] - a[:, 2]) <= max_tan * np.maximum(horiz, 1e-9)
    bins = heading_bin(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], table.shape[2])
    # the samples of the OMPL motion validator: both ends, and n = floor(horiz / half cell)
    # interior points at t = k / (n + 1)
    n_inner = (horiz / (0.5 * tmap.voxels.cell_m)).astype(np.int64)
    for k in range(-1, int(n_inner.max()) + 1 if len(n_inner) else 0):
        kk = np.flatnonzero(keep & ((n_inner >= k) | (k <= 0)))
        if not len(kk):
            continue
        t = np.full(len(kk), 1.0) if k == 0 else (np.zeros(len(kk)) if k == -1 else k / (n_inner[kk] + 1.0))
        fits = _box_fits(tmap, table, a[kk, :2] + (b[kk, :2] - a[kk, :2]) * t[:, None], bins[kk])
        keep[kk[~fits]] = False
    edges = edges[keep]
    return SearchGraph.from_edges(pos, edges, tmap.obstacle_distance, node_valid=valid, clearance=clear,
                                  footprint=footprint)
