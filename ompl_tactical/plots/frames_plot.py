"""Fig. 3: curvature and roll rate about T of the Frenet-Serret frame against the
rotation-minimizing frame along one trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..attitude import frame_roll_rate, frenet_serret, rotation_minimizing
from ..trajectory.reference import Trajectory
from .terrain_plot import save_figure

__all__ = ["frame_comparison", "plot_frames"]


def frame_comparison(traj: Trajectory) -> dict[str, np.ndarray]:
    """Along ``traj``: arc length, curvature (eq. 20), torsion (eq. 22), and each frame's
    measured rotation rate about T and perpendicular to it (rad/m)."""
    from scipy.spatial.transform import Rotation

    sp = traj.spline
    d1, d2, d3 = sp(traj.xi, 1), sp(traj.xi, 2), sp(traj.xi, 3)
    fs, curvature, torsion = frenet_serret(d1, d2, d3)
    rmf = rotation_minimizing(traj.position, d1 / np.linalg.norm(d1, axis=1, keepdims=True))
    out = {"s": traj.s, "curvature": curvature, "torsion": torsion}
    for name, frames in (("frenet", fs), ("rmf", rmf)):
        out[f"{name}_roll_rate"] = frame_roll_rate(frames, traj.s)
        rel = np.einsum("nji,njk->nik", frames[:-1], frames[1:])
        rv = Rotation.from_matrix(rel).as_rotvec()
        ds = np.maximum(np.diff(traj.s), 1e-9)
        bend = np.linalg.norm(rv[:, 1:], axis=1) / ds
        out[f"{name}_bending"] = np.r_[bend, bend[-1]]
    return out


def plot_frames(traj: Trajectory, path: str | Path, title: str = "Frenet-Serret vs rotation-minimizing frame",
                min_turn_radius_m: float | None = None, a_lat_max_mps2: float | None = None) -> Path:
    """Frenet-Serret and rotation-minimizing frames along ``traj`` (Fig. 3), and a third panel of
    what the vehicle is asked for: the turn curvature |kappa_z| and the lateral acceleration
    v^2 |kappa_z|, with the limits 1 / ``min_turn_radius_m`` and ``a_lat_max_mps2`` drawn;
    saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = frame_comparison(traj)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(10, 9.5), dpi=110, sharex=True)
    ax1.plot(c["s"], c["curvature"], color="#2c3e50", lw=1.2, label="curvature $\\gamma$ (eq. 20)")
    ax1.plot(c["s"], c["rmf_bending"], "--", color="#e67e22", lw=1.0, label="RMF: rotation rate $\\perp$ T")
    ax1.set_ylabel("[1/m]")
    ax1.legend(fontsize=8)
    ax1.set_title(title)
    lim = np.nanpercentile(np.abs(c["frenet_roll_rate"]), 99.5) * 1.2 + 1e-3
    ax2.plot(c["s"], c["frenet_roll_rate"], color="#c0392b", lw=1.0, label="Frenet-Serret: roll rate about T")
    ax2.plot(c["s"], np.clip(c["torsion"], -lim, lim), ":", color="#8e44ad", lw=1.0,
             label="torsion $\\tau$ (eq. 22, clipped)")
    ax2.plot(c["s"], c["rmf_roll_rate"], color="#27ae60", lw=1.6, label="rotation-minimizing: roll rate about T")
    ax2.set_ylim(-lim, lim)
    ax2.set_ylabel("[rad/m]")
    ax2.legend(fontsize=8)
    kz = np.abs(np.nan_to_num(traj.turn_curvature))
    ax3.plot(traj.s, kz, color="#2c3e50", lw=1.2, label="turn curvature $|\\kappa_z|$ [1/m]")
    if min_turn_radius_m:
        ax3.axhline(1.0 / min_turn_radius_m, color="#2c3e50", ls="--", lw=0.9,
                    label=f"1 / min turn radius ({min_turn_radius_m:g} m)")
    ax3.set_ylabel("[1/m]")
    ax4 = ax3.twinx()
    ax4.plot(traj.s, traj.speed ** 2 * kz, color="#c0392b", lw=1.0, label="lateral acceleration $v^2|\\kappa_z|$")
    if a_lat_max_mps2:
        ax4.axhline(a_lat_max_mps2, color="#c0392b", ls="--", lw=0.9, label=f"a_lat limit ({a_lat_max_mps2:g} m/s$^2$)")
    ax4.set_ylabel("[m/s$^2$]", color="#c0392b")
    h3, l3 = ax3.get_legend_handles_labels()
    h4, l4 = ax4.get_legend_handles_labels()
    ax3.legend(h3 + h4, l3 + l4, fontsize=8, loc="upper right")
    ax3.set_xlabel("arc length s [m]")
    fig.tight_layout()
    return save_figure(fig, path)
