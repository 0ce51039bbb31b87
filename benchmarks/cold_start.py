"""The first ``eelsim simulate`` with an empty numba cache, this tree against an older commit.

    python benchmarks/cold_start.py                      # against 05b9fa5 (issue 21's baseline), 3 rounds
    python benchmarks/cold_start.py --against REV --rounds 5
    python benchmarks/cold_start.py --profile            # what this tree compiles, and for how long

Each round runs the default ``eelsim simulate`` (the paper's robot, 20 s, figures included) once per
tree, old and new interleaved, each in a fresh process with an empty ``NUMBA_CACHE_DIR``, then once
more with that cache filled (the warm start); the table gives the medians. The older commit's
``src/`` is exported with ``git archive`` into a temporary folder and run with the same Python and
the same installed dependencies. ``--profile`` instead compiles this tree in this process under
numba's event recorder and lists the compiled functions by the compile time they took themselves
(their own time, with the functions they compiled meanwhile subtracted), with their specialisations.
Writes benchmarks/results/cold_start.json (``record.write``).
"""

from __future__ import annotations

import argparse
import collections
import io
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import record  # noqa: E402

BASELINE = "05b9fa5"  # the tree issue 21 measured


def export_tree(rev: str, into: Path) -> Path:
    """``src/`` of commit ``rev`` under ``into``; returns the folder to put on sys.path."""
    blob = subprocess.run(["git", "archive", "--format=tar", rev, "src"], cwd=ROOT, capture_output=True, check=True)
    with tarfile.open(fileobj=io.BytesIO(blob.stdout)) as t:
        t.extractall(into, filter="data")
    return into / "src"


def simulate_once(src: Path, cache: Path, out: Path, **extra_env) -> float:
    """Wall time [s] of ``eelsim simulate --out OUT`` in a fresh process with the package from ``src``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(src), PYTHONDONTWRITEBYTECODE="1",
               **extra_env)
    env.pop("EELSIM_NUMBA_INTERNALS", None)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "eelsim", "simulate", "--out", str(out), "--quiet"], env=env,
                       capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode:
        raise RuntimeError(f"eelsim simulate from {src} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return wall


def compare(rev: str, rounds: int) -> list[dict]:
    """Old tree, new tree, and the new tree without its compile helper (the A/B of eelsim.runs.prewarm),
    interleaved in a rotated order."""
    variants = ("old", "new", "new, no helper")
    times = {(v, k): [] for v in variants for k in ("cold", "warm")}
    with tempfile.TemporaryDirectory(prefix="eelsim-cold-") as tmp:
        tmp = Path(tmp)
        trees = {"old": export_tree(rev, tmp / "old"), "new": ROOT / "src", "new, no helper": ROOT / "src"}
        for i in range(rounds):
            order = variants[i % 3:] + variants[:i % 3]
            for j, tree in enumerate(order):
                cache = tmp / f"cache-{i}-{j}"
                cache.mkdir()
                env = {"EELSIM_PREWARM": "0"} if tree == "new, no helper" else {}
                for kind in ("cold", "warm"):
                    w = simulate_once(trees[tree], cache, tmp / f"out-{i}-{j}-{kind}", **env)
                    times[tree, kind].append(w)
                    print(f"round {i + 1}: {tree} tree, {kind} cache: {w:.1f} s", flush=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    runs = {k: ", ".join(f"{x:.1f}" for x in v) for k, v in times.items()}
    rows = [record.row(f"old tree ({rev}), median", med["old", "cold"], "s", 1.0,
                       f"first eelsim simulate, empty cache; runs {runs['old', 'cold']}"),
            record.row("new tree, median", med["new", "cold"], "s", med["new", "cold"] / med["old", "cold"],
                       f"× the old tree (goal ≤ 0.5); runs {runs['new', 'cold']}"),
            record.row("new tree without the compile helper (EELSIM_PREWARM=0), median", med["new, no helper", "cold"],
                       "s", med["new, no helper", "cold"] / med["old", "cold"],
                       f"× the old tree; the helper's A/B: {med['new', 'cold'] / med['new, no helper', 'cold']:.2f}; "
                       f"runs {runs['new, no helper', 'cold']}"),
            record.row("old tree, warm cache", med["old", "warm"], "s", 1.0, "the same command, cache filled"),
            record.row("new tree, warm cache", med["new", "warm"], "s", med["new", "warm"] / med["old", "warm"],
                       "× the old tree")]
    return rows


def profile(top: int) -> list[dict]:
    """Compile this tree's default swim in this process under numba's event recorder."""
    if "numba" in sys.modules:
        raise RuntimeError("--profile needs a process that has not imported numba yet")
    sys.path.insert(0, str(ROOT / "src"))
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["NUMBA_CACHE_DIR"] = tmp  # read when numba is imported: an empty cache
        from numba.core import event

        import eelsim

        with event.install_recorder("numba:compile") as rec:
            t = time.perf_counter()
            eelsim.simulate(eelsim.paper_model(), eelsim.TravellingWave(), 0.1, 5e-3)
            total = time.perf_counter() - t
    own, count, stack = collections.defaultdict(float), collections.Counter(), []
    for ts, ev in rec.buffer:
        name = ev.data["dispatcher"].py_func.__module__.removeprefix("eelsim.") + "." + \
            ev.data["dispatcher"].py_func.__qualname__
        if ev.is_start:
            stack.append([name, ts, 0.0])
        else:
            nm, t0, inner = stack.pop()
            dur = ts - t0
            own[nm] += dur - inner
            count[nm] += 1
            if stack:
                stack[-1][2] += dur
    rows = [record.row("default swim's first call, in process", total, "s", None,
                       f"{sum(count.values())} compilations of {len(count)} functions")]
    for nm, s in sorted(own.items(), key=lambda kv: -kv[1])[:top]:
        rows.append(record.row(f"  {nm}", s, "s", s / total, f"{count[nm]} specialisation(s); share of the call"))
    for r in rows:
        print(f"{r['measure']:70s} {r['value']:8.2f} s  {r['note']}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=BASELINE, help=f"the older commit (default {BASELINE})")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="list what this tree compiles instead")
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args(argv)
    if a.profile:
        record.write("compile_profile", "What the first default swim compiles (benchmarks/cold_start.py --profile)",
                     profile(a.top))
        return
    rows = compare(a.against, a.rounds)
    for r in rows:
        ratio = "" if r["ratio"] is None else f"{r['ratio']:.2f}"
        print(f"{r['measure']:40s} {r['value']:7.1f} s  {ratio}")
    record.write("cold_start", f"Cold start: the first eelsim simulate, empty cache, against {a.against} "
                 "(benchmarks/cold_start.py)", rows, {"against": a.against, "rounds": a.rounds})


if __name__ == "__main__":
    main()
