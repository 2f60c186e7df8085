r"""The kinematic tactical A*: a kappa-weighted Hybrid-A* whose path keeps a turning radius.

The paper's A* searches the terrain mesh's graph; its path turns on the spot at mesh
nodes, which no car-like UGV can follow (the paper names "maximum speed and turn radius"
as future work). This planner searches (x, y, heading) instead (Dolgov et al. 2010,
the planner behind Nav2's Smac Hybrid-A*):

- **Motions**: forward arcs of ``planner.primitive_length_m`` at curvatures
  :math:`\{-1, -\tfrac12, 0, \tfrac12, 1\} / R_p`, :math:`R_p` = the vehicle's
  ``min_turn_radius_m`` x (1 + ``turn_radius_margin``) (the margin leaves room for the C2
  spline of the trajectory stage, which rounds the arcs' curvature jumps). Each arc is
  driven in chords of at most a quarter cell; every chord passes the traversability
  layer's motion rule at its own heading (the footprint of the heading bin), exactly as a
  graph edge does; sampled every fifth of a cell, the arc's footprint also fits
  ``TRACK_TOLERANCE_CELLS`` beside it and ``TRACK_TOLERANCE_DEG`` off its tangent, so the
  trajectory that follows it passes the same check (:mod:`ompl_tactical.trajectory.corridor`).
- **Cost**: eq. (3), the exact integral of kappa along every chord (the kernel of the
  graph's edge costs and of the OMPL objective), plus a small penalty per change of
  curvature (``SWITCH_PENALTY_M`` metres per full-lock change) that keeps the path from
  weaving; the reported cost is eq. (3) alone.
- **Heuristic**: the larger of eq. (4), :math:`(1-\mu_2)` x distance to the goal disk, and
  the eq. (3) cost-to-go of a 16-connected grid over the layer's cells (Dijkstra from the
  goal, ignoring the turning radius: the "holonomic with obstacles" heuristic of Hybrid-A*).
  The grid path is up to 2.7 % longer than a straight line, so the search is not exactly
  admissible; like every Hybrid-A* it is resolution-complete, not optimal.
- **Nodes**: closed per (layer cell, one of ``HEADING_BINS`` headings); the start takes
  every heading (the Table I missions give none) or the vehicle's own (online).

The goal test is the goal disk: the arc entering it stops at the chord that enters.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..config import PlannerConfig, SpeedConfig
from ..errors import ConfigError, PlanningError
from ..status import PlanStatus
from ..terrain.traversability import TraversabilityMap
from .cost import GoalDisk, TacticalCost

__all__ = ["KinematicPlanner", "KinematicPath", "HEADING_BINS", "SWITCH_PENALTY_M"]

#: Heading resolution of the closed set: 72 bins of 5 degrees.
HEADING_BINS = 72
#: Search penalty, metres, for a change of curvature from full left to full right lock.
SWITCH_PENALTY_M = 0.5
#: Relative curvature levels of the motion primitives (times 1 / R_p).
CURVATURE_LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: Weight of the heuristic (weighted A*: at most this factor above the search's optimum).
HEURISTIC_WEIGHT = 1.15
#: The arcs are checked also this far (cells) and this far (degrees) off themselves, room
#: for the trajectory's spline, which follows them within a few centimetres.
TRACK_TOLERANCE_CELLS = 0.1
TRACK_TOLERANCE_DEG = 3.0
#: Samples per metre of the dense path the planner returns.
SAMPLES_PER_M = 4


@dataclass(frozen=True)
class KinematicPath:
    """A kinematic plan, sampled every 1 / ``SAMPLES_PER_M`` metres (local metres, radians)."""

    xy: np.ndarray  # (N, 2)
    heading: np.ndarray  # (N,) rad
    curvature: np.ndarray  # (N,) 1/m, signed (left > 0), of the arc leaving each sample
    cost: float  # eq. (3), float64
    expanded: int
    seconds: float
    heuristic_s: float

    @property
    def length_2d_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.xy, axis=0), axis=1).sum())


def _kernels():
    from . import _hybrid_kernel

    return _hybrid_kernel


class KinematicPlanner:
    """Hybrid-A* (module docstring) on one traversability layer for one turning radius."""

    def __init__(self, layer: TraversabilityMap, radius_m: float, config: PlannerConfig | None = None,
                 max_nodes: int = 4_000_000, heuristic_weight: float = HEURISTIC_WEIGHT,
                 chord_cells: float = 1.0) -> None:
        if not (isinstance(radius_m, (int, float)) and math.isfinite(radius_m) and radius_m > 0):
            raise ConfigError(f"`radius_m` must be a finite radius > 0 m, got {radius_m!r}")
        self.layer = layer
        self.radius_m = float(radius_m)
        self.config = config or PlannerConfig()
        self.max_nodes = int(max_nodes)
        self.curvatures = np.array(CURVATURE_LEVELS) / self.radius_m
        self.step_m = float(self.config.primitive_length_m)
        self.chords = max(2, int(math.ceil(self.step_m / (chord_cells * layer.grid.cell_m))))
        self.heuristic_weight = float(heuristic_weight)

    def cost_to_go(self, goal: GoalDisk, kfield: np.ndarray) -> np.ndarray:
        """The heuristic grid (module docstring): eq. (3) cost-to-go per cell, (ny, nx)."""
        lay = self.layer
        ox, oy = lay.grid.origin
        goal_cells = goal.contains(lay.grid.flat_centres()).reshape(lay.grid.shape)
        h, _ = _kernels().grid_cost_to_go(lay.valid, lay.ground, lay.known, ox, oy, lay.grid.cell_m, kfield,
                                          goal_cells, np.inf)
        return h

    def plan(self, start_xy, goal: GoalDisk, cost: TacticalCost, start_heading: float | None = None,
             kfield: np.ndarray | None = None, start_speed_mps: float = 0.0,
             speed: SpeedConfig | None = None, free_start_m: float = 0.0) -> KinematicPath:
        """A path from ``start_xy`` (at ``start_heading``, radians, or any) into the goal disk.

        A vehicle moving at ``start_speed_mps`` turns no tighter than ``speed.a_lat_max_mps2``
        / v^2 while it can brake at ``speed.a_long_max_mps2`` (the online loop's replans).
        Arcs starting within ``free_start_m`` of the start are not checked (the online loop's
        way out of a pose the growing map no longer accepts).

        Raises
        ------
        PlanningError
            ``INFEASIBLE`` when no sequence of arcs reaches the disk (a passage narrower or a
            bend tighter than the radius allows), naming how close the search came.
        """
        lay = self.layer
        ox, oy = lay.grid.origin
        kfield = cost.field(lay) if kfield is None else kfield
        sp = speed or SpeedConfig()
        t0 = time.perf_counter()
        h = self.cost_to_go(goal, kfield)
        t1 = time.perf_counter()
        sx, sy = float(start_xy[0]), float(start_xy[1])
        r, c, inside = lay.grid.index(np.array([[sx, sy]]))
        if not inside[0] or (not np.isfinite(h[r[0], c[0]]) and free_start_m <= 0):
            raise PlanningError("goal disk is cut off from the start: no traversable passage joins them, whatever "
                                "the turning radius", PlanStatus.INFEASIBLE)
        free = start_heading is None
        res = _kernels().hybrid_astar(*lay.kernel_args, kfield, h, 0.0, cost.kappa_min, sx, sy,
                                      0.0 if free else float(start_heading), free, float(goal.centre_xy[0]),
                                      float(goal.centre_xy[1]), float(goal.radius_m), self.curvatures, self.step_m,
                                      self.chords, HEADING_BINS, SWITCH_PENALTY_M, self.heuristic_weight,
                                      TRACK_TOLERANCE_CELLS * lay.grid.cell_m, math.radians(TRACK_TOLERANCE_DEG),
                                      float(start_speed_mps) ** 2, sp.a_long_max_mps2, sp.a_lat_max_mps2,
                                      float(free_start_m), self.max_nodes)
        u, px, py, pth, parent, prim, nch, _g, expanded = res
        seconds = time.perf_counter() - t0
        if u < 0:
            closest = float(np.min(goal.distance(np.column_stack([px, py])))) if len(px) else float("nan")
            why = ("the search ran out of nodes" if u == -2 else
                   "no sequence of arcs of the turning radius reaches it")
            raise PlanningError(
                f"goal disk is out of reach at turning radius {self.radius_m:.2f} m: {why} (expanded "
                f"{expanded:,} states, closest {closest:.1f} m from the disk); a passage may be narrower or a bend "
                f"tighter than the vehicle can turn", PlanStatus.INFEASIBLE)
        chain = []
        while u >= 0:
            chain.append(u)
            u = parent[u]
        chain.reverse()
        xy, heading, curv = self._sample(chain, px, py, pth, prim, nch)
        path_cost = cost.path_cost(lay, xy, kfield)
        return KinematicPath(xy, heading, curv, path_cost, int(expanded), seconds, t1 - t0)

    def _sample(self, chain, px, py, pth, prim, nch):
        """Dense samples of the arcs along the node chain."""
        arc_point = _kernels().arc_point
        xs, ys, ths, ks = [px[chain[0]]], [py[chain[0]]], [pth[chain[0]]], []
        for a, b in zip(chain[:-1], chain[1:]):
            k = float(self.curvatures[prim[b]])
            length = self.step_m * nch[b] / self.chords
            n = max(1, int(math.ceil(length * SAMPLES_PER_M)))
            for j in range(1, n + 1):
                x, y, th = arc_point(px[a], py[a], pth[a], k, length * j / n)
                xs.append(x)
                ys.append(y)
                ths.append(th)
                ks.append(k)
        ks.append(ks[-1] if ks else 0.0)
        return np.column_stack([xs, ys]), np.array(ths), np.array(ks)
