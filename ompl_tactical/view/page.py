"""The interactive 3-D page of a run: terrain, obstacles, every mission's path, trajectory
(coloured by speed) and attitude frames, and for a ``simulate`` run a time slider that replays
the drive with the map growing.

Built with plotly (``pip install 'ompl_tactical[view]'``): it writes one self-contained HTML
file (plotly.js inlined, arrays as base64 typed arrays), which opens offline in any browser,
draws with WebGL, toggles a mission by clicking its legend entry and animates frames from a
slider, with no server and no build step. pydeck (deck.gl) loads its JavaScript from a CDN and
Open3D's web visualizer needs a live WebRTC server; neither gives a file one can mail.

How much is drawn is bounded by ``max_points`` (vertices of the terrain surface plus obstacle
points, default :data:`DEFAULT_MAX_POINTS`, at most :data:`MAX_POINTS`): the default keeps the
page loading in a few seconds even in a software-rendered browser; raise it on a machine with
a GPU.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import ConfigError, OutputError
from ..geo.frame import unit_symbol
from .scene import Scene, read_scene

__all__ = ["build_figure", "render_page", "write_page", "DEFAULT_MAX_POINTS", "MAX_POINTS", "VIEW_EXTRA"]

VIEW_EXTRA = "pip install 'ompl_tactical[view]'"
DEFAULT_MAX_POINTS = 40_000
MAX_POINTS = 2_000_000
#: The most snapshots the time slider steps through (a longer drive is subsampled).
MAX_FRAMES = 60
#: Mission 1 red ... mission 5 white, as in the paper's Fig. 1 (and the PNG figures).
COLOURS = ["#e41a1c", "#ff7f00", "#4daf4a", "#377eb8", "#ffffff", "#984ea3", "#a65628", "#f781bf"]
LIFT_M = 0.6  # lines are drawn this far above the ground, so the surface does not hide them
FRAME_COLOURS = ("#ff4040", "#40d040", "#4080ff")  # body x, y, z


def _plotly():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise OutputError(f"the viewer needs plotly: {VIEW_EXTRA}") from None
    return go


def _read_csv(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    try:
        with path.open() as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise OutputError(f"{path}: cannot be read ({exc.strerror})") from None
    if not rows:
        raise OutputError(f"{path}: empty, expected a header and rows")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise OutputError(f"{path}: no column {missing[0]!r} (header: {','.join(header)})")
    idx = [header.index(c) for c in columns]
    try:
        data = np.array([[float(r[i]) for i in idx] for r in rows[1:] if r], float).reshape(-1, len(columns))
    except (ValueError, IndexError):
        raise OutputError(f"{path}: a row is not {len(header)} numbers") from None
    if not np.isfinite(data).all():
        raise OutputError(f"{path}: holds non-finite numbers")
    return data


def _missions(run_dir: Path, scene: Scene) -> list[dict]:
    """Each mission's path (K, 3), trajectory position (N, 3), speed, time and frames, local metres."""
    from scipy.spatial.transform import Rotation

    out = []
    s, off = scene.unit_scale, np.asarray(scene.offset, float)
    for m in scene.missions:
        item = {"name": m["name"], "path": None, "traj": None}
        if m.get("path"):
            native = _read_csv(run_dir / m["path"], ("x", "y", "z"))
            item["path"] = (native - off) * s
        if m.get("trajectory"):
            t = _read_csv(run_dir / m["trajectory"], ("t", "x", "y", "z", "speed", "roll", "pitch", "yaw"))
            # trajectory.csv / drive.csv: SI, positions + offset * unit_scale (local for the built-in world)
            item["traj"] = t[:, 1:4] - off * s
            item["t"], item["speed"] = t[:, 0], t[:, 4]
            item["frames"] = Rotation.from_euler("ZYX", t[:, [7, 6, 5]]).as_matrix()
        out.append(item)
    return out


def _ticks(lo: float, hi: float, scale: float, offset: float) -> dict:
    """Axis ticks at round values of the input's frame, placed at their local positions."""
    from matplotlib.ticker import MaxNLocator

    native = MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(lo / scale + offset, hi / scale + offset)
    native = native[(native >= lo / scale + offset) & (native <= hi / scale + offset)]
    return {"tickvals": ((native - offset) * scale).tolist(),
            "ticktext": [f"{v:.0f}" if abs(v) >= 100 else f"{v:g}" for v in native]}


