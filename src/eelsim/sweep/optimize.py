"""``eelsim optimize``: the fastest or cheapest gait within limits, by CMA-ES (docs/sweeps.md).

An optimisation file (TOML)::

    base = "robot.toml"          # optional, as in a sweep file; duration, dt, record_every too
    objective = "speed"          # maximised; or "cost_of_transport", minimised
    budget = 200                 # evaluations (runs)
    popsize = 8                  # optional: candidates per generation (default CMA-ES's 4 + 3 ln d)
    sigma0 = 0.3                 # initial step, a fraction of each parameter's range
    seed = 1
    [[parameters]]
    key = "gait.wavelength"
    bounds = [1.0, 3.0]
    [[constraints]]
    key = "peak_motor_torque"    # a metric column
    op = "<="
    value = 3.0

CMA-ES (the ``cma`` package, ask/tell) searches x ∈ [0, 1]^d, mapped linearly onto the bounds, from
the centre. Each generation's candidates are runs like a sweep's: evaluated in parallel by the same
executors and committed to the same database (``runs.sqlite``). The fitness CMA-ES minimises is
−speed or the cost of transport for a feasible run (ok and within every constraint),
:data:`PENALTY` × (1 + Σ relative violations) for an infeasible one (so every feasible candidate
ranks above every infeasible one, and a smaller violation above a larger), and :data:`FAILED` for a
failed run. The budget may be raised on ``--resume`` (the replay continues where it stopped). An
interrupted optimisation resumes by replaying the seeded
ask/tell from the database: every candidate already run is read back, exactly, instead of run again.

Writes ``history.csv`` (one row per evaluation), ``best.toml`` (the best feasible gait as a
ready-to-run config, written with ``tomli-w``) and ``convergence.png``.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.build import _read
from ..config.schema import merge_tables
from ..config.values import hint, show
from ..errors import ConfigError
from ..io.atomic import write_atomic, write_text
from ..io.folderlock import lock_folder
from .driver import (
    booleans_of,
    check_memory_fits,
    morison_warning,
    prepare_directory,
    run_tasks,
    study_digest,
    tasks_of,
)
from .execute import make_executor
from .metrics import METRIC_COLUMNS
from .spec import SIMULATION_KEYS, Run, SweepSpec, _overrides, _resolve, config_key, parse_sweep, run_id
from .store import _text

__all__ = ["OptSpec", "load_optimization", "parse_optimization", "run_optimize", "OptOutcome", "PENALTY", "FAILED"]

PENALTY = 1e6  # above any objective value (speeds and costs of transport are O(1))
FAILED = 1e9
OBJECTIVES = {"speed": -1.0, "cost_of_transport": 1.0}  # the sign CMA-ES minimises
TOP = ("base", *SIMULATION_KEYS, "objective", "budget", "popsize", "sigma0", "seed", "parameters", "constraints")
MAX_BUDGET = 100_000
HISTORY, BEST, CONVERGENCE = "history.csv", "best.toml", "convergence.png"


@dataclass(frozen=True)
class OptSpec:
    sweep: SweepSpec  # base, simulation overrides and the parameters (as ranges)
    objective: str
    budget: int
    popsize: int | None
    sigma0: float
    seed: int
    constraints: tuple  # (key, op, value)
    digest: str

    @property
    def keys(self):
        return [p.key for p in self.sweep.parameters]


def _int(where, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"{where}: expected an integer in [{lo}, {hi}], got {show(v)}", key=where, value=v)
    return v


def parse_optimization(raw: dict, *, label: str = "optimize", root: Path | None = None) -> OptSpec:
    """An :class:`OptSpec` of an optimisation file's table (see the module docstring)."""
    for name in raw:
        if name not in TOP:
            raise ConfigError(f"{label}: {name}: unknown top-level key; expected one of {list(TOP)}{hint(name, TOP)}",
                              key=name)
    objective = raw.get("objective", "speed")
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective: expected one of {list(OBJECTIVES)}, got {show(objective)}", key="objective")
    budget = _int("budget", raw.get("budget", 100), 1, MAX_BUDGET)
    popsize = None if raw.get("popsize") is None else _int("popsize", raw["popsize"], 2, 10_000)
    seed = _int("seed", raw.get("seed", 0), 0, 2**31 - 2)
    sigma0 = raw.get("sigma0", 0.3)
    if isinstance(sigma0, bool) or not isinstance(sigma0, (int, float)) or not 0 < sigma0 <= 1:
        raise ConfigError(f"sigma0: expected a fraction of the ranges in (0, 1], got {show(sigma0)}", key="sigma0")
    entries = raw.get("parameters")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{label}: parameters: expected at least one [[parameters]] table with key and bounds",
                          key="parameters")
    if len(entries) < 2:  # the cma package does not run in one dimension
        raise ConfigError(f"{label}: parameters: CMA-ES needs at least two parameters, got {len(entries)}; sweep a "
                          "single key with eelsim sweep", key="parameters")
    params = []
    for i, e in enumerate(entries):
        where = f"parameters[{i}]"
        if not isinstance(e, dict) or set(e) - {"key", "bounds"} or "key" not in e or "bounds" not in e:
            raise ConfigError(f"{where}: expected a table with exactly key and bounds = [min, max], got {show(e)}",
                              key=where)
        key = config_key(e["key"], f"{where}.key")
        if key.kind not in ("number", "numbers"):
            raise ConfigError(f"{where} ({e['key']}): CMA-ES varies real numbers; {e['key']} is of kind {key.kind} "
                              "(sweep it instead)", key=e["key"])
        params.append({"key": e["key"], "range": e["bounds"]})
    sweep_raw = {k: raw[k] for k in ("base", *SIMULATION_KEYS) if k in raw}
    try:
        sweep = parse_sweep({**sweep_raw, "parameters": params, "sample": {"n": 1}}, label=label, root=root)
    except ConfigError as exc:  # a sweep's "range" is an optimisation's "bounds"
        raise ConfigError(str(exc).replace(".range", ".bounds"), key=exc.key, value=exc.value) from None
    cons = []
    entries = raw.get("constraints", [])
    if not isinstance(entries, list):
        raise ConfigError(f"constraints: expected [[constraints]] tables (key, op, value), got {show(entries)}",
                          key="constraints")
    for i, c in enumerate(entries):
        where = f"constraints[{i}]"
        if not isinstance(c, dict):
            raise ConfigError(f"{where}: expected a table with key, op and value, got {show(c)}", key=where)
        for name in sorted(set(c) - {"key", "op", "value"}):
            raise ConfigError(f"{where}.{name}: unknown key; expected key, op and value", key=f"{where}.{name}")
        for name in ("key", "op", "value"):
            if name not in c:
                raise ConfigError(f"{where}.{name}: missing", key=f"{where}.{name}")
        if c["key"] not in METRIC_COLUMNS or c["key"] in ("settled", "wall_time"):
            raise ConfigError(f"{where}.key: expected a metric column, got {show(c['key'])}"
                              f"{hint(str(c['key']), METRIC_COLUMNS)}", key=f"{where}.key")
        if c["op"] not in ("<=", ">="):
            raise ConfigError(f"{where}.op: expected \"<=\" or \">=\", got {show(c['op'])}", key=f"{where}.op")
        v = c["value"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}.value: expected a finite number, got {show(v)}", key=f"{where}.value")
        cons.append((c["key"], c["op"], float(v)))
    centre = run_id(_resolve(sweep, {p.key: (p.low + p.high) / 2 for p in sweep.parameters}, "the bounds' centre"))
    digest = study_digest([p.key for p in sweep.parameters], runs=[centre], objective=objective, popsize=popsize,
                          sigma0=float(sigma0), seed=seed, constraints=cons,
                          bounds=[[p.low, p.high] for p in sweep.parameters])  # not the budget: it may grow
    return OptSpec(sweep, objective, budget, popsize, float(sigma0), seed, tuple(cons), digest)


