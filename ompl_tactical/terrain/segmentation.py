r"""Terrain/obstacle segmentation: Algorithm 1 on the whole cloud, per scan, and the
whole-map ground filter built on it.

Three segmenters share one interface (:class:`Segmenter`): ``segment(cloud, rng)``
returns per-point labels (0 terrain, 1 obstacle).

``single-plane``
    Algorithm 1 once on the whole cloud, Z' = world Z. Right for a small, flat scan.
``per-scan``
    The paper's mode: Algorithm 1 on each scan in its sensor frame J (before the scans
    are aligned into I), Z' = the vehicle's body z axis from the scan's pose.
``whole-map``
    A map is not one plane: a ground filter for whole maps, dense vehicle scans and
    sparse airborne surveys alike, in four stages (:class:`WholeMapSegmenter`):

    1. *Algorithm 1 per tile*: the map is cut into square tiles (``tile_size_m``, larger
       where the survey is sparse, so a tile holds some 48 returns) and in each the
       best plane within the cone is found with a *lowest-surface prior* (a hypothesis
       loses ``below_penalty`` per point more than epsilon below it, so a roof or a
       canopy never beats the ground beneath it). The planes give the local ground
       slope; no admissible plane anywhere is an error naming the flattest tilt seen.
    2. *A lowest surface* (:mod:`~ompl_tactical.terrain.lowest_surface`): isolated low
       returns are dropped; each ``cell_m`` cell keeps its lowest return, moved to the
       cell's centre along its tile's plane; empty cells are filled (push-pull); a
       *progressive opening* with windows up to ``max_window_m`` flags every cell it
       lowers by more than ``opening_slope`` per metre of window (roofs, crowns, cars).
       A second pass raises that slope by ``slope_gain`` times the first pass's ground
       slope, so that steep hillsides and the convex edges of terraces stay ground.
    3. *Roofs larger than the window*: cells of the surface are joined where neighbours
       differ by at most ``max_step_m``; a component standing above its neighbours along
       most of its rim and smaller than ``max_building_m`` across is a roof (or a bridge
       deck), if it also stands 2 m above the lowest surface over a window as large as
       the largest building (so a courtyard, a ditch's far bank or a hillside terrace is
       not) and 2 m (a storey) above the ground within about three point spacings where
       there is ground that near (so a terrace bench or a bump on an embankment is not).
       No rim of ground around the roof is needed: a roof reaching the map's edge is
       judged on the rim it has (the survey's edge, not the grid's: a survey cut at an angle
       to the axes leaves empty corners, which count as beyond the edge). *Lower roofs inside
       higher ones* (a courtyard roof, a recessed section of a large hall) are found the other
       way round: a piece of the surface enclosed by higher returns along most of its rim,
       joined to no other ground through steps of at most ``max_step_m``, smaller than
       ``max_building_m`` across, that
       stands a storey above the ground filled in under it from the other pieces (a
       courtyard at street level does not). *Landforms* go back to the ground: a raised area of at
       least 1000 m^2 (its cells joined through steps of at most 0.5 m), standing a storey
       above the ground around it, that meets that ground in small steps along at least a
       fifth of its rim (some of it in a piece of the ground as large as a landform, not an
       island of a roof's own top), is an embankment, a dike or a mound, whose top the openings
       remove as they would a roof: a building meets the ground through walls all round, a
       bridge along its whole sides.
    4. *Classification*: every return within ``threshold_m`` plus ``threshold_slope_scalar``
       times the local slope of the ground surface is terrain (first with the wider
       ``provisional_threshold_m`` and ``provisional_slope_scalar`` band, from which the
       surface is refit twice), except near-ground returns in a fine column that also
       rises 0.3-1.2 m above it (the foot of a trunk, a wall or a rock). Then *faces*:
       a return with terrain both above and below it within about two point spacings,
       where that terrain rises at least ``face_grade`` (its height range over the window's
       width), is terrain too:
       cliffs, quarry walls and terrace risers, which every opening rejects with the rim
       above them (a building's wall has a roof above it, not terrain). Then *crests*: a
       return level with the terrain beside it (within ``threshold_m`` of the plane through
       that terrain), with terrain at least 2 m below it that falls no steeper than
       ``crest_grade`` and terrain between, is terrain too: the rim of a bench or a bank,
       which the filled surface rounds off where the survey is sparse (a roof's walls fall
       sheer, a bush stands above the plane).

Parameters a user tunes: ``threshold_m`` (sensor noise and ground roughness; 0.3 m
for a vehicle's LiDAR and most airborne surveys), ``max_window_m`` (the half-width of the
largest object the openings remove; buildings up to ``max_building_m`` are found by
stage 3), ``opening_slope`` (raise it on steep, rough terrain, lower it where low
objects on flat ground matter), ``cone_angle_deg`` (the steepest ground to accept) and
``max_building_m`` (the largest roof; a larger raised area is taken as a terrace) and
``face_grade`` (0 turns the face rule off, e.g. where sheer walls stand on terrain and a
terrace above them, as buildings dug into a hillside do) and ``crest_grade`` (0 turns the
crest rule off; raise it towards 1.5 where the benches of a quarry fall steeply).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from .._arrays import column_max, column_min
from .._memory import release_freed_memory
from ..config import SegmentationConfig
from ..errors import MapSizeError, NoGroundPlaneError, SegmentationError
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud
from ..pointcloud.scans import scans_in_sensor_frames
from .grid import KERNEL_MIN_POINTS, Grid, grade
from .ground_surface import GroundSurface
from .lowest_surface import (
    cell_minimum,
    fill_push_pull,
    low_clusters,
    low_outliers,
    opening_grade,
)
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
    """(N,) int8 labels of a terrain mask (written into an int8 array: ``np.where`` of the two
    labels made an int64 one first, 0.8 GB at 100 M points)."""
    terrain = np.asarray(terrain, bool)
    labels = np.full(len(terrain), OBSTACLE, np.int8)
    labels[terrain] = TERRAIN
    return labels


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
    """Tiled Algorithm 1, a progressive-opening lowest surface, roofs found from their rims,
    a slope-adaptive band (see the module doc)."""

    config: SegmentationConfig
    name: str = "whole-map"
    hypotheses_chunk: int = 256
    score_points: int = 64
    tile_points: int = 48        # returns per RANSAC tile aimed at in sparse surveys
    refits: int = 2              # refits of the ground surface from the band's returns
    outlier_rounds: int = 3      # rounds of the low-outlier test, each on what the last left
    slope_smooth_m: float = 5.0  # the first pass's ground slope is taken over this window
    roof_height_m: float = 2.0   # a roof stands this high above the building-wide lowest surface
    #                              and above the ground within ~3 point spacings, where there is some

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        pts = cloud.points
        c = self.config
        lo, hi = column_min(pts[:, :2]), column_max(pts[:, :2])  # every grid below covers them from these
        spacing = _point_spacing(pts[:, :2], lo, hi)
        # 1. Algorithm 1 per tile: the local ground plane (its slope) under the lowest-surface prior
        tile_m = max(c.tile_size_m, spacing * np.sqrt(self.tile_points))
        tiles = Grid.covering(pts[:, :2], tile_m, origin=lo, upper=hi)
        tile_of_point = tiles.flat_index(pts[:, :2], tiles.index_dtype)  # int32: 4 bytes a point
        planes, best_tilt = self._tile_planes(pts, tiles, tile_of_point, rng)
        release_freed_memory()  # the tiles' sort and draws (where glibc keeps freed blocks)
        if not np.isfinite(planes[:, 2]).any():
            raise NoGroundPlaneError(
                f"{cloud.source}: no tile of {tile_m:g} m has a ground plane within the cone "
                f"angle: the flattest RANSAC plane is tilted {best_tilt:.1f} deg from Z, above "
                f"cone_angle_deg = {c.cone_angle_deg:g} (is the cloud's Z axis up?)"
            )
        # 2. the lowest surface: cell minima at the cell centres, low outliers dropped
        grid = Grid.covering(pts[:, :2], c.cell_m, origin=lo, upper=hi)
        cell_of_point = grid.flat_index(pts[:, :2], grid.index_dtype)
        if len(pts) >= KERNEL_MIN_POINTS:  # one pass, no (N,) temporaries
            from ._segmentation_kernels import centred_heights

            z_centred = centred_heights(pts, cell_of_point, tile_of_point, planes, grid.origin[0], grid.origin[1],
                                        grid.cell_m, grid.shape[1])
        else:
            slope_x = np.nan_to_num(planes[tile_of_point, 0])
            slope_y = np.nan_to_num(planes[tile_of_point, 1])
            centre = grid.flat_centres()[cell_of_point]
            z_centred = pts[:, 2] - slope_x * (pts[:, 0] - centre[:, 0]) - slope_y * (pts[:, 1] - centre[:, 1])
            del slope_x, slope_y, centre
        del tile_of_point  # (N,) arrays are freed once used: 8 bytes a point each (0.8 GB at 100 M)
        usable = np.ones(len(pts), bool)
        zmin = cell_minimum(z_centred, cell_of_point, grid.size, usable)  # once per set of usable returns
        if c.low_outlier_m > 0:
            for _ in range(self.outlier_rounds):  # a round can uncover lows its neighbours hid
                found = low_outliers(pts, z_centred, cell_of_point, grid, spacing, c.low_outlier_m, usable, zmin)
                if not found.any():
                    break
                usable &= ~found
                zmin = cell_minimum(z_centred, cell_of_point, grid.size, usable)
        # the tiles' ground slope at every cell: steps between cells are measured from it (stage 3)
        gradient = _cell_gradient(planes, tiles, grid)
        if c.low_outlier_m > 0:  # clusters of lows, which vouch for each other above
            below = low_clusters(zmin.reshape(grid.shape), c.cell_m, spacing, np.hypot(*gradient)).reshape(-1)
            in_cluster = np.isfinite(below)
            if in_cluster.any():
                idx = np.flatnonzero(in_cluster[cell_of_point] & usable)
                usable[idx[z_centred[idx] <= below[cell_of_point[idx]]]] = False
                zmin = cell_minimum(z_centred, cell_of_point, grid.size, usable)
            del below, in_cluster
        zmin = zmin.reshape(grid.shape)
        del z_centred
        release_freed_memory()
        dem = self._ground_surface(zmin, lo, spacing, gradient)
        release_freed_memory()  # the surface's grid temporaries (where glibc keeps freed blocks)
        terrain = self._classify(pts, dem, lo, grid, cell_of_point, usable, spacing, hi)
        return _labels_from_mask(terrain)

    def _ground_surface(self, zmin: np.ndarray, lo: np.ndarray, spacing: float,
                        gradient: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Stages 2-3: the filled ground surface from the cell minima, by a progressive opening
        at ``opening_slope`` and again at the slope raised by ``slope_gain`` x that surface's
        grade (over ``slope_smooth_m``)."""
        from scipy import ndimage

        c = self.config
        known = np.isfinite(zmin)
        filled = fill_push_pull(zmin)
        roof_floor = self._building_floor(filled, c.cell_m, _survey_footprint(known, spacing, c.cell_m))
        removed = opening_grade(filled, c.cell_m, c.max_window_m)  # both passes' openings (one slope each)
        dem, landform = self._ground_pass(zmin, known, filled, roof_floor, removed, lo, spacing, c.opening_slope,
                                          gradient, last=c.slope_gain <= 0)
        if c.slope_gain > 0:
            smooth = ndimage.uniform_filter(dem, size=max(1, int(round(self.slope_smooth_m / c.cell_m))) | 1,
                                            mode="nearest")
            slope = c.opening_slope + c.slope_gain * grade(smooth, c.cell_m)
            dem, _ = self._ground_pass(zmin, known, filled, roof_floor, removed, lo, spacing, slope, gradient,
                                       landform)
        return dem

    def _ground_pass(self, zmin, known, filled, roof_floor, removed, lo, spacing, slope, gradient=None,
                     landform_before: np.ndarray | None = None, last: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """One pass: the openings flag objects (``removed``: :func:`opening_grade` of ``filled``,
        above ``slope``), the plateau rule (gated by the building-wide floor) finds roofs wider
        than the windows, landforms come back, decks too with ``bridges: ground``; the remaining
        cells filled. In the ``last`` pass the vegetation on a landform is left out (the cells of
        it that the smallest opening, 3 x 3 cells, lowers by more than ``slope`` allows: bushes
        and trees standing on an embankment; its crest, wider than that, stays); not in the first,
        whose surface sets the second's slope (left out there, it smoothed that surface over a
        block of roofs the first pass took for a landform, and the second then took it too: a
        synthetic city segmented in 100 m tiles, 8,044 wrong returns in one tile against 1,263).
        Returns (the filled surface, the landform cells).

        ``landform_before``: the landforms of a pass at a lower slope, whose cells stay landforms.
        The steeper slope keeps a landform's flanks as ground, which leaves its crest raised in
        pieces, each smaller than :data:`LANDFORM_M2` or with too little of its rim on the
        ground: on their own they would be taken for buildings, and which of them passes the
        rim test turned on a few cells (ISPRS samp61, its embankments: 1.36-1.99 % total error
        over RANSAC seeds 0-7; 1.03-1.12 % with this rule and the vegetation's)."""
        c = self.config
        objects = removed > slope
        ground_cells = np.where(known & ~objects, zmin, np.nan)
        surface = GroundSurface(lo, c.cell_m, ground_cells.copy())
        # the share of cells with a return when returns fall one per spacing^2 (Poisson)
        known_share = 1.0 - float(np.exp(-((c.cell_m / spacing) ** 2)))
        surface.reject_plateaus(c.max_step_m, c.max_building_m, max_gap_m=max(3 * c.cell_m, 5 * spacing),
                                gradient=gradient, known_share=known_share)
        roof = np.isfinite(ground_cells) & ~np.isfinite(surface.z) & (zmin - roof_floor > self.roof_height_m)
        if roof.any():  # terrace risers and bumps are raised plateaus too, but lower than a storey
            reach = max(3, int(np.ceil(3 * spacing / c.cell_m)))
            roof &= ~_low_rimmed(roof, ground_cells, zmin, self.roof_height_m, reach)
        ground_cells = np.where(roof, np.nan, ground_cells)
        pits = _raised_pits(ground_cells, known, filled, zmin, spacing, c, self.roof_height_m, gradient)
        pits &= zmin - roof_floor > self.roof_height_m
        ground_cells = np.where(pits, np.nan, ground_cells)
        raised = objects | roof | pits
        landform = _landforms(filled, known, raised, ground_cells, c, self.roof_height_m, known_share, spacing)
        if landform_before is not None:
            landform |= _confirmed(landform_before, raised) & raised
        terrain = landform & known
        if last and terrain.any():  # what stands on a landform: cells a 3 x 3 opening lowers by more than the slope
            terrain &= ~(opening_grade(filled, c.cell_m, c.cell_m) > slope)
        ground_cells = np.where(terrain, zmin, ground_cells)
        if c.bridges == "ground":
            deck = _bridge_decks(filled, known, raised & ~landform, np.isfinite(ground_cells), c, spacing)
            ground_cells = np.where(deck & known, zmin, ground_cells)
        return fill_push_pull(ground_cells), landform

    def _classify(self, pts, dem, lo, grid: Grid, cell_of_point, usable, spacing: float, hi=None) -> np.ndarray:
        """Stage 4: (N,) bool terrain: within the slope-adaptive band of the surface, which is
        refit ``refits`` times from the returns in it; the feet of obstacles excepted."""
        c = self.config

        kernels = len(pts) >= KERNEL_MIN_POINTS  # one pass each, no (N,) temporaries
        if kernels:
            from .._parallel import over_cores
            from ._segmentation_kernels import band_of_surface

        def band(dem, threshold, scalar):
            if kernels:  # the heights above the surface computed where they are used, not stored
                height = _SurfaceHeights(pts, *GroundSurface(lo, c.cell_m, dem).bilinear_args())
                cell_grade = np.ascontiguousarray(grade(dem, c.cell_m).reshape(-1))
                inside = np.empty(len(pts), np.bool_)
                over_cores(len(pts), lambda r: band_of_surface(pts, *height[1:], cell_grade, cell_of_point, usable,
                                                               threshold, scalar, inside, r.start, r.stop))
                return height, inside
            height = pts[:, 2] - GroundSurface(lo, c.cell_m, dem).height_at(pts[:, :2])
            slope = grade(dem, c.cell_m).reshape(-1)[cell_of_point]  # the cell's grade
            return height, usable & (np.abs(height) <= threshold + scalar * slope)

        height, terrain = band(dem, c.provisional_threshold_m, c.provisional_slope_scalar)
        for _ in range(self.refits):
            if kernels:
                cnt, tot = _masked_height_sums(pts, height, cell_of_point, terrain, grid.size)
            else:
                cnt = np.bincount(cell_of_point[terrain], minlength=grid.size)
                tot = np.bincount(cell_of_point[terrain], weights=height[terrain], minlength=grid.size)
            del height, terrain  # before the next band's: one (N,) pair alive at a time
            dem = dem + fill_push_pull(np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan).reshape(grid.shape))
            height, terrain = band(dem, c.threshold_m, c.threshold_slope_scalar)
        if c.foot_cell_m > 0:
            terrain &= ~_feet_of_obstacles(pts[:, :2], height, lo, c.foot_cell_m,
                                           c.threshold_m, c.foot_height_m, c.foot_min_points, upper=hi)
        del height  # (small clouds: 8 bytes a point) not needed by the faces
        if c.face_grade > 0:
            terrain |= usable & _terrain_faces(pts, terrain, grid, cell_of_point, spacing, c.face_grade)
        if c.crest_grade > 0:
            _add_crests(pts, terrain, usable, grid, cell_of_point, spacing, c.crest_grade, c.threshold_m,
                        self.roof_height_m)
        return terrain

    def _building_floor(self, filled: np.ndarray, cell_m: float, footprint: np.ndarray) -> np.ndarray:
        """The lowest surface over square windows as wide as the largest building that lie
        wholly inside the map (an opening); -inf where no such window covers a cell.

        Windows are not allowed over the map's edge: beyond it nothing is known, and a
        roof that reaches the edge must not look wider than it is seen. The edge is the
        survey's (``footprint``, :func:`_survey_footprint`), not the grid's: a survey whose
        outline is not the grid's rectangle (cut along a road, or at an angle to the axes)
        leaves empty corners that the fill gives the heights of the roofs beside them, and a
        window over them took such a roof's own height for the floor. ISPRS samp42 turned
        15 / 30 / 60 / 75 deg: 1.50 / 2.27 / 2.27 / 2.69 -> 1.32 / 1.98 / 2.05 / 2.16 % total
        error (the landform rule's guard in place); unturned, the six samples, the built-in world
        and the synthetic tiles are unchanged, samp53 at a quarter of its returns loses
        0.2-0.3 %, its quarry at the edge of a 4.6 m spaced survey. A survey narrower than the
        largest building (a strip, a small sample) takes the widest window that fits in it:
        with none at all, every raised area there passed the floor's test (ISPRS samp42's
        southern half alone, 230 m x 100 m: the tracks between its trains taken for lower roofs,
        18.9 % total error; 2.8 % now).
        """
        from scipy import ndimage

        half = max(1, int(np.ceil(self.config.max_building_m / 2 / cell_m)))
        # a survey narrower than the largest building: the widest window that fits in it (the
        # chessboard distance to the outside or the grid's border), not none at all
        room = int(ndimage.distance_transform_cdt(np.pad(footprint, 1), metric="chessboard").max()) - 1
        half = max(1, min(half, room))
        size = 2 * half + 1
        eroded = ndimage.minimum_filter(filled, size=size, mode="nearest")
        # the window's centre where the whole window lies in the footprint (a square erosion)
        inside = ndimage.minimum_filter(footprint.view(np.uint8), size=size, mode="constant", cval=0).view(bool)
        eroded = np.where(inside, eroded, -np.inf)
        return ndimage.maximum_filter(eroded, size=size, mode="constant", cval=-np.inf)

    def _tile_planes(self, pts: np.ndarray, tiles: Grid, tid: np.ndarray, rng: np.random.Generator,
                     route: str | None = None) -> tuple[np.ndarray, float]:
        """Per tile (a, b, z_centre, score) of the best admissible plane z = z0 + a dx + b dy,
        and the smallest tilt (degrees from Z) of any hypothesis drawn; ``tid`` is each point's
        flat tile index.

        Tiles with too few points, or no admissible hypothesis, get NaN. ``route``: ``"fused"``
        (one numba pass per chunk of tiles, the default from :data:`KERNEL_MIN_POINTS` points),
        ``"scores"`` (NumPy for the hypotheses, numba for their scores) or ``"numpy"`` (the
        default below): the same numbers each way (tested).
        """
        c = self.config
        counts = np.bincount(tid, minlength=tiles.size)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        if route is None:
            route = "fused" if len(pts) >= KERNEL_MIN_POINTS else "numpy"
        kernels = route != "numpy"
        if kernels:
            from ._segmentation_kernels import (
                best_tile_planes,
                order_by_bucket,
                plane_scores,
            )

            order = order_by_bucket(tid, starts, np.empty(0, np.int32 if len(tid) < 2 ** 31 else np.int64))
        else:
            order = np.argsort(tid, kind="stable")
        out = np.full((tiles.size, 4), np.nan)
        good = np.flatnonzero(counts >= c.min_tile_points)
        cos_cone = np.cos(np.deg2rad(c.cone_angle_deg))
        centres = tiles.flat_centres()
        h, m = c.iterations, self.score_points
        chunks = [ch for ch in np.array_split(good, max(1, int(np.ceil(len(good) / self.hypotheses_chunk))))
                  if len(ch)]
        # the random draws first, in order (the same stream as one chunk after the other), then the
        # chunks on every core: numpy's gathers and the score kernel release the GIL
        draws = [(rng.random((len(ch), h, 3)), rng.random((len(ch), m))) for ch in chunks]

        def fit(k: int) -> float:
            """Fit chunk ``k``'s tiles into ``out``; its largest n_z of any shaped hypothesis."""
            chunk, (u_pick, u_score) = chunks[k], draws[k]
            if route == "fused":  # the same numbers in one pass, with no (tiles x hypotheses) temporaries
                n_b, d_b, s_b = np.empty((len(chunk), 3)), np.empty(len(chunk)), np.empty(len(chunk))
                top = best_tile_planes(pts, order, starts, counts, chunk, u_pick, u_score,
                                       c.distance_threshold_m / 3, cos_cone, c.distance_threshold_m,
                                       float(c.below_penalty), n_b, d_b, s_b)
                self._store_planes(out, chunk, centres, n_b, d_b, s_b)
                return top
            st, ct = starts[chunk], counts[chunk]
            pick = st[:, None, None] + (u_pick * ct[:, None, None]).astype(np.int64)
            tri = pts[order[pick]]  # (T, H, 3, 3)
            nrm = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
            ln = np.linalg.norm(nrm, axis=-1)
            shaped = (ln > 1e-12) & well_shaped(tri, ln, c.distance_threshold_m / 3)
            nrm = nrm / np.where(ln > 1e-12, ln, 1.0)[..., None]
            nrm *= np.where(nrm[..., 2] < 0, -1.0, 1.0)[..., None]
            admissible = shaped & (nrm[..., 2] >= cos_cone)
            p0 = tri[:, :, 0]  # the dot product summed x, y, z in order (as the fused kernel does)
            off = -(nrm[..., 0] * p0[..., 0] + nrm[..., 1] * p0[..., 1] + nrm[..., 2] * p0[..., 2])
            sp = st[:, None] + (u_score * ct[:, None]).astype(np.int64)
            q = pts[order[sp]]  # (T, M, 3)
            eps = c.distance_threshold_m
            if kernels:
                score = plane_scores(nrm, off, q, eps, float(c.below_penalty))
            else:
                r = np.einsum("thk,tmk->thm", nrm, q) + off[..., None]
                score = (np.abs(r) <= eps).sum(-1) - c.below_penalty * (r < -eps).sum(-1)
            score = np.where(admissible, score, -np.inf)
            best = np.argmax(score, axis=1)
            ar = np.arange(len(chunk))
            self._store_planes(out, chunk, centres, nrm[ar, best], off[ar, best], score[ar, best])
            return float(np.where(shaped, nrm[..., 2], -1.0).max())

        from .._parallel import over_cores

        # the largest n_z of any hypothesis: the best tilt, for the error message
        flattest = max([-1.0, *(f for part in over_cores(len(chunks), lambda ks: [fit(k) for k in ks])
                                for f in part)])
        return out, float(np.rad2deg(np.arccos(np.clip(flattest, -1.0, 1.0))))


    @staticmethod
    def _store_planes(out: np.ndarray, chunk: np.ndarray, centres: np.ndarray, n_b: np.ndarray, d_b: np.ndarray,
                      s_b: np.ndarray) -> None:
        """Rows ``chunk`` of ``out``: (a, b, z at the tile's centre, score) of each tile's best
        plane n . p + d = 0 (unit normal ``n_b``, offset ``d_b``, score ``s_b``; -inf: none)."""
        ok = np.isfinite(s_b)
        cx, cy = centres[chunk, 0], centres[chunk, 1]
        nz = np.where(ok, n_b[:, 2], 1.0)  # inadmissible rows are dropped below
        # z = -(n_x x + n_y y + d) / n_z
        a = -n_b[:, 0] / nz
        b = -n_b[:, 1] / nz
        z0 = -(n_b[:, 0] * cx + n_b[:, 1] * cy + d_b) / nz
        out[chunk[ok]] = np.column_stack([a, b, z0, s_b])[ok]  # chunks hold disjoint tiles


