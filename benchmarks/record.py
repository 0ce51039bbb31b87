"""What every benchmark writes: its rows, stamped with the commit, the CPU and the date.

A benchmark calls :func:`write` with its name and a list of :func:`row` records; the file
``benchmarks/results/NAME.json`` is replaced atomically (temp file + rename). ``benchmarks/table.py``
turns the files into docs/benchmarks.md, the one place the README and the docs take numbers from.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import tempfile
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def row(measure: str, value: float, unit: str, ratio: float | None = None, note: str = "") -> dict:
    """One line of a benchmark's table: ``value`` in ``unit``; ``ratio`` against the row ``note`` names."""
    return {"measure": measure, "value": float(value), "unit": unit,
            "ratio": None if ratio is None else float(ratio), "note": note}


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _commit() -> str:
    """The checkout's commit, with ``+dirty`` when tracked files differ from it (numbers of a dirty tree
    say so)."""
    here = Path(__file__).resolve().parent

    def git(*args):
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10)

    try:
        head = git("rev-parse", "--short=10", "HEAD")
        if head.returncode:
            return "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
        return head.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for mod in ("eelsim", "numpy", "numba", "scipy", "pinocchio", "mujoco"):
        try:
            out[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return out


def stamp() -> dict:
    """Where and when the numbers were taken."""
    return {"commit": _commit(), "cpu": _cpu(), "cpus": os.cpu_count(),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "load_average": round(os.getloadavg()[0], 2), "versions": _versions()}


def write(name: str, title: str, rows: list[dict], extra: dict | None = None, out: Path | None = None) -> Path:
    """Write ``{stamp, title, rows, **extra}`` to ``results/NAME.json`` (or ``out``) atomically."""
    doc = {"benchmark": name, "title": title, "stamp": stamp(), "rows": rows, **(extra or {})}
    out = Path(out) if out is not None else RESULTS / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(doc, f, indent=1)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise
    print(f"written {out}")
    return out
