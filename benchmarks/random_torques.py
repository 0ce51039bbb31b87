"""Random joint torques against the joint stops (issue 23): how many swims finish without a leg error?

    python benchmarks/random_torques.py                  # 100 runs per level, 20 s each, the default stops
    python benchmarks/random_torques.py --runs 20 --stops none --output motor

Each run holds torques drawn uniformly in ±level [N m] (numpy's default_rng(seed), seed = run number) for
0.1 s each (eelsim.control.HeldTorques, compiled), on the paper's robot at dt = 5 ms, levels 5, 1 and 0.1 N m.
A run "finishes" when it swims its whole duration; the others are counted by their error's class, with the
median time of failure. Not a timing: the wall time is printed for information. Writes
benchmarks/results/random_torques.json (``record.write``).
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import record  # noqa: E402

import eelsim  # noqa: E402
from eelsim.control import Actuators, HeldTorques  # noqa: E402

HOLD = 0.1  # [s] each torque held this long


def study(level, runs, duration, dt, output, stops):
    model = eelsim.paper_model()
    outcome, failed_at = collections.Counter(), []
    for seed in range(runs):
        values = np.random.default_rng(seed).uniform(-level, level, size=(int(round(duration / HOLD)) + 1,
                                                                            model.n_modules, 3))
        try:
            eelsim.simulate(model, HeldTorques(values, HOLD, output=output), duration, dt, record_every=20,
                            actuators=Actuators(stops=stops))
            outcome["finished"] += 1
        except eelsim.errors.EelsimError as exc:
            outcome[type(exc).__name__] += 1
            failed_at.append(getattr(exc, "time", np.nan))
    return outcome, (float(np.nanmedian(failed_at)) if failed_at else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=5e-3)
    ap.add_argument("--output", choices=("joint", "motor"), default="joint")
    ap.add_argument("--stops", choices=("auto", "none"), default="auto")
    args = ap.parse_args(argv)
    stops = None if args.stops == "none" else "auto"
    rows = []
    print(f"random torques held {HOLD} s, {args.runs} runs × {args.duration:g} s at dt = {args.dt:g} s, "
          f"output {args.output}, stops {args.stops}")
    for level in (5.0, 1.0, 0.1):
        t = time.perf_counter()
        outcome, median = study(level, args.runs, args.duration, args.dt, args.output, stops)
        share = outcome["finished"] / args.runs
        others = ", ".join(f"{k} {v}" for k, v in sorted(outcome.items()) if k != "finished") or "none"
        print(f"  ±{level:g} N m: {outcome['finished']}/{args.runs} finished ({100 * share:.0f} %); failed: {others}"
              + (f" (median at t = {median:.3g} s)" if median is not None else "")
              + f"  [{time.perf_counter() - t:.1f} s]")
        rows.append(record.row(f"finished at ±{level:g} N m", 100 * share, "%", note=others))
    record.write("random_torques", "Random joint torques against the joint stops", rows,
                 extra={"runs": args.runs, "duration": args.duration, "dt": args.dt, "output": args.output,
                        "stops": args.stops})


if __name__ == "__main__":
    main()