def _decimate_ground(scene: Scene, budget: int):
    z = scene.ground_z
    k = max(1, int(np.ceil(np.sqrt(z.size / max(budget, 1)))))
    zs = z[::k, ::k]
    cell = scene.ground_cell_m * k
    x = scene.ground_origin[0] + (np.arange(zs.shape[1]) * k + 0.5) * scene.ground_cell_m
    y = scene.ground_origin[1] + (np.arange(zs.shape[0]) * k + 0.5) * scene.ground_cell_m
    return x.astype(np.float32), y.astype(np.float32), zs.astype(np.float32), cell


def _height_at(x, y, zs, xy: np.ndarray) -> np.ndarray:
    """Nearest stored ground height under (N, 2) points (0 where none is known)."""
    c = np.clip(np.searchsorted(x, xy[:, 0]), 0, len(x) - 1)
    r = np.clip(np.searchsorted(y, xy[:, 1]), 0, len(y) - 1)
    h = zs[r, c]
    return np.where(np.isfinite(h), h, np.nanmedian(zs) if np.isfinite(zs).any() else 0.0)


def build_figure(run_dir: str | Path, max_points: int = DEFAULT_MAX_POINTS, seed: int = 0):
    """The plotly Figure of a run directory (see the module docstring)."""
    go = _plotly()
    if not (isinstance(max_points, int) and 1000 <= max_points <= MAX_POINTS):
        raise ConfigError(f"`max_points` must be an integer in [1000, {MAX_POINTS:,}], got {max_points!r}")
    run_dir = Path(run_dir)
    scene = read_scene(run_dir)
    missions = _missions(run_dir, scene)
    s, off = scene.unit_scale, np.asarray(scene.offset, float)
    unit = unit_symbol(s)
    x, y, zs, _ = _decimate_ground(scene, max_points // 2)
    n_obs = min(len(scene.obstacles), max_points - zs.size)
    obs = scene.obstacles
    if len(obs) > n_obs:
        obs = obs[np.sort(np.random.default_rng(seed).choice(len(obs), n_obs, replace=False))]
    traces = []
    snaps = scene.snapshots
    surface = dict(x=x, y=y, z=zs, name="terrain", showlegend=True, hoverinfo="skip",
                   lighting=dict(ambient=0.6, diffuse=0.7, specular=0.05), showscale=False)
    if snaps is not None:  # the surface coloured by what the vehicle has seen
        surface.update(surfacecolor=_snap_colour(snaps, 0, x, y), cmin=0, cmax=2, colorscale=SEEN_COLOURS)
    else:
        surface.update(colorscale="earth")
    traces.append(go.Surface(**surface))
    traces.append(go.Scatter3d(x=obs[:, 0], y=obs[:, 1], z=obs[:, 2], mode="markers", hoverinfo="skip",
                               name=f"obstacles ({len(obs):,} of {len(scene.obstacles):,} points)",
                               marker=dict(size=1.6, color="#8c6d5a", opacity=0.85),
                               visible=True if snaps is None else "legendonly"))
    speeds = [m["speed"] for m in missions if m["traj"] is not None]
    vmax = float(max(np.max(v) for v in speeds)) if speeds else 1.0
    for i, m in enumerate(missions):
        colour, group = COLOURS[i % len(COLOURS)], m["name"]
        if m["path"] is not None:
            p = m["path"]
            traces.append(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2] + LIFT_M, mode="lines", name="path",
                                       legendgroup=group, legendgrouptitle_text=group, line=dict(color=colour, width=5),
                                       hovertemplate=f"{group}<extra></extra>"))
        if m["traj"] is not None:
            q = m["traj"]
            traces.append(go.Scatter3d(
                x=q[:, 0], y=q[:, 1], z=q[:, 2] + LIFT_M + 0.3, mode="lines", name="trajectory (speed)",
                legendgroup=group, legendgrouptitle_text=group, customdata=np.column_stack([m["t"], m["speed"]]),
                hovertemplate="t %{customdata[0]:.1f} s, %{customdata[1]:.2f} m/s<extra>" + group + "</extra>",
                line=dict(color=m["speed"], colorscale="Viridis", cmin=0.0, cmax=vmax, width=7,
                          showscale=not any(isinstance(t, go.Scatter3d) and t.line.showscale for t in traces),
                          colorbar=dict(title="speed [m/s]", x=1.0, len=0.5))))
            traces.extend(_frame_traces(go, m, group))
    traces.extend(_endpoints(go, scene))
    frames, sliders, menus = [], [], []
    if snaps is not None:
        frames, sliders, menus = _drive_frames(go, scene, snaps, x, y, zs, len(traces))
        traces.extend(_drive_traces(go, scene, snaps, x, y, zs))
    fig = go.Figure(data=traces, frames=frames)
    ext_x, ext_y = float(x[-1] - x[0]) or 1.0, float(y[-1] - y[0]) or 1.0
    zr = float(np.nanmax(zs) - np.nanmin(zs)) if np.isfinite(zs).any() else 1.0
    local = s == 1.0 and not np.any(off)
    axes = {}
    for name, lo, hi, k in (("xaxis", float(x[0]), float(x[-1]), 0), ("yaxis", float(y[0]), float(y[-1]), 1)):
        axes[name] = dict(title=f"{'xy'[k]} [{unit}]" + ("" if local else ", input frame"), **(
            {} if local else _ticks(lo, hi, s, off[k])))
    axes["zaxis"] = dict(title=f"z [m]{'' if local else ', local'}")
    crs = scene.crs if scene.crs is None or len(scene.crs) < 60 else scene.crs.split('"')[1]
    fig.update_layout(
        template="plotly_dark", margin=dict(l=0, r=0, t=40, b=0), sliders=sliders, updatemenus=menus,
        title=dict(text=f"{scene.kind}: {Path(scene.source).name}" + (f" ({crs})" if crs else ""), x=0.01,
                   font=dict(size=14)),
        legend=dict(groupclick="togglegroup", itemsizing="constant", x=0.0, y=0.95, bgcolor="rgba(0,0,0,0.4)"),
        scene=dict(aspectmode="manual", aspectratio=dict(x=1.0, y=ext_y / ext_x, z=max(0.12, 3.0 * zr / ext_x)),
                   camera=dict(eye=dict(x=-0.55, y=-0.85, z=0.55)), **axes),
        meta={"missions": [m["name"] for m in missions], "kind": scene.kind})
    return fig


