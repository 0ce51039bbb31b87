"""Figures of a swim: the paper's Fig. 5 and Fig. 6, joint angles, joint moments, body snapshots,
and with the legs modelled the motor torques, the motor power and the workspace margin of each module.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with an Agg canvas, never through
``pyplot``: no global figure state, nothing to show or leak, safe in threads and headless runs.
"""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..analysis.control import saturated
from ..core.rotations import quat_to_matrix
from .atomic import write_atomic
from .results import result_arrays

__all__ = ["save_figures", "FIGURES", "trajectory_figure", "velocity_figure", "joint_angle_figure",
           "joint_moment_figure", "snapshot_figure", "motor_torque_figure", "motor_power_figure",
           "workspace_margin_figure", "control_figure", "MARGIN_POINTS"]

_AXES = ("roll θ", "pitch φ", "yaw ψ")
_MOTORS = ("motor 1 (crank, leg 1)", "motor 2 (crank, leg 2)", "motor 3 (roll shaft)")
MARGIN_POINTS = 400  # samples of the recorded Θ at most in workspace_margin.png when it is computed here


def _figure(nrows=1, *, size=(7.0, 4.5), sharex=True):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, axes


def _module_colors(n):
    from matplotlib import colormaps

    return colormaps["viridis"](np.linspace(0.0, 0.9, n))


