"""What every figure shares: Agg figures, module colours, heat maps, legends kept off the data, the
head's attitude angles and the test of a 3-D run."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ...core.rotations import quat_to_matrix

__all__ = ["new_figure", "module_colors", "use_heatmap", "heatmap", "place_legend", "legend_overlaps",
           "head_attitude", "is_3d", "PLANAR_TOL", "HEATMAP_MODULES", "zero_note"]

# a module series is a heat map (module × time) from this many modules on; fewer stay lines, which
# show values exactly and do not overlap
HEATMAP_MODULES = 5
# [m] and [rad]: a run is 3-D when the head leaves z_w = 0 or rolls or pitches by more than this
# (a planar gait keeps them at exactly 0; 1e-9 is far above rounding and far below any real motion)
PLANAR_TOL = 1e-9


def new_figure(nrows=1, ncols=1, *, size=(7.0, 4.5), sharex=True):
    """A constrained-layout figure on its own Agg canvas and its axes as a flat array."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False).ravel()
    return fig, axes


def module_colors(n):
    from matplotlib import colormaps

    return colormaps["viridis"](np.linspace(0.0, 0.9, n))


def use_heatmap(n_modules: int) -> bool:
    return n_modules >= HEATMAP_MODULES


def _uniform(t) -> bool:
    step = np.diff(t)
    return step.size == 0 or bool(np.ptp(step) <= 1e-9 * max(float(np.max(np.abs(t))), 1.0))


def heatmap(fig, ax, t, values, *, label: str, signed: bool | None = None, cmap=None):
    """``values`` (N, n) drawn as an image, module (1..n, bottom to top) × time, with a colour bar.

    Signed data get a diverging map centred on 0, non-negative data a sequential one. Uniform
    sample times (every recorded run) make an :class:`~matplotlib.image.AxesImage` of array (n, N);
    other times a mesh of the same array. Returns the artist.
    """
    v = np.asarray(values, dtype=float).T  # (n, N)
    n = v.shape[0]
    signed = bool(np.any(v < 0)) if signed is None else signed
    top = float(np.max(np.abs(v))) or 1.0
    lim = dict(vmin=-top, vmax=top) if signed else dict(vmin=min(0.0, float(np.min(v))), vmax=top)
    cmap = cmap or ("RdBu_r" if signed else "magma")
    if _uniform(t) and len(t) > 1:
        im = ax.imshow(v, aspect="auto", origin="lower", interpolation="nearest", cmap=cmap,
                       extent=(t[0], t[-1], 0.5, n + 0.5), **lim)
    else:
        im = ax.pcolormesh(t, np.arange(1, n + 1), v, shading="nearest", cmap=cmap, **lim)
    ax.set_ylabel("module")
    ax.yaxis.set_major_locator(MaxNLocator(nbins=6, integer=True, min_n_ticks=1))
    fig.colorbar(im, ax=ax, label=label)
    return im


def zero_note(names) -> str:
    """The sentence saying which series are identically zero (and so not drawn)."""
    return "" if not names else f"identically 0, not drawn: {', '.join(names)}"


def _data_points(ax):
    """Display coordinates of every drawn data point of ``ax`` (lines and scatter offsets)."""
    pts = [ax.transData.transform(np.asarray(line.get_xydata(), dtype=float)) for line in ax.get_lines()]
    for c in ax.collections:
        off = c.get_offsets()
        if len(off) and c.get_offset_transform() is ax.transData:
            pts.append(ax.transData.transform(np.asarray(off, dtype=float)))
    pts = [p[np.all(np.isfinite(p), axis=1)] for p in pts]
    return np.vstack(pts) if pts else np.empty((0, 2))


def legend_overlaps(ax, legend=None) -> bool:
    """Whether the legend of ``ax`` (drawn inside its axes) covers a data point, as rendered now."""
    legend = legend or ax.get_legend()
    if legend is None:
        return False
    fig = ax.figure
    fig.canvas.draw()  # the final layout and the "best" placement are computed at draw time
    box = legend.get_window_extent(fig.canvas.get_renderer())
    p = _data_points(ax)
    return bool(np.any((p[:, 0] >= box.x0) & (p[:, 0] <= box.x1) & (p[:, 1] >= box.y0) & (p[:, 1] <= box.y1)))


def place_legend(ax, **kw):
    """A legend inside ``ax`` at matplotlib's "best" spot if it covers no data point there, else
    outside on the right of the axes."""
    legend = ax.legend(loc="best", **kw)
    if legend_overlaps(ax, legend):
        legend.remove()
        legend = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), **kw)
    return legend


def head_attitude(q) -> np.ndarray:
    """Roll, pitch, yaw (N, 3) [rad] of the head frame Σ_0 in the world frame: the Z-Y-X Tait–Bryan
    angles, R_w0 = Rz(yaw) Ry(pitch) Rx(roll), from the quaternions (N, 4) (x, y, z, w).

    Pitch is in [−π/2, π/2]; roll and yaw are unwrapped along the samples (continuous in time, so a
    roll-over shows as |roll| passing 90° rather than as a jump at ±180°).
    """
    R = quat_to_matrix(np.asarray(q, dtype=float))
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return np.column_stack([np.unwrap(roll), pitch, np.unwrap(yaw)])


def is_3d(d: dict, tol: float = PLANAR_TOL) -> bool:
    """A run is 3-D when the head leaves the plane z_w = 0 or rolls or pitches by more than ``tol``."""
    z = np.asarray(d["head_position"])[:, 2]
    if np.any(np.abs(z) > tol):
        return True
    if d.get("head_orientation") is None:
        return False
    rpy = head_attitude(d["head_orientation"])
    return bool(np.any(np.abs(rpy[:, :2]) > tol))
