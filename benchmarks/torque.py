"""Forward dynamics and torque-driven swims against their prescribed counterparts and Pinocchio's ``aba``.

    python benchmarks/torque.py            # about a minute; --quick for a smoke run

Every per-call time is the median of interleaved rounds (a change of machine speed affects all
cases alike); the ratios come from the same run. Pinocchio's ``aba(model, data, q, v, tau)`` is
called as its documentation shows, on the exported rigid model (vacuum: Pinocchio has no fluid).
The goals of issue 10: ``eelsim.forward_dynamics`` ≤ 2 × ``eelsim.head_acceleration`` per call, and
a torque-driven RK4 step with a built-in controller ≤ 2 × a prescribed step.
"""

from __future__ import annotations

import argparse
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
from run import has, interleaved  # noqa: E402

from eelsim import export  # noqa: E402
from eelsim.control import CPG, PD, Actuators, ComputedTorque, Heading  # noqa: E402


def per_call(q):
    """Per call, n = 12, a random 3-D state (|Θ| ≤ 0.3), fluid and vacuum."""
    rng = np.random.default_rng(0)
    m_fl, m_vac, m_legs = (eelsim.paper_model(leg_length=None), eelsim.paper_model(fluid=None, leg_length=None),
                           eelsim.paper_model())
    n = 12
    nu, th, thd = 0.3 * rng.normal(size=6), rng.uniform(-0.3, 0.3, (n, 3)), rng.normal(size=(n, 3))
    thdd, tau = rng.normal(size=(n, 3)), 0.1 * rng.normal(size=(n, 3))
    calls = {
        "head_acceleration_fluid": lambda: eelsim.head_acceleration(m_fl, nu, th, thd, thdd),
        "forward_dynamics_fluid": lambda: eelsim.forward_dynamics(m_fl, nu, th, thd, tau),
        "forward_dynamics_vacuum": lambda: eelsim.forward_dynamics(m_vac, nu, th, thd, tau),
        "forward_dynamics_motors": lambda: eelsim.forward_dynamics(m_legs, nu, th, thd, motor_torques=tau),
        "inverse_dynamics_fluid": lambda: eelsim.inverse_dynamics(m_fl, nu, th, thd, thdd, motors=False),
    }
    if has("pinocchio"):
        import pinocchio as pin

        pm = export.to_pinocchio(m_vac)
        data = pm.createData()
        qp, vp = export.pinocchio_state(m_vac, nu, th, thd)[:2]
        tp = np.concatenate([np.zeros(6), tau.ravel()])
        calls["pinocchio_aba_vacuum"] = lambda: pin.aba(pm, data, qp, vp, tp)
    return interleaved(calls, 500 if q else 4000, 5 if q else 15)


def per_step(q):
    """Per RK4 step of a swim at dt = 5 ms (the paper's gait), prescribed and torque-driven: the marginal
    cost, (T(long) − T(short)) / (its extra steps), so that the fixed costs of one call (the prescribed
    swim's workspace pre-check, the result's assembly) count on neither side. Each T is the best of
    interleaved rounds (as timeit advises: the noise of a shared machine only adds time). Both
    durations record ≥ 256 samples, so a prescribed swim pipelines its recording on a second thread in
    both (the torque loop records inline); ``prescribed_one_thread`` records inline too."""
    from eelsim.fast.runtime import threads

    model, gait = eelsim.paper_model(), eelsim.TravellingWave()
    cpg, cpg_motor = CPG.from_gait(gait, model), CPG.from_gait(gait, model, output="motor")
    short, long = (1.5, 3.0) if q else (2.0, 10.0)
    steps = int(round((long - short) / 5e-3))
    drivers = {
        "prescribed": gait,
        "prescribed_one_thread": gait,
        "pd_joint": PD(gait),
        "pd_motor": PD(gait, output="motor"),
        "pd_motor_limited": PD(gait, output="motor"),
        "computed_torque_joint": ComputedTorque(gait),
        "computed_torque_motor": ComputedTorque(gait, output="motor"),
        "cpg_joint": cpg,
        "cpg_motor": cpg_motor,
        "heading_pd_joint": Heading(PD(gait)),
        "heading_cpg_joint": Heading(cpg),
    }

    # a torque limit at about half the unlimited swim's peak |Γ| (3.9 N m): saturated at about half the samples
    options = {"pd_motor_limited": {"actuators": Actuators(torque_limit=2.0)}}

    def swim(k, d):
        keep = threads.PIPELINE_MIN_RECORDS
        if k == "prescribed_one_thread":
            threads.PIPELINE_MIN_RECORDS = 10**12  # recording inline, no second thread
        try:
            t = time.perf_counter()
            eelsim.simulate(model, drivers[k], d, 5e-3, **options.get(k, {}))
            return time.perf_counter() - t
        finally:
            threads.PIPELINE_MIN_RECORDS = keep

    times = {(k, d): [] for k in drivers for d in (short, long)}
    for k in drivers:
        swim(k, short)
    for _ in range(3 if q else 25):  # the minimum of many short runs: this machine's noise comes in bursts
        for (k, d), v in times.items():
            v.append(swim(k, d))
    return {k: (min(times[k, long]) - min(times[k, short])) / steps for k in drivers}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    c, s = per_call(a.quick), per_step(a.quick)
    ha = c["head_acceleration_fluid"]
    print(f"{'per call (n = 12, 3-D state)':44s} {'µs':>9s} {'ratio':>8s}  note")
    rows = [("eelsim.head_acceleration, fluid", "head_acceleration_fluid", ha, "1"),
            ("eelsim.forward_dynamics(tau=), fluid", "forward_dynamics_fluid", ha, "× head_acceleration (goal ≤ 2)"),
            ("eelsim.forward_dynamics(tau=), vacuum", "forward_dynamics_vacuum", c.get("pinocchio_aba_vacuum"),
             "× Pinocchio aba (vacuum)"),
            ("eelsim.forward_dynamics(motor_torques=), legs", "forward_dynamics_motors", ha, "× head_acceleration"),
            ("eelsim.inverse_dynamics(motors=False), fluid", "inverse_dynamics_fluid", ha, "× head_acceleration"),
            ("Pinocchio aba, vacuum", "pinocchio_aba_vacuum", None, "")]
    out = []
    for label, key, den, note in rows:
        if key in c:
            r = None if den is None else c[key] / den
            out.append(record.row(label, c[key] * 1e6, "µs", r, note))
            print(f"{label:44s} {c[key] * 1e6:9.2f} {'' if r is None else f'{r:8.3f}':>8s}  {note}")
    p, p1 = s["prescribed"], s["prescribed_one_thread"]
    print(f"\n{'per RK4 step, dt = 5 ms, legs, Morison':44s} {'µs':>9s} {'ratio':>8s} {'1 thread':>9s}  note")
    for k, v in s.items():
        note = "× prescribed (goal ≤ 2); × its one-thread step" if k.startswith(("pd", "comp", "cpg", "head")) else ""
        out.append(record.row(k, v * 1e6, "µs", v / p, f"RK4 step × the prescribed step ({v / p1:.2f} × its "
                              "one-thread step)"))
        print(f"{k:44s} {v * 1e6:9.1f} {v / p:8.2f} {v / p1:9.2f}  {note}")
    record.write("torque", "Forward dynamics and torque-driven swims (benchmarks/torque.py)", out)

if __name__ == "__main__":
    main()
