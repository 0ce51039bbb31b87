"""eelsim against Pinocchio and MuJoCo, measured side by side in one run.

    python benchmarks/run.py            # full run, a few minutes; add --quick for a smoke run

Prints a table with the ratios and writes it as JSON to benchmarks/results/peers.json (atomically, stamped with
the commit, the CPU and the date; ``benchmarks/table.py`` makes docs/benchmarks.md of it).
Every time is the median over repeated runs; the machine's load average is recorded with them,
since other processes on a 2-core machine change absolute times (the ratios are taken in the same
run). Pinocchio and MuJoCo come from the ``bench`` extra; a missing peer is reported as absent.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
try:
    import eelsim
except ImportError:  # running from a source checkout without installing
    sys.path.insert(0, str(HERE.parent / "src"))
    import eelsim
sys.path.insert(0, str(HERE))
import peers  # noqa: E402
import record  # noqa: E402

from eelsim import export, fast  # noqa: E402

L_TOTAL = 2.08


def median_call(fn, number, repeat):
    """Median over ``repeat`` runs of the mean time of ``number`` calls [s]."""
    fn()
    return statistics.median(t / number for t in timeit.repeat(fn, number=number, repeat=repeat))


def interleaved(calls: dict, number: int, rounds: int) -> dict:
    """Median per-call time [s] of each callable, measured in ``rounds`` rounds that visit every
    callable once (so a change of machine speed during the run affects all of them alike)."""
    for fn in calls.values():
        fn()
        fn()
    times = {k: [] for k in calls}
    for _ in range(rounds):
        for k, fn in calls.items():
            n = max(1, number // 50) if k.endswith("_reference") else number
            times[k].append(timeit.timeit(fn, number=n) / n)
    return {k: statistics.median(v) for k, v in times.items()}


def median_run(fn, repeat):
    fn()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def state(model, seed=0, spatial=False):
    """The benchmark state: the paper's gait at t = 5 s (planar), or a random 3-D one (|Θ| ≤ 0.3)."""
    rng = np.random.default_rng(seed)
    nu = np.array([-0.3, 0.05, 0.0, 0.0, 0.0, 0.2]) + 0.01 * rng.normal(size=6)
    if spatial:
        n = model.n_modules
        return nu, rng.uniform(-0.3, 0.3, (n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    m = eelsim.TravellingWave().evaluate(5.0, model)
    return nu, m.theta, m.theta_dot, m.theta_ddot


def has(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False


def bench_head_acceleration(q):
    """Per call, n = 12, 10 quadrature points, numpy arrays as a user passes them, through the public
    names (``eelsim.head_acceleration``, ``eelsim.inverse_dynamics``); every case in one interleaved
    measurement with Pinocchio's crba + rnea + 6×6 solve of the head block."""
    out = {}
    m_fl, m_vac = eelsim.paper_model(12), eelsim.paper_model(12, fluid=None)
    args, args3 = state(m_fl), state(m_fl, spatial=True)
    calls = {
        "eelsim_head_acceleration_fluid": lambda: eelsim.head_acceleration(m_fl, *args),
        "eelsim_head_acceleration_vacuum": lambda: eelsim.head_acceleration(m_vac, *args),
        "eelsim_head_acceleration_fluid_3d": lambda: eelsim.head_acceleration(m_fl, *args3),
        "eelsim_inverse_dynamics_fluid": lambda: eelsim.inverse_dynamics(m_fl, *args),
        "eelsim_inverse_dynamics_fluid_3d": lambda: eelsim.inverse_dynamics(m_fl, *args3),
        "eelsim_inverse_dynamics_fluid_reference": lambda: eelsim.inverse_dynamics(m_fl, *args, backend="reference"),
    }
    if has("pinocchio"):
        ph = peers.PinocchioHead(m_vac)
        pose = np.array([0, 0, 0, 0, 0, 0, 1.0])
        qva, qva3 = ph.state(pose, *args), ph.state(pose, *args3)
        calls["pinocchio_vacuum"] = lambda: ph.solve(*qva)
        calls["pinocchio_vacuum_3d"] = lambda: ph.solve(*qva3)
        err = np.abs(export.classical_head_acceleration(ph.solve(*qva), args[0])
                     - eelsim.head_acceleration(m_vac, *args)).max()
        out["pinocchio_vs_eelsim_vacuum_max_abs_diff"] = float(err)
    if has("mujoco"):
        import mujoco

        for fluid in (False, True):
            mm = mujoco.MjModel.from_xml_string(peers.mujoco_xml(m_fl, fluid, "Euler"))
            d = mujoco.MjData(mm)
            calls[f"mujoco_mj_step_euler_{'fluid' if fluid else 'vacuum'}"] = lambda mm=mm, d=d: mujoco.mj_step(mm, d)
    out.update(interleaved(calls, 2000 if q else 10000, 5 if q else 21))
    return out


def bench_swim(q):
    """Time per step of a swim at dt = 1 ms with RK4.

    Every case runs once per round, in rounds (so a change of machine speed affects all alike),
    after one warm run each (compiled code and first-touch memory: a fresh 100 MB result pays a
    page fault per page, about 0.2 s in a VM). The eelsim swims include the workspace pre-check of
    the gait and record every step (every field, motors included) unless stated."""
    from eelsim.fast.runtime import threads

    model, vac = eelsim.paper_model(12), eelsim.paper_model(12, fluid=None)
    gait = eelsim.TravellingWave()
    dur, pdur, rep = (5.0, 2.0, 3) if q else (20.0, 10.0, 7)

    def one_thread():
        keep = threads.PIPELINE_MIN_RECORDS
        threads.PIPELINE_MIN_RECORDS = 10**12  # recording inline, no second thread
        try:
            eelsim.simulate(model, gait, dur, 1e-3)
        finally:
            threads.PIPELINE_MIN_RECORDS = keep

    runs = {"eelsim_simulate_step": lambda: eelsim.simulate(model, gait, dur, 1e-3),
            "eelsim_simulate_step_one_thread": one_thread,
            "eelsim_simulate_step_record_every_10": lambda: eelsim.simulate(model, gait, dur, 1e-3, record_every=10),
            "eelsim_simulate_step_no_recording": lambda: eelsim.simulate(model, gait, dur, 1e-3, record_every=10**6),
            "eelsim_simulate_step_vacuum": lambda: eelsim.simulate(vac, gait, dur, 1e-3)}
    steps = {k: dur / 1e-3 for k in runs}
    if has("pinocchio"):
        runs["pinocchio_python_loop_step_vacuum"] = lambda: peers.pinocchio_swim(vac, pdur, 1e-3)
        steps["pinocchio_python_loop_step_vacuum"] = pdur / 1e-3
    times = {k: [] for k in runs}
    for fn in runs.values():
        fn()  # warm: compiled code and first-touch memory
    for _ in range(rep):
        for k, fn in runs.items():
            t = time.perf_counter()
            fn()
            times[k].append((time.perf_counter() - t) / steps[k])
    out = {k: statistics.median(v) for k, v in times.items()}
    out["all_runs"] = times
    out["eelsim_simulate_duration"] = dur
    out["eelsim_real_time_factor"] = 1e-3 / out["eelsim_simulate_step"]
    if has("pinocchio"):
        out["pinocchio_python_loop_duration"] = pdur
    if has("mujoco"):
        import mujoco

        for fluid in (False, True):
            mm = mujoco.MjModel.from_xml_string(peers.mujoco_xml(model, fluid, "RK4"))
            d = mujoco.MjData(mm)
            n_steps = 2000 if q else 10000
            ctrl = 0.2 * np.sin(np.linspace(0, 20, n_steps))[:, None] * np.ones(mm.nu)

            def loop(mm=mm, d=d, ctrl=ctrl):
                mujoco.mj_resetData(mm, d)
                for c in ctrl:
                    d.ctrl[:] = c
                    mujoco.mj_step(mm, d)

            out[f"mujoco_rk4_step_{'fluid' if fluid else 'vacuum'}"] = median_run(loop, 3) / n_steps
    return out


def bench_scaling(q):
    """Head acceleration (fluid) per call for n modules at a fixed total length 2.08 m."""
    out = {}
    for n in (6, 12, 24, 48, 96):
        m = eelsim.paper_model(n, length=L_TOTAL / (n + 1))
        args = state(m)
        out[f"eelsim_fast_fluid_n{n}"] = median_call(lambda m=m, a=args: eelsim.head_acceleration(m, *a),
                                                     1000 if q else 5000, 5 if q else 11)
        if has("pinocchio"):
            ph = peers.PinocchioHead(m.replace(fluid=None))
            pose = np.array([0, 0, 0, 0, 0, 0, 1.0])
            out[f"pinocchio_vacuum_n{n}"] = median_call(lambda ph=ph, a=args, p=pose: ph.spatial(p, *a), 200, 5)
    return out


def bench_batch(q):
    """64 gaits (amplitude × period sweep) of the paper's robot, dt = 1 ms."""
    out = {}
    model = eelsim.paper_model(12)
    gaits = [eelsim.TravellingWave(amplitude=a, period=p) for a in np.linspace(0.1, 0.25, 8)
             for p in np.linspace(1.5, 4.0, 8)]
    dur = 1.0 if q else 5.0
    for threads in (1, 2):
        t = median_run(lambda th=threads: fast.simulate_batch(model, gaits, dur, 1e-3, threads=th), 2 if q else 3)
        out[f"batch_robot_seconds_per_second_threads{threads}"] = len(gaits) * dur / t
    out["batch_members"], out["batch_duration"] = len(gaits), dur
    return out


_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import eelsim
from eelsim import fast
t1 = time.perf_counter()
m = eelsim.paper_model(12)
z = np.zeros((12, 3))
eelsim.head_acceleration(m, np.zeros(6), z, z, z)
t2 = time.perf_counter()
eelsim.simulate(m, eelsim.TravellingWave(), 0.3, 1e-3)
t3 = time.perf_counter()
fast.simulate_batch(m, [eelsim.TravellingWave()] * 2, 0.05, 1e-3)
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first_head_acceleration": t2 - t1, "first_simulate": t3 - t2,
                  "first_simulate_batch": t4 - t3}))
