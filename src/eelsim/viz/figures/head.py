"""Figures of the head: its path (paper Fig. 5; a side view beside the top view for a 3-D run), its
velocity (paper Fig. 6) and, for a 3-D run, its roll, pitch and yaw."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ...core.rotations import quat_to_matrix
from .common import head_attitude, is_3d, new_figure, place_legend, zero_note

__all__ = ["trajectory_figure", "velocity_figure", "attitude_figure", "SIDE_EQUAL_RATIO"]

# the side view is drawn to scale when its depth range is at least this fraction of its x range;
# below, a to-scale view is a flat line and the depth axis is stretched (and the title says so)
SIDE_EQUAL_RATIO = 0.05


def _path(ax, p, t, i, j, names):
    ax.plot(p[:, i], p[:, j], lw=1.2, color="C0", label="head path")
    ax.plot(p[0, i], p[0, j], "o", color="C2", label=f"start, t = {t[0]:g} s")
    ax.plot(p[-1, i], p[-1, j], "s", color="C3", label=f"end, t = {t[-1]:g} s")
    ax.set(xlabel=f"{names[0]} [m]", ylabel=f"{names[1]} [m]")
    ax.grid(alpha=0.3)


def trajectory_figure(d: dict) -> Figure:
    """Fig. 5: the head (nose tip O_0) path in the x_w–y_w plane, equal aspect; for a 3-D run
    (:func:`~eelsim.viz.figures.common.is_3d`) the side view x_w–z_w beside it."""
    p, t = d["head_position"], d["time"]
    if not is_3d(d):
        fig, (ax,) = new_figure(size=(7.0, 4.0))
        _path(ax, p, t, 0, 1, ("x_w", "y_w"))
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("Head trajectory in the x_w–y_w plane (paper Fig. 5)")
        place_legend(ax, fontsize="small")
        return fig
    fig, (top, side) = new_figure(1, 2, size=(12.0, 4.5), sharex=False)
    _path(top, p, t, 0, 1, ("x_w", "y_w"))
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("Top view (x_w–y_w), to scale")
    _path(side, p, t, 0, 2, ("x_w", "z_w"))
    depth, run = np.ptp(p[:, 2]), max(np.ptp(p[:, 0]), 1e-12)
    if depth >= SIDE_EQUAL_RATIO * run:
        side.set_aspect("equal", adjustable="datalim")
        side.set_title("Side view (x_w–z_w), to scale")
    else:
        side.set_title(f"Side view (x_w–z_w), z_w stretched (depth range {depth:.3g} m)")
    for ax in (top, side):
        place_legend(ax, fontsize="small")
    fig.suptitle("Head trajectory (paper Fig. 5; nose tip O_0)")
    return fig


def velocity_figure(d: dict) -> Figure:
    """Fig. 6: the head velocity components and speed in the world frame against time."""
    fig, (ax,) = new_figure()
    v = np.einsum("nij,nj->ni", quat_to_matrix(d["head_orientation"]), d["head_twist"][:, :3])
    t = d["time"]
    for i, name in enumerate("xyz"):
        ax.plot(t, v[:, i], lw=1.0, label=f"v_{name} (world)")
    ax.plot(t, np.linalg.norm(v, axis=1), "k", lw=1.2, label="speed |v|")
    ax.set(xlabel="time [s]", ylabel="velocity of O_0 [m/s]", title="Head velocity in the world frame (paper Fig. 6)")
    ax.grid(alpha=0.3)
    place_legend(ax, fontsize="small", ncol=2)
    return fig


_ATTITUDE = ("roll", "pitch", "yaw")


def attitude_figure(d: dict) -> Figure:
    """Head roll, pitch and yaw [deg] against time: the Z-Y-X Tait–Bryan angles of the head frame Σ_0
    in the world frame, R_w0 = Rz(yaw) Ry(pitch) Rx(roll) (:func:`~eelsim.viz.figures.common.head_attitude`);
    roll and yaw unwrapped. An angle identically 0 gets no panel (the title says so)."""
    t = d["time"]
    rpy = np.degrees(head_attitude(d["head_orientation"]))
    keep = [c for c in range(3) if np.any(rpy[:, c] != 0.0)]
    skipped = [_ATTITUDE[c] for c in range(3) if c not in keep]
    fig, axes = new_figure(max(len(keep), 1), size=(7.0, 1.8 + 1.7 * max(len(keep), 1)))
    if not keep:
        axes[0].text(0.5, 0.5, "roll, pitch and yaw are identically 0", ha="center", va="center",
                     transform=axes[0].transAxes)
        axes[0].set_axis_off()
    for ax, c in zip(axes, keep, strict=False):
        ax.plot(t, rpy[:, c], lw=1.1, color=f"C{c}")
        ax.set_ylabel(f"{_ATTITUDE[c]} [deg]")
        ax.grid(alpha=0.3)
        if c == 0 and np.max(np.abs(rpy[:, 0])) > 90.0:  # rolled over: show where
            for s in (-90.0, 90.0):
                ax.axhline(s, color="k", ls=":", lw=0.8)
    axes[-1].set_xlabel("time [s]")
    note = zero_note(skipped)
    axes[0].set_title("Head attitude: Z-Y-X Tait–Bryan angles of Σ_0 in the world frame\n"
                      "R_w0 = Rz(yaw) Ry(pitch) Rx(roll); roll and yaw unwrapped" + (f"\n({note})" if note else ""),
                      fontsize="medium")
    return fig