def trajectory_figure(d: dict) -> Figure:
    """Fig. 5: the head (nose tip O_0) trajectory in the x_w–y_w plane, equal aspect."""
    fig, (ax,) = _figure(size=(7.0, 4.0))
    p = d["head_position"]
    ax.plot(p[:, 0], p[:, 1], lw=1.2, color="C0")
    ax.plot(*p[0, :2], "o", color="C2", label=f"start, t = {d['time'][0]:g} s")
    ax.plot(*p[-1, :2], "s", color="C3", label=f"end, t = {d['time'][-1]:g} s")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x_w [m]", ylabel="y_w [m]", title="Head trajectory in the x_w–y_w plane (paper Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def velocity_figure(d: dict) -> Figure:
    """Fig. 6: the head velocity components and speed in the world frame against time."""
    fig, (ax,) = _figure()
    v = np.einsum("nij,nj->ni", quat_to_matrix(d["head_orientation"]), d["head_twist"][:, :3])
    t = d["time"]
    for i, name in enumerate("xyz"):
        ax.plot(t, v[:, i], lw=1.0, label=f"v_{name} (world)")
    ax.plot(t, np.linalg.norm(v, axis=1), "k", lw=1.2, label="speed |v|")
    ax.set(xlabel="time [s]", ylabel="velocity of O_0 [m/s]", title="Head velocity in the world frame (paper Fig. 6)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small", ncol=2)
    return fig


def _per_module(d, key, label, unit, title, *, columns=None, transform=None):
    a = d[key] if transform is None else transform(d[key])
    if a.ndim == 2:
        a = a[..., None]
    cols = [c for c in range(a.shape[2]) if np.any(a[..., c] != 0)] if columns is None else columns
    cols = cols or [a.shape[2] - 1]
    fig, axes = _figure(len(cols), size=(7.0, 2.2 + 1.6 * len(cols)))
    n = a.shape[1]
    colors = _module_colors(n)
    for ax, c in zip(axes, cols, strict=True):
        for k in range(n):
            ax.plot(d["time"], a[:, k, c], lw=0.9, color=colors[k], label=f"module {k + 1}")
        name = label(c)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    return fig


def joint_angle_figure(d: dict) -> Figure:
    """Θ_k against time, one line per module, one panel per driven angle (roll, pitch, yaw)."""
    return _per_module(d, "theta", lambda c: _AXES[c], "rad", "Joint angles Θ_k (eq. 42)")


def joint_moment_figure(d: dict) -> Figure:
    """|n_k| (moment part of f_k, at O_k) against time, one line per module."""
    return _per_module(d, "wrenches", lambda c: "|n_k|", "N m", "Joint moments |n_k| (eq. 22)",
                       columns=[0], transform=lambda w: np.linalg.norm(w[..., 3:], axis=-1))


def _row(ncols, *, size):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(1, ncols, sharex=True, squeeze=False)[0]


def motor_torque_figure(d: dict) -> Figure:
    """Motor torques Γ_k against time: three panels side by side (motors 1, 2, 3), one line per module."""
    g, t = d["motor_torques"], d["time"]
    n = g.shape[1]
    colors = _module_colors(n)
    fig, axes = _row(3, size=(12.0, 4.0))
    for c, ax in enumerate(axes):
        for k in range(n):
            ax.plot(t, g[:, k, c], lw=0.9, color=colors[k], label=f"module {k + 1}")
        ax.set(title=_MOTORS[c], xlabel="time [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("Γ [N m]")
    axes[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    fig.suptitle("Motor torques Γ_k = J_kᵀ n_k + I_a q̈ + F_v q̇ + F_s sign q̇ (docs/model.md §8)")
    return fig


def _motor_power(d):
    p = d.get("motor_power")
    return d["motor_torques"] * d["motor_rates"] if p is None else p


def motor_power_figure(d: dict) -> Figure:
    """Motor power Γ·q̇: per module (sum of its three motors), and the total with the drawn power."""
    p, t = _motor_power(d), d["time"]  # (N, n, 3)
    module = p.sum(axis=-1)
    n = module.shape[1]
    colors = _module_colors(n)
    fig, (top, bottom) = _figure(2, size=(7.0, 6.0))
    for k in range(n):
        top.plot(t, module[:, k], lw=0.9, color=colors[k], label=f"module {k + 1}")
    top.set(ylabel="Σ_i Γ_i q̇_i [W]", title="Motor power of each module (sum of its three motors)")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    total, drawn = module.sum(axis=1), np.maximum(p, 0.0).sum(axis=(1, 2))
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))  # noqa: E731
    bottom.plot(t, total, "k", lw=1.2, label=f"total Σ Γ q̇ (net work {trap(total):.4g} J)")
    bottom.plot(t, drawn, color="C3", lw=0.9, ls="--", label=f"drawn Σ max(Γ q̇, 0) ({trap(drawn):.4g} J)")
    bottom.set(xlabel="time [s]", ylabel="power [W]", title="All motors (works: trapezoid rule)")
    bottom.legend(loc="best", fontsize="small")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    return fig


def workspace_margin_figure(d: dict) -> Figure:
    """m_k(t): the largest s such that s Θ_k(t) is still reachable, one line per module; inside iff ≥ 1."""
    t, m = d["workspace_time"], d["workspace_margin"]
    n = m.shape[1]
    colors = _module_colors(n)
    fig, (ax,) = _figure()
    for k in range(n):
        ax.plot(t, m[:, k], lw=0.9, color=colors[k], label=f"module {k + 1}")
    ax.axhline(1.0, color="C3", ls="--", lw=1.0, label="boundary m = 1")
    i, k = np.unravel_index(int(np.argmin(m)), m.shape)
    note = d.get("_workspace_note") or f"{t.size} samples"
    ax.set(xlabel="time [s]", ylabel="margin m_k(t) (capped at 10)", ylim=(0.0, None),
           title=f"Workspace margin: largest s with s Θ_k(t) reachable\n(min {m[i, k]:.3g}, module {k + 1}, "
                 f"t = {t[i]:.3g} s; {note})")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    return fig


def _backbone(d, i):
    """O_0 … O_n (and the tail tip O_{n+1} when the lengths are known) at sample i, (m, 3)."""
    pts = d["body_positions"][i]
    if "lengths" in d:
        tip = pts[-1] + d["lengths"][-1] * d["body_rotations"][i, -1, :, 0]
        pts = np.vstack([pts, tip])
    return pts


def snapshot_figure(d: dict, count: int = 6) -> Figure:
    """The backbone O_0 … O_{n+1} seen from above (x_w–y_w) at ``count`` evenly spaced times."""
    fig, (ax,) = _figure(size=(8.0, 4.5))
    t = d["time"]
    idx = np.unique(np.linspace(0, t.size - 1, max(count, 1)).round().astype(int))
    colors = _module_colors(len(idx))
    p = d["head_position"]
    ax.plot(p[:, 0], p[:, 1], color="0.7", lw=0.8, label="head path")
    for c, i in zip(colors, idx, strict=True):
        b = _backbone(d, i)
        ax.plot(b[:, 0], b[:, 1], "-", marker=".", ms=4, lw=1.5, color=c, label=f"t = {t[i]:.2f} s")
        ax.plot(b[0, 0], b[0, 1], "o", ms=6, color=c)  # the nose
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x_w [m]", ylabel="y_w [m]", title="Body snapshots seen from above (● = nose O_0)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return fig


def control_figure(d: dict) -> Figure:
    """A torque-driven swim: the tracking error |Θ_ref − Θ| per module over time (a heat map), and each
    actuator axis's peak applied torque over the modules against the limit, with the saturated samples."""
    t, cmd, app = d["time"], d["commanded_torques"], d["applied_torques"]
    err = d.get("tracking_error")
    fig, axes = _figure(2 if err is not None else 1, size=(8.0, 6.5 if err is not None else 3.5))
    ax = axes[0]
    if err is not None:
        e = np.abs(err).max(axis=2).T  # (n, N)
        im = ax.pcolormesh(t, np.arange(1, e.shape[0] + 1), e, shading="nearest", cmap="magma")
        fig.colorbar(im, ax=ax, label="max over θ, φ, ψ of |Θ_ref − Θ| [rad]")
        ax.set(ylabel="module", title="Tracking error")
        ax = axes[1]
    names = _MOTORS if d.get("_output") == "motor" else _AXES
    for c in range(3):
        ax.plot(t, np.abs(app[:, :, c]).max(axis=1), lw=1.0, label=f"|applied|, {names[c]}")
    sat = saturated(cmd, app, d.get("_actuators")).any(axis=(1, 2))
    lim = d.get("_torque_limit")
    if lim is not None:
        ax.axhline(lim, color="k", ls="--", lw=1.0, label=f"limit {lim:.3g} N m")
    if sat.any():
        top = float(np.max(np.abs(app))) * 1.05
        ax.fill_between(t, 0.0, top, where=sat, color="tab:red", alpha=0.12, lw=0,
                        label=f"saturated ({100 * sat.mean():.1f} % of samples)")
    ax.set(xlabel="time [s]", ylabel="[N m]", title="Peak applied torque over the modules")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    return fig


# file name → (function, needed keys)
FIGURES = {
    "head_trajectory.png": (trajectory_figure, ("head_position",)),
    "head_velocity.png": (velocity_figure, ("head_orientation", "head_twist")),
    "joint_angles.png": (joint_angle_figure, ("theta",)),
    "joint_moments.png": (joint_moment_figure, ("wrenches",)),
    "motor_torques.png": (motor_torque_figure, ("motor_torques",)),
    "motor_power.png": (motor_power_figure, ("motor_torques", "motor_rates")),
    "workspace_margin.png": (workspace_margin_figure, ("workspace_time", "workspace_margin")),
    "snapshots.png": (snapshot_figure, ("body_positions", "body_rotations")),
    "control.png": (control_figure, ("commanded_torques", "applied_torques")),
}


def save_figures(result, directory, *, model=None, workspace=None, snapshots: int = 6, dpi: int = 120,
                 limits=None, control_output: str | None = None) -> list[Path]:
    """Draw every figure whose data is present and write them as PNG into ``directory``.

    Parameters
    ----------
    result : SimulationResult (in memory or from :func:`eelsim.io.load_results`), or the dict of
        :func:`eelsim.io.load_arrays`.
    directory : path  created if missing; files are written atomically, all or none.
    model : EelModel, optional  gives the tail length for the snapshots of a SimulationResult, and
        the leg geometry for workspace_margin.png when neither ``workspace`` nor the result has the
        margins (then computed from the recorded Θ, at most :data:`MARGIN_POINTS` samples).
    workspace : GaitWorkspaceReport, optional  margins of a gait check (:func:`eelsim.check_gait`).
    snapshots : int  number of body outlines in snapshots.png (0: no snapshot figure).
    dpi : int
    limits : eelsim.control.Actuators, optional  the torque limit and passive modules of control.png
        (torque-driven runs); control_output: "motor" or "joint", what the torques there are.

    Returns
    -------
    list of Path  the files written.
    """
    d = result_arrays(result, model, workspace=workspace)
    if limits is not None and limits.torque_limit is not None:
        d["_torque_limit"] = float(np.max(limits.torque_limit))
    info = {} if isinstance(result, dict) else result.info
    d["_output"], d["_actuators"] = control_output or info.get("control_output"), limits
    if "workspace_margin" in d:
        step = np.diff(d["workspace_time"])
        d = {**d, "_workspace_note": f"sampled every {np.median(step):.3g} s" if step.size else "1 sample"}
    elif getattr(model, "modules", ()) and "theta" in d:
        from ..analysis.metrics import workspace_margin_series

        t, m = workspace_margin_series(model.modules, d["time"], d["theta"], max_points=MARGIN_POINTS)
        note = f"{t.size} of {d['time'].size} samples" if t.size < d["time"].size else f"{t.size} samples"
        d = {**d, "workspace_time": t, "workspace_margin": m, "_workspace_note": note}
    images = {}
    for name, (draw, needs) in FIGURES.items():
        if any(d.get(k) is None for k in needs) or (name == "snapshots.png" and snapshots < 1):
            continue
        fig = draw(d, snapshots) if name == "snapshots.png" else draw(d)
        buf = _io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        images[name] = buf.getvalue()
    written = write_atomic(directory, {name: (lambda fh, b=data: fh.write(b)) for name, data in images.items()})
    return list(written.values())


def comparison_figure(comp) -> Figure:
    """One figure of a fluid comparison (:func:`eelsim.analysis.studies.compare_fluids`): speed per
    period, mean motor and drag power per period, head paths."""
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for name, s in comp.series.items():
        (line,) = ax1.plot(s["period_end"], s["period_speed"], "o-", ms=3, label=name)
        ax2.plot(s["period_end"], s["period_motor_power"], "o-", ms=3, color=line.get_color(), label=f"{name}: motors")
        ax2.plot(s["period_end"], s["period_drag_power"], "--", color=line.get_color(), label=f"{name}: drag")
        ax3.plot(s["head_xy"][:, 0], s["head_xy"][:, 1], color=line.get_color(), label=name)
    ax1.set(xlabel="end of period [s]", ylabel="centre-of-mass speed over the period [m/s]", title="speed per period")
    ax2.axhline(0.0, color="0.5", lw=0.8)
    ax2.set(xlabel="end of period [s]", ylabel="mean power over the period [W]",
            title="motor power and drag dissipation")
    ax3.set(xlabel="x_w [m]", ylabel="y_w [m]", title="nose path (swims towards −x_w)")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=7, ncol=2, loc="best")
    return fig
