"""The Python side of the compiled torque-driven loop (:mod:`eelsim.fast.loops.torque`): which
controllers it runs, their packing, the chunks (for the progress bar) and the samples in the form
:func:`eelsim.sim.torque.simulate_torque` assembles."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..control.actuators import STOP_DEPTH, stops_of
from ..control.primitives import Held, Oscillators, Steering, Tracking, compiled_controller
from ..dynamics.results import forward_layout
from ..errors import SimulationDivergedError, SingularityError, WorkspaceError
from ..sim.rk4 import rk4
from ..sim.torque import assemble, keep_partial
from .kernels.motors import OUT_OF_WORKSPACE
from .loops import samples as _ts
from .loops import torque as _tl
from .loops.pipeline import run_chunks
from .pack.laws import law_supported, no_law, pack_law
from .pack.model import packed, unsupported_reason
from .runtime.threads import pipelined

__all__ = ["compiled_loop", "compiled_parts", "compiled_law", "pack_control", "allocate", "to_result", "supported",
           "raise_failure"]


def _parts(controller):
    """(tracking or oscillators record, steering record or None) of a controller the compiled loop runs
    (:func:`eelsim.control.primitives.compiled_controller`: by its ``primitive`` hook), else None."""
    p = compiled_controller(controller)
    steer = None
    if isinstance(p, Steering):
        steer, p = p, p.inner
    if p is None or (isinstance(p, Tracking) and not law_supported(p.gait)) or (
            isinstance(p, Held) and (steer is not None or not law_supported(p.law))):
        return None
    return p, steer


def _own_model(tracking, model):
    """The computed torque's own model when the compiled loop can run it: the same modules at the same
    abscissae (the reference is one law on both), legs on both or neither, a fluid the fast path runs."""
    own = tracking.model
    if own is None or own is model:
        return None
    same = (own.n_modules == model.n_modules and np.array_equal(own.joint_positions, model.joint_positions)
            and bool(own.modules) == bool(model.modules) and unsupported_reason(own) is None)
    return own if same else False


def supported(controller) -> bool:
    """Whether the compiled loop runs ``controller``: PD or ComputedTorque tracking any built-in motion law,
    the CPG, and Heading steering any of them."""
    return _parts(controller) is not None


def pack_control(parts, model, actuators) -> _tl.Control:
    """The :class:`eelsim.fast.loops.torque.Control` record of a supported controller (``parts`` of
    :func:`_parts`) on ``model`` under ``actuators`` (whose limits and springs are per-axis (3,) arrays
    already, control.actuators)."""
    inner, steer = parts
    n = model.n_modules
    act, passive, zero3 = actuators, actuators.passive, np.zeros(3)
    cpg, held = isinstance(inner, Oscillators), isinstance(inner, Held)
    kp, kd = (np.zeros((n, 3)), np.zeros((n, 3))) if held else inner.gains(n)
    law = _tl.CPG_LAW if cpg else _tl.HELD_LAW if held else _tl.COMPUTED_TORQUE if inner.computed else _tl.PD_LAW
    own = None if cpg or held else _own_model(inner, model)
    pk = packed(own if own else model)
    f = dict(law=int(law), motor_output=inner.output == "motor", kp=kp, kd=kd, own_model=bool(own), ct_buf=pk.buf,
             ct_hdr=pk.hdr, ct_flat_size=pk.work_size if own else 1,
             torque_limited=act.torque_limit is not None,
             torque_limit=zero3 if act.torque_limit is None else np.asarray(act.torque_limit, dtype=np.float64),
             speed_limited=act.speed_limit is not None,
             speed_limit=zero3 if act.speed_limit is None else np.asarray(act.speed_limit, dtype=np.float64),
             passive=np.zeros(n, dtype=np.bool_) if passive is None else passive.mask(n),
             stiffness=zero3 if passive is None else np.asarray(passive.stiffness, dtype=np.float64),
             damping=zero3 if passive is None else np.asarray(passive.damping, dtype=np.float64),
             heading=False, heading_kp=0.0, heading_ki=0.0, heading_kd=0.0, heading_max_offset=0.0,
             heading_period=0.0, waypoint_mode=False, heading_target=0.0, waypoint=np.zeros(2),
             cpg_frequency=0.0, cpg_offset=0.0, cpg_coupling=0.0, cpg_convergence=0.0, cpg_axis=0,
             cpg_amplitudes=np.zeros(n), cpg_lags=np.zeros(1))
    stops = stops_of(model, act.stops)
    law = np.zeros((4, n, 3)) if stops is None else np.stack([stops.lo, stops.hi, stops.k, stops.c]).astype(np.float64)
    f.update(stops=stops is not None, stop_law=np.ascontiguousarray(law), stop_depth=STOP_DEPTH)
    if steer is not None:
        h = steer
        f.update(heading=True, heading_kp=float(h.kp), heading_ki=float(h.ki), heading_kd=float(h.kd),
                 heading_max_offset=float(h.max_offset), heading_period=float(h.period),
                 heading_target=float(h.heading))
        if h.waypoint is not None:
            f.update(waypoint_mode=True, waypoint=np.array(h.waypoint, dtype=np.float64))
    for name, default in _tl.OPTIONS.items():  # options travel by name (docs/control.md §6)
        f[name] = _field(getattr(inner, name)) if name in inner._fields else default
    if cpg:
        d = inner.drive
        f.update(cpg_frequency=float(d.frequency), cpg_offset=float(d.offset), cpg_coupling=float(inner.coupling),
                 cpg_convergence=float(inner.convergence), cpg_axis=int(inner.axis),
                 cpg_amplitudes=np.array(d.amplitudes(n), dtype=np.float64))
        if n > 1:
            f.update(cpg_lags=np.array(d.lags(n), dtype=np.float64))
    return _tl.Control(**f)


def _field(value):
    """A record value as the loop reads it: bool, int and float as they are, anything else a float64 array."""
    if isinstance(value, (bool, int, float)):
        return value
    return np.ascontiguousarray(value, dtype=np.float64)


def compiled_loop(system, plan, y, tick):
    """The SimulationResult of the RK4 run of ``plan``, or None when the controller is not supported. A
    failure raises from the loop's code (:func:`raise_failure`), without re-running the swim."""
    model, n, act = system.model, system.n, system.actuators
    parts = compiled_parts(system.controller, model, system.m)
    if parts is None:
        return None
    pk = packed(model)
    ops, vals = compiled_law(parts, model)
    ctl = pack_control(parts, model, act)
    tracks = not isinstance(parts[0], Held)
    motor = ctl.motor_output
    y = np.array(y, dtype=float)
    out = allocate(n, len(plan.records), len(y))
    code, step, r_fail, kept = _run(pk, ops, vals, ctl, y, plan, tick, motor, out)
    if code != 0:
        if r_fail is not None:  # a sample the second thread completed: replay its step from its state
            step, y = int(plan.records[r_fail]), out.y[r_fail]
        try:
            raise_failure(system, plan, step, y, code)
        except Exception as exc:
            keep_partial(exc, lambda: _partial(model, out, kept, system.stops, tracks))
            raise
    return to_result(model, out, system.stops, tracks)