"""


def bench_compile():
    """First-call times in fresh processes: an empty numba cache (cold), then the same cache (warm)."""
    out = {}
    env = dict(os.environ)
    src = str(HERE.parent / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        for kind in ("cold", "warm"):
            p = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
            out[kind] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def ratio(a, b):
    return None if a is None or b is None else a / b


# the goals of the benchmark: (name, numerator, denominator, section, bound); "≥" bounds are speed-ups
GOALS = (
    ("head_acceleration_vs_pinocchio", "eelsim_head_acceleration_fluid", "pinocchio_vacuum", "head_acceleration",
     "≤", 0.15),
    ("inverse_dynamics_vs_pinocchio", "eelsim_inverse_dynamics_fluid", "pinocchio_vacuum", "head_acceleration",
     "≤", 0.5),
    ("readme_inverse_dynamics_speedup", "eelsim_inverse_dynamics_fluid_reference", "eelsim_inverse_dynamics_fluid",
     "head_acceleration", "≥", 50.0),
    ("simulate_step_vs_pinocchio_loop", "eelsim_simulate_step", "pinocchio_python_loop_step_vacuum", "swim", "≤", 0.04),
)


def ratios(res) -> dict:
    """Every goal's measured ratio (from the same run) and whether it is met."""
    out = {}
    for name, num, den, sec, op, bound in GOALS:
        a, b = res[sec].get(num), res[sec].get(den)
        r = ratio(a, b)
        out[name] = {"ratio": r, "goal": f"{op} {bound:g}",
                     "met": None if r is None else (r <= bound if op == "≤" else r >= bound)}
    return out


