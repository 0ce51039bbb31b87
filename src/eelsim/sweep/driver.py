"""``eelsim sweep``: every run of a sweep file, durable and resumable (docs/sweeps.md).

In order, and nothing written before step 2:

1. the sweep file is read and checked, each value alone resolved; the runs are counted and the first
   window of :data:`~eelsim.sweep.spec.WINDOW` runs resolved (:class:`~eelsim.sweep.spec.RunStream`):
   a bad file, or a bad combination in a sweep of at most WINDOW runs, is refused in one line naming
   the key, before anything is written;
2. the output directory: a directory holding another study is refused unless ``resume`` (continue
   it, the same sweep file only, unless ``force``) or ``force`` (start over);
3. warnings about what the table will mean (the Morison fluid's net motor work);
4. window by window, the runs the database does not hold, in tasks of a few runs, on the executor
   (a bounded number in flight); each finished task's rows are committed at once, with a progress
   bar of runs done, failed and the time left; the next window is resolved while the last one runs;
5. ``results.csv`` (and ``.parquet``) exported from the database through a cursor, then the figures.

Nothing holds every run at once: a sweep of 10⁶ runs starts within a second and runs in bounded
memory (docs/sweeps.md gives the numbers).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError, EelsimWarning
from ..io.atomic import remove_orphans
from ..io.folderlock import lock_folder
from .evaluate import WorkerLost, row_of_error
from .execute import make_executor
from .spec import Run, RunStream, SweepSpec, load_sweep, spec_identity
from .store import CSV, DATABASE, PARQUET, RunStore, StudyRows

__all__ = ["run_sweep", "SweepOutcome", "morison_warning", "prepare_directory", "run_tasks", "MAX_TASK",
           "study_digest", "check_memory_fits", "booleans_of", "tasks_of"]

log = logging.getLogger("eelsim")
MAX_TASK = 8  # runs per task: bounds what a killed driver loses and a batch's memory
# what a study writes into its directory (--force deletes exactly these, never anything else)
STUDY_FILES = (DATABASE, DATABASE + "-wal", DATABASE + "-shm", CSV, PARQUET, "maps.png", "parameters.png",
               "history.csv", "best.toml", "convergence.png")


def study_digest(keys, **identity) -> str:
    """What a resumed study must equal: its swept keys, eelsim's version and ``identity`` (a sweep's
    canonical spec, :func:`~eelsim.sweep.spec.spec_identity`; an optimisation's settings)."""
    from ..version import __version__

    text = json.dumps({"keys": list(keys), "version": __version__, **identity}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did: the rows (sorted by the swept keys), files written, the counts."""

    rows: StudyRows  # a Sequence read from the database on demand (a list-like view, never all in memory)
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


def tasks_of(runs: list[Run], workers: int) -> list[list]:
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


def run_tasks(store: RunStore, tasks, executor, bar=None) -> tuple[int, int]:
    """Run ``tasks`` (an iterable of tasks, pulled as the executor has room) on ``executor`` and commit
    each task's rows as it finishes; returns (runs, failed). ``bar``: a tqdm progress bar to advance."""
    ran = failed = 0
    for task, rows in executor.map(tasks):
        if rows is None:  # its worker was lost more often than the retries allow
            rows = [row_of_error(rid, vals, WorkerLost("worker lost (killed or out of memory) on every try"))
                    for rid, vals, _ in task]
        store.add(rows)
        ran += len(rows)
        failed += sum(r["status"] != "ok" for r in rows)
        if bar is not None:
            bar.update(len(rows))
            bar.set_postfix(failed=failed, refresh=False)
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
    stream = RunStream(spec)
    windows = stream.windows()
    try:
        first = next(windows)
        cores = workers or os.cpu_count() or 1
        check_memory_fits(first, cores)
        out = Path(out)
        keys = [p.key for p in spec.parameters]
        digest = study_digest(keys, spec=spec_identity(spec))
        executor = make_executor(workers, scheduler)  # a Dask cluster is reached before anything is written
        try:
            store = prepare_directory(out, digest, keys, resume=resume, force=force, kind="sweep",
                                      booleans=booleans_of(spec))
            try:
                warned = _morison(first, False)
                ran, failed = _stream(store, stream, first, windows, executor, cores, progress, out, warned)
                whole = store.count() == stream.total  # else the database also holds an earlier study's rows
                rows = StudyRows(store.path, keys, store.booleans, ids=None if whole else stream.ids)
                files = {DATABASE: store.path, **store.export(out, rows)}
            finally:
                store.close()
        finally:
            executor.close()
    finally:
        windows.close()
    name = executor.name if ran else "none"
    if figures:
        from .figures import sweep_figures

        files.update(sweep_figures(rows, spec, out))
    return SweepOutcome(rows, files, ran, failed, time.perf_counter() - start, name)


def _morison(window, warned: bool) -> bool:
    """Warn (once per sweep) when a run of ``window`` uses the Morison fluid; whether it was warned."""
    if not warned and any(r.config["fluid"]["model"] == "morison" for r in window):
        morison_warning([r.config for r in window])
        return True
    return warned


def _stream(store, stream, first, windows, executor, cores, progress, out, warned) -> tuple[int, int]:
    """Step 4: every window's missing runs through :func:`run_tasks`; returns (runs, failed)."""

    def tasks():
        nonlocal warned
        window = first
        while window is not None:
            if window is not first:
                warned = _morison(window, warned)
                check_memory_fits(window, cores)
            have = store.done_of([r.run_id for r in window])
            pending = [r for r in window if r.run_id not in have]
            if bar is not None and len(pending) < len(window):
                bar.update(len(window) - len(pending))
            yield from tasks_of(pending, executor.workers)
            window = _next_window(windows, store)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        print(f"sweep: {stream.total} runs into {out}", file=sys.stderr)
        bar = tqdm(total=stream.total, unit="run", desc="sweep", dynamic_ncols=True)
    try:
        return run_tasks(store, tasks(), executor, bar)
    finally:
        if bar is not None:
            bar.close()


def _next_window(windows, store):
    """The next window of runs, or None; a combination refused mid-stream says what is kept."""
    try:
        return next(windows)
    except StopIteration:
        return None
    except ConfigError as exc:
        raise ConfigError(f"{exc} (the {store.count()} runs finished before it are recorded; fix the sweep file "
                          "and resume with --resume --force)", key=exc.key) from None
