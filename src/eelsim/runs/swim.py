"""One swim from a resolved config to its output directory: what ``eelsim simulate`` runs.

In order, and nothing written before step 4:

1. bounds: the steps, the memory and the disk the run needs, estimated from the config and refused
   with the key to change (:func:`check_bounds`);
2. the gait's workspace pre-check (as :func:`eelsim.simulate`'s, with the compiled search); the full
   :func:`eelsim.check_gait` report only when asked or when the pre-check fails;
3. compilation of the fast path, announced once when it happens (``on_compile``), so that the
   progress bar's ETA is measured on the run itself;
4. the output directory (:class:`~eelsim.runs.rundir.RunDir`: orphans removed, no silent overwrite);
5. the run: in chunks with a checkpoint after each (memory: one chunk; results assembled from the
   parts) or, without checkpoints, in one call;
6. ``results.npz``, ``head.csv``, ``config.json``, then ``summary.json`` from the written results.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import config as C
from ..api import backend_for, check_gait, simulate
from ..errors import ConfigError, EelsimError, ResourceError
from ..io.checkpoints import remove_checkpoint
from ..io.folderlock import lock_folder
from ..io.results import load_results, save_results
from ..sim.options import check_memory, sample_count
from ..sim.progress import progress_bar
from ..sim.resources import file_sample_bytes, free_disk, gigabytes, sample_bytes
from . import prewarm
from .chunked import run_in_chunks
from .rundir import RunDir

__all__ = ["Swim", "run_swim", "check_bounds", "fingerprint"]

log = logging.getLogger("eelsim")

CSV_ROW_BYTES = 12 * 19  # head.csv on disk: 12 columns of ≤ 18 characters and a separator
CSV_MEMORY_BYTES = 640  # head.csv while written: its table, text and encoding (measured 444–618 B per row)
REFERENCE_FACTOR = 4  # the reference path holds ≈4× the fast path's bytes per sample (measured 20.5 kB, n = 12)


def fingerprint(cfg: dict) -> str:
    """Identifies what a checkpoint depends on: everything but the duration and the output."""
    keep = {k: v for k, v in cfg.items() if k not in ("output",)}
    keep["simulation"] = {k: v for k, v in cfg["simulation"].items() if k != "duration"}
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def check_bounds(model, opts: dict, checkpoint_every: float, out) -> int:
    """Refuse a run that exceeds the step cap, the memory this process can allocate, or the free disk
    of ``out``, naming the config key; returns the number of samples the run records."""
    dt, every = opts["dt"], opts["record_every"]  # validated by the config schema (steps ≤ MAX_STEPS)
    nsteps = int(round(opts["duration"] / dt))
    n, legs = model.n_modules, bool(model.modules)
    samples = sample_count(nsteps, every)
    run = sample_bytes(n, legs) * (1 if backend_for(model, "auto", method=opts["method"]) == "fast"
                                   else REFERENCE_FACTOR)
    try:
        if checkpoint_every > 0:  # one chunk in memory, and the head's series for head.csv
            per = max(every, int(round(checkpoint_every / dt)))
            check_memory(sample_count(per, every), run, copies=2,
                         key="output.checkpoint_every", hint="checkpoint more often (output.checkpoint_every)")
            check_memory(samples, CSV_MEMORY_BYTES, key="simulation.record_every",
                         hint="record fewer samples (simulation.record_every) or shorten simulation.duration")
        else:
            check_memory(samples, run + 8 + (file_sample_bytes(n, legs) - sample_bytes(n, legs)) + CSV_MEMORY_BYTES,
                         key="simulation.record_every",
                         hint="record fewer samples (simulation.record_every), shorten simulation.duration or "
                              "write checkpoints (output.checkpoint_every > 0: then one chunk is in memory)")
    except ResourceError as exc:
        raise ConfigError(str(exc), key=exc.key) from None
    need = samples * (file_sample_bytes(n, legs) * (2 if checkpoint_every > 0 else 1) + CSV_ROW_BYTES)
    done = Path(out) / "checkpoint"  # what a resumed run has already written counts as written
    if done.is_dir():
        need -= sum(p.stat().st_size for p in done.glob("part-*.npz"))
    free = free_disk(out)
    if free is not None and need > free:
        raise ConfigError(f"output.dir: the run writes ≈{gigabytes(need)} ({samples} samples"
                          f"{', results and checkpoints' if checkpoint_every > 0 else ''}) but {out} has "
                          f"{gigabytes(free)} free; record fewer samples (simulation.record_every) or write "
                          "elsewhere", key="output.dir", value=str(out))
    return samples


@dataclass
class Swim:
    """What :func:`run_swim` did: the summary, the files written (name → path), the workspace report
    (or None), the output directory and the wall time [s]."""

    summary: dict
    files: dict
    report: object
    out: RunDir
    elapsed: float


def _workspace(model, gait, duration, *, check: bool, full: bool):
    if not model.modules or not (check or full):
        return None
    start = time.perf_counter()
    report = check_gait(model, gait, duration, quick=not full)
    if not report.ok and not full:
        report = check_gait(model, gait, duration)  # the details of the refusal
    log.info("workspace check: %d samples in %.2f s", len(report.time), time.perf_counter() - start)
    return report


def run_swim(cfg: dict, *, resume: bool = False, force: bool = False, progress: bool = True, check: bool = True,
             full_report: bool = False, refuse=None, on_compile=None, should_stop=None, on_start=None,
             on_chunks_done=None) -> Swim:
    """Run the swim of ``cfg`` into ``cfg["output"]["dir"]`` (steps in the module docstring).

    refuse(report) -> Exception  builds the error of a gait that leaves the workspace.
    on_compile(path)  called once if the fast path compiles, with numba's cache directory.
    should_stop() -> str | None  polled after each chunk (see :func:`eelsim.runs.run_in_chunks`).
    on_start(rundir)  called once the output directory is prepared (before the run).
    on_chunks_done()  called when the last chunk is checkpointed, before the results are assembled.
    """
    model, gait, opts = C.model_from_config(cfg), C.gait_from_config(cfg), C.sim_options(cfg)
    driver, actuators = C.driver_from_config(cfg, model, gait)
    every = cfg["output"]["checkpoint_every"]
    if not cfg["output"]["dir"].strip():  # "" would be the working directory itself
        raise ConfigError(f"output.dir: expected a folder name, got {cfg['output']['dir']!r}", key="output.dir")
    out = RunDir(cfg["output"]["dir"])
    if resume and every == 0:
        raise ConfigError("--resume: needs checkpoints, but output.checkpoint_every = 0", key="output.checkpoint_every")
    check_bounds(model, opts, every, out.path)
    with _compile_notice(on_compile):
        # a cold cache: a helper compiles the workspace search and the motor terms on the second core
        # while this process compiles the loop first (eelsim.runs.prewarm)
        torque = actuators is not None
        helper = prewarm.start(("workspace",) if torque else ("motors", "workspace"), torque=torque)
        try:
            if helper is not None:
                _warm_up(model, driver, opts, actuators, errors="ignore")  # the check below refuses a bad gait
            report = _workspace(model, gait, opts["duration"], check=check, full=full_report)
            if report is not None and not report.ok and refuse is not None:
                raise refuse(report)  # before anything is written
            if helper is None:
                _warm_up(model, driver, opts, actuators)
        finally:
            prewarm.stop(helper)  # all compiled (or loaded) by now: the second core is the run's again
    with lock_folder(out.path, key=out.key):  # before the folder is inspected; held until the run is complete
        return _locked(cfg, model, driver, opts, actuators, out, every, report, resume, force, progress, should_stop,
                       full_report, on_start, on_chunks_done)


def _locked(cfg, model, driver, opts, actuators, out, every, report, resume, force, progress, should_stop,
            full_report, on_start, on_chunks_done) -> Swim:
    out.prepare(resume=resume, force=force, config=cfg)
    if on_start is not None:
        on_start(out)
    start = time.perf_counter()
    failure = None
    try:
        result, files = _run(model, driver, cfg, opts, out, every, resume, progress, should_stop,
                             report if full_report else None, on_chunks_done, actuators)
    except _Partial as p:  # a swim that failed mid-run: what came before is written, then its error raised
        failure, result, files = p.error, p.result, p.files
    except BaseException:
        out.discard()
        raise
    elapsed = time.perf_counter() - start
    from ..analysis.metrics import swim_summary
    from ..io.atomic import json_text, write_text

    summary = swim_summary(result, C.gait_period(cfg))
    if actuators is not None:
        from ..analysis.control import control_summary

        summary.update(control_summary(result, actuators, output=getattr(driver, "output", None)))
    summary["status"] = "ok" if failure is None else failure_status(failure)
    if failure is not None:
        summary["failed_at"] = getattr(failure, "time", None)
    summary["wall_time"] = elapsed
    if report is not None and full_report:
        summary.update(workspace_max_amplitude_scale=report.max_amplitude_scale, workspace_min_margin=report.min_margin)
    files["summary.json"] = write_text(out.path / "summary.json", json_text(summary))
    out.record("summary.json")
    if cfg["output"]["figures"]:
        from ..viz.plots import save_figures

        figs = save_figures(result, out.path, model=model, workspace=report if full_report else None,
                            snapshots=cfg["output"]["snapshots"], dpi=cfg["output"]["dpi"],
                            limits=actuators, control_output=getattr(driver, "output", None))
        files.update({p.name: p for p in figs})
        out.record(*(p.name for p in figs))
    if every > 0:
        remove_checkpoint(out.checkpoint)  # the run is complete (or failed): results.npz supersedes it
        out.forget("checkpoint")
    swim = Swim(summary, files, report, out, elapsed)
    if failure is not None:
        failure.swim = swim  # the CLI names what was written
        raise failure
    return swim


def failure_status(exc) -> str:
    """summary.json's ``status`` of a swim that failed mid-run: "failed: <error class>: <message>"."""
    return f"failed: {type(exc).__name__}: {' '.join(str(exc).split())}"


