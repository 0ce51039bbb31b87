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
from array import array
from pathlib import Path

import numpy as np

from ..io.atomic import write_atomic

__all__ = ["sweep_figures", "map_grid", "MAPS", "PARAMETERS"]

MAPS = "maps.png"
PARAMETERS = "parameters.png"
_LABEL = {"speed": "speed [m/s]", "cost_of_transport": "cost of transport [J/(kg m)]"}
_SIGN = {"speed": -1.0, "cost_of_transport": 1.0}  # the best is the lowest of sign × metric


class _Table:
    """The columns the figures draw, read in one pass over the rows (a study's rows may be 10⁶: read
    from the database's cursor, held as arrays, never as dicts)."""

    def __init__(self, rows, keys):
        vals = {k: [] for k in keys}
        ok, settled = array("b"), array("b")
        metric = {m: array("d") for m in _LABEL}
        nan = float("nan")
        for r in rows:
            for k in keys:
                vals[k].append(r[k])
            good = r["status"] == "ok"
            ok.append(good)
            settled.append(good and r.get("settled") is False)
            for m, a in metric.items():
                v = r.get(m)
                a.append(nan if v is None else v)  # SQLite stores NaN as NULL: None and NaN are one
        self.n = len(ok)
        self.values = vals
        self.ok = np.frombuffer(ok, dtype=np.int8).astype(bool)
        self.loose = np.frombuffer(settled, dtype=np.int8).astype(bool)  # ok but not settled
        self.metric = {m: np.frombuffer(a, dtype=float) for m, a in metric.items()}

    def numeric(self, key) -> bool:
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values[key])

    def good(self, metric) -> np.ndarray:
        """Runs that finished ok with a value of ``metric``."""
        return self.ok & ~np.isnan(self.metric[metric])


def map_grid(rows, x, y, metric):
    """(xs, ys, Z, failed): the sorted distinct values of keys x and y, the best ``metric`` of each
    cell (NaN: no ok run) and whether every run of the cell failed; None if the runs are not on a grid."""
    return _grid(rows if isinstance(rows, _Table) else _Table(rows, sorted({x, y})), x, y, metric)


def _grid(t: _Table, x, y, metric):
    xv, yv = np.asarray(t.values[x], dtype=float), np.asarray(t.values[y], dtype=float)
    xs, ys = np.unique(xv), np.unique(yv)
    if len(xs) * len(ys) > 4 * t.n:  # scattered samples, not a grid
        return None
    cell = np.searchsorted(ys, yv) * len(xs) + np.searchsorted(xs, xv)
    seen = np.bincount(cell, minlength=len(xs) * len(ys)) > 0
    v = t.metric[metric]
    use = t.ok & np.isfinite(v)
    best = np.full(len(xs) * len(ys), np.inf)
    np.minimum.at(best, cell[use], _SIGN[metric] * v[use])  # the best run of each cell
    ok = np.isfinite(best)
    Z = np.where(ok, _SIGN[metric] * best, np.nan).reshape(len(ys), len(xs))
    return xs.tolist(), ys.tolist(), Z, (seen & ~ok).reshape(Z.shape)


def _edges(v):
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.95, 1.05])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _map(ax, t: _Table, x, y, metric):
    grid = _grid(t, x, y, metric)
    xv, yv = np.asarray(t.values[x], dtype=float), np.asarray(t.values[y], dtype=float)
    if grid is not None:
        xs, ys, Z, failed = grid
        ex, ey = _edges(xs), _edges(ys)
        mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), shading="flat", cmap="viridis")
        for j, i in zip(*np.nonzero(failed), strict=True):
            ax.fill_between([ex[i], ex[i + 1]], ey[j], ey[j + 1], facecolor="none", edgecolor="0.4", hatch="xx",
                            linewidth=0)
        if np.isfinite(Z).any():
            j, i = np.unravel_index(np.nanargmin(_SIGN[metric] * Z), Z.shape)
            ax.plot(xs[i], ys[j], marker="*", ms=16, mfc="red", mec="white", ls="none", label="optimum")
    else:
        good = t.good(metric)
        v = t.metric[metric]
        mesh = ax.scatter(xv[good], yv[good], c=v[good], cmap="viridis", s=30) if good.any() else None
        if (~good).any():
            ax.scatter(xv[~good], yv[~good], marker="x", c="0.4", s=25, label="failed")
        if good.any():
            b = np.flatnonzero(good)[np.argmin(_SIGN[metric] * v[good])]  # the first best, as max/min pick it
            ax.plot(xv[b], yv[b], marker="*", ms=16, mfc="red", mec="white", ls="none", label="optimum")
    if t.loose.any():  # a speed still changing by > 0.1 % per period: the run was too short to settle
        ax.scatter(xv[t.loose], yv[t.loose], marker="o", s=22, facecolors="none", edgecolors="white", linewidths=1.0)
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
    """Draw ``maps.png`` (when two numeric keys are swept) and ``parameters.png`` into ``out``; ``rows``
    is read once."""
    from matplotlib.figure import Figure

    keys = [p.key for p in spec.parameters]
    x, y = (list(spec.plot) + [None, None])[:2]
    t = _Table(rows, sorted({*keys, *(k for k in (x, y) if k)}))
    if not t.n:
        return {}
    pngs = {}
    if x and y and t.numeric(x) and t.numeric(y):
        fig = Figure(figsize=(11, 4.6), layout="constrained")
        for ax, metric in zip(fig.subplots(1, 2), ("speed", "cost_of_transport"), strict=True):
            _map(ax, t, x, y, metric)
        pngs[MAPS] = _png(fig, dpi)
    fig = Figure(figsize=(4.2 * len(keys), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(keys)))
    good = t.good("speed")
    for ax, key in zip(axes, keys, strict=True):
        v = t.values[key]
        if good.any():
            ax.scatter([v[i] for i in np.flatnonzero(good)], t.metric["speed"][good], s=14, c="C0", label="ok")
        if (~good).any():
            bad = np.flatnonzero(~good)
            ax.scatter([v[i] for i in bad], np.zeros(len(bad)), marker="x", s=20, c="C3", label="failed (at 0)")
        ax.set_xlabel(key)
        ax.set_ylabel("speed [m/s]")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.18), ncol=2, frameon=False, fontsize=8)
    pngs[PARAMETERS] = _png(fig, dpi)
    return write_atomic(out, {name: (lambda fh, b=b: fh.write(b)) for name, b in pngs.items()})
