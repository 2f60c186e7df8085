"""Top-down pictures of a segmentation: where the terrain and the obstacles are, and, against a
cloud's own labels, where the filter errs (the ISPRS filter test's Type I and Type II errors,
Sithole & Vosselman 2004), and a chart of several filters' error rates over several samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CloudContentError
from ..pointcloud.cloud import TERRAIN
from ..terrain.scoring import filter_test_errors
from .native_axes import label_native_axes
from .terrain_plot import save_figure

__all__ = ["OUTCOMES", "outcome_codes", "draw_outcomes", "plot_segmentation", "plot_segmentations",
           "plot_filter_scores"]

#: What each point's outcome code means, its colour and its drawing order (errors drawn last, on top).
OUTCOMES = (
    ("ground kept", "#e0d2b6"),
    ("object rejected", "#5d6d7e"),
    ("Type I: ground rejected", "#e74c3c"),
    ("Type II: object accepted", "#1f6fd1"),
)
#: Without reference labels: terrain and obstacle only (codes 0 and 1).
UNSCORED = (("terrain", "#e0d2b6"), ("obstacle", "#4d5656"))

#: Above this many points a panel is drawn as an image of pixels (each showing the most important
#: outcome of its points: errors over correct, Type II over Type I), not as a scatter of points.
MAX_SCATTER_POINTS = 400_000
#: The image's side in pixels, at most (the long side of the cloud's extent).
RASTER_PIXELS = 1200


def outcome_codes(predicted: np.ndarray, truth: np.ndarray | None = None) -> np.ndarray:
    """(N,) int8 per point: with ``truth``, 0 ground kept, 1 object rejected, 2 Type I (ground
    rejected), 3 Type II (object accepted), -1 unlabelled in ``truth``; without it, 0 terrain and 1
    obstacle as ``predicted`` says (the codes index :data:`OUTCOMES` or :data:`UNSCORED`)."""
    predicted = np.asarray(predicted)
    if predicted.ndim != 1:
        raise CloudContentError(f"`predicted` must be one label per point, got shape {predicted.shape}")
    pg = predicted == TERRAIN
    if truth is None:
        return np.where(pg, np.int8(0), np.int8(1))
    truth = np.asarray(truth)
    if truth.shape != predicted.shape:
        raise CloudContentError(f"`predicted` and `truth` must have the same shape, got {predicted.shape} "
                                f"and {truth.shape}")
    g = truth == TERRAIN
    code = np.where(g, np.where(pg, 0, 2), np.where(pg, 3, 1)).astype(np.int8)
    code[truth < 0] = -1  # unlabelled (as the scores leave them out)
    return code


#: Drawing priority of the codes 0-3 (higher drawn over lower where points share a pixel).
_PRIORITY = np.array([0, 1, 2, 3], np.int8)


def _raster(xy: np.ndarray, code: np.ndarray, pixels: int):
    """(image of codes, -1 where no point falls, extent) for a large cloud."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    size = float(max(hi - lo)) / pixels or 1.0
    shape = (int((hi[1] - lo[1]) / size) + 1, int((hi[0] - lo[0]) / size) + 1)
    col = np.minimum(((xy[:, 0] - lo[0]) / size).astype(np.int64), shape[1] - 1)
    row = np.minimum(((xy[:, 1] - lo[1]) / size).astype(np.int64), shape[0] - 1)
    image = np.full(shape[0] * shape[1], -1, np.int8)
    keep = code >= 0
    np.maximum.at(image, row[keep] * shape[1] + col[keep], _PRIORITY[code[keep]])
    extent = (lo[0], lo[0] + shape[1] * size, lo[1], lo[1] + shape[0] * size)
    return image.reshape(shape), extent