def _frame_traces(go, m: dict, group: str, every_m: float = 12.0, length_m: float = 2.5) -> list:
    """The body x, y, z axes (red, green, blue) every ``every_m`` metres along the trajectory."""
    q, R = m["traj"], m["frames"]
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
    idx = np.searchsorted(s, np.arange(0.0, s[-1] + 1e-9, every_m))
    idx = np.unique(np.clip(idx, 0, len(q) - 1))
    out = []
    for a, (axis_name, colour) in enumerate(zip("xyz", FRAME_COLOURS)):
        p0 = q[idx] + [0, 0, LIFT_M + 0.3]
        p1 = p0 + length_m * R[idx][:, :, a]
        seg = np.full((3 * len(idx), 3), np.nan)
        seg[0::3], seg[1::3] = p0, p1
        out.append(go.Scatter3d(x=seg[:, 0], y=seg[:, 1], z=seg[:, 2], mode="lines", legendgroup=group,
                                name="attitude frames (x, y, z)", legendgrouptitle_text=group, showlegend=a == 0, hoverinfo="skip",
                                line=dict(color=colour, width=3)))
    return out


def _endpoints(go, scene: Scene) -> list:
    start, goal, r = np.asarray(scene.start, float), np.asarray(scene.goal, float), scene.goal_radius_m
    th = np.linspace(0, 2 * np.pi, 49)
    return [go.Scatter3d(x=[start[0]], y=[start[1]], z=[start[2] + 1.0], mode="markers", name="start",
                         marker=dict(size=6, color="white", line=dict(color="black", width=1))),
            go.Scatter3d(x=goal[0] + r * np.cos(th), y=goal[1] + r * np.sin(th), z=np.full(49, goal[2] + 1.0),
                         mode="lines", name="goal disk", line=dict(color="gold", width=6))]


SEEN_COLOURS = [[0.0, "#3a3a3a"], [0.33, "#3a3a3a"], [0.34, "#b9a77a"], [0.66, "#b9a77a"], [0.67, "#d62728"],
                [1.0, "#d62728"]]