def _survey_footprint(known: np.ndarray, spacing: float, cell_m: float) -> np.ndarray:
    """(ny, nx) bool: the cells inside the survey's outline: the cells with a return grown by
    two point spacings (so a sparse survey's cells join up), every hole that does not reach the
    grid's border filled in (a data gap inside the map, a pond or a roof's shadow, is inside it;
    the empty corners of a survey cut at an angle to the grid's axes are not), then shrunk back
    by as much (the grid's border counts as inside: the survey may run on beyond it)."""
    from scipy import ndimage

    reach = max(1, int(np.ceil(2 * spacing / cell_m)))
    square = np.ones((3, 3), bool)
    inside = ndimage.binary_fill_holes(ndimage.binary_dilation(known, structure=square, iterations=reach))
    return ndimage.binary_erosion(inside, structure=square, iterations=reach, border_value=1)


def _cell_gradient(planes: np.ndarray, tiles: Grid, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """(dz/dx, dz/dy) of the local ground at every cell of ``grid``: per tile, the median of
    the RANSAC planes' slopes over the 3 x 3 tiles around it (a tile across a roof's edge or a
    crown fits a plane between the two; its neighbours outvote it); a tile with no admissible
    plane (too few returns, or steeper than the cone) takes its nearest tile's; 0 when no tile
    has one."""
    from scipy import ndimage

    at_cell = tiles.flat_index(grid.flat_centres())
    known = np.isfinite(planes[:, 0]).reshape(tiles.shape)
    if not known.any():
        return np.zeros(grid.shape), np.zeros(grid.shape)
    nearest = ndimage.distance_transform_edt(~known, return_distances=False, return_indices=True)
    out = []
    for k in (0, 1):
        g = planes[:, k].reshape(tiles.shape)[nearest[0], nearest[1]]
        med = ndimage.median_filter(g, size=3, mode="nearest")
        out.append(med.reshape(-1)[at_cell].reshape(grid.shape))
    return out[0], out[1]


def _point_spacing(xy: np.ndarray, lo: np.ndarray, hi: np.ndarray | None = None) -> float:
    """The mean distance between returns: sqrt(area / N) over the 5 m cells from ``lo`` (the
    points' lower-left bound) that hold any (so an irregular survey outline or a lake does not
    count as sparse); ``hi``: their upper-right bound, if known."""
    cells = Grid.covering(xy, 5.0, origin=lo, upper=hi)
    occupied = np.count_nonzero(np.bincount(cells.flat_index(xy, cells.index_dtype), minlength=cells.size))
    return float(np.sqrt(25.0 * occupied / max(len(xy), 1)))


#: A continuous raised surface (a landform, a bridge deck): neighbouring cells differ by at most
#: this much (the trees or roofs on and beside it stand apart by more).
SURFACE_STEP_M = 0.5
#: Landforms (stage 3): a raised area at least this large (its cells joined through steps of at most
#: SURFACE_STEP_M) ...
LANDFORM_M2 = 1000.0
#: ... meeting the ground within a step along at least this share of its rim ...
LANDFORM_JOINED = 0.2


def _landforms(filled: np.ndarray, known: np.ndarray, raised: np.ndarray, ground_cells: np.ndarray,
               c: SegmentationConfig, height_m: float, known_share: float, spacing: float) -> np.ndarray:
    """(ny, nx) bool: raised cells that are terrain: embankments, dikes, mounds.

    A component of ``raised`` cells 8-connected through steps of at most :data:`SURFACE_STEP_M`
    (a landform's surface is continuous; the trees or roofs on and beside it stand apart), of
    at least :data:`LANDFORM_M2`, whose known cells stand ``height_m`` (their 90th percentile)
    above the ground surface filled in under it, and whose rim meets the known ground
    (``ground_cells`` finite) within ``max_step_m`` of the component's nearest cell along at
    least :data:`LANDFORM_JOINED` of it. A building meets the ground through walls all round
    (the six ISPRS samples' roofs of 1000 m^2 or more: at most 0.11), a bridge along its whole
    sides (samp21's: 0.14, its two ends only; and 446 m^2), a landform through its slopes (samp61's
    embankments: 0.29-0.94). And the ground it meets must be the ground: some of the joined rim
    must lie in a piece of the ground (:func:`_ground_pieces`) of :data:`LANDFORM_M2` or more
    (its cells over ``known_share``, the share of cells a survey this dense has returns in).
    Found on ISPRS samp42 turned by 15-75 deg (the survey's outline then cuts its roofs at an
    angle): a roof in a corner met only cells of its own top that no rule had rejected, islands
    of at most 54 m^2, which passed the share test with 5 of 5 or 20 of 20 and brought the roof
    in as ground (1.44 -> 3.79 % at 15 deg, 3.48 % at 60); samp61's embankments, at any angle and
    at half its returns, meet pieces of 49,000 m^2 and more (along 1-33 joined cells; the rest
    of their joined rims, at half the returns, are isolated returns on their flanks, pieces of
    10-60 m^2, so a majority rule lost one of them).
    """
    from scipy import ndimage

    out = np.zeros(raised.shape, bool)
    # a landform lies inside an 8-connected component of raised cells at least as large
    coarse, _ = ndimage.label(raised, structure=np.ones((3, 3), bool))
    big = (np.bincount(coarse.ravel()) * c.cell_m ** 2 >= LANDFORM_M2)[coarse] & raised
    if not big.any():
        return out
    labels = _step_components(big, filled, SURFACE_STEP_M)
    ground = np.isfinite(ground_cells)
    base = pieces = None
    sizes = np.bincount(labels.ravel()) * c.cell_m ** 2
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or sizes[k] < LANDFORM_M2:
            continue
        win = _with_rim(sl, raised.shape)
        mine = labels[win] == k
        inner = mine & known[win]
        if not inner.any():
            continue
        ring, step = _rim_steps(mine, ground[win], filled[win], inner)
        joined = np.abs(step) <= c.max_step_m
        if not ring.any() or joined.mean() < LANDFORM_JOINED:
            continue
        if pieces is None:  # the pieces of the ground, and their areas
            pieces = _ground_pieces(ground_cells, spacing, c)
            piece_m2 = np.bincount(pieces[ground], minlength=int(pieces.max()) + 1) * c.cell_m ** 2 / known_share
        if not (joined & (piece_m2[pieces[win][ring]] >= LANDFORM_M2)).any():
            continue
        if base is None:  # the ground filled in under every raised area
            base = fill_push_pull(ground_cells)
        if np.percentile(filled[win][inner] - base[win][inner], 90) < height_m:
            continue
        out[win] |= mine
    return out


#: A landform of the first pass stays one in the second where the second took at least this
#: share of it for ground by itself (its flanks, at the steeper slope).
LANDFORM_CONFIRMED = 0.25


def _confirmed(landform: np.ndarray, raised: np.ndarray) -> np.ndarray:
    """(ny, nx) bool: the cells of each 8-connected component of ``landform`` (the first pass's
    landforms) of which the second pass, at its steeper slope, left at least
    :data:`LANDFORM_CONFIRMED` unraised: an embankment's flanks come in as ground then. A block
    of buildings the first pass took for a landform (a sparse survey's: ISPRS samp42 at a
    quarter of its returns, 91 % still raised) stays raised nearly whole."""
    from scipy import ndimage

    labels, n = ndimage.label(landform, structure=np.ones((3, 3), bool))
    if n == 0:
        return landform
    cells = np.bincount(labels.ravel(), minlength=n + 1)
    still = np.bincount(labels.ravel(), weights=raised.ravel(), minlength=n + 1)
    keep = (cells - still) >= LANDFORM_CONFIRMED * cells
    keep[0] = False
    return keep[labels]


#: Bridge decks (``bridges: ground``), continuous surfaces (SURFACE_STEP_M) whose known cells lie
#: within this RMS of a quadratic surface (an arched or ramped deck, not a crown or a gabled roof) ...
DECK_RMS_M = 0.3
#: ... the deck is at least this long, and its two ends (lane-wide stretches) this far apart ...
DECK_LENGTH_M = 10.0
#: ... one end at least a stretch of rim this long (a lane) joined to the map's ground at large: a
#: step-connected piece of ground of at least DECK_GROUND_M2 (not a patch of roof left as ground) ...
LANE_M = 3.0
DECK_GROUND_M2 = 500.0
#: ... the other joined too, or where the deck crosses the map's edge, along at least this much.
EDGE_END_M = 2.0


def _bridge_decks(filled: np.ndarray, known: np.ndarray, raised: np.ndarray, ground: np.ndarray,
                  c: SegmentationConfig, spacing: float) -> np.ndarray:
    """Raised cells that a vehicle can drive onto: bridge decks, ramps to them (the option
    ``bridges: ground``; the benchmarks count decks as objects).

    A deck is a component of raised cells (``raised``: flagged by the openings or a roof),
    8-connected through steps of at most :data:`SURFACE_STEP_M` (so the trees along a deck, or
    the vehicles on the road beneath, are not part of it), at least :data:`DECK_LENGTH_M` long,
    smooth (its known cells within :data:`DECK_RMS_M` RMS of their least-squares quadratic
    surface: an arched deck or a ramp, no crown or gabled roof), standing above the ground
    along at least a third of its rim (its sides) and with two ends :data:`DECK_LENGTH_M`
    apart. One end, at least, is a stretch of rim :data:`LANE_M` long continuous with the map's
    ground at large (a step of at most ``max_step_m`` from a neighbouring ground cell of a
    step-connected piece of ground of :data:`DECK_GROUND_M2` or more); the other is another such
    stretch or where the deck crosses the map's edge (it goes on where the map stops: unexplored,
    as the paper takes it) along at least :data:`EDGE_END_M`. Rim cells up to the point
    ``spacing`` apart belong to one stretch (a sparse survey has a return in only some of them).
    A roof meets the ground through walls, nowhere along a lane's width within a step; a train or
    a platform roof running off the map has no joined end.
    """
    from scipy import ndimage

    labels = _step_components(raised, filled, SURFACE_STEP_M)
    deck = np.zeros(raised.shape, bool)
    rows, cols = np.indices(raised.shape)
    border = np.zeros(raised.shape, bool)
    border[[0, -1], :] = border[:, [0, -1]] = True
    reach = max(1, int(np.ceil(spacing / c.cell_m / 2)))  # cells `spacing` apart: their squares touch
    square = np.ones((2 * reach + 1,) * 2, bool)
    land = None
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) * c.cell_m < DECK_LENGTH_M:
            continue
        win = _with_rim(sl, raised.shape)
        mine = labels[win] == k
        pts = mine & known[win]
        if pts.sum() < 6:
            continue
        y, x = rows[win][pts] * c.cell_m, cols[win][pts] * c.cell_m
        y, x = y - y.mean(), x - x.mean()
        a = np.column_stack([np.ones(len(x)), x, y, x * x, x * y, y * y])
        z = filled[win][pts]
        coef, *_ = np.linalg.lstsq(a, z, rcond=None)
        if np.sqrt(np.mean((a @ coef - z) ** 2)) > DECK_RMS_M:
            continue
        ring, step = _rim_steps(mine, ground[win], filled[win])
        if not ring.any() or (step > c.max_step_m).mean() < 1 / 3:
            continue
        if land is None:  # the map's ground at large: step-connected ground, DECK_GROUND_M2 or more
            parts = _step_components(ground, filled, c.max_step_m)
            land = (np.bincount(parts.ravel()) * c.cell_m ** 2 >= DECK_GROUND_M2)[parts] & ground
        joined = _cells_where(ring, np.abs(step) <= c.max_step_m) & land[win]
        joined_ends = _stretches(joined, square, LANE_M / c.cell_m)
        if not joined_ends:
            continue  # a deck is reached from the ground inside the map
        edge_ends = _stretches(mine & border[win], square, EDGE_END_M / c.cell_m)
        ends = np.array(joined_ends + edge_ends) * c.cell_m
        if np.hypot(*(ends[:, None] - ends[None]).transpose(2, 0, 1)).max() < DECK_LENGTH_M:
            continue
        deck[win] |= mine
    return deck