def draw_outcomes(ax, xy: np.ndarray, code: np.ndarray, scored: bool = True, marker_size: float = 3.0):
    """Draw the points of ``xy`` (N, 2) coloured by :func:`outcome_codes` on ``ax``, top down;
    returns the legend handles (with each class's count)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    classes = OUTCOMES if scored else UNSCORED
    counts = np.bincount(code[code >= 0], minlength=len(classes))
    if len(xy) > MAX_SCATTER_POINTS:
        image, extent = _raster(xy, code, RASTER_PIXELS)
        ax.imshow(np.ma.masked_less(image, 0), origin="lower", extent=extent, interpolation="nearest",
                  cmap=ListedColormap([c for _, c in classes]), vmin=-0.5, vmax=len(classes) - 0.5)
    else:
        for k, (_, colour) in enumerate(classes):
            sel = code == k
            if sel.any():  # errors larger than the correct points, so a lone one shows
                ax.scatter(xy[sel, 0], xy[sel, 1], s=marker_size * (2.5 if k >= 2 else 1.0), c=colour,
                           marker="s" if k >= 2 else "o", linewidths=0, zorder=2 + k)
    ax.set_aspect("equal")
    return [Patch(color=colour, label=f"{name} ({counts[k]:,})") for k, (name, colour) in enumerate(classes)]


def plot_segmentation(xy: np.ndarray, predicted: np.ndarray, path: str | Path, truth: np.ndarray | None = None,
                      title: str = "Segmentation", offset=None, unit_scale: float = 1.0) -> Path:
    """Write a PNG of one cloud's segmentation, top down: terrain and obstacles, or, with the
    reference labels ``truth``, the four outcomes of the ISPRS filter test and its measures
    (Type I, Type II, total error, Cohen's kappa) in the title. ``xy`` is in the local frame;
    with ``offset`` and ``unit_scale`` the axes are labelled in the cloud's own coordinates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] < 2 or len(xy) != len(predicted):
        raise CloudContentError(f"`xy` must be (N, 2) for the N = {len(predicted)} labels, got {xy.shape}")
    code = outcome_codes(predicted, truth)
    span = np.ptp(xy[:, :2], axis=0) if len(xy) else np.ones(2)
    aspect = float(span[1] / max(span[0], 1e-9))
    fig, ax = plt.subplots(figsize=(9.0, float(np.clip(9.0 * aspect, 3.5, 12.0)) + 1.2), dpi=110)
    handles = draw_outcomes(ax, xy[:, :2], code, scored=truth is not None)
    if truth is not None and (code >= 0).any():
        e = filter_test_errors(predicted, truth)
        title = (f"{title}\nType I {e['type_i']:.1f} %, Type II {e['type_ii']:.1f} %, "
                 f"total {e['total']:.2f} %, kappa {e['kappa']:.3f}")
    ax.set_title(title, fontsize=10)
    if offset is not None:
        label_native_axes(ax, offset, unit_scale, "xy")
    else:
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_segmentations(panels, path: str | Path, title: str = "Segmentation errors", columns: int = 3) -> Path:
    """Write a PNG of several clouds' outcomes side by side (:func:`plot_segmentation`'s map, one
    panel each, local frame): ``panels`` is a sequence of (name, xy, predicted, truth) with
    ``truth`` the reference labels; each panel's title gives its Type I, Type II and total error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    panels = list(panels)
    if not panels:
        raise CloudContentError("no cloud to plot")
    columns = max(1, min(columns, len(panels)))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 4.6 * rows + 0.8), dpi=110, squeeze=False)
    for ax, (name, xy, predicted, truth) in zip(axes.flat, panels):
        xy = np.asarray(xy, dtype=np.float64)[:, :2]
        code = outcome_codes(predicted, truth)
        draw_outcomes(ax, xy - xy.min(axis=0), code, marker_size=1.2)
        e = filter_test_errors(predicted, truth)
        ax.set_title(f"{name}: T1 {e['type_i']:.1f} %, T2 {e['type_ii']:.1f} %, total {e['total']:.2f} %",
                     fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.legend(handles=[Patch(color=c, label=n) for n, c in OUTCOMES], loc="lower center", ncol=4, fontsize=9,
               frameon=False)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return save_figure(fig, path)


def plot_filter_scores(scores: dict[str, dict[str, dict]], path: str | Path, title: str = "Ground filters",
                       limits: dict[str, float] | None = None) -> Path:
    """Write a PNG of several filters' ISPRS measures over several samples: total error (%) and
    Cohen's kappa per sample, and their means, one bar per filter.

    ``scores``: filter name -> sample name -> :func:`~ompl_tactical.terrain.filter_test_errors`
    dict. ``limits``: label -> total error (%) drawn as a dashed line (targets, say)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    filters = [f for f, by_sample in scores.items() if by_sample]
    if not filters:
        raise CloudContentError("no filter has a scored sample to plot")
    samples = list(dict.fromkeys(s for f in filters for s in scores[f]))
    groups = [*samples, "mean"]
    width = 0.8 / len(filters)
    x = np.arange(len(groups))
    fig, axes = plt.subplots(2, 1, figsize=(max(7.0, 1.1 * len(groups) + 2.5), 7.5), dpi=110, sharex=True)
    for k, f in enumerate(filters):
        for ax, key in zip(axes, ("total", "kappa")):
            values = [scores[f][s][key] if s in scores[f] else np.nan for s in samples]
            values.append(float(np.mean([scores[f][s][key] for s in scores[f]])))
            ax.bar(x + (k - (len(filters) - 1) / 2) * width, values, width, label=f)
    for label, value in (limits or {}).items():
        axes[0].axhline(value, ls="--", lw=1.0, color="#555555")
        axes[0].text(len(groups) - 0.45, value, f" {label}", va="bottom", ha="right", fontsize=7, color="#555555")
    axes[0].set_ylabel("total error [%]")
    axes[1].set_ylabel("Cohen's kappa")
    axes[1].set_ylim(min(0.0, axes[1].get_ylim()[0]), 1.0)
    for ax in axes:
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, ncol=min(len(filters), 4))
    axes[1].set_xticks(x, groups)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
