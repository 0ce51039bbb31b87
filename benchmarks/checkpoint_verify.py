"""What trusting a checkpoint costs: verifying every part on resume, against the run that wrote it.

    python benchmarks/checkpoint_verify.py                # the default swim, 600 s at dt = 5 ms and 1 ms
    python benchmarks/checkpoint_verify.py --runs 60:5e-3  # one run (duration:dt), a smoke test

Each run is the default config's swim (the paper's robot and gait, its record rate and checkpoint
interval): once as ``eelsim simulate --duration D --dt DT`` in a fresh process (figures included, the
compiled code cached), the uninterrupted run the budget is measured against, and once chunk by chunk
into a checkpoint from Python (``eelsim.runs.run_in_chunks``, compiled and warm). That checkpoint is
then opened as ``--resume`` opens it (every part's CRC-32s checked and the chain of part records,
docs/results.md), three times; the median is compared with both wall times. The budget (issue 22):
≤ 10 % of the command's. The part files
are in the page cache, as they are when a run is resumed soon after it stopped. Writes
benchmarks/results/checkpoint_verify.json (``record.write``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
try:
    import eelsim
except ImportError:  # a source checkout without installing
    sys.path.insert(0, str(HERE.parent / "src"))
    import eelsim
sys.path.insert(0, str(HERE))
import record  # noqa: E402

from eelsim import config as C  # noqa: E402
from eelsim.io import checkpoints  # noqa: E402
from eelsim.runs import run_in_chunks  # noqa: E402


def one(duration: float, dt: float) -> list[dict]:
    cfg = C.load_config(None, {"simulation": {"duration": duration, "dt": dt}})
    model, gait, opts = C.model_from_config(cfg), C.gait_from_config(cfg), C.sim_options(cfg)
    every = cfg["output"]["checkpoint_every"]
    eelsim.simulate(model, gait, 0.1, dt)  # compiled and warm
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint"
        start = time.perf_counter()
        ck = run_in_chunks(model, gait, duration, dt, path, chunk=every, record_every=opts["record_every"],
                           check_workspace=False)
        run = time.perf_counter() - start
        size = sum(p.stat().st_size for p in path.iterdir())
        times = []
        for _ in range(3):
            t = time.perf_counter()
            checkpoints.Checkpoint.open(path, write=True).verify()
            times.append(time.perf_counter() - t)
        verify = statistics.median(times)
        env = dict(os.environ, PYTHONPATH=str(HERE.parent / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "eelsim", "simulate", "--duration", str(duration), "--dt", str(dt),
                        "--quiet", "--out", str(Path(tmp) / "cli")], check=True, env=env, capture_output=True)
        cli = time.perf_counter() - start
    label = f"{duration:g} s at dt = {dt:g} s ({ck.parts} parts, {size / 1e6:.0f} MB)"
    return [record.row(f"eelsim simulate, {label}", cli, "s", None, "uninterrupted, figures included"),
            record.row(f"run_in_chunks, {label}", run, "s", None, "compiled and warm"),
            record.row(f"verify on resume, {label}", verify, "s", verify / cli,
                       f"share of the command's wall time (budget 0.10); {verify / run:.3f} of run_in_chunks'; "
                       f"{size / verify / 1e9:.2f} GB/s")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=["600:5e-3", "600:1e-3"], metavar="D:DT")
    args = ap.parse_args(argv)
    rows = []
    for spec in args.runs:
        d, dt = (float(x) for x in spec.split(":"))
        rows += one(d, dt)
        for r in rows[-3:]:
            ratio = "" if r["ratio"] is None else f"  ({r['ratio']:.3f})"
            print(f"{r['measure']:60s} {r['value']:8.3f} s{ratio}  {r['note']}")
    record.write("checkpoint_verify", "Verifying a checkpoint on resume (issue 22)", rows)


if __name__ == "__main__":
    main()
