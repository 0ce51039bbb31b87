"""This tree against an older commit, case by case, interleaved: is every case at least as fast?

    python benchmarks/against.py                     # against 05b9fa5 (issue 21's baseline), 15 rounds
    python benchmarks/against.py --against REV --rounds 5 --quick

The cases and the harness are those of ``benchmarks/optimisations.py`` (each tree in its own process
with its own numba cache, warmed up first; in each round every case is timed once in every process,
in a rotated order): the marginal cost of a prescribed, a PD (motor output) and a computed-torque RK4
step, a recorded 1 ms swim, and ``head_acceleration`` / ``inverse_dynamics`` / ``forward_dynamics``
per call. A second process of this tree ("new, again") gives the noise band. The older commit's
``src/`` is exported with ``git archive``. The goal of issue 21: every case's median ratio new/old
≤ 1.03. Writes benchmarks/results/against.json (``record.write``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import record  # noqa: E402
from cold_start import BASELINE, export_tree  # noqa: E402
from optimisations import CASES, Worker, timed_rounds  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=BASELINE, help=f"the older commit (default {BASELINE})")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--quick", action="store_true", help="shorter swims and fewer calls per sample")
    a = ap.parse_args(argv)
    names = ("new", "new, again", "old")
    with tempfile.TemporaryDirectory(prefix="eelsim-against-") as tmp:
        tmp = Path(tmp)
        trees = {"new": ROOT / "src", "new, again": ROOT / "src", "old": export_tree(a.against, tmp / "old")}
        caches = {"new": tmp / "cache-new", "new, again": tmp / "cache-new", "old": tmp / "cache-old"}
        workers = {}
        try:
            for name in names:  # one at a time: "new, again" loads what "new" compiled
                workers[name] = Worker(name, trees[name], caches[name], a.quick)
                print(f"{name}: compiled and warm in {workers[name].compile:.1f} s", flush=True)
            med = timed_rounds(workers, names, a.rounds)
        finally:
            for w in workers.values():
                w.close()
    rows = []
    for c, what in CASES.items():
        noise = abs(med["new, again", c] / med["new", c] - 1)
        ratio = med["new", c] / med["old", c]
        rows.append(record.row(f"{c}: {what}", med["new", c] * 1e6, "µs", ratio,
                               f"× {a.against} ({med['old', c] * 1e6:.4g} µs); noise band ±{100 * noise:.1f} %; "
                               f"{'met' if ratio <= 1.03 else 'NOT met'} (≤ 1.03)"))
    for r in rows:
        print(f"{r['measure'][:90]:90s} {r['value']:10.3f} µs {r['ratio']:7.3f}  {r['note']}")
    record.write("against", f"This tree against {a.against}, case by case (benchmarks/against.py)", rows,
                 {"against": a.against, "rounds": a.rounds, "quick": a.quick,
                  "compile_s": {n: w.compile for n, w in workers.items()}})


if __name__ == "__main__":
    main()
