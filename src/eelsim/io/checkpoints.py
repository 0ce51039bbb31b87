"""Long runs in chunks with an atomic checkpoint after each chunk, and resuming from one.

:func:`simulate_in_chunks` runs :func:`eelsim.simulate` chunk by chunk; each chunk continues from the
previous one, so the joined result equals one uninterrupted run bit for bit (RK4, any dt).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..api import simulate
from ..core.validation import real_number
from ..sim.options import plan_run
from ..sim.progress import progress_bar
from ..sim.results import SERIES, SimulationResult
from .atomic import write_atomic

__all__ = ["simulate_in_chunks", "load_checkpoint"]

log = logging.getLogger(__name__)


def _concat(parts: list[SimulationResult]) -> SimulationResult:
    """Join chunk results; each chunk after the first repeats its predecessor's last sample."""
    if len(parts) == 1:
        return parts[0]
    kw = {}
    for name in SERIES:
        vals = [getattr(p, name) for p in parts]
        kw[name] = None if vals[0] is None else np.concatenate([vals[0]] + [v[1:] for v in vals[1:]])
    return SimulationResult(**kw, info=dict(parts[0].info))


def _save_checkpoint(path: Path, result: SimulationResult, meta: dict):
    arrays = result.series()
    arrays["_meta"] = np.array(json.dumps(meta))
    write_atomic(path.parent, {path.name: lambda fh: np.savez(fh, **arrays)})


def load_checkpoint(path) -> tuple[SimulationResult, dict]:
    """The partial result and the metadata (steps done, dt, method, fingerprint) of a checkpoint."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        meta = json.loads(str(arrays.pop("_meta")))
        kw = {name: arrays.get(name) for name in SERIES}
        result = SimulationResult(**kw, info={"method": meta["method"], "dt": meta["dt"]})
    except FileNotFoundError:
        raise
    except Exception as exc:
        raise ValueError(f"{path}: not a readable eelsim checkpoint ({exc})") from None
    return result, meta


def simulate_in_chunks(model, gait, duration: float, dt: float, checkpoint_path, *, chunk: float = 5.0,
                       resume: bool = False, method: str = "rk4", record_every: int = 1, fingerprint: str = "",
                       progress=False, **simulate_kwargs) -> SimulationResult:
    """:func:`eelsim.simulate` run chunk by chunk with an atomic checkpoint after each chunk.

    Each chunk continues from the previous one (``initial_state=final_state``, ``start_step`` = the
    steps done, so its times are ``i dt`` of the single run); the first sample of a chunk repeats
    the last one of the previous chunk and is dropped. With RK4 the joined result equals one
    uninterrupted run bit for bit, for any dt. Adaptive methods restart at every chunk, so they agree
    only to their tolerance.

    Parameters
    ----------
    checkpoint_path : path   where the checkpoint (.npz) is written after every chunk.
    chunk : float  simulated seconds per chunk (rounded to whole multiples of ``record_every`` steps).
    resume : bool  continue from ``checkpoint_path`` if it exists (else start at t = 0).
    fingerprint : str  identifies the run (model, gait, options); a checkpoint written with another
        fingerprint, dt, method or record_every is refused.
    progress : bool or callable  as for :func:`eelsim.simulate`, but one bar for the whole run.
    **simulate_kwargs : rtol, atol of the adaptive methods.

    Raises
    ------
    ValueError  bad arguments, or a checkpoint that does not belong to this run.
    """
    path = Path(checkpoint_path)
    chunk = real_number("chunk", chunk, low=0.0, strict=True, unit="s")
    plan = plan_run(duration, dt, method=method, record_every=record_every)  # the rules of simulate
    total, dt, record_every = plan.nsteps, plan.dt, plan.record_every
    per = max(record_every, int(round(chunk / dt)) // record_every * record_every)
    meta = {"dt": float(dt), "method": method, "record_every": int(record_every), "fingerprint": fingerprint,
            "n_modules": model.n_modules, "steps": 0}
    parts: list[SimulationResult] = []
    done, t0, state = 0, 0.0, None
    if resume and path.exists():
        previous, old = load_checkpoint(path)
        for key in ("dt", "method", "record_every", "fingerprint", "n_modules"):
            if old.get(key) != meta[key]:
                raise ValueError(f"{path}: the checkpoint was written by another run ({key} = {old.get(key)!r}, "
                                 f"this run has {meta[key]!r}); delete it or run without --resume")
        done = int(old["steps"])
        if done > total:
            raise ValueError(f"{path}: the checkpoint is at t = {previous.time[-1]:g} s, beyond the duration "
                             f"{duration:g} s")
        parts, t0, state = [previous], float(previous.time[-1]), previous.final_state
        log.info("resuming from %s at t = %g s", path, t0)
    elif resume:
        log.warning("no checkpoint at %s: starting at t = 0", path)
    bar, tick = progress_bar(duration, t0) if progress is True else (None, progress or None)
    try:
        while done < total:
            m = min(per, total - done)
            part = simulate(model, gait, m * dt, dt, method=method, record_every=record_every, initial_state=state,
                            start_step=done, progress=tick, **simulate_kwargs)
            parts = [_concat(parts + [part])]
            done += m
            t0, state = float(part.time[-1]), part.final_state
            _save_checkpoint(path, parts[0], {**meta, "steps": done})
    finally:
        if bar is not None:
            bar.close()
    return parts[0]