def _with_rim(sl: tuple[slice, slice], shape: tuple[int, int]) -> tuple[slice, slice]:
    """A component's box (``ndimage.find_objects``) widened by one cell, inside the grid: the
    component and its rim."""
    return tuple(slice(max(s.start - 1, 0), min(s.stop + 1, n)) for s, n in zip(sl, shape))


def _rim_steps(mine: np.ndarray, ground: np.ndarray, filled: np.ndarray,
               known: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(ring, step) in a component's window: ``ring``, the ``ground`` cells 8-adjacent to the
    component ``mine``; ``step``, at each of them (row-major), the height of the component's
    nearest cell (of its ``known`` cells, when given) less its own (``filled``): above 0 where
    the component stands over it. In a sparse survey a component's cells without a return take
    their heights from the fill, which blends a roof into the ground across its walls: measured
    from them, a roof's rim looked joined to the ground (ISPRS samp31 at half its returns: a
    1,700 m^2 roof with 0.19-0.20 of its rim joined, taken for a landform; from its known cells 0.13)."""
    from scipy import ndimage

    ring = ndimage.binary_dilation(mine, structure=np.ones((3, 3), bool)) & ~mine & ground
    if not ring.any():
        return ring, np.zeros(0)
    source = mine if known is None or not known.any() else known
    nearest = ndimage.distance_transform_edt(~source, return_distances=False, return_indices=True)
    return ring, filled[nearest[0][ring], nearest[1][ring]] - filled[ring]


def _stretches(cells: np.ndarray, square: np.ndarray, min_cells: float) -> list[tuple[float, float]]:
    """The (row, col) centres of the stretches of ``cells`` at least ``min_cells`` long (the
    diagonal of their box), cells whose ``square``s touch belonging to one stretch."""
    from scipy import ndimage

    if not cells.any():
        return []
    stretch, n = ndimage.label(ndimage.binary_dilation(cells, structure=square), structure=np.ones((3, 3), bool))
    out = []
    for e in range(1, n + 1):
        r, q = np.nonzero(cells & (stretch == e))
        if np.hypot(np.ptp(r) + 1, np.ptp(q) + 1) >= min_cells:
            out.append((float(r.mean()), float(q.mean())))
    return out


def _cells_where(mask: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A mask of ``mask``'s shape: ``mask``'s cells (in row-major order) where ``values`` holds."""
    out = np.zeros(mask.shape, bool)
    out[mask] = values
    return out