def rows_of(res):
    """The run's table as :func:`record.row` records."""
    h, s, sc, b, c = res["head_acceleration"], res["swim"], res["scaling"], res["batch"], res.get("compile", {})
    pin_call = h.get("pinocchio_vacuum")
    pin_step = s.get("pinocchio_python_loop_step_vacuum")
    rows = [
        ("eelsim.head_acceleration, fluid, n=12", h["eelsim_head_acceleration_fluid"] * 1e6, "µs",
         ratio(h["eelsim_head_acceleration_fluid"], pin_call), "≤ 0.15 × Pinocchio vacuum"),
        ("  same, vacuum", h["eelsim_head_acceleration_vacuum"] * 1e6, "µs",
         ratio(h["eelsim_head_acceleration_vacuum"], pin_call), ""),
        ("  same, fluid, a 3-D state (|Θ| ≤ 0.3)", h["eelsim_head_acceleration_fluid_3d"] * 1e6, "µs",
         ratio(h["eelsim_head_acceleration_fluid_3d"], h.get("pinocchio_vacuum_3d")), "vs Pinocchio, same state"),
        ("eelsim.inverse_dynamics (wrenches, motors), fluid", h["eelsim_inverse_dynamics_fluid"] * 1e6, "µs",
         ratio(h["eelsim_inverse_dynamics_fluid"], pin_call), "≤ 0.5 × Pinocchio vacuum"),
        ("  same, a 3-D state", h["eelsim_inverse_dynamics_fluid_3d"] * 1e6, "µs",
         ratio(h["eelsim_inverse_dynamics_fluid_3d"], h.get("pinocchio_vacuum_3d")), "vs Pinocchio, same state"),
        ("  same, backend='reference' (the readable code)", h["eelsim_inverse_dynamics_fluid_reference"] * 1e6, "µs",
         ratio(h["eelsim_inverse_dynamics_fluid_reference"], h["eelsim_inverse_dynamics_fluid"]),
         "× the default (≥ 50)"),
        ("Pinocchio crba + rnea + 6×6 solve, vacuum", (pin_call or np.nan) * 1e6, "µs", 1.0 if pin_call else None, ""),
        ("  same, the 3-D state", h.get("pinocchio_vacuum_3d", np.nan) * 1e6, "µs", None, ""),
        ("MuJoCo mj_step (Euler), vacuum", h.get("mujoco_mj_step_euler_vacuum", np.nan) * 1e6, "µs",
         ratio(h.get("mujoco_mj_step_euler_vacuum"), pin_call), "other model"),
        ("MuJoCo mj_step (Euler), its fluid", h.get("mujoco_mj_step_euler_fluid", np.nan) * 1e6, "µs",
         ratio(h.get("mujoco_mj_step_euler_fluid"), pin_call), "other fluid"),
        ("simulate, 20 s swim, RK4 dt=1 ms, step", s["eelsim_simulate_step"] * 1e6, "µs",
         ratio(s["eelsim_simulate_step"], pin_step), "≤ 0.04 × Pinocchio loop"),
        ("  same, one thread (recording inline)", s["eelsim_simulate_step_one_thread"] * 1e6, "µs",
         ratio(s["eelsim_simulate_step_one_thread"], pin_step), ""),
        ("  same, recording every 10th step", s["eelsim_simulate_step_record_every_10"] * 1e6, "µs",
         ratio(s["eelsim_simulate_step_record_every_10"], pin_step), ""),
        ("  same, no recording (first and last step only)", s["eelsim_simulate_step_no_recording"] * 1e6, "µs",
         ratio(s["eelsim_simulate_step_no_recording"], pin_step), ""),
        ("  same, vacuum", s["eelsim_simulate_step_vacuum"] * 1e6, "µs",
         ratio(s["eelsim_simulate_step_vacuum"], pin_step), ""),
        ("  real-time factor", s["eelsim_real_time_factor"], "×", None, ""),
        ("Pinocchio Python RK4 loop, vacuum, step", (pin_step or np.nan) * 1e6, "µs", 1.0 if pin_step else None, ""),
        ("MuJoCo RK4 step, vacuum", s.get("mujoco_rk4_step_vacuum", np.nan) * 1e6, "µs",
         ratio(s.get("mujoco_rk4_step_vacuum"), pin_step), "other model"),
        ("MuJoCo RK4 step, its fluid", s.get("mujoco_rk4_step_fluid", np.nan) * 1e6, "µs",
         ratio(s.get("mujoco_rk4_step_fluid"), pin_step), "other fluid"),
    ]
    for n in (6, 12, 24, 48, 96):
        rows.append((f"head acceleration, fluid, n={n}", sc[f"eelsim_fast_fluid_n{n}"] * 1e6, "µs",
                     ratio(sc[f"eelsim_fast_fluid_n{n}"], sc["eelsim_fast_fluid_n12"]), "vs n=12"))
    for n in (12, 96):
        if f"pinocchio_vacuum_n{n}" in sc:
            rows.append((f"Pinocchio vacuum, n={n}", sc[f"pinocchio_vacuum_n{n}"] * 1e6, "µs",
                         ratio(sc[f"pinocchio_vacuum_n{n}"], sc["pinocchio_vacuum_n12"]), "vs n=12"))
    for th in (1, 2):
        rows.append((f"batch, {b['batch_members']} gaits, {th} thread(s)",
                     b[f"batch_robot_seconds_per_second_threads{th}"], "robot-s/s",
                     ratio(b[f"batch_robot_seconds_per_second_threads{th}"],
                           b["batch_robot_seconds_per_second_threads1"]), "vs 1 thread"))
    for kind in ("cold", "warm"):
        if kind in c:
            k = c[kind]
            rows.append((f"first call, {kind} cache: import / head acc / simulate / batch",
                         k["first_head_acceleration"], "s", None,
                         f"{k['import']:.2f} / {k['first_head_acceleration']:.2f} / {k['first_simulate']:.2f} / "
                         f"{k['first_simulate_batch']:.2f} s"))
    return [record.row(name, val, unit, r, note) for name, val, unit, r, note in rows if np.isfinite(val)]


