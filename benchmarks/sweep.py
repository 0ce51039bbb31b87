"""Sweep throughput: ``eelsim.sweep.run_sweep`` against ``simulate_batch(..., full=True)`` on the same gaits.

Both swim the same 64 gaits (8 wavelengths × 8 periods of the paper's robot) for ``--duration``
seconds on every core; the ratio is robot-seconds per wall second of the sweep (everything it does:
resolving the configs, the workspace margins, the metrics, the database and the CSV, figures off)
over that of the batch (its own workspace pre-check included, as simulate_batch runs by default).
The goal of issue 11 is a ratio ≥ 0.8. Each is timed ``--repeat`` times after a warm-up, best kept.

    python benchmarks/sweep.py [--duration 10] [--repeat 3] [--workers N]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import record  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args(argv)

    import eelsim
    from eelsim import config as C
    from eelsim.sweep import parse_sweep, run_sweep

    warnings.simplefilter("ignore", eelsim.EelsimWarning)
    lam, per = np.linspace(1.5, 2.5, 8), np.linspace(1.5, 3.0, 8)
    cfg = C.load_config(None)
    model, g0 = C.model_from_config(cfg), C.gait_from_config(cfg)
    gaits = [dataclasses.replace(g0, wavelength=float(a), period=float(b)) for a in lam for b in per]
    dt = cfg["simulation"]["dt"]
    eelsim.simulate_batch(model, gaits[:2], 0.2, dt, full=True)  # compile / load
    batch = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        eelsim.simulate_batch(model, gaits, args.duration, dt, full=True, threads=args.workers)
        batch.append(time.perf_counter() - t)
    spec = parse_sweep({"duration": args.duration,
                        "parameters": [{"key": "gait.wavelength", "values": [float(v) for v in lam]},
                                       {"key": "gait.period", "values": [float(v) for v in per]}]})
    sweep = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            out = run_sweep(spec, d, workers=args.workers, progress=False, figures=False)
            sweep.append(time.perf_counter() - t)
            assert out.failed == 0, out.rows
    robot_s = len(gaits) * args.duration
    b, s = min(batch), min(sweep)
    print(f"64 swims of {args.duration:g} s (dt = {dt:g} s) on {args.workers} cores:")
    print(f"  simulate_batch(full=True): {b:.3f} s  ({robot_s / b:.0f} robot-s/s)")
    print(f"  run_sweep ({out.executor}): {s:.3f} s  ({robot_s / s:.0f} robot-s/s)")
    print(f"  ratio sweep / batch throughput: {b / s:.3f}  (goal ≥ 0.8)")
    record.write("sweep", f"Sweep throughput, 64 swims of {args.duration:g} s on {args.workers} cores "
                 "(benchmarks/sweep.py)",
                 [record.row("simulate_batch(full=True)", robot_s / b, "robot-s/s", 1.0, ""),
                  record.row(f"run_sweep ({out.executor})", robot_s / s, "robot-s/s", b / s,
                             "× the batch's throughput (goal ≥ 0.8)")])


if __name__ == "__main__":
    main()