def _partial(model, out, k, stops, tracks):
    """The SimulationResult of the first ``k`` (complete) samples of ``out``, or None if there are none."""
    if k == 0:
        return None
    part = to_result(model, _ts.Samples(*(x[:k].copy() for x in out)), stops, tracks)
    part.info["loop"] = "compiled"
    return part


def compiled_parts(controller, model, m):
    """:func:`_parts` of a controller whose swim (with m controller states) the compiled loop runs on
    ``model``, else None (a computed torque's own model of another layout runs the Python loop)."""
    parts = _parts(controller)
    if parts is None:
        return None
    cpg = isinstance(parts[0], Oscillators)
    if m != (3 if parts[1] is not None else 0) + (3 * model.n_modules if cpg else 0) or (
            isinstance(parts[0], Tracking) and _own_model(parts[0], model) is False):
        return None
    return parts


def compiled_law(parts, model):
    """The packed table (ops, vals) of the motion law the controller tracks (the CPG reads none)."""
    if isinstance(parts[0], Oscillators):
        return no_law(model.n_modules)
    return pack_law(parts[0].law if isinstance(parts[0], Held) else parts[0].gait, model)


def allocate(n, N, size, batch=(), compact=False):
    """The :data:`~eelsim.fast.loops.samples.Samples` of N samples of a state of ``size`` values (with a
    leading member axis ``batch``); ``compact``: only t, y, V̇_0 and the tail's speed (fwd (N, 7); a batch's
    head series, loops.samples.record_head)."""
    def a(*shape, fill=None):
        return np.empty(batch + shape) if fill is None else np.full(batch + shape, fill)

    if compact:
        return _ts.Samples(a(N), a(N, size), a(0, n, 3), a(0, n, 3), a(0, n, 3), a(N, 7), a(0, n, 3),
                           a(0, n + 1, 3), a(0, n + 1, 3, 3))
    return _ts.Samples(a(N), a(N, size), a(N, n, 3), a(N, n, 3), a(N, n, 3), a(N, forward_layout(n)[1]),
                       a(N, n, 3, fill=np.nan), a(N, n + 1, 3), a(N, n + 1, 3, 3))


