"""The files of a fluid comparison (:func:`eelsim.analysis.studies.compare_fluids`): CSV, JSON, PNG."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..analysis.studies import COLUMNS
from ..io.atomic import json_text, write_bytes, write_text
from ..viz.plots import comparison_figure

__all__ = ["comparison_csv", "comparison_json", "comparison_names", "write_comparison"]


def comparison_json(comp) -> str:
    """The settings and rows as JSON (non-finite numbers as null)."""
    return json_text({"settings": comp.settings, "rows": comp.rows})


def comparison_csv(comp) -> str:
    """One row per model: the columns of :data:`eelsim.analysis.studies.COLUMNS`, then the speed of each period."""
    K = max(len(r["period_speed"]) for r in comp.rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(COLUMNS) + [f"speed_period_{j + 1}" for j in range(K)])
    for r in comp.rows:
        w.writerow([r[c] for c in COLUMNS] + list(r["period_speed"]))
    return buf.getvalue()


def comparison_names(stem: str = "compare_fluids") -> tuple[str, ...]:
    """The names :func:`write_comparison` writes."""
    return f"{stem}.csv", f"{stem}.json", f"{stem}.png"


def write_comparison(comp, out_dir, stem: str = "compare_fluids") -> dict:
    """Write ``stem``.csv, ``stem``.json and ``stem``.png into ``out_dir``, each atomically.

    Returns the paths written, by kind.
    """
    out = Path(out_dir)
    paths = {kind: out / name for kind, name in zip(("csv", "json", "png"), comparison_names(stem), strict=True)}
    write_text(paths["csv"], comparison_csv(comp))
    write_text(paths["json"], comparison_json(comp))
    buf = io.BytesIO()
    comparison_figure(comp).savefig(buf, format="png", dpi=130)
    write_bytes(paths["png"], buf.getvalue())
    return paths
