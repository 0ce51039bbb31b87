"""The A/B of each shortcut of the compiled loops: this tree against copies with one shortcut removed.

    python benchmarks/optimisations.py               # every variant, 15 interleaved rounds (≈25 min)
    python benchmarks/optimisations.py --quick       # 3 rounds, shorter swims (a smoke run)
    python benchmarks/optimisations.py --only lanes cos_sin

Each variant is a copy of ``src/`` with one textual patch (listed in VARIANTS: the patch is the A/B,
nothing in the product has a switch for it), run in its own process with its own numba cache, so
that the compiled code of each variant is exactly what the patched sources compile to. Two copies
of the unpatched tree ("base" and "base, again", two processes) give the noise band: the spread of identical code
in the same run. Every case is timed in every process once per round, the processes visited in a
rotated order (a change of machine speed affects all alike); the table gives each variant's median
time over the base's. A shortcut is kept when removing it costs ≥ 3 % on the whole step of at least
one case it is for, outside the noise band; the compile row (each process's first warm-up, with an
empty cache, one sample) is shown for the inlining variant, which is about compile time.
Writes benchmarks/results/optimisations.json (``record.write``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import record  # noqa: E402

# name: (what the shortcut is, the cases it is for, [(file under src/eelsim, text, replacement[, count])]):
# each text must occur ``count`` times (default once)
VARIANTS = {
    "lanes": ("the legs 16 modules at a time in SIMD lanes (kernels/motors.py)", ("pd_motor", "prescribed"),
              [("fast/kernels/motors.py", "FEW = 6  #", "FEW = 10**9  #")]),
    "cos_sin": ("cos_sin's (1, x) below 2⁻²⁷ without calling cos and sin (kernels/rotations.py)",
                ("prescribed", "pd_motor"),
                [("fast/kernels/rotations.py", "    if abs(x) < _SMALL_ANGLE:\n        return 1.0, x\n", "")]),
    "madvise": ("prefaulting a fresh result's pages on the second thread (entry.py)", ("long_recorded",),
                [("fast/entry.py", "prefault = None if _loop.allocate.reused else (lambda: _populate(out[:9]))",
                  "prefault = None")]),
    "buffer_pool": ("a run's output carved from a reused buffer (runtime/memory.py)", ("long_recorded",),
                    [("fast/runtime/memory.py", "    with _LOCK:\n        while _RETURNED:",
                      "    if nbytes >= 0:\n        return np.empty(max(nbytes, 8), dtype=np.uint8), False\n"
                      "    with _LOCK:\n        while _RETURNED:")]),
    "per_call": ("eelsim.head_acceleration / forward_dynamics straight to the compiled entry (api.py)",
                 ("head_acceleration", "inverse_dynamics", "forward_dynamics"),
                 [("api.py", '    if backend == "auto" and _fast is not None and head_orientation is None:\n'
                   "        pk = _fast.PACKED.get(model)",
                   '    if False:\n        pk = _fast.PACKED.get(model)'),
                  ("api.py", '    if backend == "auto" and _fast is not None and model in _fast.PACKED:',
                   "    if False:", 2)]),  # inverse_dynamics and forward_dynamics
    "no_refcount": ("kernels compiled without numba's reference counting (runtime/cache.py)",
                    ("prescribed", "pd_motor", "computed_torque"),
                    [("fast/runtime/cache.py", "KERNEL = dict(JIT, **compat.no_refcount_option())", "KERNEL = JIT")]),
    "inline": ("numba-level inlining of the small helpers, inline='always' (runtime/cache.py)",
               ("prescribed", "pd_motor", "computed_torque", "head_acceleration"),
               [("fast/runtime/cache.py", 'INLINE = dict(JIT, inline="always")', "INLINE = JIT")]),
}

# the cases, timed in every process
CASES = {
    "prescribed": "the paper's swim at dt = 5 ms, prescribed (marginal cost of an RK4 step, 10 s less 2 s)",
    "long_recorded": "20 s at dt = 1 ms, every step recorded, repeated in one process (whole run per step)",
    "pd_motor": "PD with motor output at dt = 5 ms (marginal cost of an RK4 step)",
    "computed_torque": "computed torque, joint output, at dt = 5 ms (marginal cost of an RK4 step)",
    "head_acceleration": "eelsim.head_acceleration per call, a 3-D state",
    "inverse_dynamics": "eelsim.inverse_dynamics per call (wrenches, motors), a 3-D state",
    "forward_dynamics": "eelsim.forward_dynamics(tau=) per call, a 3-D state",
}

# runs in each variant's process: warm up every case (compiling it), say so, then time the case named
# on each stdin line and print the seconds per step or per call
_WORKER = r"""
import sys, time, warnings
import numpy as np
quick = sys.argv[1] == "1"
t0 = time.perf_counter()
import eelsim
from eelsim.control import PD, ComputedTorque
warnings.simplefilter("ignore")
m = eelsim.paper_model()
wave = eelsim.TravellingWave()
short = 2.0 if quick else 10.0
rng = np.random.default_rng(0)
th, thd = rng.uniform(-0.3, 0.3, (12, 3)), rng.uniform(-1, 1, (12, 3))
thdd, nu = rng.uniform(-3, 3, (12, 3)), rng.uniform(-0.3, 0.3, 6)
tau = eelsim.inverse_dynamics(m, nu, th, thd, thdd).generalized_forces
calls = 2000 if quick else 20000
def swim(driver, d, dt):
    t = time.perf_counter()
    eelsim.simulate(m, driver, d, dt)
    return time.perf_counter() - t