#: Grids at least this large get their step components from a numba union-find (three ints a
#: cell), smaller ones from scipy's connected components (no numba import for small clouds). The
#: graph route's edge lists, held for a 1 km map's grid in the middle of the segmentation, left
#: the heap fragmented: the 10 M point tile's layer and graph then took 0.2 GB and 2 s more.
STEP_KERNEL_CELLS = 250_000


def _step_components(cells: np.ndarray, z: np.ndarray, max_step: float, kernel_from: int | None = None) -> np.ndarray:
    """(ny, nx) int labels (0 outside ``cells``, 1.. per component) of the cells 8-connected
    through neighbours whose ``z`` differ by at most ``max_step``, numbered in row-major order of
    their first cell (as ``ndimage.label`` numbers). Grids of ``kernel_from`` cells or more
    (default :data:`STEP_KERNEL_CELLS`) take the numba union-find, 16 bytes a cell; below, scipy's
    connected components over the pairs (the same labels, ~150 bytes a cell)."""
    if cells.size >= (STEP_KERNEL_CELLS if kernel_from is None else kernel_from):
        from ._segmentation_kernels import step_components

        return step_components(np.ascontiguousarray(cells), np.ascontiguousarray(z, dtype=np.float64),
                               float(max_step))
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ny, nx = cells.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    a, b = [index[cells]], [index[cells]]  # each cell joined to itself: the singletons count
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        here = (slice(0, ny - dr), slice(max(0, -dc), nx - max(0, dc)))
        there = (slice(dr, ny), slice(max(0, dc), nx - max(0, -dc)))
        ok = cells[here] & cells[there] & (np.abs(z[here] - z[there]) <= max_step)
        a.append(index[here][ok])
        b.append(index[there][ok])
    i, j = np.concatenate(a), np.concatenate(b)
    graph = coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(ny * nx, ny * nx)).tocsr()
    _, component = connected_components(graph, directed=False)
    component = component.reshape(ny, nx)
    # renumber the components that hold cells by their first cell in row-major order
    out = np.zeros((ny, nx), np.int64)
    flat = component[cells]
    _, first_at, inverse = np.unique(flat, return_index=True, return_inverse=True)
    rank = np.empty(len(first_at), np.int64)
    rank[np.argsort(first_at, kind="stable")] = np.arange(1, len(first_at) + 1)
    out[cells] = rank[inverse]
    return out