class _Partial(Exception):
    """The swim failed mid-run with ``error``; ``result`` and ``files``: what was written of it."""

    def __init__(self, error, result, files):
        super().__init__(str(error))
        self.error, self.result, self.files = error, result, files


def _compile_notice(on_compile):
    if on_compile is None:
        return contextlib.nullcontext()
    try:
        from ..fast.runtime.notice import compile_notice
    except ImportError:  # no numba: nothing compiles
        return contextlib.nullcontext()
    return compile_notice(on_compile)




def _warm_up_steps() -> int:
    """More records than a pipelined swim needs, so that its second thread's kernels compile too."""
    try:
        from ..fast.runtime.threads import PIPELINE_MIN_RECORDS
    except ImportError:  # no numba: the reference path, nothing to compile
        return 2
    return PIPELINE_MIN_RECORDS + 44


def _warm_up(model, driver, opts, actuators=None, errors="raise"):
    """A few hundred steps of the run (a few ms), so that every kernel it uses is compiled (or loaded
    from numba's cache) before the progress bar starts (a torque-driven run: a few steps). With
    ``errors="ignore"`` a failure of those steps is left to the run (or to the check) to report."""
    dt = opts["dt"]
    steps = min(_warm_up_steps() if actuators is None else 3, int(round(opts["duration"] / dt)))
    if opts["method"] == "rk4" and steps >= 2:
        try:
            simulate(model, driver, steps * dt, dt, check_workspace=False, actuators=actuators)
        except EelsimError:
            if errors == "raise":
                raise