def load_optimization(path) -> OptSpec:
    """Read and check an optimisation file; ConfigError names the key."""
    path = Path(path)
    return parse_optimization(_read(path, str(path)), label=str(path), root=path.parent)


def violation(row: dict, spec: OptSpec) -> float | None:
    """Σ of the constraints' relative violations (0: feasible), None for a failed run or a missing value."""
    if row["status"] != "ok" or row.get(spec.objective) is None:
        return None
    total = 0.0
    for key, op, limit in spec.constraints:
        v = row.get(key)
        if v is None:
            return None
        excess = (v - limit) if op == "<=" else (limit - v)
        if excess > 0:
            total += excess / max(abs(limit), 1e-12)
    return total


def fitness(row: dict, spec: OptSpec) -> float:
    """What CMA-ES minimises for one run (see the module docstring)."""
    v = violation(row, spec)
    if v is None:
        return FAILED
    return PENALTY * (1.0 + v) if v > 0 else OBJECTIVES[spec.objective] * row[spec.objective]


def _candidate(spec: OptSpec, x) -> Run:
    values = {p.key: float(p.low + (p.high - p.low) * float(np.clip(xi, 0.0, 1.0)))
              for p, xi in zip(spec.sweep.parameters, x, strict=True)}
    cfg = _resolve(spec.sweep, values, ", ".join(f"{k} = {v!r}" for k, v in values.items()))
    return Run(run_id(cfg), values, cfg)


@dataclass
class OptOutcome:
    best: dict | None
    history: list
    files: dict
    evaluations: int
    ran: int
    elapsed: float


def run_optimize(spec, out, *, workers=None, scheduler=None, resume=False, force=False, progress=True) -> OptOutcome:
    """Run an optimisation into ``out`` (see the module docstring); returns its :class:`OptOutcome`. ``out``
    is locked for the whole call, as :func:`eelsim.sweep.run_sweep`'s."""
    with lock_folder(out, key="--out"):
        return _run_optimize(spec, out, workers, scheduler, resume, force, progress)


