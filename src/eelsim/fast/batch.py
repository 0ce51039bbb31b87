"""Many swims in one compiled call: gait and gain sweeps and robot families on all cores.

:func:`simulate_batch` runs B independent RK4 swims of robots with the same number of modules,
each under its own motion law (any built-in law) or its own built-in controller (torque-driven), in a
numba ``prange`` over the members (one compiled call, no Python in the loop, no pickling). Every
member is exactly the swim :func:`eelsim.simulate` computes for it (same kernel, bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
from numba.typed import List as TypedList

from ..control.primitives import Held
from ..core.validation import integer, real_array
from ..errors import SimulationDivergedError, SingularityError, WorkspaceError
from ..sim.options import check_memory, check_model, initial_state, is_controller, plan_run
from ..sim.reference import workspace_pre_check
from ..sim.resources import sample_bytes
from ..sim.results import BatchResult
from ..sim.state import check_state
from ..sim.torque import TorqueSystem, run_info
from .entry import explain_motor_failures, to_result
from .forward_entry import TORQUE_BACKEND
from .kernels.workspace import search
from .loops import prescribed as _loop
from .loops import samples as _ts
from .loops import torque as _tl
from .pack.laws import law_supported, pack_law, pad_laws
from .pack.model import packed, unsupported_reason
from .runtime import threads as _threads
from .tail import check_batch_tails, check_tails  # Lighthill's tail term: one warning if a tail backs up
from .torque_run import allocate, compiled_law, compiled_parts, pack_control, raise_failure, supported
from .torque_run import to_result as torque_result

__all__ = ["BatchResult", "simulate_batch"]


def _members(value):
    return list(value) if isinstance(value, (list, tuple)) else None


def simulate_batch(models, gaits, duration: float = 20.0, dt: float = 5e-3, *, record_every: int = 1,
                   initial_states=None, t0: float = 0.0, full: bool = False, errors: str = "raise",
                   threads: int | None = None, check_workspace: bool = True, actuators=None):
    """Simulate B swims at once, in parallel over the members.

    Parameters
    ----------
    models : EelModel or sequence of B EelModel  all with the same number of modules n and a fluid
        that the fast path supports (None, Morison, Kirchhoff or Lighthill); one model is shared by every member.
    gaits : driver or sequence of B drivers  any built-in motion law (TravellingWave, AsymmetricWave,
        JointOffset, SampledGait, GaitSum, GaitSequence, TurnBias), or any built-in controller the compiled
        torque loop runs (PD, ComputedTorque, CPG, Heading; as :func:`eelsim.simulate`, torque-driven);
        one driver is shared. All members are prescribed or all torque-driven, with one controller state
        size. B is the length of whichever argument is a sequence (models, gaits, actuators or a 2-D
        ``initial_states``; several: equal lengths).
    duration, dt, record_every, t0 : as :func:`eelsim.simulate` (RK4).
    initial_states : (13,) or (B, 13), optional  [p_0, q_0 (xyzw), v, ω]; default at rest.
    full : bool  False (default): a compact :class:`BatchResult` (head trajectories only, 4 arrays
        of (B, N, ·)). True: also ``BatchResult.results``, B :class:`~eelsim.SimulationResult`, each
        equal to ``eelsim.simulate(models[b], gaits[b], ...)`` (memory: about 5 kB per sample per
        member for n = 12).
    errors : "raise" (default) or "nan"  what a failing member does: raise its error
        (:class:`~eelsim.SimulationDivergedError`, or :class:`~eelsim.WorkspaceError` /
        :class:`~eelsim.SingularityError` for a gait that leaves a module's workspace) naming the
        member, or leave NaN in its samples and flag it in ``BatchResult.failed`` with the reason in
        ``BatchResult.reasons`` (compact results only). A refused gait never returns numbers.
    threads : int, optional  numba threads (default: all, ``numba.get_num_threads()``).
    check_workspace : bool  run :func:`eelsim.simulate`'s workspace pre-check once per distinct
        (model, gait) pair of legged members (default True; prescribed members only, as simulate).
    actuators : Actuators or sequence of B, optional  torque-driven members only: as :func:`eelsim.simulate`.

    Returns
    -------
    BatchResult
    """
    mlist, glist, alist = _members(models), _members(gaits), _members(actuators)
    states = None if initial_states is None else real_array("initial_states", initial_states,
                                                              "(13,) or (B, 13) states [p, q (xyzw), v, ω]")
    sizes = [len(x) for x in (mlist, glist, alist) if x is not None] + ([len(states)] if states is not None
                                                                and states.ndim == 2 else [])
    B = sizes[0] if sizes else 1
    if any(b != B for b in sizes):
        raise ValueError(f"models, gaits, actuators, initial_states: the sequences must have one length (members), "
                         f"got {sizes}")
    if B < 1:
        raise ValueError("models, gaits: expected at least one member, got an empty sequence")
    mlist = mlist if mlist is not None else [models] * B
    glist = glist if glist is not None else [gaits] * B
    alist = alist if alist is not None else [actuators] * B
    torque = [is_controller(g) for g in glist]
    if any(torque) and not all(torque):
        b = torque.index(not torque[0])
        raise ValueError(f"gaits[{b}]: members are all prescribed or all torque-driven; gaits[0] is "
                         f"{type(glist[0]).__name__}, gaits[{b}] {type(glist[b]).__name__}")
    if not torque[0]:
        for b, a in enumerate(alist):
            if a is not None:
                raise ValueError(f"actuators[{b}]: only for torque-driven members (a Controller as driver)")
    if errors not in ("raise", "nan"):
        raise ValueError(f"errors: expected 'raise' or 'nan', got {errors!r}")
    if full and errors == "nan":
        raise ValueError("errors: 'nan' is for compact results; use full=False or errors='raise'")
    if threads is not None:
        threads = integer("threads", threads, low=1)
    plan = plan_run(duration, dt, record_every=record_every, t0=t0)
    nsteps, y0 = plan.nsteps, plan.y0
    for b, m in enumerate(mlist):
        try:
            check_model(m)
        except TypeError as exc:
            raise TypeError(f"models[{b}]: {str(exc).split(': ', 1)[1]}") from None
    n = mlist[0].n_modules
    for b, (m, g) in enumerate(zip(mlist, glist, strict=True)):
        if m.n_modules != n:
            raise ValueError(f"models[{b}]: expected {n} modules like models[0], got {m.n_modules}")
        why = unsupported_reason(m)
        if why is not None:
            raise ValueError(f"models[{b}]: simulate_batch needs the fast path, which does not support {why}")
        if torque[0]:
            continue
        if not law_supported(g):
            raise ValueError(f"gaits[{b}]: simulate_batch compiles the built-in motion laws, got "
                             f"{type(g).__name__}; run eelsim.simulate for each member instead")
    if torque[0]:
        return _torque_batch(mlist, glist, alist, states, plan, full, errors, threads)
    Y = _initial_states(states, B, y0)
    pks, bufs, hdrs = _packed_models(mlist)
    refused = _workspace_refusals(mlist, glist, pks, plan, check_workspace, errors)
    ops, vals = pad_laws([pack_law(g, m) for m, g in zip(mlist, glist, strict=True)])
    rec = plan.records
    legs = any(p.has_legs for p in pks)
    per = sample_bytes(n, legs and bool(full)) if full else 8 * 20  # compact: the head's 20 values
    check_memory(len(rec), per, copies=B, hint="record fewer samples (record_every) or swim fewer members per call")
    out = _loop.allocate(n, len(rec), bool(full), legs and bool(full), batch=(B,))
    status, fail = np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64)
    with _threads.parallel_region(threads) as old:  # a fork-safe layer, one thread at a time on workqueue
        steps = _loop.Steps(float(t0), float(dt), 0, 0, nsteps + 1, nsteps, rec, np.zeros(1, dtype=np.int64),
                            2 if full else 0)
        _loop.run_batch((bufs, hdrs), (ops, vals), Y, steps, out, status, fail)
    failed = (status != 0) | np.array([r is not None for r in refused])
    if failed.any() and errors == "raise":
        b = int(np.flatnonzero(failed)[0])
        t = t0 + int(fail[b]) * dt
        try:
            check_state(t, Y[b])
        except SimulationDivergedError as exc:
            raise SimulationDivergedError(f"member {b}: {exc}", time=exc.time, quantity=exc.quantity,
                                          value=exc.value) from None
        raise SimulationDivergedError(f"member {b}: simulation diverged at t = {t:.6g} s", time=t, quantity="state")
    check_batch_tails(mlist, glist, t0 + rec * dt, out, failed)
    info = {"method": "rk4", "dt": dt, "backend": "fast", "threads": int(threads or old)}
    if full:
        results = []
        for b in range(B):
            ob = _loop.Records(*(a[b] for a in out))
            if pks[b].has_legs:
                explain_motor_failures(mlist[b], ob, len(rec))
            res = to_result(ob, pks[b].has_legs)
            res.info.update(info, gait="compiled", record_every=plan.record_every,
                            model_fingerprint=mlist[b].fingerprint)
            results.append(res)
        return _stacked(results, np.zeros(B, dtype=bool), (None,) * B, info)
    t_rec, Yr, acc = t0 + rec * dt, out.state, out.head_acceleration  # as the loop forms them (any member may fail)
    reasons = []
    for b in range(B):  # samples at and after the failing step are undefined
        if refused[b] is not None:
            Yr[b], acc[b] = math.nan, math.nan
            reasons.append(refused[b])
        elif failed[b]:
            _undefined_after(rec, fail[b], Yr[b], acc[b])
            reasons.append(f"simulation diverged at t = {t0 + int(fail[b]) * dt:.6g} s")
        else:
            reasons.append(None)
    return BatchResult(time=t_rec, head_position=Yr[..., :3], head_orientation=Yr[..., 3:7], head_twist=Yr[..., 7:13],
                       head_acceleration=acc, failed=failed, reasons=tuple(reasons), info=info)


def _packed_models(mlist):
    """The members' packed models, and their buffers (B, ·) (zero-padded) and headers (B, ·)."""
    pks = [packed(m) for m in mlist]
    bufs = np.zeros((len(pks), max(p.buf.size for p in pks)))
    for b, p in enumerate(pks):
        bufs[b, :p.buf.size] = p.buf
    return pks, bufs, np.ascontiguousarray([p.hdr for p in pks])


def _torque_batch(mlist, glist, alist, states, plan, full, errors, threads):
    """simulate_batch of torque-driven members: :func:`eelsim.fast.loops.torque.run_torque_batch`, each member
    the swim :func:`eelsim.simulate` computes for it (the same compiled loop, bit for bit)."""
    B, n = len(mlist), mlist[0].n_modules
    systems, ys, parts = [], [], []
    for b, (m, c, a) in enumerate(zip(mlist, glist, alist, strict=True)):
        try:
            s = TorqueSystem.build(m, c, a, **TORQUE_BACKEND)
            y = s.initial(plan.t0, None if states is None else states[b] if states.ndim == 2 else states)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"member {b}: {exc}") from None
        p = compiled_parts(c, m, s.m)
        if p is None:
            raise ValueError(f"gaits[{b}]: simulate_batch compiles the built-in controllers, got {type(c).__name__}"
                             f"{' with a model of another layout' if supported(c) else ''}; run "
                             "eelsim.simulate for each member instead")
        if b and len(y) != len(ys[0]):
            raise ValueError(f"gaits[{b}]: its state has {len(y)} values, gaits[0]'s {len(ys[0])}: members share "
                             "one state size (e.g. all steered by a Heading or none, all with joint stops or none)")
        systems.append(s)
        ys.append(y)
        parts.append(p)
    _, bufs, hdrs = _packed_models(mlist)
    ops, vals = pad_laws([compiled_law(p, m) for p, m in zip(parts, mlist, strict=True)])
    ctls = TypedList([pack_control(p, m, s.actuators) for p, m, s in zip(parts, mlist, systems, strict=True)])
    Y = np.ascontiguousarray(ys)
    rec = plan.records
    per = sample_bytes(n, True) + 8 * (5 * 3 * n + Y.shape[1] + 1) if full else 8 * (Y.shape[1] + 8)
    check_memory(len(rec), per, copies=B, hint="record fewer samples (record_every) or swim fewer members per call")
    out = allocate(n, len(rec), Y.shape[1], batch=(B,), compact=not full)
    status, fail = np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64)
    with _threads.parallel_region(threads) as old:
        steps = _tl.Steps(float(plan.t0), float(plan.dt), 0, 0, plan.nsteps + 1, plan.nsteps, rec,
                          np.zeros(1, dtype=np.int64), 2 if full else 0)
        _tl.run_torque_batch((bufs, hdrs), (ops, vals), ctls, Y, steps, out, status, fail)
    info = {"method": "rk4", "dt": plan.dt, "backend": "fast", "threads": int(threads or old)}
    reasons = []
    for b in range(B):
        reason = None
        if status[b] != 0:
            try:
                raise_failure(systems[b], plan, int(fail[b]), Y[b], int(status[b]))  # it replays from a copy
            except (SimulationDivergedError, WorkspaceError, SingularityError) as exc:
                if errors == "raise":
                    exc.args = (f"member {b}: {exc}",) + exc.args[1:]
                    raise
                reason = f"{type(exc).__name__}: {exc}"
        reasons.append(reason)
    failed = np.array([r is not None for r in reasons])
    if full:
        results = []
        for b in range(B):
            res = torque_result(mlist[b], _ts.Samples(*(x[b] for x in out)), systems[b].stops,
                                not isinstance(parts[b][0], Held))
            res.info.update(run_info(systems[b], plan, "compiled"), threads=info["threads"])
            results.append(res)
        check_tails(mlist, results[0].time, lambda b: results[b].body_twists[:, -1, 0], failed)
        return _stacked(results, failed, tuple(reasons), info)
    t_rec = plan.t0 + rec * plan.dt
    check_tails(mlist, t_rec, lambda b: out.fwd[b, :, 6], failed)  # the tail's u, kept by record_head
    Yr, acc = out.y[..., :13], out.fwd[..., :6]
    for b in np.flatnonzero(failed):
        _undefined_after(rec, fail[b], Yr[b], acc[b])
    return BatchResult(time=t_rec, head_position=Yr[..., :3], head_orientation=Yr[..., 3:7],
                       head_twist=Yr[..., 7:13], head_acceleration=acc, failed=failed, reasons=tuple(reasons),
                       info=info)


