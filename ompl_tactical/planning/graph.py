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
from .cost import TacticalCost

__all__ = ["SearchGraph", "build_search_graph"]


@dataclass(eq=False)
class SearchGraph:
    """A directed graph in CSR arrays (both directions of each valid undirected edge).

    Attributes
    ----------
    positions : (N, 3) float64, metres
    indptr : (N + 1,) int32 ; indices : (E,) int32
    lengths : (E,) float32, metres, rounded up (the A* kernel's layout, see
        :func:`~ompl_tactical.planning.astar.csr_lengths`): 3-D length between the nodes; None
        until :meth:`edge_lengths` is asked (the planners read the edge costs, not these: 4
        bytes a directed edge, 0.9 GB of a 100 M point map, that building a map never holds)
    node_valid : (N,) bool
    layer : TraversabilityMap or None — the layer validity and edge costs come from
    first : (N,) int32 — how many of each source's edges begin their undirected pair (a source's
        slots list those first, :func:`~ompl_tactical.planning._graph_kernels.csr_from_pairs`)
    pairs, pair_of_edge : the undirected edges and the one of each directed edge, which only the
        edge costs read: given, or numbered from the CSR and ``first`` when first asked for (8
        bytes a directed edge that a map planned on by the kinematic planner never holds: 0.7 GB
        of a 2 km map)
    """

    positions: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    lengths: np.ndarray | None
    node_valid: np.ndarray
    layer: TraversabilityMap | None = None
    pairs: np.ndarray | None = None  # (M, 2) the undirected edges
    pair_of_edge: np.ndarray | None = None  # (E,) int32: the undirected edge of each directed one
    first: np.ndarray | None = None  # (N,) int32: how many of each source's edges begin their pair
    _fields: dict = field(default_factory=dict, repr=False)  # (mu1..mu4, prior) -> kappa field
    _costs: dict = field(default_factory=dict, repr=False)  # (mu1..mu4, prior) -> edge costs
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
        """CSR graph from undirected (M, 2) edges (each becomes two directed edges, grouped by
        source by a counting sort: :func:`~ompl_tactical.planning._graph_kernels.csr_from_pairs`)."""
        from ._graph_kernels import csr_from_pairs

        positions = np.ascontiguousarray(positions, dtype=np.float64)
        n = len(positions)
        edges = np.ascontiguousarray(np.asarray(edges, dtype=np.int64).reshape(-1, 2))
        if 2 * len(edges) >= 2 ** 31:
            raise PlanningError(f"A* takes graphs below 2**31 edges, got {2 * len(edges)}")
        indptr, indices, lengths, pair = csr_from_pairs(edges, n, positions)
        return cls(positions=positions, indptr=indptr, indices=indices, lengths=lengths,
                   node_valid=np.ones(n, bool) if node_valid is None else np.asarray(node_valid, bool),
                   layer=layer, pairs=edges, pair_of_edge=pair)

    def edge_lengths(self) -> np.ndarray:
        """(E,) float32 :attr:`lengths`, computed from the positions and the CSR when not given
        (:func:`~ompl_tactical.planning._graph_kernels.fill_lengths`) and kept."""
        if self.lengths is None:
            from ._graph_kernels import fill_lengths

            self.lengths = fill_lengths(np.ascontiguousarray(self.indptr), np.ascontiguousarray(self.indices),
                                        np.ascontiguousarray(self.positions, dtype=np.float64))
        return self.lengths

    def edge_costs(self, cost: TacticalCost) -> np.ndarray:
        """(E,) float32, rounded up: the eq. (3) cost of every directed edge's motion.

        Computed once per (mu1, mu2, mu3, mu4, prior) and undirected edge (a motion costs the same
        both ways) with the kernel the OMPL objective uses, and kept; rounding up keeps
        the eq. (4) heuristic consistent (see ``csr_lengths``).
        """
        key = self._key(cost)
        if key not in self._costs:
            from ._cost_kernels import graph_edge_costs, pair_dz

            kf, ground, known, ox, oy, cell = self.layer.cost_args(self.kappa_field(cost))
            pairs, pair_of_edge = self.pair_arrays()
            if self._pair_dz is None:  # mission-independent: the edges' height changes
                self._pair_dz = pair_dz(ground, known, ox, oy, cell, self.positions, pairs)
            self._costs[key] = graph_edge_costs(kf, ox, oy, cell, self.positions, pairs, self._pair_dz,
                                                pair_of_edge)
        return self._costs[key]

    def pair_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(pairs, pair_of_edge): as given, else numbered from the CSR and :attr:`first` (once)."""
        if self.pairs is None or self.pair_of_edge is None:
            if self.first is None:
                raise PlanningError("the graph has neither its undirected edges nor `first` to number them from")
            from ._graph_kernels import pairs_from_csr

            try:
                self.pairs, self.pair_of_edge = pairs_from_csr(self.indptr, self.indices, self.first)
            except ValueError as exc:
                raise PlanningError(f"the search graph's edges do not pair up: {exc}") from None
        return self.pairs, self.pair_of_edge

    def first_counts(self) -> np.ndarray:
        """(N,) int32 :attr:`first`, counted from the pairs when it was not given."""
        if self.first is None:
            self.first = np.bincount(self.pairs[:, 0], minlength=self.n_nodes).astype(np.int32)
        return self.first

    def kappa_field(self, cost: TacticalCost) -> np.ndarray:
        """(ny, nx) kappa of the layer's d2 for ``cost`` (what :meth:`edge_costs` integrates), kept.
        The kinematic planner needs only this: the graph's edge costs (87 M edges, ~8 s on a
        2 km map) are computed when the graph A* asks for them."""
        key = self._key(cost)
        if key not in self._fields:
            self._fields[key] = cost.field(self.layer)
        return self._fields[key]

    def _key(self, cost: TacticalCost) -> tuple:
        if self.layer is None:
            raise PlanningError("edge costs need the traversability layer; build the graph with build_search_graph")
        version = getattr(self.layer, "visibility_version", 0) if cost.mu4 > 0 else None
        return (cost.mu1, cost.mu2, cost.mu3, cost.mu4, version)

    def to_scipy(self, weights: np.ndarray):
        """The graph as a scipy CSR matrix with the given per-edge weights."""
        from scipy.sparse import csr_matrix

        return csr_matrix((weights, self.indices, self.indptr), shape=(self.n_nodes, self.n_nodes))

    def edge_sources(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_nodes), np.diff(self.indptr))


def _mesh_edges(tmap: TerrainMap) -> np.ndarray:
    """Undirected node-index edges: vertex-vertex, incenter-vertex, incenter-incenter."""
    from ._graph_kernels import candidate_edges

    if len(tmap.mesh.vertices) + len(tmap.mesh.triangles) >= 2 ** 31:
        raise PlanningError(f"the search graph takes below 2**31 nodes, got "
                            f"{len(tmap.mesh.vertices) + len(tmap.mesh.triangles)}")
    return candidate_edges(np.ascontiguousarray(tmap.mesh.triangles, dtype=np.int64), len(tmap.mesh.vertices))


def _node_cells(layer: TraversabilityMap, px: np.ndarray, py: np.ndarray) -> tuple[tuple, tuple]:
    """((cell, ground, known) of every node, the layer's arrays the edge kernel reads), by
    :func:`~ompl_tactical.planning._graph_kernels.node_cells` on every core (13 bytes a node)."""
    from .._parallel import over_cores
    from ._graph_kernels import node_cells

    valid, valid3, ground, known, ox, oy, cell, max_grade = layer.kernel_args
    if not (valid.shape == valid3.shape[:2] == ground.shape == known.shape):
        raise PlanningError(f"the layer's arrays disagree on its grid: valid {valid.shape}, by heading "
                            f"{valid3.shape}, ground {ground.shape}, known {known.shape}")
    n = len(px)
    index = np.int32 if valid.size < 2 ** 31 else np.int64
    cell_of, ground_of, known_of = np.empty(n, index), np.empty(n), np.empty(n, np.bool_)
    over_cores(n, lambda r: node_cells(px, py, ground, known, ox, oy, cell, r.start, r.stop, cell_of, ground_of,
                                       known_of))
    return (cell_of, ground_of, known_of), (valid, valid3, ox, oy, cell, max_grade)


def build_search_graph(tmap: TerrainMap, vehicle: VehicleConfig, planner: PlannerConfig | None = None,
                       layer: TraversabilityMap | None = None) -> SearchGraph:
    """The valid-edge CSR graph of ``tmap`` for ``vehicle`` (see the module docstring).

    ``layer`` defaults to :meth:`TraversabilityMap.from_terrain_map` (FCL footprint table included).
    """
    planner = planner or PlannerConfig()
    if layer is None:
        layer = TraversabilityMap.from_terrain_map(tmap, vehicle, planner.footprint_margin_m)
    from .._memory import release_freed_memory
    from .._parallel import over_cores
    from ._graph_kernels import (
        csr_from_pairs,
        first_counts,
        kept_rows,
        valid_edges_of_nodes,
    )

    pos = np.ascontiguousarray(tmap.nodes, dtype=np.float64)
    r, c, inside = layer.grid.index(pos[:, :2])
    valid = inside & layer.valid[r, c]
    del r, c, inside  # (N,) arrays are freed once used: 17 bytes a node
    release_freed_memory()  # those and the layer's temporaries (where glibc keeps freed blocks: the command line)
    edges = _mesh_edges(tmap)
    release_freed_memory()  # the edge keys' sort (16 bytes a triangle edge)
    keep = np.empty(len(edges), np.bool_)
    px, py = pos[:, 0], pos[:, 1]  # views: the kernels read them by node (a copy: 16 bytes a node)
    cells, ends = _node_cells(layer, px, py)  # each node's cell and ground, once
    over_cores(len(edges), lambda chunk: valid_edges_of_nodes(edges, chunk.start, chunk.stop, valid, *cells, px, py,
                                                              *ends, keep))
    cells = ends = px = py = None  # freed before the pairs (the lambda above holds the names)
    release_freed_memory()
    if len(edges) >= 2 ** 30:
        raise PlanningError(f"A* takes graphs below 2**31 edges, got {2 * len(edges)} candidates")
    pairs = kept_rows(edges, keep)
    edges = keep = None  # freed before the CSR
    release_freed_memory()
    indptr, indices, _, _ = csr_from_pairs(pairs, len(pos), pos, pair_of_edge=False, lengths=False)
    # the pairs are numbered again from the CSR when edge costs are first asked for (the graph
    # A*): the kinematic planner never needs them, and they are 8 bytes a directed edge; the
    # lengths, which no planner reads, are computed when asked (SearchGraph.edge_lengths)
    first = first_counts(pairs, len(pos))
    del pairs
    release_freed_memory()
    return SearchGraph(positions=pos, indptr=indptr, indices=indices, lengths=None, node_valid=valid,
                       layer=layer, first=first)
