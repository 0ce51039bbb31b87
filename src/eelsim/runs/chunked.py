"""Long runs in chunks, checkpointed after each chunk, and resumed from the checkpoint.

:func:`run_in_chunks` runs :func:`eelsim.simulate` chunk by chunk into a checkpoint directory
(:mod:`eelsim.io.checkpoints`) and returns the :class:`~eelsim.io.Checkpoint`; each chunk continues
from the previous one, so the joined result equals one uninterrupted run bit for bit (RK4, any dt,
any record rate). :func:`simulate_in_chunks` returns the joined :class:`~eelsim.SimulationResult`.
"""

from __future__ import annotations

import logging
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..api import simulate
from ..core.validation import real_number
from ..errors import Interrupted
from ..io.atomic import finish_writes
from ..io.checkpoints import Checkpoint, resume_checkpoint, writer_lock
from ..sim.options import is_controller, plan_run
from ..sim.progress import progress_bar
from ..sim.results import SimulationResult
from ..version import __version__

__all__ = ["run_in_chunks", "simulate_in_chunks"]

log = logging.getLogger("eelsim.io.checkpoints")  # the logger these messages always had


def run_in_chunks(model, gait, duration: float, dt: float, checkpoint_path, *, chunk: float = 5.0,
                  resume: bool = False, method: str = "rk4", record_every: int = 1, fingerprint: str = "",
                  progress=False, should_stop=None, **simulate_kwargs) -> Checkpoint:
    """:func:`eelsim.simulate` run chunk by chunk, each chunk appended to the checkpoint directory
    ``checkpoint_path``; returns the complete :class:`Checkpoint`. At most two chunks are in memory:
    one being written while the next one computes. Arguments as :func:`simulate_in_chunks`, and

    should_stop : callable, optional  called after each chunk is handed to the writer; a signal name
        (e.g. ``"SIGTERM"``) stops the run, once that chunk is on disk, with :class:`eelsim.errors.Interrupted`
        (a KeyboardInterrupt): a signal costs at most one chunk's work.
    """
    path = Path(checkpoint_path)
    chunk = real_number("chunk", chunk, low=0.0, strict=True, unit="s")
    plan = plan_run(duration, dt, method=method, record_every=record_every, records=False)  # simulate's rules
    dt, record_every = plan.dt, plan.record_every
    per = max(record_every, int(round(chunk / dt)) // record_every * record_every)
    identity = {"dt": float(dt), "method": method, "record_every": int(record_every), "fingerprint": fingerprint,
                "n_modules": model.n_modules, "model_fingerprint": model.fingerprint, "eelsim_version": __version__}
    ranges = _stop_ranges(model, gait, simulate_kwargs.get("actuators"))
    if ranges is not None:  # part of the run's identity, and of its results file (the energy books need them)
        identity["stop_ranges"] = ranges
    with writer_lock(path):
        return _run_locked(model, gait, path, identity, plan, per, duration, resume, progress, should_stop,
                           simulate_kwargs)


def _stop_ranges(model, driver, actuators):
    """The joint stops' ranges (sim.torque.stop_ranges) of a torque-driven run, else None."""
    if not is_controller(driver):
        return None
    from ..control.actuators import Actuators, stops_of
    from ..sim.torque import stop_ranges

    return stop_ranges(stops_of(model, (actuators or Actuators()).stops))


def _run_locked(model, gait, path, identity, plan, per, duration, resume, progress, should_stop, simulate_kwargs):
    total, dt, record_every, method = plan.nsteps, plan.dt, plan.record_every, identity["method"]
    ck = resume_checkpoint(path, identity, total, duration) if resume else None
    if resume and ck is None:
        log.warning("no checkpoint at %s: starting at t = 0", path)
    t0, state = (0.0, None) if ck is None or not ck.parts else (ck.last_time(), ck.final_state())
    if ck is None:
        ck = Checkpoint.create(path, identity)
    elif t0 > 0:
        log.info("resuming from %s at t = %g s", path, t0)
    done = ck.steps
    bar, tick = progress_bar(duration, t0) if progress is True else (None, progress or None)
    warned: set = set()
    writer, pending = ThreadPoolExecutor(1, "eelsim-checkpoint"), None  # appends each chunk while the next computes
    try:
        while done < total:
            m = min(per, total - done)
            with warnings.catch_warnings(record=True) as caught:  # a chunk's warnings once per run, not per chunk
                warnings.simplefilter("always")
                part = simulate(model, gait, m * dt, dt, method=method, record_every=record_every,
                                initial_state=state, start_step=done, progress=tick, **simulate_kwargs)
            for w in caught:
                key = (w.category, str(w.message).split("(")[0])
                if key not in warned:
                    warned.add(key)
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            done += m
            state = part.final_state
            # the whole torque-driven state now holds Θ, Θ̇: the initial ones were for the first chunk
            simulate_kwargs.pop("initial_theta", None), simulate_kwargs.pop("initial_theta_dot", None)
            if pending is not None:
                pending.result()  # the previous chunk is on disk (or its error is raised here)
            pending = writer.submit(ck.append, part, done)
            sig = should_stop() if should_stop is not None else None
            if sig:  # also after the last chunk: the caller stops before assembling (resume re-assembles)
                pending.result()
                raise Interrupted(sig, done)
        if pending is not None:
            pending.result()
    except BaseException as exc:
        finish_writes(writer, pending, exc)
        _keep_partial(ck, exc, dt)
        raise
    else:
        finish_writes(writer, pending, None)
    finally:
        if bar is not None:
            bar.close()
    return ck


def _keep_partial(ck, exc, dt) -> None:
    """A chunk that failed after its first step: its samples before the failing step (``exc.result``)
    become the checkpoint's last part, and ``exc.checkpoint`` the checkpoint, so the whole swim up to the
    failure can be assembled (:func:`eelsim.runs.swim.run_swim` writes it). A part that would hold no new
    sample (the chunk's first repeats the last part's) is not written."""
    part = getattr(exc, "result", None)
    if not isinstance(exc, Exception) or part is None:
        return
    try:
        if len(part.time) > (1 if ck.parts else 0):
            ck.append(part, int(round(float(part.time[-1]) / dt)))  # its steps: t = steps × dt from t = 0
        exc.checkpoint = ck
    except Exception:  # noqa: BLE001 — the swim's own error is what the user must see
        pass


def simulate_in_chunks(model, gait, duration: float, dt: float, checkpoint_path, *, chunk: float = 5.0,
                       resume: bool = False, method: str = "rk4", record_every: int = 1, fingerprint: str = "",
                       progress=False, **simulate_kwargs) -> SimulationResult:
    """:func:`eelsim.simulate` run chunk by chunk with a checkpoint after each chunk.

    Each chunk continues from the previous one (``initial_state=final_state``, ``start_step`` = the
    steps done, so its times are ``i dt`` of the single run); the first sample of a chunk repeats
    the last one of the previous chunk and is dropped. With RK4 the joined result equals one
    uninterrupted run bit for bit, for any dt. Adaptive methods restart at every chunk, so they agree
    only to their tolerance.

    Parameters
    ----------
    checkpoint_path : path   the checkpoint directory (``meta.json`` and one part per chunk). Without
        ``resume`` an earlier checkpoint there is discarded.
    chunk : float  simulated seconds per chunk (rounded to whole multiples of ``record_every`` steps).
    resume : bool  continue from the checkpoint at ``checkpoint_path`` if there is one (a version-1
        ``checkpoint.npz`` beside it is converted), else start at t = 0.
    fingerprint : str  identifies the run (model, gait, options); a checkpoint written with another
        fingerprint, dt, method, record_every or number of modules is refused.
    progress : bool or callable  as for :func:`eelsim.simulate`, but one bar for the whole run.
    **simulate_kwargs : rtol, atol of the adaptive methods, backend.

    Raises
    ------
    ValueError  bad arguments, or a checkpoint that does not belong to this run.
    """
    return run_in_chunks(model, gait, duration, dt, checkpoint_path, chunk=chunk, resume=resume, method=method,
                         record_every=record_every, fingerprint=fingerprint, progress=progress,
                         **simulate_kwargs).result()
