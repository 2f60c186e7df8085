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


def plot_frames(traj: Trajectory, path: str | Path, title: str = "Frenet-Serret vs rotation-minimizing frame"
                ) -> Path:
    """Frenet-Serret and rotation-minimizing frames along ``traj`` (Fig. 3), with roll, pitch,
    yaw and steering; saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = frame_comparison(traj)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), dpi=110, sharex=True)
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
    ax2.set_xlabel("arc length s [m]")
    ax2.set_ylabel("[rad/m]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
