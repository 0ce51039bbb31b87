"""Figures of per-module series: joint angles, joint moments, motor torques and power, workspace
margin and the tracking of a torque-driven run.

A series of n modules is one line per module below :data:`~eelsim.viz.figures.common.HEATMAP_MODULES`
modules and a heat map (module × time) from there on. A component identically zero over the run
(a motor that never moves, a joint axis the gait does not drive) gets no panel; the title says so.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ...analysis.control import saturated
from ...analysis.metrics import ROUNDING
from .common import heatmap, module_colors, new_figure, place_legend, use_heatmap, zero_note

__all__ = ["joint_angle_figure", "joint_moment_figure", "motor_torque_figure", "motor_power_figure",
           "workspace_margin_figure", "control_figure", "AXES", "MOTORS"]

AXES = ("roll θ", "pitch φ", "yaw ψ")
MOTORS = ("motor 1 (crank, leg 1)", "motor 2 (crank, leg 2)", "motor 3 (roll shaft)")


def _lines(ax, t, a, *, legend: bool):
    """One line per module of ``a`` (N, n)."""
    colors = module_colors(a.shape[1])
    for k in range(a.shape[1]):
        ax.plot(t, a[:, k], lw=0.9, color=colors[k], label=f"module {k + 1}")
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")




def _empty_text(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()


def _series(d, t, a, names, unit, title, *, signed=None, row=False):
    """Panels of ``a`` (N, n, c), one per component ``names[c]`` above rounding: lines or heat maps. A
    component identically 0, or within :data:`ROUNDING` of the largest (a planar swim's roll motor: ≈1e-31
    N m), gets no panel; the title says which."""
    peak = float(np.max(np.abs(a))) if a.size else 0.0
    zero = [c for c in range(a.shape[2]) if not np.any(a[..., c] != 0)]
    tiny = [c for c in range(a.shape[2]) if c not in zero and float(np.max(np.abs(a[..., c]))) <= ROUNDING * peak]
    keep = [c for c in range(a.shape[2]) if c not in zero and c not in tiny]
    skipped = [names[c] for c in zero]
    m, heat = max(len(keep), 1), use_heatmap(a.shape[1])
    if row:
        fig, axes = new_figure(1, m, size=(4.0 * m + 1.5, 4.0))
    else:
        fig, axes = new_figure(m, size=(7.5, 2.2 + (2.0 if heat else 1.6) * m))
    if not keep:
        _empty_text(axes[0], f"{title}: every component is identically 0")
    for j, (ax, c) in enumerate(zip(axes, keep, strict=False)):
        if heat:
            heatmap(fig, ax, t, a[..., c], label=f"[{unit}]" if row else f"{names[c]} [{unit}]", signed=signed)
        else:
            _lines(ax, t, a[..., c], legend=j == (len(keep) - 1 if row else 0))
            ax.set_ylabel(f"{names[c]} [{unit}]" if not row else f"[{unit}]")
            ax.grid(alpha=0.3)
        if row:
            ax.set(title=names[c], xlabel="time [s]")
    if not row:
        axes[-1].set_xlabel("time [s]")
    notes = [zero_note(skipped)] + ([f"within {ROUNDING:g} of the largest (rounding), not drawn: "
                                     f"{', '.join(names[c] for c in tiny)}"] if tiny else [])
    note = "; ".join(x for x in notes if x)
    full = title + (f"\n({note})" if note else "")
    fig.suptitle(full) if row else axes[0].set_title(full)
    return fig


def joint_angle_figure(d: dict) -> Figure:
    """Θ_k against time, one panel per driven angle (roll, pitch, yaw)."""
    return _series(d, d["time"], np.asarray(d["theta"]), AXES, "rad", "Joint angles Θ_k (eq. 42)")


def joint_moment_figure(d: dict) -> Figure:
    """|n_k| (moment part of f_k, at O_k) against time."""
    a = np.linalg.norm(np.asarray(d["wrenches"])[..., 3:], axis=-1)[..., None]
    return _series(d, d["time"], a, ("|n_k|",), "N m", "Joint moments |n_k| (eq. 22)", signed=False)


def motor_torque_figure(d: dict) -> Figure:
    """Motor torques Γ_k against time: panels side by side (motors 1, 2, 3)."""
    return _series(d, d["time"], np.asarray(d["motor_torques"]), MOTORS, "N m",
                   "Motor torques Γ_k = J_kᵀ n_k + I_a q̈ + F_v q̇ + F_s sign q̇ (docs/model.md §8)", row=True)


def _motor_power(d):
    p = d.get("motor_power")
    return d["motor_torques"] * d["motor_rates"] if p is None else p


def motor_power_figure(d: dict) -> Figure:
    """Motor power Γ·q̇: per module (sum of its three motors), and the total with the drawn power."""
    p, t = np.asarray(_motor_power(d)), d["time"]  # (N, n, 3)
    module = p.sum(axis=-1)
    heat = use_heatmap(module.shape[1])
    fig, (top, bottom) = new_figure(2, size=(7.5, 6.5 if heat else 6.0))
    title = "Motor power of each module (sum of its three motors)"
    if not np.any(module != 0):
        _empty_text(top, f"{title}: identically 0")
    elif heat:
        heatmap(fig, top, t, module, label="Σ_i Γ_i q̇_i [W]", signed=True)
        top.set_title(title)
    else:
        _lines(top, t, module, legend=True)
        top.set(ylabel="Σ_i Γ_i q̇_i [W]", title=title)
        top.grid(alpha=0.3)
    total, drawn = module.sum(axis=1), np.maximum(p, 0.0).sum(axis=(1, 2))
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))  # noqa: E731
    bottom.plot(t, total, "k", lw=1.2, label=f"total Σ Γ q̇ (net work {trap(total):.4g} J)")
    bottom.plot(t, drawn, color="C3", lw=0.9, ls="--", label=f"drawn Σ max(Γ q̇, 0) ({trap(drawn):.4g} J)")
    bottom.set(xlabel="time [s]", ylabel="power [W]", title="All motors (works: trapezoid rule)")
    bottom.grid(alpha=0.3)
    place_legend(bottom, fontsize="small")
    return fig


def workspace_margin_figure(d: dict) -> Figure:
    """m_k(t): the largest s such that s Θ_k(t) is still reachable; inside iff ≥ 1."""
    t, m = d["workspace_time"], np.asarray(d["workspace_margin"])
    n = m.shape[1]
    fig, (ax,) = new_figure(size=(7.5, 4.5))
    i, k = np.unravel_index(int(np.argmin(m)), m.shape)
    note = d.get("_workspace_note") or f"{t.size} samples"
    title = (f"Workspace margin: largest s with s Θ_k(t) reachable\n(min {m[i, k]:.3g}, module {k + 1}, "
             f"t = {t[i]:.3g} s; {note})")
    if use_heatmap(n):
        heatmap(fig, ax, t, m, label="margin m_k(t) (capped at 10; inside iff ≥ 1)", signed=False, cmap="viridis")
        ax.plot(t[i], k + 1, "x", color="C3", ms=8, mew=2)  # the smallest margin
        ax.set(xlabel="time [s]", title=title)
        return fig
    colors = module_colors(n)
    for j in range(n):
        ax.plot(t, m[:, j], lw=0.9, color=colors[j], label=f"module {j + 1}")
    ax.axhline(1.0, color="C3", ls="--", lw=1.0, label="boundary m = 1")
    ax.set(xlabel="time [s]", ylabel="margin m_k(t) (capped at 10)", ylim=(0.0, None), title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="x-small")
    return fig


def control_figure(d: dict) -> Figure:
    """A torque-driven swim: the tracking error |Θ_ref − Θ| per module over time (a heat map), and each
    actuator axis's peak applied torque over the modules against the limit, with the saturated samples."""
    t, cmd, app = d["time"], d["commanded_torques"], d["applied_torques"]
    err = d.get("tracking_error")
    fig, axes = new_figure(2 if err is not None else 1, size=(8.0, 6.5 if err is not None else 3.5))
    ax = axes[0]
    if err is not None:
        heatmap(fig, ax, t, np.abs(err).max(axis=2), label="max over θ, φ, ψ of |Θ_ref − Θ| [rad]",
                signed=False)
        ax.set_title("Tracking error")
        ax = axes[1]
    names = MOTORS if d.get("_output") == "motor" else AXES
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
