"""Swim the paper's gait with each fluid model and compare (docs/fluid_models.md §6).

    python examples/compare_fluids.py [--duration 60] [--dt 0.005] [--no-drag] [--workers 2] [--out DIR]

Prints one table (speed, head lateral amplitude, mean motor power, net cost of transport, and the power
bookkeeping over the last gait period) and writes DIR/compare_fluids.{csv,json,png} atomically
(default DIR: eelsim-out). The three 60 s swims take a few seconds on the compiled fast path.
"""

from __future__ import annotations

import argparse
import logging

from eelsim.studies import compare_fluids, write_comparison

import eelsim


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", default=["morison", "kirchhoff", "lighthill"],
                   choices=sorted(eelsim.FLUID_MODELS), help="fluid models to swim")
    p.add_argument("--duration", type=float, default=60.0, help="swim length [s] (default 60)")
    p.add_argument("--dt", type=float, default=5e-3, help="RK4 step [s] (default 0.005)")
    p.add_argument("--no-drag", dest="drag", action="store_false", help="switch the resistive drag off")
    p.add_argument("--workers", type=int, default=1, help="models swum in parallel (processes)")
    p.add_argument("--out", default="eelsim-out", help="output directory (default eelsim-out)")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    comp = compare_fluids(a.models, duration=a.duration, dt=a.dt, drag=a.drag, workers=a.workers)
    print(comp.table())
    for kind, path in write_comparison(comp, a.out).items():
        print(f"wrote {kind}: {path}")


if __name__ == "__main__":
    main()
