"""An interactive 3-D viewer of a recorded swim (``eelsim view``): one self-contained HTML page.

The page carries plotly.js inside it (no ``<script src=...>`` at all, so it opens without a
network): the body's elliptic sections as one mesh, the head's whole path and its path so far, a time
slider and play/pause buttons (Plotly frames), orbit and zoom with the mouse, axes to scale (equal
aspect). The body at each frame is placed from the recorded head pose and Θ(t) through the model's
kinematics (:class:`~eelsim.viz.figures.body.BodyMesh`). Needs ``plotly`` (the ``view`` extra).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import write_text
from .animate import MissingExtraError
from .figures.body import body_mesh

__all__ = ["view", "view_html", "MAX_FRAMES", "DIV_ID", "BODY_COLORS"]

MAX_FRAMES = 100  # default: frames of the page (each holds every vertex: ≈10 kB a frame for 12 modules)
DIV_ID = "eelsim-view"
BODY_COLORS = ("#e66100", "#1f5fbf", "#7fa7e0")  # the head, then the modules alternating (count them)
TRAIL_POINTS = 400  # samples of the head's path drawn (and the frames' own)
# coordinates are stored as float32 in the page (plotly writes them as binary: 4 bytes, 0.1 µm at 1 m)


def _plotly():
    try:
        import plotly.graph_objects as go
        import plotly.io as pio
    except ImportError:
        raise MissingExtraError("the HTML viewer needs plotly: pip install 'eelsim[view]'") from None
    return go, pio


def _triangles(mesh):
    """The quads split into triangles (i, j, k), those folded onto a repeated vertex dropped."""
    q = mesh.quads
    tri = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    body = np.concatenate([mesh.face_body, mesh.face_body])
    ok = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return tri[ok], body[ok]


def view_html(results, *, frames: int = MAX_FRAMES, around: int = 16) -> str:
    """The page of :func:`view` as text (arguments as there)."""
    from ..io.results import load_arrays

    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise ValueError(f"frames: expected an integer ≥ 2, got {frames!r}")
    go, pio = _plotly()
    d = load_arrays(results, mmap=True) if not isinstance(results, dict) else results
    t = np.asarray(d["time"])
    idx = np.unique(np.linspace(0, t.size - 1, min(frames, t.size)).round().astype(int))
    mesh = body_mesh(d, around=around)
    tri, body = _triangles(mesh)
    colors = np.where(body == 0, BODY_COLORS[0], np.where(body % 2 == 1, BODY_COLORS[1], BODY_COLORS[2]))
    verts = np.stack([mesh.vertices(i) for i in idx]).astype(np.float32)
    p = np.asarray(d["head_position"], dtype=float)
    lo, hi = np.minimum(verts.min(axis=(0, 1)), p.min(0)), np.maximum(verts.max(axis=(0, 1)), p.max(0))
    pad = 0.05 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad  # fixed ranges (the same every frame); "data" aspect: one scale on all axes
    keep = np.unique(np.append(np.linspace(0, len(p) - 1, min(len(p), TRAIL_POINTS)).round().astype(int), idx))

    def body_trace(v):
        return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=tri[:, 0], j=tri[:, 1], k=tri[:, 2],
                         facecolor=colors, flatshading=True, name="body", hoverinfo="skip",
                         lighting=dict(ambient=0.75, diffuse=0.5, specular=0.05, roughness=0.9))

    def trail(i):
        q = p[keep[keep <= i]].astype(np.float32)
        return go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="lines", line=dict(color="#c0392b", width=5),
                            name="head path so far", hoverinfo="skip")

    corners = np.array([[a, b, e] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for e in (lo[2], hi[2])])
    path = p[keep].astype(np.float32)
    data = [body_trace(verts[0]), trail(idx[0]),
            go.Scatter3d(x=path[:, 0], y=path[:, 1], z=path[:, 2], mode="lines", line=dict(color="#999999", width=2),
                         name="head path", hoverinfo="skip"),
            # the box's corners, invisible: "data" aspect then spans the fixed ranges, the same every frame
            go.Scatter3d(x=corners[:, 0], y=corners[:, 1], z=corners[:, 2], mode="markers", marker=dict(opacity=0),
                         showlegend=False, hoverinfo="skip")]
    # a frame holds only what moves (plotly merges it into the traces): vertices and the trail
    frames_ = [go.Frame(data=[go.Mesh3d(x=verts[f, :, 0], y=verts[f, :, 1], z=verts[f, :, 2]), trail(i)],
                        traces=[0, 1], name=str(f))
               for f, i in enumerate(idx)]
    step_ms = max(20, int(round(1000 * (t[idx[-1]] - t[idx[0]]) / max(len(idx) - 1, 1))))  # real time
    still = dict(frame=dict(duration=0, redraw=True), mode="immediate", transition=dict(duration=0))
    slider = dict(active=0, x=0.08, len=0.9, y=0.02, currentvalue=dict(prefix="t = ", suffix=" s"),
                  steps=[dict(method="animate", label=f"{t[i]:.2f}", args=[[str(f)], still])
                         for f, i in enumerate(idx)])
    buttons = [dict(label="▶ play", method="animate",
                    args=[None, dict(frame=dict(duration=step_ms, redraw=True), fromcurrent=True,
                                     transition=dict(duration=0))]),
               dict(label="❚❚ pause", method="animate", args=[[None], still])]
    axis = dict(backgroundcolor="#f2f2f2", gridcolor="#d0d0d0", zerolinecolor="#b0b0b0")
    fig = go.Figure(data=data, frames=frames_)
    fig.update_layout(
        title=f"eelsim swim: {t[0]:g}–{t[-1]:g} s, {len(idx)} frames (drag to orbit, scroll to zoom)",
        template="plotly_white", margin=dict(l=0, r=0, t=40, b=0), paper_bgcolor="white",
        scene=dict(aspectmode="data", xaxis=dict(title="x_w [m]", range=[lo[0], hi[0]], **axis),
                   yaxis=dict(title="y_w [m]", range=[lo[1], hi[1]], **axis),
                   zaxis=dict(title="z_w [m]", range=[lo[2], hi[2]], **axis),
                   camera=dict(eye=dict(x=0.6, y=-2.1, z=1.4))),
        sliders=[slider], legend=dict(x=0.01, y=0.98),
        updatemenus=[dict(type="buttons", direction="left", x=0.0, y=0.02, xanchor="right", yanchor="bottom",
                          showactive=False, buttons=buttons)])
    html = pio.to_html(fig, include_plotlyjs=True, full_html=True, div_id=DIV_ID, auto_play=False,
                       default_width="100%", default_height="100vh")
    if "<script src=" in html.lower():  # the promise of the page: nothing to fetch
        raise RuntimeError("plotly wrote a page that loads a script from elsewhere; expected a self-contained page")
    return html


def view(results, out, *, frames: int = MAX_FRAMES, around: int = 16, replace: bool = True) -> Path:
    """Write the interactive 3-D viewer of a swim to ``out`` (an HTML page, written atomically).

    Parameters
    ----------
    results : path of a ``results.npz``, or the dict of :func:`eelsim.io.load_arrays`.
    out : path of the page (.html).
    frames : int ≥ 2  at most this many frames on the slider, evenly spaced over the samples.
    around : int  points on each elliptic section.
    replace : bool  replace an existing ``out`` (else :class:`eelsim.io.outputs.OutputExistsError`); a
        symlink, FIFO or device at ``out`` is refused, never replaced.

    Raises
    ------
    ValueError  a bad argument (named), or a results file eelsim cannot read.
    MissingExtraError  plotly is not installed.
    """
    if Path(out).suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"out: expected a file name ending in .html, got {str(out)!r}")
    return write_text(out, view_html(results, frames=frames, around=around), replace=replace)
