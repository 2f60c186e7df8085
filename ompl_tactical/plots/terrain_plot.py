"""Top-down picture of a terrain map: height shading, obstacles, unexplored cells, and a
zoomed inset with the Delaunay triangles and their incenters."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..geo.frame import unit_symbol
from ..terrain.terrain_map import NODE_INCENTER, TerrainMap
from .native_axes import label_native_axes

__all__ = ["plot_terrain_map", "draw_map", "save_figure"]


#: A map larger than this many cells across is drawn in blocks of cells (a figure is ~1000 pixels wide).
MAX_PIXELS = 1000


def _block_any(mask: np.ndarray, step: int) -> np.ndarray:
    """(ceil(ny / step), ceil(nx / step)) bool: whether any cell of each step x step block is set, so
    an obstacle of one cell still shows on a map drawn in blocks."""
    if step == 1:
        return mask
    ny, nx = mask.shape
    padded = np.zeros((-(-ny // step) * step, -(-nx // step) * step), bool)
    padded[:ny, :nx] = mask
    return padded.reshape(padded.shape[0] // step, step, padded.shape[1] // step, step).any(axis=(1, 3))


def draw_map(ax, tmap: TerrainMap, unexplored: bool = True):
    """Hill-shaded ground height, unexplored (grey), occupied (red) and void (dark blue) cells.

    Returns the legend handles and the colour-bar mappable.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource, to_rgb
    from matplotlib.patches import Patch

    v = tmap.voxels
    ext = v.grid.extent
    step = max(1, -(-max(v.shape) // MAX_PIXELS))  # a figure shows ~1000 pixels across: no more cells
    z = v.ground[::step, ::step]  # the height shading: every step-th cell
    # the blocks of the last row and column reach past the map when its size is not a multiple of step
    shown = (ext[0], ext[0] + z.shape[1] * step * v.cell_m, ext[2], ext[2] + z.shape[0] * step * v.cell_m)
    ls = LightSource(azdeg=315, altdeg=45)
    rgb = ls.shade(z, cmap=plt.get_cmap("terrain"), vert_exag=2.0, blend_mode="soft",
                   dx=v.cell_m * step, dy=v.cell_m * step, vmin=np.nanmin(z) - 0.3 * np.ptp(z), vmax=np.nanmax(z))
    # the cell layers composited here into one image, drawn once (four map-sized images, each
    # resampled and composited by matplotlib, took half of a 1000 x 1000 cell figure's time)
    handles = [Patch(color="#c0392b", label="occupied (obstacle)")]
    if unexplored:
        grey = _block_any(v.unexplored, step)
        rgb[grey, :3] = 0.55 * rgb[grey, :3] + 0.45 * np.array(to_rgb("#7f7f7f"))
        handles.append(Patch(color="#7f7f7f", alpha=0.45, label="unexplored (traversable)"))
    rgb[_block_any(v.occupied, step), :3] = to_rgb("#c0392b")
    if v.void.any():
        rgb[_block_any(v.void, step), :3] = to_rgb("#1f4e79")
        handles.append(Patch(color="#1f4e79", label="no return, seen (blocked)"))
    ax.imshow(rgb, origin="lower", extent=shown, interpolation="nearest")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    label_native_axes(ax, tmap.offset, tmap.unit_scale)
    zn = z / tmap.unit_scale + tmap.offset[2]  # the colour bar in the input's vertical frame and units
    sm = plt.cm.ScalarMappable(cmap="terrain", norm=plt.Normalize(np.nanmin(zn), np.nanmax(zn)))
    return handles, sm


def map_figsize(tmap: TerrainMap, width_in: float = 10.0, extra_in: float = 1.6) -> tuple[float, float]:
    """A figure size that fits the map's aspect ratio (no empty bands around a long map)."""
    x0, x1, y0, y1 = tmap.voxels.grid.extent
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    return width_in, float(np.clip(0.8 * width_in * aspect + extra_in, 3.5, 1.1 * width_in))


def save_figure(fig, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path


def plot_terrain_map(tmap: TerrainMap, path: str | Path, title: str = "Terrain map",
                     start_xy=None, goal_xy=None, goal_radius_m: float | None = None,
                     inset_centre=None, inset_half_m: float = 6.0) -> Path:
    """Write a PNG of ``tmap`` to ``path`` (atomically) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Circle, Rectangle

    v = tmap.voxels
    ext = v.grid.extent
    w, hgt = map_figsize(tmap, 12.0)
    fig, (ax, ins) = plt.subplots(1, 2, figsize=(w, hgt), dpi=110, gridspec_kw={"width_ratios": [4, 1]})
    handles, sm = draw_map(ax, tmap)
    if start_xy is not None:
        ax.plot(*start_xy, "o", color="white", mec="black", ms=9, label="start")
    if goal_xy is not None:
        ax.add_patch(Circle(goal_xy, goal_radius_m or 5.0, fc="gold", ec="black", lw=1.0, zorder=5))
        ax.plot([], [], "o", color="gold", mec="black", label="goal disk")
    ax.set_title(title)
    fig.colorbar(sm, ax=ax, shrink=0.8, label=f"terrain height [{unit_symbol(tmap.unit_scale)}]")

    # inset: triangles and incenters around a spot with an obstacle edge
    if inset_centre is None:
        inset_centre = _interesting_spot(tmap)
    cx, cy = inset_centre
    h = inset_half_m
    m = tmap.mesh
    tri_c = m.incenters  # inside each triangle (no (T, 3, 3) gather of a large mesh)
    sel = (np.abs(tri_c[:, 0] - cx) < h) & (np.abs(tri_c[:, 1] - cy) < h)
    tri = m.triangles[sel]
    if len(tri):  # every triangle's outline in one line, NaN between them (one artist, not one each)
        ring = m.vertices[tri[:, [0, 1, 2, 0]], :2]  # (T, 4, 2)
        ring = np.concatenate([ring, np.full((len(tri), 1, 2), np.nan)], axis=1).reshape(-1, 2)
        ins.plot(ring[:, 0], ring[:, 1], "-", color="#34495e", lw=0.5)
    r0, c0 = (max(int((q - o) / v.cell_m - h / v.cell_m) - 1, 0) for q, o in ((cy, ext[2]), (cx, ext[0])))
    r1, c1 = (min(int((q - o) / v.cell_m + h / v.cell_m) + 2, n) for q, o, n in ((cy, ext[2], v.shape[0]),
                                                                           (cx, ext[0], v.shape[1])))
    window = (ext[0] + c0 * v.cell_m, ext[0] + c1 * v.cell_m, ext[2] + r0 * v.cell_m, ext[2] + r1 * v.cell_m)
    ins.imshow(np.where(v.occupied[r0:r1, c0:c1], 1.0, np.nan), origin="lower", extent=window,
               cmap=ListedColormap(["#c0392b"]), alpha=0.6, interpolation="nearest")
    vert = m.vertices
    vs = (np.abs(vert[:, 0] - cx) < h) & (np.abs(vert[:, 1] - cy) < h)
    ins.plot(vert[vs, 0], vert[vs, 1], ".", color="#2c3e50", ms=4, label="cell nodes")
    inc = tmap.nodes[tmap.node_kind == NODE_INCENTER]
    isel = (np.abs(inc[:, 0] - cx) < h) & (np.abs(inc[:, 1] - cy) < h)
    ins.plot(inc[isel, 0], inc[isel, 1], "x", color="#e67e22", ms=3, label="incenters")
    ins.set_xlim(cx - h, cx + h)
    ins.set_ylim(cy - h, cy + h)
    ins.set_xticks([])
    ins.set_yticks([])
    ins.set_aspect("equal")
    ins.set_title("Delaunay + incenters\n(white box on the map)", fontsize=8)
    ins.legend(fontsize=6, loc="lower right")
    ax.add_patch(Rectangle((cx - h, cy - h), 2 * h, 2 * h, fill=False, ec="white", lw=1.0))
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="upper center", bbox_to_anchor=(0.5, -0.09),
              ncol=4, fontsize=8, frameon=False)
    fig.tight_layout()
    return save_figure(fig, path)


def _interesting_spot(tmap: TerrainMap) -> tuple[float, float]:
    """A cell next to an obstacle, near the map's centre (deterministic)."""
    v = tmap.voxels
    occ = np.argwhere(v.occupied)
    centre = v.grid.centres()
    if len(occ) == 0:
        ny, nx = v.shape
        return tuple(centre[ny // 2, nx // 2])
    mid = np.array(v.shape) / 2
    r, c = occ[np.argmin(((occ - mid) ** 2).sum(axis=1))]
    return float(centre[r, c, 0]), float(centre[r, c, 1])
