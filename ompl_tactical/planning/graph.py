r"""The search graph over the terrain map :math:`\mathcal{M}_\mathcal{T}`, in CSR form.

Nodes are the terrain map's nodes (terrain cells, unexplored cells, incenters). Edges
come from the Delaunay mesh: vertex-vertex (mesh edges), incenter-vertex (each
incenter to its triangle's three corners) and incenter-incenter (triangles that share
an edge). Unexplored cells are nodes like any other: unexplored space is traversable.

Validity is the traversability layer's (:mod:`ompl_tactical.terrain.traversability`),
read with the same kernels as the OMPL validity checker and motion validator: a node
is valid where the layer's cell is, an edge where the layer accepts the straight
motion between its nodes. The weight of an edge is the eq. (3) cost of that motion
(:func:`ompl_tactical.planning.cost.TacticalCost` and the kernel the OMPL objective
calls), so the OMPL objective's cost of an A* path is A*'s own cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import PlannerConfig, VehicleConfig
from ..errors import PlanningError
from ..terrain.terrain_map import TerrainMap
from ..terrain.traversability import TraversabilityMap
from .astar import csr_indptr, csr_lengths
from .cost import TacticalCost

__all__ = ["SearchGraph", "build_search_graph"]


@dataclass(eq=False)
class SearchGraph:
    """A directed graph in CSR arrays (both directions of each valid undirected edge).

    Attributes
    ----------
    positions : (N, 3) float64, metres
    indptr : (N + 1,) int32 ; indices : (E,) int32 ; lengths : (E,) float32, metres, rounded up
        (the A* kernel's layout, see :func:`~ompl_tactical.planning.astar.csr_lengths`): 3-D length
        between the nodes
    node_valid : (N,) bool
    layer : TraversabilityMap or None — the layer validity and edge costs come from
    """

    positions: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    lengths: np.ndarray
    node_valid: np.ndarray
    layer: TraversabilityMap | None = None
    pairs: np.ndarray | None = None  # (M, 2) the undirected edges
    pair_of_edge: np.ndarray | None = None  # (E,) int32: the undirected edge of each directed one
    _costs: dict = field(default_factory=dict, repr=False)  # (mu1..mu4, prior) -> (kappa field, edge costs)
    _pair_dz: np.ndarray | None = field(default=None, repr=False)  # height change of each pair

    @property
    def n_nodes(self) -> int:
        return int(len(self.positions))

    @property
    def n_edges(self) -> int:
        return int(len(self.indices))

    @classmethod
    def from_edges(cls, positions: np.ndarray, edges: np.ndarray, node_valid: np.ndarray | None = None,
                   layer: TraversabilityMap | None = None) -> SearchGraph:
        """CSR graph from undirected (M, 2) edges (each becomes two directed edges)."""
        positions = np.asarray(positions, dtype=np.float64)
        n = len(positions)
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
        src = np.concatenate([edges[:, 0], edges[:, 1]])
        dst = np.concatenate([edges[:, 1], edges[:, 0]])
        order = np.argsort(src, kind="stable")
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        pair = np.tile(np.arange(len(edges), dtype=np.int32), 2)[order]
        return cls(positions=positions, indptr=csr_indptr(indptr), indices=dst[order].astype(np.int32),
                   lengths=csr_lengths(np.concatenate([lengths, lengths])[order]),
                   node_valid=np.ones(n, bool) if node_valid is None else np.asarray(node_valid, bool),
                   layer=layer, pairs=np.ascontiguousarray(edges), pair_of_edge=pair)

    def edge_costs(self, cost: TacticalCost) -> np.ndarray:
        """(E,) float32, rounded up: the eq. (3) cost of every directed edge's motion.

        Computed once per (mu1, mu2, mu3, mu4, prior) and undirected edge (a motion costs the same
        both ways) with the kernel the OMPL objective uses, and kept; rounding up keeps
        the eq. (4) heuristic consistent (see ``csr_lengths``).
        """
        return self._mission(cost)[1]

    def kappa_field(self, cost: TacticalCost) -> np.ndarray:
        """(ny, nx) kappa of the layer's d2 for ``cost`` (what :meth:`edge_costs` integrated), kept."""
        return self._mission(cost)[0]

    def _mission(self, cost: TacticalCost) -> tuple[np.ndarray, np.ndarray]:
        if self.layer is None:
            raise PlanningError("edge costs need the traversability layer; build the graph with build_search_graph")
        version = getattr(self.layer, "visibility_version", 0) if cost.mu4 > 0 else None
        key = (cost.mu1, cost.mu2, cost.mu3, cost.mu4, version)
        if key not in self._costs:
            from ._cost_kernels import graph_edge_costs, pair_dz

            kf, ground, known, ox, oy, cell = self.layer.cost_args(cost.field(self.layer))
            if self._pair_dz is None:  # mission-independent: the edges' height changes
                self._pair_dz = pair_dz(ground, known, ox, oy, cell, self.positions, self.pairs)
            self._costs[key] = (kf, graph_edge_costs(kf, ox, oy, cell, self.positions, self.pairs, self._pair_dz,
                                                     self.pair_of_edge))
        return self._costs[key]

    def to_scipy(self, weights: np.ndarray):
        """The graph as a scipy CSR matrix with the given per-edge weights."""
        from scipy.sparse import csr_matrix

        return csr_matrix((weights, self.indices, self.indptr), shape=(self.n_nodes, self.n_nodes))

    def edge_sources(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_nodes), np.diff(self.indptr))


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
                       layer: TraversabilityMap | None = None) -> SearchGraph:
    """The valid-edge CSR graph of ``tmap`` for ``vehicle`` (see the module docstring).

    ``layer`` defaults to :meth:`TraversabilityMap.from_terrain_map` (FCL footprint table included).
    """
    planner = planner or PlannerConfig()
    if layer is None:
        layer = TraversabilityMap.from_terrain_map(tmap, vehicle, planner.footprint_margin_m)
    pos = tmap.nodes
    r, c, inside = layer.grid.index(pos[:, :2])
    valid = inside & layer.valid[r, c]
    edges = _mesh_edges(tmap)
    edges = edges[valid[edges[:, 0]] & valid[edges[:, 1]]]
    keep = layer.motions_valid(pos[edges[:, 0], :2], pos[edges[:, 1], :2])
    return SearchGraph.from_edges(pos, edges[keep], node_valid=valid, layer=layer)
