"""``eelsim sweep``: every run of a sweep file, durable and resumable (docs/sweeps.md).

In order, and nothing written before step 3:

1. the sweep file is read and every run's config resolved (:mod:`eelsim.sweep.spec`): a bad file is
   refused in one line naming the key, before any warning;
2. warnings about what the table will mean (the Morison fluid's net motor work);
3. the output directory: a directory holding another study is refused unless ``resume`` (continue
   it, the same sweep file only, unless ``force``) or ``force`` (start over);
4. the runs the database does not hold, in tasks of a few runs, on the executor; each finished
   task's rows are committed at once, with a progress bar of runs done, failed and the time left;
5. ``results.csv`` (and ``.parquet``) exported from the database, then the figures.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError, EelsimWarning
from ..io.atomic import remove_orphans
from ..io.folderlock import lock_folder
from .evaluate import WorkerLost, row_of_error
from .execute import make_executor
from .spec import Run, SweepSpec, expand, load_sweep
from .store import CSV, DATABASE, PARQUET, RunStore

__all__ = ["run_sweep", "SweepOutcome", "morison_warning", "prepare_directory", "run_tasks", "MAX_TASK",
           "study_digest", "check_memory_fits", "booleans_of"]

log = logging.getLogger("eelsim")
MAX_TASK = 8  # runs per task: bounds what a killed driver loses and a batch's memory
# what a study writes into its directory (--force deletes exactly these, never anything else)
STUDY_FILES = (DATABASE, DATABASE + "-wal", DATABASE + "-shm", CSV, PARQUET, "maps.png", "parameters.png",
               "history.csv", "best.toml", "convergence.png")


def study_digest(run_ids, keys, **more) -> str:
    """What a resumed study must equal: its runs (ids of resolved configs), swept keys, eelsim's version."""
    from ..version import __version__

    text = json.dumps({"runs": sorted(run_ids), "keys": list(keys), "version": __version__, **more}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did: the rows (sorted by the swept keys), files written, the counts."""

    rows: list
    files: dict
    ran: int
    failed: int
    elapsed: float
    executor: str


def morison_warning(cfgs, what: str = "reported") -> None:
    """Warn once when a cost of transport is computed under the paper's Morison fluid."""
    if any(c["fluid"]["model"] == "morison" for c in cfgs):
        warnings.warn(f"cost of transport {what} under the Morison fluid (the paper's): its added mass is not "
                      "conservative, so the net motor work can be negative (energy from nowhere) and the cost "
                      "of transport understates the true cost (docs/fluid_models.md); compare with "
                      "fluid.model = \"kirchhoff\"", EelsimWarning, stacklevel=2)


def prepare_directory(out: Path, digest: str, keys, *, resume: bool, force: bool, kind: str,
                      booleans=()) -> RunStore:
    """The study directory's database (step 3 of the module docstring)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} is a file; expected a directory", key="--out", value=str(out))
    held = [n for n in STUDY_FILES if (out / n).exists()] if out.is_dir() else []
    if held and not (out / DATABASE).exists():  # files of a study's names, but no study: the user's
        raise ConfigError(f"--out: {out} holds files that eelsim did not write but would replace "
                          f"({', '.join(held)}; no {DATABASE}); choose another --out", key="--out", value=str(out))
    if held and not (resume or force):
        raise ConfigError(f"--out: {out} holds another study ({', '.join(held)}); pass --resume to continue it, "
                          "--force to start over, or choose another --out", key="--out", value=str(out))
    if held and force and not resume:
        for n in STUDY_FILES:
            (out / n).unlink(missing_ok=True)
    if resume and not (out / DATABASE).exists():
        raise ConfigError(f"--resume: {out} holds no {DATABASE} to continue", key="--out", value=str(out))
    out.mkdir(parents=True, exist_ok=True)
    remove_orphans(out)
    store = RunStore(out, keys, kind=kind, booleans=booleans)
    was, old = store.meta("kind"), store.meta("digest")
    if was is not None and was != kind:
        store.close()
        raise ConfigError(f"--resume: {out} holds an {was}, not an {kind}; choose another --out", key="--out")
    if old is not None and old != digest and not force:
        store.close()
        raise ConfigError(f"--resume: the {kind} changed since it started in {out} (its runs, its keys or "
                          "eelsim's version); --resume --force continues with the new one (the runs already done "
                          "are kept), or restore the file", key="--resume")
    store.set_meta(digest=digest, keys=list(keys), kind=kind)
    return store


def _tasks(runs: list[Run], workers: int) -> list[list]:
    """Tasks of ≤ MAX_TASK runs, grouped by what batches together, ≈4 per worker."""
    size = max(1, min(MAX_TASK, math.ceil(len(runs) / (4 * max(1, workers)))))
    by = {}
    for r in runs:
        by.setdefault(_group(r.config), []).append(r)
    out = []
    for members in by.values():
        out += [[(r.run_id, r.values, r.config) for r in members[i:i + size]] for i in range(0, len(members), size)]
    return out


def _group(cfg):
    s = cfg["simulation"]
    return cfg["robot"]["n_modules"], s["duration"], s["dt"], s["record_every"], cfg["control"]["type"]


def check_memory_fits(runs: list[Run], workers: int) -> None:
    """Refuse, before anything runs, a sweep whose tasks would not fit in memory: ``workers`` tasks at
    once, each holding the full results of up to :data:`MAX_TASK` runs (the metrics read every sample)."""
    from ..errors import ResourceError
    from ..sim.options import check_memory, default_record_every, sample_count
    from ..sim.resources import sample_bytes

    worst = {}
    for r in runs:
        s, n = r.config["simulation"], r.config["robot"]["n_modules"]
        every = s["record_every"] or default_record_every(s["dt"])
        samples = sample_count(int(round(s["duration"] / s["dt"])), every)
        need = samples * sample_bytes(n, bool(r.config["modules"]["legs"]))
        if need > worst.get("need", -1):
            worst = {"need": need, "samples": samples, "per": need // max(samples, 1)}
    copies = min(MAX_TASK, len(runs)) * max(1, min(workers, len(runs)))
    try:
        check_memory(worst["samples"], worst["per"], copies=copies, key="simulation.record_every",
                     hint="record fewer samples (record_every), shorten the runs (duration) or use fewer --workers")
    except ResourceError as exc:
        raise ConfigError(f"{exc} ({copies} runs in memory at once)", key=exc.key) from None


def run_tasks(store: RunStore, pending: list[Run], executor, progress, total: int, done: int,
              desc: str = "sweep") -> tuple[int, int]:
    """Run ``pending`` on ``executor`` and commit each task's rows; returns (runs, failed)."""
    if not pending:
        return 0, 0
    tasks = _tasks(pending, executor.workers)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, initial=done, unit="run", desc=desc, dynamic_ncols=True)
    ran = failed = 0
    try:
        for i, rows in executor.map(tasks):
            if rows is None:  # its worker was lost more often than the retries allow
                rows = [row_of_error(rid, vals, WorkerLost("worker lost (killed or out of memory) on every try"))
                        for rid, vals, _ in tasks[i]]
            store.add(rows)
            ran += len(rows)
            failed += sum(r["status"] != "ok" for r in rows)
            if bar is not None:
                bar.update(len(rows))
                bar.set_postfix(failed=failed, refresh=False)
    finally:
        if bar is not None:
            bar.close()
    return ran, failed