def _run(model, gait, cfg, opts, out, every, resume, progress, should_stop, ws, on_chunks_done, actuators=None):
    opts = dict(opts)
    if actuators is not None:  # a torque-driven run (gait is its controller)
        opts["actuators"] = actuators
    duration, dt = opts.pop("duration"), opts.pop("dt")
    if every > 0:
        out.record("checkpoint")
        try:
            ck = run_in_chunks(model, gait, duration, dt, out.checkpoint, chunk=every, resume=resume,
                               fingerprint=fingerprint(cfg), progress=progress, should_stop=should_stop,
                               check_workspace=False, **opts)  # checked above
        except Exception as exc:
            ck = getattr(exc, "checkpoint", None)
            if ck is None or not ck.parts:
                raise
            raise _Partial(exc, *_save_checkpoint(ck, model, cfg, out, dt, opts, ws)) from None
        if on_chunks_done is not None:
            on_chunks_done()
        return _save_checkpoint(ck, model, cfg, out, dt, opts, ws)
    bar, tick = progress_bar(duration) if progress else (None, False)
    try:
        result = simulate(model, gait, duration, dt, progress=tick, check_workspace=False, **opts)  # checked above
    except Exception as exc:
        part = getattr(exc, "result", None)
        if part is None:
            raise
        files = save_results(part, model, cfg, out.path, workspace=ws)
        out.record(*files)
        raise _Partial(exc, part, files) from None
    finally:
        if bar is not None:
            bar.close()
    files = save_results(result, model, cfg, out.path, workspace=ws)
    out.record(*files)
    return result, files


def _save_checkpoint(ck, model, cfg, out, dt, opts, ws):
    """results.npz and head.csv of the checkpoint's parts: (the result, memory-mapped; the files)."""
    info = ck.info()
    arrays = {**ck.pieces(), "dt": np.array(float(dt)), "record_every": np.array(int(opts["record_every"]))}
    if info.get("model_fingerprint"):
        arrays["model_fingerprint"] = np.array(str(info["model_fingerprint"]))
    if info.get("stop_ranges"):
        arrays["stop_ranges"] = np.array(info["stop_ranges"], dtype=float)
    files = save_results(arrays, model, cfg, out.path, workspace=ws)
    out.record(*files)
    return load_results(out.path / "results.npz", mmap=True), files
