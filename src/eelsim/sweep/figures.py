"""Figures of a sweep: maps of speed and cost of transport over two swept keys, speed against each key.

``maps.png``: two heat maps over the keys of ``[plot]`` (default the first two swept keys). On a grid
each cell is a run (several swept keys beyond the two: the best run of the cell, highest speed or
lowest cost); cells where every run failed are hatched; the optimum is marked with a star. Sampled
sweeps are drawn as coloured points, failed runs as crosses; runs that did not settle (speed still
changing by more than 0.1 % per period) are ringed. ``parameters.png``: the speed of every
run against each swept key, failed runs as crosses on the axis. Drawn on Agg figures (no display),
written atomically.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..io.atomic import write_atomic

__all__ = ["sweep_figures", "map_grid", "MAPS", "PARAMETERS"]

MAPS = "maps.png"
PARAMETERS = "parameters.png"
_BEST = {"speed": max, "cost_of_transport": min}
_LABEL = {"speed": "speed [m/s]", "cost_of_transport": "cost of transport [J/(kg m)]"}


def _numeric(rows, key):
    return all(isinstance(r[key], (int, float)) and not isinstance(r[key], bool) for r in rows)


def map_grid(rows, x, y, metric):
    """(xs, ys, Z, failed): the sorted distinct values of keys x and y, the best ``metric`` of each
    cell (NaN: no ok run) and whether every run of the cell failed; None if the runs are not on a grid."""
    xs, ys = sorted({r[x] for r in rows}), sorted({r[y] for r in rows})
    if len(xs) * len(ys) > 4 * len(rows):  # scattered samples, not a grid
        return None
    Z = np.full((len(ys), len(xs)), np.nan)
    seen = np.zeros(Z.shape, dtype=bool)
    ok = np.zeros(Z.shape, dtype=bool)
    for r in rows:
        j, i = ys.index(r[y]), xs.index(r[x])
        seen[j, i] = True
        v = r.get(metric)
        if r["status"] == "ok" and v is not None and math.isfinite(v):
            ok[j, i] = True
            Z[j, i] = v if np.isnan(Z[j, i]) else _BEST[metric](Z[j, i], v)
    return xs, ys, Z, seen & ~ok


def _edges(v):
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.95, 1.05])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _map(ax, rows, x, y, metric):
    grid = map_grid(rows, x, y, metric)
    if grid is not None:
        xs, ys, Z, failed = grid
        ex, ey = _edges(xs), _edges(ys)
        mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), shading="flat", cmap="viridis")
        for j, i in zip(*np.nonzero(failed), strict=True):
            ax.fill_between([ex[i], ex[i + 1]], ey[j], ey[j + 1], facecolor="none", edgecolor="0.4", hatch="xx",
                            linewidth=0)
        if np.isfinite(Z).any():
            j, i = np.unravel_index(np.nanargmax(Z) if metric == "speed" else np.nanargmin(Z), Z.shape)
            ax.plot(xs[i], ys[j], marker="*", ms=16, mfc="red", mec="white", ls="none", label="optimum")
    else:
        good = [r for r in rows if r["status"] == "ok" and r.get(metric) is not None]
        bad = [r for r in rows if r not in good]
        mesh = ax.scatter([r[x] for r in good], [r[y] for r in good], c=[r[metric] for r in good], cmap="viridis",
                          s=30) if good else None
        if bad:
            ax.scatter([r[x] for r in bad], [r[y] for r in bad], marker="x", c="0.4", s=25, label="failed")
        if good:
            best = _BEST[metric](good, key=lambda r: r[metric])
            ax.plot(best[x], best[y], marker="*", ms=16, mfc="red", mec="white", ls="none", label="optimum")
    loose = [r for r in rows if r["status"] == "ok" and r.get("settled") is False]
    if loose:  # a speed still changing by > 0.1 % per period: the run was too short to settle
        ax.scatter([r[x] for r in loose], [r[y] for r in loose], marker="o", s=22, facecolors="none",
                   edgecolors="white", linewidths=1.0)
        ax.plot([], [], "o", mfc="none", mec="0.3", label="not settled")  # the legend's entry: visible on white
    if mesh is not None:
        ax.figure.colorbar(mesh, ax=ax, label=_LABEL[metric])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{_LABEL[metric].split(' [')[0]} ({'highest' if metric == 'speed' else 'lowest'} ★)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, frameon=False, fontsize=8)


def _png(fig, dpi):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def sweep_figures(rows, spec, out, *, dpi: int = 110) -> dict[str, Path]:
    """Draw ``maps.png`` (when two numeric keys are swept) and ``parameters.png`` into ``out``."""
    from matplotlib.figure import Figure

    if not rows:
        return {}
    pngs = {}
    keys = [p.key for p in spec.parameters]
    x, y = (list(spec.plot) + [None, None])[:2]
    if x and y and _numeric(rows, x) and _numeric(rows, y):
        fig = Figure(figsize=(11, 4.6), layout="constrained")
        for ax, metric in zip(fig.subplots(1, 2), ("speed", "cost_of_transport"), strict=True):
            _map(ax, rows, x, y, metric)
        pngs[MAPS] = _png(fig, dpi)
    fig = Figure(figsize=(4.2 * len(keys), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(keys)))
    for ax, key in zip(axes, keys, strict=True):
        good = [r for r in rows if r["status"] == "ok" and r["speed"] is not None]
        bad = [r for r in rows if r not in good]
        if good:
            ax.scatter([r[key] for r in good], [r["speed"] for r in good], s=14, c="C0", label="ok")
        if bad:
            ax.scatter([r[key] for r in bad], [0.0] * len(bad), marker="x", s=20, c="C3", label="failed (at 0)")
        ax.set_xlabel(key)
        ax.set_ylabel("speed [m/s]")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.18), ncol=2, frameon=False, fontsize=8)
    pngs[PARAMETERS] = _png(fig, dpi)
    return write_atomic(out, {name: (lambda fh, b=b: fh.write(b)) for name, b in pngs.items()})