def booleans_of(spec) -> list[str]:
    """The swept keys of boolean kind (SQLite stores them as 0/1)."""
    return [p.key for p in spec.parameters if p.kind == "boolean"]


def run_sweep(spec: SweepSpec | str | Path, out, *, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, force: bool = False, progress: bool = True, figures: bool = True) -> SweepOutcome:
    """Run a sweep into ``out`` (the steps of the module docstring); returns its :class:`SweepOutcome`.

    Parameters
    ----------
    spec : SweepSpec or path of a sweep file.
    out : the study directory (``runs.sqlite``, ``results.csv``, figures).
    workers : processes of the local pool (default: every core; 1: this process), or Dask workers of
        ``scheduler="local"``.
    scheduler : None (local pool), "local" (a Dask LocalCluster) or a Dask scheduler address.
    resume, force : continue the study in ``out`` / start over (see :func:`prepare_directory`).

    ``out`` is locked for the whole call (:mod:`eelsim.io.folderlock`): another live writer of it,
    ``force`` or not, raises :class:`~eelsim.FolderBusyError` naming the holder.
    """
    with lock_folder(out, key="--out"):
        return _run_sweep(spec, out, workers, scheduler, resume, force, progress, figures)


def _run_sweep(spec, out, workers, scheduler, resume, force, progress, figures) -> SweepOutcome:
    start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers: expected an integer ≥ 1, got {workers!r}", key="--workers", value=workers)
    runs = expand(spec)
    check_memory_fits(runs, workers or os.cpu_count() or 1)
    out = Path(out)
    keys = [p.key for p in spec.parameters]
    digest = study_digest([r.run_id for r in runs], keys)
    executor = make_executor(workers, scheduler)  # a Dask cluster is reached before anything is written
    try:
        store = prepare_directory(out, digest, keys, resume=resume, force=force, kind="sweep",
                                  booleans=booleans_of(spec))
        morison_warning([r.config for r in runs])
        try:
            have = store.done()
            pending = [r for r in runs if r.run_id not in have]
            ran, failed = run_tasks(store, pending, executor, progress, len(runs), len(runs) - len(pending))
            rows = store.rows({r.run_id for r in runs})
            files = {DATABASE: store.path, **store.export(out, rows)}
        finally:
            store.close()
    finally:
        executor.close()
    name = executor.name if ran else "none"
    if figures:
        from .figures import sweep_figures

        files.update(sweep_figures(rows, spec, out))
    return SweepOutcome(rows, files, ran, failed, time.perf_counter() - start, name)
