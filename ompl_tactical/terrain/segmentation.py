r"""Terrain/obstacle segmentation: Algorithm 1 per scan, on the whole map, and tiled.

Three segmenters share one interface (:class:`Segmenter`): ``segment(cloud, rng)``
returns per-point labels (0 terrain, 1 obstacle).

``single-plane``
    Algorithm 1 once on the whole cloud, Z' = world Z. Right for a small, flat scan.
``per-scan``
    The paper's mode: Algorithm 1 on each scan in its sensor frame J (before the scans
    are aligned into I), Z' = the vehicle's body z axis from the scan's pose.
``whole-map``
    A 500 m map is not one plane. The map is cut into square tiles
    (``tile_size_m``); in every tile Algorithm 1 runs with a *lowest-surface prior*
    (a hypothesis loses ``below_penalty`` per point lying more than epsilon below it, so
    a roof or a canopy never beats the ground beneath it). Each tile plane is then
    *checked against its neighbours*, where the two planes meet (side midpoints and
    corners, so a curved hillside passes): a single tile standing more than
    ``max_step_m`` above most of its neighbours is rejected (a dense crown, a wall top),
    and so is every *raised plateau*, a connected set of mutually continuous tiles that
    stands above its surroundings along most of its rim and is smaller than
    ``max_building_m`` across (a roof of any size up to that, a bridge deck). Finally
    the inliers of the accepted planes give a ground elevation grid (``refine_cell_m``;
    cells standing above the line through their neighbours are cleared, empty cells
    are filled from their rims), and every point within ``refine_threshold_m`` of that
    surface is terrain, except near-ground points in a column that also rises
    0.3-1.2 m above it (the foot of a trunk, a wall or a rock). The last step follows
    the curvature of hills that a plane per tile cannot.

Parameters a user tunes: ``distance_threshold_m`` and ``refine_threshold_m`` (sensor
noise and ground roughness), ``cone_angle_deg`` (the steepest ground to accept),
``tile_size_m`` (smaller on rough relief, larger where obstacles are big),
``max_step_m`` (the highest ground step between neighbouring tiles) and
``max_building_m`` (the largest roof; a larger raised area is taken as a terrace).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..config import SegmentationConfig
from ..errors import SegmentationError
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud
from ..pointcloud.scans import scans_in_sensor_frames
from .grid import Grid
from .ground_surface import GroundSurface, _nanmedian0, _shift, raised_components
from .ransac import fit_plane_ransac, well_shaped

__all__ = [
    "Segmenter",
    "SinglePlaneSegmenter",
    "PerScanSegmenter",
    "WholeMapSegmenter",
    "make_segmenter",
    "segment_cloud",
]

log = logging.getLogger(__name__)


class Segmenter(Protocol):
    """Anything that labels a cloud's points as terrain (0) or obstacle (1)."""

    name: str

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        """(N,) int8 labels for ``cloud.points``."""
        ...


def _labels_from_mask(terrain: np.ndarray) -> np.ndarray:
    return np.where(terrain, TERRAIN, OBSTACLE).astype(np.int8)


@dataclass(frozen=True)
class SinglePlaneSegmenter:
    """Algorithm 1 on the whole cloud."""

    config: SegmentationConfig
    name: str = "single-plane"

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        try:
            _, inliers = fit_plane_ransac(cloud.points, c.distance_threshold_m, c.cone_angle_deg,
                                          max(c.iterations, 200), rng)
        except SegmentationError as exc:
            raise SegmentationError(f"{cloud.source}: {exc}") from None
        return _labels_from_mask(inliers)


@dataclass(frozen=True)
class PerScanSegmenter:
    """Algorithm 1 on every scan, in its sensor frame J (Section II-B).

    Needs ``cloud.scan_ids`` and ``cloud.scan_poses``. A scan with no admissible plane
    (the sensor saw only obstacles) is labelled obstacle throughout.
    """

    config: SegmentationConfig
    name: str = "per-scan"

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        terrain = np.zeros(len(cloud), dtype=bool)
        failed = 0
        for idx, local in scans_in_sensor_frames(cloud, self.name):
            try:
                _, inl = fit_plane_ransac(local, c.distance_threshold_m, c.cone_angle_deg,
                                          max(c.iterations, 100), rng)
            except SegmentationError:
                failed += 1
                continue
            terrain[idx[inl]] = True
        if failed:
            log.warning("%d scans had no admissible ground plane", failed)
        return _labels_from_mask(terrain)


