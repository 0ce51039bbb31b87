"""Every built-in motion law against the plain travelling wave, prescribed and tracked by a PD, on the
compiled loops (issue 21's goal: each ≤ 1.3 × the wave in the same loop).

    python benchmarks/laws.py            # about a minute; --quick for a smoke run

Each case is one whole swim (the paper's robot, dt = 5 ms); times are medians of interleaved rounds
(every case once per round, so a change of machine speed affects all alike), after a warm-up that
compiles or loads the loops. Writes benchmarks/results/laws.json (atomically).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
try:
    import eelsim
except ImportError:  # a source checkout without installing
    sys.path.insert(0, str(HERE.parent / "src"))
    import eelsim
sys.path.insert(0, str(HERE))
import record  # noqa: E402

from eelsim import control  # noqa: E402


def laws(model):
    w = eelsim.TravellingWave()
    ts = np.linspace(0.0, 6.0, 121)
    turn = eelsim.GaitSum((w, eelsim.JointOffset("yaw", 0.05)))
    return {
        "wave": w,
        "wave + offset": turn,
        "asymmetric": eelsim.AsymmetricWave(asymmetry=0.3),
        "turn bias": control.TurnBias(w, 0.05),
        "wave + pitch wave": eelsim.GaitSum((w, eelsim.TravellingWave(axis="pitch", amplitude=0.02))),
        "sampled": eelsim.SampledGait(ts, w.angles(ts, model)),
        "sequence": eelsim.GaitSequence([(0.0, w), (1.5, turn), (3.0, eelsim.AsymmetricWave(asymmetry=0.3))],
                                        blend=1.0),
    }


def measure(duration, rounds):
    model = eelsim.paper_model()
    cases = {}
    for name, law in laws(model).items():
        cases[("prescribed", name)] = lambda g=law: eelsim.simulate(model, g, duration, 5e-3)
        cases[("pd", name)] = lambda g=law: eelsim.simulate(model, control.PD(g), duration, 5e-3)
    for fn in cases.values():  # compile or load, and check every case runs compiled
        r = fn()
        assert r.info.get("gait", r.info.get("loop")) == "compiled", r.info
    times = {k: [] for k in cases}
    for _ in range(rounds):
        for k, fn in cases.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    duration, rounds = (1.0, 3) if args.quick else (5.0, 7)
    med = measure(duration, rounds)
    rows = []
    print(f"{duration:g} s swims, dt = 5 ms, median of {rounds} interleaved rounds")
    print(f"{'law':20s} {'prescribed [s]':>15s} {'ratio':>6s} {'PD [s]':>9s} {'ratio':>6s}")
    for name in laws(eelsim.paper_model()):
        p, c = med[("prescribed", name)], med[("pd", name)]
        rp, rc = p / med[("prescribed", "wave")], c / med[("pd", "wave")]
        rows.append(record.row(f"{name}, prescribed", p, "s", rp, "× the wave, prescribed (goal ≤ 1.3)"))
        rows.append(record.row(f"{name}, PD", c, "s", rc, "× the wave under PD (goal ≤ 1.3)"))
        print(f"{name:20s} {p:15.4f} {rp:6.2f} {c:9.4f} {rc:6.2f}")
    record.write("laws", f"Motion laws against the travelling wave, a {duration:g} s swim (benchmarks/laws.py)",
                 rows, {"duration_s": duration, "rounds": rounds})

if __name__ == "__main__":
    main()