def to_result(model, out, stops=None, tracks=True):
    """The SimulationResult of one swim's samples ``out`` (:func:`allocate`, not compact) under the joint
    ``stops`` (control.actuators.Stops) or none; ``tracks``: the controller has a reference (held torques
    have none: out.ref holds their values)."""
    n, N = model.n_modules, len(out.t)
    layout = forward_layout(n)[0]
    fields = {}
    for name, (o, rows, cols) in layout.items():  # the forward dynamics' series: views of the samples
        fields[name] = out.fwd[:, o:o + rows * cols].reshape(N, rows, cols)
    fields["head_acceleration"] = fields["body_accelerations"][:, 0]
    if model.modules:
        fields["motor_torques"] = out.gam
    else:
        for name in ("motor_angles", "motor_rates", "motor_accelerations"):
            del fields[name]
    return assemble(model, out.t, out.y, fields, out.cmd, out.app, out.ref if tracks else None,
                    poses=(out.rot, out.pos), stops=stops)


def _run(pk, ops, vals, ctl, y, plan, tick, motor, out):
    """The compiled loop over the plan, in chunks (:func:`eelsim.fast.loops.pipeline.run_chunks`: for the
    progress bar and, when :func:`eelsim.fast.runtime.threads.pipelined`, a second thread that completes
    the samples one chunk behind, as a prescribed swim's). Returns (code, step, sample): 0 when the run
    completed; else the failure code, and the step (from the plan's start) whose state ``y`` holds, or the
    first sample whose completion failed (then ``y`` is past it); and how many samples (from the first) are
    complete and before the failing step."""
    pipeline = pipelined(len(plan.records))
    records, fail, r0, at = plan.records, np.zeros(1, dtype=np.int64), [0], [0]

    def advance(a, b, last):
        at[0] = a
        rec = records[(records >= a) & ((records <= b) if last else (records < b))] - a
        sl = slice(r0[0], r0[0] + len(rec))
        steps = _tl.Steps(plan.t0, plan.dt, plan.start_step + a, 0, b - a + 1, b - a, rec, np.zeros(1, dtype=np.int64),
                          1 if pipeline else 2)
        st = _tl.run_torque(pk.buf, pk.hdr, (ops, vals), ctl, y, steps, _ts.Samples(*(x[sl] for x in out)), fail)
        if st == 0:
            r0[0] += len(rec)
        return st, r0[0]

    def complete(r_a, r_b):
        return _ts.complete_samples(pk.buf, pk.hdr, r_a, r_b, out, motor)

    st, code = run_chunks(plan.nsteps, plan.dt, tick, advance, complete if pipeline else None)
    if st != 0:
        step = at[0] + int(fail[0])
        kept = int(np.searchsorted(records, step))  # the samples of the steps before the failing one
        if pipeline and kept > r0[0]:  # stored by the failing chunk, not completed by the second thread
            complete(r0[0], kept)
        return st, step, None, kept
    if code != 0:
        saved = out.fwd.copy()  # completing a sample again is not idempotent (the fluid wrenches add in place)
        r = next(r for r in range(len(records)) if complete(r, r + 1) != 0)
        out.fwd[:] = saved
        return code, None, r, r
    return 0, None, None, len(records)


def raise_failure(system, plan, step, y, code):
    """Raise the error of the compiled loop's failure ``code`` at ``step`` (state ``y``): that one step
    replayed by the Python loop (the reference's exact message and data), or, if rounding lets it pass
    there, an error built from the code itself; the compiled loop's decision stands either way."""
    sub = replace(plan, y0=y, nsteps=0 if step >= plan.nsteps else 1, start_step=plan.start_step + step,
                  records=np.array([0]))
    t = plan.t0 + (plan.start_step + step) * plan.dt
    rk4(sub, np.array(y), lambda t, y, record: system.evaluate(t, y, record=record, legs_check=True),
        lambda t, y: system.evaluate(t, y)[0], system.check)
    # codes: 1–3 the state check; 20 + the stage's (1 head inertia, 2 RPY singularity, 10 + a leg code);
    # 10 + a leg code from a sample's completion
    leg = code - 30 if code >= 30 else code - 10 if 10 <= code < 20 else None
    if code in (1, 2, 3, 21):
        what = {1: "state", 2: "head speed", 3: "theta_dot", 21: "head articulated inertia"}[code]
        raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s: {what}", time=t, quantity=what)
    if leg == OUT_OF_WORKSPACE:
        raise WorkspaceError(f"a module left its legs' workspace in the step from t = {t:.6g} s", time=t)
    raise SingularityError(f"a module reached a singular pose in the step from t = {t:.6g} s", time=t)