def _stacked(results, failed, reasons, info):
    """The BatchResult of full results: the members' head series stacked, and the results."""
    return BatchResult(time=results[0].time, head_position=np.stack([r.head_position for r in results]),
                       head_orientation=np.stack([r.head_orientation for r in results]),
                       head_twist=np.stack([r.head_twist for r in results]),
                       head_acceleration=np.stack([r.head_acceleration for r in results]),
                       failed=failed, reasons=reasons, info=info, results=tuple(results))


def _undefined_after(rec, step, state, acc):
    """NaN in a failed member's samples (N, ·) at and after its failing ``step`` (recorded steps ``rec``)."""
    k = int(np.searchsorted(rec, step))
    state[k:] = math.nan
    acc[k:] = math.nan


def _workspace_refusals(mlist, glist, pks, plan, check, errors):
    """Per member None or the one-line reason its gait is refused (raised at once with errors="raise")."""
    out, seen = [], {}
    for b, (m, g, pk) in enumerate(zip(mlist, glist, pks, strict=True)):
        if not (check and m.modules):
            out.append(None)
            continue
        key = (id(m), g)
        if key not in seen:
            try:
                workspace_pre_check(m, g, plan, True, search(pk))
                seen[key] = None
            except (WorkspaceError, SingularityError) as exc:
                if errors == "raise":
                    raise type(exc)(f"member {b}: {exc}", module=exc.module, leg=exc.leg, pose=exc.pose,
                                    time=exc.time) from None
                seen[key] = f"{type(exc).__name__}: {exc}"
        out.append(seen[key])
    return out


def _initial_states(initial_states, B, y0):
    if initial_states is None:
        return np.tile(y0, (B, 1))
    arr = initial_states
    if arr.shape == (13,):
        arr = np.tile(arr, (B, 1))
    if arr.shape != (B, 13):
        raise ValueError(f"initial_states: expected shape (13,) or ({B}, 13), got {arr.shape}")
    return np.ascontiguousarray([initial_state(row) for row in arr])
