"""One task of a sweep: a few runs in, their table rows out (what a pool or Dask worker executes).

For each run, in order: its model, gait and driver from the resolved config; the workspace margin
along the gait (a run below 1 fails here, with the pre-check's error); the swim; the metrics
(:mod:`eelsim.sweep.metrics`). Runs of one task that the compiled batch can take (prescribed gaits on
the fast path, RK4, the same number of modules, duration and step) swim in one
:func:`eelsim.simulate_batch` call; a batch that fails is swum again run by run, so one diverging run
fails alone. A row's numbers do not depend on how the runs were grouped: every member of a batch is
the swim :func:`eelsim.simulate` computes for it, bit for bit.

A failed run (workspace, singularity, divergence, any exception) gives a row with
``status = "failed"`` and its error in one line (the exception's class first); it never stops the task.
"""

from __future__ import annotations

import json
import time

from ..config import build as C
from ..core.derived import PerObject
from .metrics import failed_metrics, run_metrics, workspace_margin

__all__ = ["evaluate_runs", "row_of_error", "Task", "WorkerLost", "LOST"]

# models are immutable and cost ≈7 ms to build: one per distinct robot in a worker process
_MODELS: dict[str, object] = {}
_MODEL_CACHE = 64
_SEARCH = PerObject()  # model → its compiled workspace search
_NOT_MODEL = ("gait", "simulation", "control", "output")

Task = list  # of (run_id, values: dict, config: dict)


class WorkerLost(RuntimeError):
    """The process running a run died (killed, out of memory) on every try: not the run's own failure,
    so a resumed study runs it again."""


LOST = "WorkerLost"  # the error column of such a row starts with it


def _model(cfg):
    key = json.dumps({k: v for k, v in cfg.items() if k not in _NOT_MODEL}, sort_keys=True)
    m = _MODELS.get(key)
    if m is None:
        if len(_MODELS) >= _MODEL_CACHE:
            _MODELS.clear()
        m = _MODELS[key] = C.model_from_config(cfg)
    return m


def _search(model):
    """The compiled margin search of ``model`` when the fast path runs it (cached on the model), else None."""
    if not model.modules:
        return None
    from ..api import _fast_entry, backend_for

    try:
        if backend_for(model, "auto") != "fast":
            return None
    except ValueError:
        return None
    s = _SEARCH.get(model)
    if s is None:
        s = _SEARCH[model] = _fast_entry().workspace_search(model)
    return s


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{type(exc).__name__}: {text}"[:500]


def _cells(values: dict) -> dict:
    """Swept values as table cells: a list or table value (a vector key) as its JSON text."""
    return {k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in values.items()}


def row_of_error(run_id, values, exc, margin=None, wall_time=None) -> dict:
    """The row of a run that failed with ``exc``."""
    row = {"run_id": run_id, **_cells(values), "status": "failed", "error": _one_line(exc), **failed_metrics(margin)}
    row["wall_time"] = wall_time
    return row


def _ok(run_id, values, metrics) -> dict:
    return {"run_id": run_id, **_cells(values), "status": "ok", "error": None, **metrics}


class _Prepared:
    """A run ready to swim: its model, driver, actuators and options."""

    def __init__(self, run_id, values, cfg):
        self.run_id, self.values, self.cfg = run_id, values, cfg
        self.start = time.perf_counter()
        self.model, self.gait, self.driver, self.actuators, self.opts, self.period = C.run_parts(cfg, _model(cfg))
        self.margin = None

    def batchable(self) -> bool:
        from ..fast.pack.laws import law_supported
        from ..fast.pack.model import unsupported_reason

        return (self.actuators is None and self.driver is self.gait and self.opts["method"] == "rk4"
                and unsupported_reason(self.model) is None and law_supported(self.gait))

    def group(self):
        o = self.opts
        return self.model.n_modules, o["duration"], o["dt"], o["record_every"]

    def check(self):
        """The margin; raises the simulator's error if a module leaves its workspace."""
        from ..robot.gait_check import require_inside

        self.margin = workspace_margin(self.model, self.gait, self.opts["duration"], search=_search(self.model))
        if self.margin is not None and self.margin < 1:
            from ..api import check_gait

            require_inside(check_gait(self.model, self.gait, self.opts["duration"], quick=True))

    def swim(self):
        from ..api import simulate

        o = dict(self.opts)
        duration, dt = o.pop("duration"), o.pop("dt")
        return simulate(self.model, self.driver, duration, dt, check_workspace=False, actuators=self.actuators, **o)

    def row(self, result) -> dict:
        return _ok(self.run_id, self.values, run_metrics(result, self.model, self.period, self.margin,
                                                         time.perf_counter() - self.start))

    def failed(self, exc) -> dict:
        return row_of_error(self.run_id, self.values, exc, self.margin, time.perf_counter() - self.start)


def _batch(members: list[_Prepared]) -> list[dict]:
    from ..api import simulate_batch

    p = members[0]
    start = time.perf_counter()
    try:
        results = simulate_batch([m.model for m in members], [m.gait for m in members], p.opts["duration"],
                                 p.opts["dt"], record_every=p.opts["record_every"], full=True, threads=1,
                                 check_workspace=False)
    except Exception:  # noqa: BLE001 — find which run failed, and why
        return [_single(m) for m in members]
    share = (time.perf_counter() - start) / len(members)
    return [_row_timed(m, r, share) for m, r in zip(members, results.results, strict=True)]


def _row_timed(m: _Prepared, result, share: float) -> dict:
    m.start = time.perf_counter() - share - m.own
    try:
        return m.row(result)
    except Exception as exc:  # noqa: BLE001 — as in _single
        return m.failed(exc)


def _single(m: _Prepared) -> dict:
    try:
        return m.row(m.swim())
    except Exception as exc:  # noqa: BLE001 — any failure of one run is its row, never the sweep's end
        return m.failed(exc)


def evaluate_runs(task: Task) -> list[dict]:
    """The rows of the runs of ``task`` (a list of (run_id, values, config)), in its order."""
    rows: dict[str, dict] = {}
    groups: dict[tuple, list[_Prepared]] = {}
    for run_id, values, cfg in task:
        t0, m = time.perf_counter(), None
        try:
            m = _Prepared(run_id, values, cfg)
            m.check()
        except Exception as exc:  # noqa: BLE001 — as in _single
            rows[run_id] = row_of_error(run_id, values, exc, getattr(m, "margin", None), time.perf_counter() - t0)
            continue
        m.own = time.perf_counter() - m.start  # preparation and margin, before the swim
        if m.batchable():
            groups.setdefault(m.group(), []).append(m)
        else:
            rows[run_id] = _single(m)
    for members in groups.values():
        for row in (_batch(members) if len(members) > 1 else [_single(m) for m in members]):
            rows[row["run_id"]] = row
    return [rows[run_id] for run_id, _, _ in task]