#: A piece of the surface is enclosed when at least this share of its rim (the known cells next
#: to it, counted per contact) stands :data:`PIT_RIM_M` or more above its median height.
PIT_ENCLOSED = 0.75
PIT_RIM_M = 0.5
#: Raised pits are looked for where the local ground is no steeper than this (rise over run, 17 deg).
PIT_MAX_GRADE = 0.3
#: From this many cells on, the pieces are joined by the numba union-find (the pairs' edge lists
#: of scipy's route added ~20 MB to a 2 M point tile's peak; the same labels).
PIT_KERNEL_CELLS = 100_000


def _ground_pieces(ground_cells: np.ndarray, spacing: float, c: SegmentationConfig) -> np.ndarray:
    """(ny, nx) int labels (0 nowhere) of the pieces of the ground: the cells with ground
    (``ground_cells`` finite) and those within about a point spacing of one, joined through steps
    of at most ``max_step_m``, each gap taking the height of its nearest ground cell (so no ramp is
    filled in across a wall)."""
    from scipy import ndimage

    ground = np.isfinite(ground_cells)
    half = max(1, int(np.ceil(spacing / c.cell_m)))
    joined = ndimage.binary_dilation(ground, structure=np.ones((2 * half + 1, 2 * half + 1), bool))
    ir, ic = ndimage.distance_transform_edt(~ground, return_distances=False, return_indices=True)
    labels = _step_components(joined, ground_cells[ir, ic], c.max_step_m, kernel_from=PIT_KERNEL_CELLS)
    del ir, ic, joined
    return labels