def table(res):
    lines = [f"{'measure':58s} {'value':>10s} {'unit':9s} {'ratio':>8s}  note", "-" * 100]
    for r in rows_of(res):
        rs = "" if r["ratio"] is None else f"{r['ratio']:8.3f}"
        lines.append(f"{r['measure']:58s} {r['value']:10.3f} {r['unit']:9s} {rs:>8s}  {r['note']}")
    lines.append("goals: " + "; ".join(f"{k} {v['ratio']:.3g} ({v['goal']}: {'met' if v['met'] else 'NOT met'})"
                                       for k, v in ratios(res).items() if v["ratio"] is not None))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and shorter swims (a smoke run)")
    ap.add_argument("--no-compile", action="store_true", help="skip the cold/warm compilation measurement")
    ap.add_argument("--out", default=str(record.RESULTS / "peers.json"), help="JSON output path")
    a = ap.parse_args(argv)
    fast.warmup()
    res = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform(),
                       "load_average_start": os.getloadavg()},
           "versions": {"eelsim": eelsim.__version__, "numpy": np.__version__}}
    for mod in ("numba", "pinocchio", "mujoco"):
        if has(mod):
            res["versions"][mod] = __import__(mod).__version__
    t = time.perf_counter()
    for name, fn in (("head_acceleration", bench_head_acceleration), ("swim", bench_swim),
                     ("scaling", bench_scaling), ("batch", bench_batch)):
        res[name] = fn(a.quick)
        print(f"[{time.perf_counter() - t:6.1f} s] {name} done", file=sys.stderr)
    if not a.no_compile:
        res["compile"] = bench_compile()
    res["machine"]["load_average_end"] = os.getloadavg()
    res["ratios"] = ratios(res)
    print(table(res))
    print(f"load average at start {res['machine']['load_average_start']}, end {res['machine']['load_average_end']}")
    record.write("peers", "eelsim against Pinocchio and MuJoCo (benchmarks/run.py)", rows_of(res), res,
                 out=a.out)


if __name__ == "__main__":
    main()