def _snap_colour(snaps: dict, k: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Snapshot ``k``'s map (0 unseen, 1 seen, 2 obstacle) on the surface's cells (uint8)."""
    cell = float(snaps["cell_m"])
    m = snaps["map"][k]
    r = np.clip((y / cell).astype(int), 0, m.shape[0] - 1)
    c = np.clip((x / cell).astype(int), 0, m.shape[1] - 1)
    return m[np.ix_(r, c)].astype(np.uint8)


def _snap_steps(snaps: dict) -> np.ndarray:
    n = len(snaps["cycle"])
    return np.unique(np.linspace(0, n - 1, min(n, MAX_FRAMES)).round().astype(int))


def _drive_at(snaps: dict, k: int, x, y, zs):
    vehicle = snaps["vehicle"][: k + 1]
    lo, hi = snaps["plan_ptr"][k], snaps["plan_ptr"][k + 1]
    plan = snaps["plan"][lo:hi]
    if len(plan) == 0:
        plan = vehicle[-1:]
    return (np.column_stack([vehicle, _height_at(x, y, zs, vehicle) + LIFT_M + 0.4]),
            np.column_stack([plan, _height_at(x, y, zs, plan) + LIFT_M]))


def _drive_traces(go, scene: Scene, snaps: dict, x, y, zs) -> list:
    trail, plan = _drive_at(snaps, 0, x, y, zs)
    return [go.Scatter3d(x=plan[:, 0], y=plan[:, 1], z=plan[:, 2], mode="lines", name="current plan",
                         line=dict(color="#1f9bff", width=5)),
            go.Scatter3d(x=trail[:, 0], y=trail[:, 1], z=trail[:, 2], mode="lines", name="driven so far",
                         line=dict(color="#f0f0f0", width=4)),
            go.Scatter3d(x=trail[-1:, 0], y=trail[-1:, 1], z=trail[-1:, 2] + 0.5, mode="markers", name="vehicle",
                         marker=dict(size=7, color="#ffdd00", line=dict(color="black", width=1)))]


def _drive_frames(go, scene: Scene, snaps: dict, x, y, zs, first: int):
    """One animation frame per kept snapshot: the surface's seen map, the plan, the trail, the
    vehicle (traces 0 and ``first`` .. ``first + 2``); the slider and a play button."""
    frames, steps = [], []
    for k in _snap_steps(snaps):
        trail, plan = _drive_at(snaps, int(k), x, y, zs)
        name = f"cycle {int(snaps['cycle'][k])}"
        frames.append(go.Frame(name=name, traces=[0, first, first + 1, first + 2], data=[
            go.Surface(surfacecolor=_snap_colour(snaps, int(k), x, y)),
            go.Scatter3d(x=plan[:, 0], y=plan[:, 1], z=plan[:, 2]),
            go.Scatter3d(x=trail[:, 0], y=trail[:, 1], z=trail[:, 2]),
            go.Scatter3d(x=trail[-1:, 0], y=trail[-1:, 1], z=trail[-1:, 2] + 0.5)]))
        steps.append(dict(method="animate", label=str(int(snaps["cycle"][k])),
                          args=[[name], dict(mode="immediate", frame=dict(duration=0, redraw=True),
                                             transition=dict(duration=0))]))
    sliders = [dict(active=0, steps=steps, x=0.08, len=0.9, y=0.02, currentvalue=dict(prefix="cycle "),
                    pad=dict(t=10))]
    menus = [dict(type="buttons", x=0.0, y=0.06, showactive=False, buttons=[
        dict(label="play", method="animate",
             args=[None, dict(frame=dict(duration=150, redraw=True), fromcurrent=True, mode="immediate")])])]
    return frames, sliders, menus


def render_page(run_dir: str | Path, max_points: int = DEFAULT_MAX_POINTS) -> str:
    """The self-contained HTML of :func:`build_figure` (plotly.js inlined)."""
    fig = build_figure(run_dir, max_points)
    return fig.to_html(include_plotlyjs=True, full_html=True, div_id="view", auto_play=False,
                       config={"displaylogo": False, "responsive": True, "scrollZoom": True},
                       default_width="100%", default_height="100vh")


def write_page(run_dir: str | Path, html: str | Path, max_points: int = DEFAULT_MAX_POINTS) -> Path:
    """Write the page of ``run_dir`` to ``html`` atomically; returns the path."""
    text = render_page(run_dir, max_points)
    html = Path(html)
    with atomic_path(html) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return html

