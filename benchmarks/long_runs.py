"""Long runs from the command line: wall time, bytes written and peak memory, against the API.

    python benchmarks/long_runs.py                  # 20 s, 100 s and 600 s at dt = 5 ms and 1 ms
    python benchmarks/long_runs.py --runs 20:5e-3   # one run (duration:dt), a smoke test

Each run is ``eelsim simulate --duration D --dt DT --no-figures --quiet`` in a fresh process; its
wall time, the bytes it passed to write(2) (``wchar`` of /proc/PID/io, so every checkpoint rewrite
counts), the bytes of checkpoints among them (all writes minus the final files) and its peak
resident memory (``VmHWM``) are measured by a wrapper in that process. The same swim through
``eelsim.simulate`` (same record rate, compiled and warm, in this process) gives the reference
time of the ratio "CLI / API". ``--repeat N`` runs both N times, interleaved, and compares medians.
Writes benchmarks/results/long_runs.json atomically (``record.write``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
try:
    import eelsim
except ImportError:  # a source checkout without installing
    sys.path.insert(0, str(SRC))
    import eelsim
sys.path.insert(0, str(HERE))
import record  # noqa: E402

# runs in the child: the CLI, then its own I/O counters and peak memory as one JSON line on stderr
_WRAPPER = r"""
import json, sys, time
start = time.perf_counter()
from eelsim.cli import main
rc = main(sys.argv[1:])
wall = time.perf_counter() - start
io = dict(line.split(": ") for line in open("/proc/self/io").read().split("\n") if line)
# VmHWM, not ru_maxrss: Linux keeps ru_maxrss across exec, so a child forked from a big parent would
# report the parent's memory as its own peak
rss = next(int(x.split()[1]) * 1024 for x in open("/proc/self/status") if x.startswith("VmHWM:"))
print("BENCH " + json.dumps({"rc": rc, "wall": wall, "wchar": int(io["wchar"]), "rss": rss}), file=sys.stderr)
"""

DEFAULT_RUNS = ("20:5e-3", "20:1e-3", "100:5e-3", "100:1e-3", "600:5e-3", "600:1e-3")


def cli_run(duration: float, dt: float, extra=()) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        cmd = [sys.executable, "-c", _WRAPPER, "simulate", "--duration", str(duration), "--dt", str(dt),
               "--no-figures", "--quiet", "--out", str(out), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        line = [x for x in proc.stderr.splitlines() if x.startswith("BENCH ")]
        if proc.returncode != 0 or not line:
            raise RuntimeError(f"{' '.join(cmd[3:])} failed: {proc.stderr.strip()[-2000:]}")
        rec = json.loads(line[-1][6:])
        finals = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
        results = (out / "results.npz").stat().st_size
        rec.update(results_bytes=results, final_bytes=finals, checkpoint_bytes=rec["wchar"] - finals)
        return rec


def cli_record_every(dt: float) -> int:
    """The CLI's default record rate (every step for dt ≥ 5 ms, at most 200 Hz below), 1 if it has none."""
    try:
        from eelsim.sim.options import default_record_every
    except ImportError:  # an eelsim before --record-every: every step
        return 1
    return default_record_every(dt)


def api_time(duration: float, dt: float) -> float:
    model, gait = eelsim.paper_model(), eelsim.TravellingWave()
    kw = dict(dt=dt, record_every=cli_record_every(dt))
    eelsim.simulate(model, gait, duration=min(duration, 1.0), **kw)  # compile and warm
    start = time.perf_counter()
    eelsim.simulate(model, gait, duration=duration, **kw)
    return time.perf_counter() - start


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", nargs="+", default=list(DEFAULT_RUNS), metavar="D:DT")
    ap.add_argument("--json", default=str(HERE / "results" / "long_runs.json"))
    ap.add_argument("--repeat", type=int, default=3, help="CLI and API runs per case, interleaved; medians "
                    "(default 3: a loaded machine's noise is larger than the goal's margin)")
    args = ap.parse_args(argv)
    rows = []
    cli_run(1.0, 5e-3)  # fills numba's disk cache, so that no timed run compiles
    print(f"{'run':>12} {'rec':>4} {'CLI [s]':>8} {'API [s]':>8} {'ratio':>6} {'written':>10} {'checkpoints':>12} "
          f"{'results':>10} {'ckpt/res':>8} {'peak RSS':>9}")
    for spec in args.runs:
        d, dt = (float(x) for x in spec.split(":"))
        recs, apis = [], []
        for _ in range(max(1, args.repeat)):
            recs.append(cli_run(d, dt))
            apis.append(api_time(d, dt))
        rec = dict(recs[-1], wall=statistics.median(r["wall"] for r in recs), walls=[r["wall"] for r in recs],
                   rss=max(r["rss"] for r in recs), api_walls=apis)
        rec.update(duration=d, dt=dt, record_every=cli_record_every(dt), api_wall=statistics.median(apis))
        rec["ratio"] = rec["wall"] / rec["api_wall"]
        rows.append(rec)
        mb = 1e-6
        print(f"{d:>6g}s@{dt:<5g} {rec['record_every']:>4} {rec['wall']:>8.2f} {rec['api_wall']:>8.2f} "
              f"{rec['ratio']:>6.2f} {rec['wchar'] * mb:>8.1f}MB {rec['checkpoint_bytes'] * mb:>10.1f}MB "
              f"{rec['results_bytes'] * mb:>8.1f}MB {rec['checkpoint_bytes'] / rec['results_bytes']:>8.2f} "
              f"{rec['rss'] * mb:>7.0f}MB", flush=True)
    table = []
    for r in rows:
        label = f"eelsim simulate, {r['duration']:g} s at dt = {r['dt']:g} s"
        table.append(record.row(label, r["wall"], "s", r["ratio"], "× the same swim through the API"))
        table.append(record.row(f"  same, bytes written ({r['checkpoint_bytes'] / r['results_bytes']:.2f} × "
                                "the results in checkpoints)", r["wchar"] * 1e-6, "MB", None, ""))
        table.append(record.row("  same, peak resident memory", r["rss"] * 1e-6, "MB", None, ""))
    record.write("long_runs", "Long runs from the command line (benchmarks/long_runs.py)", table, {"runs": rows},
                 out=args.json)

if __name__ == "__main__":
    main()