def step(driver, d, dt):  # the marginal cost of a step: a long swim less a short one (no per-run overhead)
    return (swim(driver, d, dt) - swim(driver, d / 5, dt)) / round(0.8 * d / dt)
def per_call(fn):
    t = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t) / calls
cases = {
    "prescribed": lambda: step(wave, short, 5e-3),
    "long_recorded": lambda: swim(wave, 4.0 if quick else 20.0, 1e-3) / round((4.0 if quick else 20.0) / 1e-3),
    "pd_motor": lambda: step(PD(wave, output="motor"), short, 5e-3),
    "computed_torque": lambda: step(ComputedTorque(wave), short, 5e-3),
    "head_acceleration": lambda: per_call(lambda: eelsim.head_acceleration(m, nu, th, thd, thdd)),
    "inverse_dynamics": lambda: per_call(lambda: eelsim.inverse_dynamics(m, nu, th, thd, thdd)),
    "forward_dynamics": lambda: per_call(lambda: eelsim.forward_dynamics(m, nu, th, thd, tau)),
}
for k, fn in cases.items():
    fn()
print("ready", time.perf_counter() - t0, flush=True)
for line in sys.stdin:
    print(cases[line.strip()](), flush=True)
"""


def variant_tree(tmp: Path, name: str, patches) -> Path:
    """A copy of src/ with ``patches`` applied; each text must occur exactly once."""
    src = tmp / name / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for rel, old, new, *count in patches:
        p = src / "eelsim" / rel
        text = p.read_text()
        want = count[0] if count else 1
        if text.count(old) != want:
            raise SystemExit(f"variant {name}: the patch's text occurs {text.count(old)} times in {rel}, not "
                             f"{want}; update VARIANTS in benchmarks/optimisations.py")
        p.write_text(text.replace(old, new))
    return src


class Worker:
    def __init__(self, name: str, src: Path, cache: Path, quick: bool):
        env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache), PYTHONDONTWRITEBYTECODE="1")
        self.name = name
        self.p = subprocess.Popen([sys.executable, "-c", _WORKER, "1" if quick else "0"], env=env, text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        line = self.p.stdout.readline().split()
        if not line or line[0] != "ready":
            raise RuntimeError(f"variant {name}: its process did not start (exit {self.p.wait()})")
        self.compile = float(line[1])

    def time(self, case: str) -> float:
        self.p.stdin.write(case + "\n")
        self.p.stdin.flush()
        return float(self.p.stdout.readline())

    def close(self):
        self.p.stdin.close()
        self.p.wait()


def timed_rounds(workers: dict, names, rounds: int) -> dict:
    """Every case timed once in every worker per round, the workers in a rotated order each round (a
    change of machine speed hits all alike); the median time by (worker, case)."""
    names = list(names)
    times = {(w, c): [] for w in names for c in CASES}
    t = time.perf_counter()
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for c in CASES:
            for w in order:
                times[w, c].append(workers[w].time(c))
        print(f"round {r + 1}/{rounds} [{time.perf_counter() - t:.0f} s]", flush=True)
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=None)
    ap.add_argument("--only", nargs="+", choices=sorted(VARIANTS), default=sorted(VARIANTS))
    a = ap.parse_args(argv)
    rounds = a.rounds or (3 if a.quick else 15)
    names = ["base", "base, again", *a.only]
    with tempfile.TemporaryDirectory(prefix="eelsim-ab-check-") as tmp:  # every patch applies, before compiling
        for name in a.only:
            variant_tree(Path(tmp), name, VARIANTS[name][2])
    workers = {}
    with tempfile.TemporaryDirectory(prefix="eelsim-ab-") as tmp:
        tmp = Path(tmp)
        try:
            for i, name in enumerate(names):  # one at a time: the compile times are not shared
                if name == "base, again":  # the same code: base's tree and its filled cache
                    workers[name] = Worker(name, tmp / "v0" / "src", tmp / "cache0", a.quick)
                else:
                    src = variant_tree(tmp, f"v{i}", VARIANTS[name][2] if name in VARIANTS else [])
                    workers[name] = Worker(name, src, tmp / f"cache{i}", a.quick)
                print(f"{name}: compiled and warm in {workers[name].compile:.1f} s", flush=True)
            med = timed_rounds(workers, names, rounds)
        finally:
            for w in workers.values():
                w.close()
    noise = {c: abs(med["base, again", c] / med["base", c] - 1) for c in CASES}
    again = {c: med["base, again", c] / med["base", c] for c in CASES}
    rows = [record.row(f"base: {CASES[c]}", med["base", c] * 1e6, "µs", 1.0,
                       f"noise band ±{100 * noise[c]:.1f} % (base, again: {again[c]:.3f})") for c in CASES]
    verdicts = {}
    for name in a.only:
        what, mine, _ = VARIANTS[name]
        gains = {c: med[name, c] / med["base", c] - 1 for c in CASES}
        kept = any(gains[c] >= 0.03 and gains[c] > noise[c] for c in mine)
        verdicts[name] = kept
        for c in CASES:
            mark = " (its case)" if c in mine else ""
            rows.append(record.row(f"without {name}: {c}{mark}", med[name, c] * 1e6, "µs", 1 + gains[c],
                                   "× base" + ("" if c != mine[0] else f"; {what}: {'KEEP' if kept else 'no gain'}")))
        if name == "inline":
            rows.append(record.row("without inline: first warm-up (compile, empty cache)", workers[name].compile, "s",
                                   workers[name].compile / workers["base"].compile, "× base's, one sample each"))
    for r in rows:
        ratio = "" if r["ratio"] is None else f"{r['ratio']:7.3f}"
        print(f"{r['measure']:80s} {r['value']:10.2f} {r['unit']:3s} {ratio}  {r['note']}")
    record.write("optimisations", "A/B of the compiled loops' shortcuts (benchmarks/optimisations.py)", rows,
                 {"rounds": rounds, "verdicts": verdicts,
                  "compile_s": {n: w.compile for n, w in workers.items()}})


if __name__ == "__main__":
    main()