@dataclass(frozen=True)
class WholeMapSegmenter:
    """Tiled Algorithm 1 with a lowest-surface prior, a neighbour check and a refit surface."""

    config: SegmentationConfig
    name: str = "whole-map"
    hypotheses_chunk: int = 256
    score_points: int = 64

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        pts = cloud.points
        c = self.config
        lo = pts[:, :2].min(axis=0)
        tiles = Grid.covering(pts[:, :2], c.tile_size_m, origin=lo)
        planes, best_tilt = self._tile_planes(pts, tiles, rng)
        if not np.isfinite(planes[:, 2]).any():
            raise SegmentationError(
                f"{cloud.source}: no tile of {c.tile_size_m:g} m has a ground plane within the cone "
                f"angle: the flattest RANSAC plane is tilted {best_tilt:.1f} deg from Z, above "
                f"cone_angle_deg = {c.cone_angle_deg:g} (is the cloud's Z axis up?)"
            )
        accepted = self._ground_components(planes, tiles) & self._raised_tiles_removed(planes, tiles)
        # Stage 3: a ground surface from the accepted planes' inliers, then reclassify.
        tile_of_point = tiles.flat_index(pts[:, :2])
        a, b, z0 = planes[:, 0], planes[:, 1], planes[:, 2]
        centre = tiles.flat_centres()[tile_of_point]
        pred = z0[tile_of_point] + a[tile_of_point] * (pts[:, 0] - centre[:, 0]) \
            + b[tile_of_point] * (pts[:, 1] - centre[:, 1])
        inlier = accepted[tile_of_point] & (np.abs(pts[:, 2] - pred) <= c.distance_threshold_m)
        # the lowest-band statistic is taken on residuals to the tile plane, so that a
        # steep slope across a cell does not bias it low
        resid = pts[inlier, 2] - pred[inlier]
        surface = GroundSurface.lowest(np.column_stack([pts[inlier, :2], resid]), lo, c.refine_cell_m,
                                       pts[:, :2].max(axis=0), c.distance_threshold_m)
        surface.add_planes(tiles, planes)
        surface.reject_plateaus(max(c.cell_step_m, c.refine_cell_m * np.tan(np.deg2rad(c.cone_angle_deg))),
                                c.max_building_m, max_gap_m=c.tile_size_m + c.refine_cell_m)
        surface.reject_bumps(c.cell_step_m)
        surface.fill_holes()
        height = pts[:, 2] - surface.height_at(pts[:, :2])
        terrain = np.abs(height) <= c.refine_threshold_m
        if c.foot_cell_m > 0:
            terrain &= ~_feet_of_obstacles(pts[:, :2], height, lo, c.foot_cell_m,
                                           c.refine_threshold_m, c.foot_height_m, c.foot_min_points)
        return _labels_from_mask(terrain)

    def _tile_planes(self, pts: np.ndarray, tiles: Grid, rng: np.random.Generator
                     ) -> tuple[np.ndarray, float]:
        """Per tile (a, b, z_centre, score) of the best admissible plane z = z0 + a dx + b dy,
        and the smallest tilt (degrees from Z) of any hypothesis drawn.

        Tiles with too few points, or no admissible hypothesis, get NaN.
        """
        c = self.config
        tid = tiles.flat_index(pts[:, :2])
        order = np.argsort(tid, kind="stable")
        counts = np.bincount(tid, minlength=tiles.size)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        out = np.full((tiles.size, 4), np.nan)
        good = np.flatnonzero(counts >= c.min_tile_points)
        cos_cone = np.cos(np.deg2rad(c.cone_angle_deg))
        centres = tiles.flat_centres()
        h, m = c.iterations, self.score_points
        flattest = -1.0  # largest n_z of any hypothesis: the best tilt, for the error message
        for chunk in np.array_split(good, max(1, int(np.ceil(len(good) / self.hypotheses_chunk)))):
            if len(chunk) == 0:
                continue
            st, ct = starts[chunk], counts[chunk]
            pick = st[:, None, None] + (rng.random((len(chunk), h, 3)) * ct[:, None, None]).astype(np.int64)
            tri = pts[order[pick]]  # (T, H, 3, 3)
            nrm = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
            ln = np.linalg.norm(nrm, axis=-1)
            shaped = (ln > 1e-12) & well_shaped(tri, ln, c.distance_threshold_m / 3)
            nrm = nrm / np.where(ln > 1e-12, ln, 1.0)[..., None]
            nrm *= np.where(nrm[..., 2] < 0, -1.0, 1.0)[..., None]
            admissible = shaped & (nrm[..., 2] >= cos_cone)
            off = -np.einsum("thk,thk->th", nrm, tri[:, :, 0])
            sp = st[:, None] + (rng.random((len(chunk), m)) * ct[:, None]).astype(np.int64)
            q = pts[order[sp]]  # (T, M, 3)
            r = np.einsum("thk,tmk->thm", nrm, q) + off[..., None]
            eps = c.distance_threshold_m
            score = (np.abs(r) <= eps).sum(-1) - c.below_penalty * (r < -eps).sum(-1)
            score = np.where(admissible, score, -np.inf)
            best = np.argmax(score, axis=1)
            ar = np.arange(len(chunk))
            n_b, d_b, s_b = nrm[ar, best], off[ar, best], score[ar, best]
            ok = np.isfinite(s_b)
            flattest = max(flattest, float(np.where(shaped, nrm[..., 2], -1.0).max()))
            cx, cy = centres[chunk, 0], centres[chunk, 1]
            nz = np.where(ok, n_b[:, 2], 1.0)  # inadmissible rows are dropped below
            # z = -(n_x x + n_y y + d) / n_z
            a = -n_b[:, 0] / nz
            b = -n_b[:, 1] / nz
            z0 = -(n_b[:, 0] * cx + n_b[:, 1] * cy + d_b) / nz
            out[chunk[ok]] = np.column_stack([a, b, z0, s_b])[ok]
        return out, float(np.rad2deg(np.arccos(np.clip(flattest, -1.0, 1.0))))

    def _raised_tiles_removed(self, planes: np.ndarray, tiles: Grid) -> np.ndarray:
        """Reject single tiles that stand above their neighbours (a crown, a wall top).

        For each of the 8 neighbours the step is this tile's plane minus the
        neighbour's, both evaluated where the two tiles meet (side midpoint or corner);
        a tile whose median step exceeds ``max_step_m`` is rejected. Two rounds, so a
        pair of raised tiles goes too. Components (:meth:`_ground_components`) catch
        plateaus of any size; this catches the small raised patch that still meets a
        neighbour's plane smoothly along one side.
        """
        c = self.config
        a, b, z = _plane_grids(planes, tiles)
        accepted = np.isfinite(z)
        h = c.tile_size_m / 2
        for _ in range(2):
            steps = []
            zz = np.where(accepted, z, np.nan)
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dx or dy:
                        mine = z + (a * dx + b * dy) * h
                        theirs = _shift(zz, dy, dx) - (_shift(a, dy, dx) * dx + _shift(b, dy, dx) * dy) * h
                        steps.append(mine - theirs)
            stack = np.stack(steps)
            have = np.isfinite(stack).sum(axis=0)
            raised = (have >= 2) & (_nanmedian0(stack) > c.max_step_m) & accepted
            if not raised.any():
                break
            accepted &= ~raised
        return accepted.reshape(-1)

    def _ground_components(self, planes: np.ndarray, tiles: Grid) -> np.ndarray:
        """Accept the tiles that belong to the ground: reject raised plateaus (roofs, crowns).

        Two 4-neighbouring tiles are *continuous* when their planes, evaluated at the
        middle of their shared side, differ by at most ``max_step_m``. Continuous tiles
        form components (a hillside is one however curved, since planes meet at side
        midpoints, not extrapolated to the far centre). Where two components touch,
        one stands above the other. A component is rejected when it stands above its
        kept neighbours along more of its rim than it lies below them, and covers less
        than ``max_building_m`` squared: a roof of any size up to that, a dense crown, a
        bridge deck; repeated until nothing changes, so a roof leaning on a higher one
        goes too. A courtyard or a ditch lies below its rim and is kept; a large
        upper terrace exceeds the size limit and is kept.
        """
        c = self.config
        ny, nx = tiles.shape
        a, b, z = _plane_grids(planes, tiles)
        have = np.isfinite(z)
        idx = np.arange(ny * nx).reshape(ny, nx)
        h = c.tile_size_m / 2
        pairs, steps = [], []
        # right neighbour (dx = 1) and upper neighbour (dy = 1): plane values at the side midpoint
        for sl_i, sl_j, ai, aj in (
            ((slice(None), slice(0, -1)), (slice(None), slice(1, None)), a, a),
            ((slice(0, -1), slice(None)), (slice(1, None), slice(None)), b, b),
        ):
            zi = z[sl_i] + ai[sl_i] * h
            zj = z[sl_j] - aj[sl_j] * h
            ok = have[sl_i] & have[sl_j]
            pairs.append(np.column_stack([idx[sl_i][ok], idx[sl_j][ok]]))
            steps.append((zi - zj)[ok])  # > 0: tile i stands above tile j
        raised = raised_components(np.vstack(pairs), np.concatenate(steps), c.max_step_m, ny * nx,
                                   int(c.max_building_m ** 2 / c.tile_size_m ** 2))
        return have.reshape(-1) & ~raised