def _run_optimize(spec, out, workers, scheduler, resume, force, progress) -> OptOutcome:
    try:
        import cma
    except ImportError:
        raise ImportError("eelsim optimize needs cma and tomli-w: pip install 'eelsim[sweep]'") from None
    start = time.perf_counter()
    if not isinstance(spec, OptSpec):
        spec = load_optimization(spec)
    out = Path(out)
    d = len(spec.keys)
    rng = np.random.default_rng(spec.seed)  # CMA-ES's own draws: nothing else in the process can shift them
    opts = {"seed": spec.seed + 1,  # cma takes seed 0 as "from the clock"
            "randn": lambda lam, n: rng.standard_normal((lam, n)),
            "bounds": [[0.0] * d, [1.0] * d], "verbose": -9, "maxfevals": spec.budget}
    if spec.popsize:
        opts["popsize"] = spec.popsize
    es = cma.CMAEvolutionStrategy([0.5] * d, spec.sigma0, opts)
    first = _candidate(spec, [0.5] * d)
    check_memory_fits([first] * es.popsize, workers or os.cpu_count() or 1)
    executor = make_executor(workers, scheduler)  # once for every generation
    try:
        store = prepare_directory(out, spec.digest, spec.keys, resume=resume, force=force, kind="optimization",
                                  booleans=booleans_of(spec.sweep))
    except BaseException:
        executor.close()
        raise
    if spec.objective == "cost_of_transport":  # a speed objective only reports it: no warning then
        morison_warning([first.config], "optimised")
    history, ran = [], 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=spec.budget, unit="run", desc="optimize", dynamic_ncols=True)
    try:
        generation = 0
        while len(history) < spec.budget and not es.stop():
            X = es.ask()
            whole = len(X)
            X = X[:spec.budget - len(history)]  # the last generation may be cut by the budget
            cands = [_candidate(spec, x) for x in X]
            have = store.done_of([c.run_id for c in cands])
            missing = list({c.run_id: c for c in cands if c.run_id not in have}.values())
            ran += run_tasks(store, tasks_of(missing, executor.workers), executor)[0]
            rows = {r["run_id"]: r for r in store.rows({c.run_id for c in cands})}
            f = [fitness(rows[c.run_id], spec) for c in cands]
            if len(X) == whole:
                es.tell(X, f)
            for c, fi in zip(cands, f, strict=True):
                history.append({"evaluation": len(history) + 1, "generation": generation, **rows[c.run_id],
                                "feasible": violation(rows[c.run_id], spec) == 0, "fitness": fi})
            generation += 1
            if bar is not None:
                bar.update(len(cands))
    finally:
        if bar is not None:
            bar.close()
        store.close()
        executor.close()
    feasible = [h for h in history if h["feasible"]]
    best = min(feasible, key=lambda h: h["fitness"]) if feasible else None
    files = _write_outputs(out, spec, history, best)
    return OptOutcome(best, history, files, len(history), ran, time.perf_counter() - start)


def _write_outputs(out: Path, spec: OptSpec, history, best) -> dict:
    cols = ["evaluation", "generation", "run_id", *spec.keys, "status", "feasible", "fitness", *METRIC_COLUMNS,
            "error"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for h in history:
        w.writerow([_text(h.get(c)) for c in cols])  # as results.csv: repr floats, true/false
    files = {HISTORY: write_text(out / HISTORY, buf.getvalue())}
    if best is not None:
        import tomli_w

        # the file the best run resolved: the base with its overrides (what spec._resolve hands the schema)
        cfg = merge_tables(spec.sweep.base, _overrides(spec.sweep, {k: best[k] for k in spec.keys}))
        head = (f"# best gait found by eelsim optimize ({spec.objective}, {len(history)} evaluations): "
                f"speed {best['speed']!r} m/s, cost of transport {best['cost_of_transport']!r} J/(kg m)\n")
        files[BEST] = write_text(out / BEST, head + tomli_w.dumps(cfg))
    files.update(_convergence(out, spec, history))
    return files


def _convergence(out, spec, history) -> dict:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sign = OBJECTIVES[spec.objective]
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ev = np.array([h["evaluation"] for h in history])
    obj = np.array([h[spec.objective] if h["feasible"] else np.nan for h in history], dtype=float)
    bad = np.isnan(obj)
    ax.plot(ev[~bad], obj[~bad], ".", c="C0", ms=5, label="feasible evaluation")
    if (~bad).any():
        best = np.fmax.accumulate(np.where(bad, -np.inf, obj)) if sign < 0 else \
            np.fmin.accumulate(np.where(bad, np.inf, obj))
        ax.step(ev, np.where(np.isfinite(best), best, np.nan), where="post", c="C3", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(spec.objective.replace("_", " ") + (" [m/s]" if spec.objective == "speed" else " [J/(kg m)]"))
    ax.set_title(f"CMA-ES: {int(bad.sum())} of {len(history)} evaluations infeasible or failed")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=2, frameon=False, fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return write_atomic(out, {CONVERGENCE: lambda fh: fh.write(buf.getvalue())})