def _raised_pits(ground_cells: np.ndarray, known: np.ndarray, filled: np.ndarray, zmin: np.ndarray,
                 spacing: float, c: SegmentationConfig, height_m: float,
                 gradient: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(ny, nx) bool: ground cells of *raised pits*, the lower roofs of larger buildings.

    The plateau rule finds a roof standing above the ground around it; a lower roof inside a
    higher one (a courtyard roof, a recessed part of a large hall or train shed) stands below its
    rim and passes it. Here the ground cells are joined into pieces (cells within about a point
    spacing of each other, through steps of at most ``max_step_m``, each gap taking the height of
    its nearest ground cell, so no ramp is filled in across a wall); every piece but the largest
    that is at most ``max_building_m`` across, enclosed (:data:`PIT_ENCLOSED` of its rim at least
    :data:`PIT_RIM_M` higher than it) and standing ``height_m`` (a storey; the median of its
    cells) above the ground filled in under it from the other pieces is a roof. A courtyard at
    street level, a clearing or a ditch stands level with that ground and stays. Where the local
    ground (``gradient``, the RANSAC tiles' slope) is steeper than :data:`PIT_MAX_GRADE` the rule
    does not apply: on a steep slope the steps between ground returns a few metres apart break the
    ground into pieces, and the ground filled in under one from the others can miss it by a storey
    (a synthetic hillside town at 0.3 points/m^2 with opaque canopies: 3 % of its ground lost).
    """
    from scipy import ndimage

    ground = np.isfinite(ground_cells)
    out = np.zeros(ground.shape, bool)
    if not ground.any() or ground.all():
        return out
    labels = _ground_pieces(ground_cells, spacing, c)
    n = int(labels.max())
    if n <= 1:
        return out
    count = np.bincount(labels[ground], minlength=n + 1)
    count[0] = 0
    side = np.zeros(n + 1, np.int64)
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is not None:
            side[k] = max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
    island = (count > 0) & (side * c.cell_m <= c.max_building_m)
    island[int(np.argmax(count))] = False
    if not island.any():
        return out
    index = np.flatnonzero(island)
    in_island = island[labels] & ground
    own = np.where(in_island, labels, 0)
    level = np.zeros(n + 1)
    level[index] = ndimage.median(zmin, own, index)
    base = fill_push_pull(np.where(in_island, np.nan, ground_cells))
    above = np.zeros(n + 1)
    above[index] = ndimage.median(zmin - base, own, index)
    # the rim: each contact of an island's cell with a known cell outside its piece
    higher = np.zeros(n + 1)
    contacts = np.zeros(n + 1)
    ny, nx = labels.shape
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)):
        here = (slice(max(0, -dr), ny - max(0, dr)), slice(max(0, -dc), nx - max(0, dc)))
        there = (slice(max(0, dr), ny - max(0, -dr)), slice(max(0, dc), nx - max(0, -dc)))
        lab = labels[here]
        edge = island[lab] & (labels[there] != lab) & known[there]
        k = lab[edge]
        contacts += np.bincount(k, minlength=n + 1)
        higher += np.bincount(k, weights=(filled[there][edge] >= level[k] + PIT_RIM_M), minlength=n + 1)
    pit = island & (contacts > 0) & (higher >= PIT_ENCLOSED * np.maximum(contacts, 1)) & (above >= height_m)
    if gradient is not None and pit.any():
        steep = np.zeros(n + 1)
        steep[index] = ndimage.median(np.hypot(*gradient), own, index)
        pit &= steep <= PIT_MAX_GRADE
    return pit[labels] & ground


def _low_rimmed(roof: np.ndarray, ground: np.ndarray, zmin: np.ndarray, step_m: float, reach_cells: int) -> np.ndarray:
    """(ny, nx) bool: cells of ``roof`` that stand less than ``step_m`` above the mean of the
    known ``ground`` cells within ``reach_cells`` of them: terrain bumps and terrace risers, not
    roofs. A roof cell with no ground that near (inside a wide roof, or a roof reaching the
    map's edge) stays a roof."""
    from scipy import ndimage

    known = np.isfinite(ground) & ~roof
    size = 2 * reach_cells + 1
    count = ndimage.uniform_filter(known.astype(np.float64), size=size, mode="constant")
    total = ndimage.uniform_filter(np.where(known, ground, 0.0), size=size, mode="constant")
    near = count * size * size >= 3
    mean = np.where(near, total / np.maximum(count, 1e-12), np.inf)
    return roof & near & (zmin - mean < step_m)


def _terrain_faces(pts: np.ndarray, terrain: np.ndarray, grid: Grid, cell_of_point: np.ndarray, spacing: float,
                   face_grade: float, rounds: int = 6, margin_m: float = 0.2) -> np.ndarray:
    """(N,) bool: returns on steep terrain faces (cliffs, quarry walls, the risers of
    terraces), which every opening-based filter rejects with the rim above them.

    A return is on a face when, within about two point spacings (at least 1.5 m), terrain
    lies both above it and below it (by ``margin_m``) and that terrain rises at least
    ``face_grade`` across the neighbourhood: the highest minus the lowest terrain in the square
    window over the window's width (a diagonal slope counts up to sqrt(2) steeper, the window's
    corners being farther apart). With the default 1.4 faces of about 60 deg along a grid axis
    and 50 deg along a diagonal are found, and bushes on a 45 deg hillside are left to the
    openings (measured at 1 m spacing; a test). A building wall has
    ground below but a roof, not terrain, above; a tree on a slope stands far above the slope's
    terrain. Grown ``rounds`` times (each round's faces are terrain for the next), cell by cell
    on the segmenter's grid, so it stays O(N).
    """
    from scipy import ndimage

    reach = max(2.0 * spacing, 1.5)
    half = max(1, int(np.ceil(reach / grid.cell_m)))
    run_m = (half + 0.5) * grid.cell_m
    z = pts[:, 2]
    face = np.zeros(len(pts), bool)
    top, bottom = _terrain_extremes(z, terrain, cell_of_point, grid.size)  # grown each round
    cand = np.flatnonzero(~terrain)  # only these can become faces: the rounds look at them alone
    rise = face_grade * 2 * run_m
    for _ in range(rounds):
        hi = ndimage.maximum_filter(top.reshape(grid.shape), size=2 * half + 1, mode="constant",
                                    cval=-np.inf).reshape(-1)
        lo = ndimage.minimum_filter(bottom.reshape(grid.shape), size=2 * half + 1, mode="constant",
                                    cval=np.inf).reshape(-1)
        if len(z) >= KERNEL_MIN_POINTS:  # one pass, no per-candidate heights (25 bytes a candidate)
            from ._segmentation_kernels import face_candidates

            new = face_candidates(cand, cell_of_point, z, hi, lo, margin_m, rise)
        else:
            hi, lo, zc = hi[cell_of_point[cand]], lo[cell_of_point[cand]], z[cand]
            new = (hi > zc + margin_m) & (lo < zc - margin_m) & (hi - lo >= rise)
        if not new.any():
            break
        found = cand[new]  # terrain for the next round: folded into the cells' extremes
        face[found] = True
        np.maximum.at(top, cell_of_point[found], z[found])
        np.minimum.at(bottom, cell_of_point[found], z[found])
        cand = cand[~new]
    return face


def _terrain_extremes(z: np.ndarray, terrain: np.ndarray, cell_of_point: np.ndarray,
                      size: int) -> tuple[np.ndarray, np.ndarray]:
    """(highest, lowest) ``z`` of the ``terrain`` returns in each of ``size`` cells (-inf / inf
    where a cell has none): what the face and crest rules look up around each return."""
    top = np.full(size, -np.inf)
    bottom = np.full(size, np.inf)
    if len(z) >= KERNEL_MIN_POINTS:
        from .._parallel import side_by_side
        from ._grid_kernels import masked_cell_max, masked_cell_min

        side_by_side(lambda: masked_cell_max(top, cell_of_point, z, terrain),
                     lambda: masked_cell_min(bottom, cell_of_point, z, terrain))
    else:
        np.maximum.at(top, cell_of_point[terrain], z[terrain])
        np.minimum.at(bottom, cell_of_point[terrain], z[terrain])
    return top, bottom


CHUNK_POINTS = 1 << 20


def _where_in_chunks(n: int, select) -> np.ndarray:
    """The indices ``i < n`` where ``select(slice)`` (a bool array for that slice of the cloud) is
    true, a chunk of :data:`CHUNK_POINTS` at a time: no (N,) temporaries (the crest rule's
    passes over the cloud, which keep a few thousand of 10 M returns)."""
    parts = [np.flatnonzero(select(slice(a, min(a + CHUNK_POINTS, n)))) + a for a in range(0, n, CHUNK_POINTS)]
    return np.concatenate(parts) if parts else np.empty(0, np.int64)


def _add_crests(pts: np.ndarray, terrain: np.ndarray, usable: np.ndarray, grid: Grid, cell_of_point: np.ndarray,
                spacing: float, crest_grade: float, threshold_m: float, fall_m: float, rounds: int = 3) -> int:
    """Marks in ``terrain`` (in place: no (N,) copy) the usable returns on the crest of a convex break of the terrain (the rim of a quarry
    bench, the top of a bank, the shoulder of a hill), which the openings take with the
    slope below them and the band then misses: between the terrain above and the fall
    below, the filled surface rounds the crest off by a metre or more.

    A return is on a crest when, within about three point spacings (at least 1.5 m): terrain
    lies at least ``fall_m`` below it, and none of it falls from the return more steeply than
    ``crest_grade`` (drop over horizontal distance; 1: 45 deg), and terrain lies between the
    two heights too (the fall is a slope with returns on it), so that a roof, whose walls fall
    sheer to the ground, is no crest, nor a piece of it the band took (a sparse synthetic
    survey: three more of its returns taken without this); and the return lies within ``threshold_m`` of the
    least-squares plane through the terrain around it that is no more than ``threshold_m``
    below it: the crest continues the level terrain beside it, as a bush or a car on a slope
    does not (it stands above that plane by its height). Grown ``rounds`` times (each
    round's crests are terrain for the next), over the returns whose cell's window holds
    terrain at both heights. Returns how many were marked. ISPRS samp53 (a quarry): 4.40 ->
    4.09 % total error; the urban samples unchanged (measured; README, stage 4)."""
    from scipy import ndimage

    from .._parallel import over_cores

    kernels = len(pts) >= KERNEL_MIN_POINTS  # the plane fits in numba; below it, NumPy
    if kernels:
        from ._segmentation_kernels import crest_returns
    reach = max(3.0 * spacing, 1.5)
    half = max(1, int(np.ceil(reach / grid.cell_m)))
    size = 2 * half + 1
    (ox, oy), (ny, nx) = grid.origin, grid.shape
    z = pts[:, 2]
    min_spread2 = (0.25 * spacing) ** 2
    top, bottom = _terrain_extremes(z, terrain, cell_of_point, grid.size)  # grown each round
    added = 0
    cand = None  # every usable return off the terrain in the first round; then those left
    for _ in range(rounds):
        high = ndimage.maximum_filter(top.reshape(grid.shape), size=size, mode="constant", cval=-np.inf).reshape(-1)
        low = ndimage.minimum_filter(bottom.reshape(grid.shape), size=size, mode="constant", cval=np.inf).reshape(-1)
        def in_window(i):  # terrain level with the returns i and terrain fall_m below them in their windows
            k, zi = cell_of_point[i], z[i]
            return (high[k] >= zi - threshold_m) & (low[k] <= zi - fall_m)

        if cand is None:
            cand = _where_in_chunks(len(pts), lambda s: usable[s] & ~terrain[s] & in_window(s))
        else:
            cand = cand[in_window(cand)]
        if not len(cand):
            break
        # the terrain returns within the candidates' windows, bucketed by cell (not the whole
        # terrain's: 0.7 s at 10 M points, where a few thousand candidates are usual)
        near = np.zeros(grid.size, np.bool_)
        near[cell_of_point[cand]] = True
        near = ndimage.maximum_filter(near.reshape(grid.shape), size=size, mode="constant").reshape(-1)
        where = _where_in_chunks(len(pts), lambda s: terrain[s] & near[cell_of_point[s]])
        if kernels:
            cells = cell_of_point[where]
            counts = np.bincount(cells, minlength=grid.size)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            order = where[np.argsort(cells, kind="stable")]
            del where, cells
            found = np.empty(len(cand), np.bool_)
            over_cores(len(cand), lambda r: crest_returns(cand, pts, order, starts, counts, ox, oy, grid.cell_m, ny,
                                                          nx, reach, threshold_m, fall_m, crest_grade, threshold_m,
                                                          min_spread2, found, r.start, r.stop))
        else:
            found = _crest_returns(pts, cand, where, reach, threshold_m, fall_m, crest_grade, threshold_m, min_spread2)
        if not found.any():
            break
        new = cand[found]
        terrain[new] = True
        added += len(new)
        np.maximum.at(top, cell_of_point[new], z[new])
        np.minimum.at(bottom, cell_of_point[new], z[new])
        cand = cand[~found]
    return added


def _crest_returns(pts: np.ndarray, cand: np.ndarray, where: np.ndarray, reach: float, level_m: float,
                   fall_m: float, fall_grade: float, threshold: float, min_spread2: float) -> np.ndarray:
    """(len(cand),) bool: the crest test of
    :func:`~ompl_tactical.terrain._segmentation_kernels.crest_returns` on the returns ``cand``
    against the terrain returns ``where``, in NumPy, for clouds below
    :data:`~ompl_tactical.terrain.grid.KERNEL_MIN_POINTS` (which then need not load numba: 0.8 s
    of a first call on ISPRS samp12; the same labels, tested): the terrain within ``reach`` of
    each candidate from a k-d tree, summed per candidate."""
    from scipy.spatial import cKDTree

    lists = cKDTree(pts[where, :2]).query_ball_point(pts[cand, :2], reach)
    lens = np.fromiter((len(x) for x in lists), np.int64, len(cand))
    owner = np.repeat(np.arange(len(cand)), lens)
    nb = where[np.concatenate([np.asarray(x, np.int64) for x in lists])] if lens.sum() else np.empty(0, np.int64)
    p = pts[cand[owner]]
    dx, dy, dz = pts[nb, 0] - p[:, 0], pts[nb, 1] - p[:, 1], pts[nb, 2] - p[:, 2]
    d2 = dx * dx + dy * dy
    inside = d2 <= reach * reach
    level = inside & (dz >= -level_m)
    fallen = inside & ~level & (dz <= -fall_m)
    between = inside & ~level & ~fallen

    def per(values, mask):
        return np.bincount(owner[mask], weights=None if values is None else values[mask], minlength=len(cand))

    n = per(None, level)
    steepest = np.zeros(len(cand))
    np.maximum.at(steepest, owner[fallen], -dz[fallen] / np.maximum(np.sqrt(d2[fallen]), 0.1))
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.maximum(n, 1)
        mx, my, mz = per(dx, level) / m, per(dy, level) / m, per(dz, level) / m
        cxx = per(dx * dx, level) / m - mx * mx
        cxy = per(dx * dy, level) / m - mx * my
        cyy = per(dy * dy, level) / m - my * my
        minor = 0.5 * (cxx + cyy) - np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
        det = cxx * cyy - cxy * cxy
        cxz = per(dx * dz, level) / m - mx * mz
        cyz = per(dy * dz, level) / m - my * mz
        a = (cxz * cyy - cyz * cxy) / det
        b = (cyz * cxx - cxz * cxy) / det
        on_plane = np.abs(mz - a * mx - b * my) <= threshold
    return ((per(None, fallen) > 0) & (per(None, between) > 0) & (steepest <= fall_grade) & (n >= 3)
            & (minor >= min_spread2) & (det > 0.0) & on_plane)


def _masked_height_sums(pts: np.ndarray, height: _SurfaceHeights, cell_of_point: np.ndarray, mask: np.ndarray,
                        size: int) -> tuple[np.ndarray, np.ndarray]:
    """(count, sum of the heights above the surface) per cell of the returns in ``mask``, by
    :func:`~ompl_tactical.terrain._segmentation_kernels.masked_height_sums` on one range of the
    cells per core."""
    from .._parallel import over_cores
    from ._segmentation_kernels import masked_height_sums

    count, total = np.zeros(size, np.int64), np.zeros(size)
    over_cores(size, lambda r: masked_height_sums(pts, *height[1:], cell_of_point, mask, count, total, r.start, r.stop))
    return count, total


class _SurfaceHeights(NamedTuple):
    """The heights of ``pts`` above a surface, to be computed where they are used (z -
    :func:`~ompl_tactical.terrain._grid_kernels.bilinear` of ``grid, ox, oy, cell``: what
    :meth:`GroundSurface.height_at` gives), not stored: 8 bytes a point (0.8 GB at 100 M)."""

    pts: np.ndarray
    grid: np.ndarray
    ox: float
    oy: float
    cell: float


def _feet_of_obstacles(xy: np.ndarray, height, origin: np.ndarray, cell_m: float,
                       low_m: float, high_m: float, min_points: int, upper: np.ndarray | None = None) -> np.ndarray:
    """Points in a fine column that also holds points ``low_m``..``high_m`` above the ground.

    The foot of a trunk, a wall or a rock lies within the ground threshold, but the
    same column rises above it: those near-ground points belong to the obstacle.
    A canopy (higher than ``high_m``) does not mark the ground beneath it. ``height``: (N,)
    heights above the ground, or (large clouds) :class:`_SurfaceHeights` of the points;
    ``upper``: the points' upper-right bound, if known.
    """
    grid = Grid.covering(xy, cell_m, origin, upper)
    if len(xy) >= KERNEL_MIN_POINTS:  # two passes, no (N,) cell indices
        from .._parallel import over_cores
        from ._segmentation_kernels import (
            in_counted_cells,
            rising_counts,
            rising_counts_of_surface,
        )

        (ox, oy), (ny, nx) = grid.origin, grid.shape
        if isinstance(height, _SurfaceHeights):
            counts = np.zeros(ny * nx, np.int32)
            over_cores(ny * nx, lambda r: rising_counts_of_surface(height.pts, *height[1:], ox, oy, cell_m, ny, nx,
                                                                  low_m, high_m, counts, r.start, r.stop))
        else:
            counts = rising_counts(xy, height, ox, oy, cell_m, ny, nx, low_m, high_m)
        out = np.empty(len(xy), np.bool_)
        over_cores(len(xy), lambda r: in_counted_cells(xy, counts, ox, oy, cell_m, ny, nx, min_points, out,
                                                       r.start, r.stop))
        return out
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
    segmenter = make_segmenter(config, mode)
    try:
        return segmenter.segment(cloud, np.random.default_rng(seed))
    except MapSizeError as exc:
        from ..pointcloud.outliers import map_size_error

        raise map_size_error(cloud, exc) from None