def _plane_grids(planes: np.ndarray, tiles: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tile planes' slopes a, b and centre heights z as (ny, nx) grids."""
    ny, nx = tiles.shape
    return tuple(planes[:, k].reshape(ny, nx) for k in range(3))


def _feet_of_obstacles(xy: np.ndarray, height: np.ndarray, origin: np.ndarray, cell_m: float,
                       low_m: float, high_m: float, min_points: int) -> np.ndarray:
    """Points in a fine column that also holds points ``low_m``..``high_m`` above the ground.

    The foot of a trunk, a wall or a rock lies within the ground threshold, but the
    same column rises above it: those near-ground points belong to the obstacle.
    A canopy (higher than ``high_m``) does not mark the ground beneath it.
    """
    grid = Grid.covering(xy, cell_m, origin)
    flat = grid.flat_index(xy)
    rising = (height > low_m) & (height <= high_m)
    counts = np.bincount(flat[rising], minlength=grid.size)
    return counts[flat] >= min_points


def make_segmenter(config: SegmentationConfig, mode: str | None = None) -> Segmenter:
    """The segmenter for ``mode`` (default ``config.mode``), one of ``SEGMENTATION_MODES``.

    ``csf``, ``smrf`` and ``patchwork++`` are adapters to optional packages
    (:mod:`ompl_tactical.terrain.ground_filters`).
    """
    from .ground_filters import CSFSegmenter, PatchworkSegmenter, SMRFSegmenter

    segmenters = {"single-plane": SinglePlaneSegmenter, "per-scan": PerScanSegmenter,
                  "whole-map": WholeMapSegmenter, "csf": CSFSegmenter, "patchwork++": PatchworkSegmenter,
                  "smrf": SMRFSegmenter}
    mode = mode or config.mode
    if mode not in segmenters:
        raise SegmentationError(f"`mode` must be one of {tuple(segmenters)}, got {mode!r}")
    return segmenters[mode](config)


def segment_cloud(cloud: PointCloud, config: SegmentationConfig | None = None, seed: int = 0,
                  mode: str | None = None) -> np.ndarray:
    """Label ``cloud`` with the configured segmenter; deterministic in ``seed``."""
    config = config or SegmentationConfig()
    return make_segmenter(config, mode).segment(cloud, np.random.default_rng(seed))
