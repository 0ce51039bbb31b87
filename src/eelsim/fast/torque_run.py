"""The Python side of the compiled torque-driven loop (:mod:`eelsim.fast.loops.torque`): which
controllers it runs, their packing, the chunks (for the progress bar) and the samples in the form
:func:`eelsim.sim.torque.simulate_torque` assembles."""

from __future__ import annotations

import numpy as np

from ..control.base import gains
from ..control.cpg import CPG
from ..control.heading import Heading
from ..control.tracking import PD, ComputedTorque, TurnBias
from ..dynamics.results import forward_layout
from ..robot.gait import AXES, TravellingWave
from ..sim.torque import assemble
from .loops import samples as _ts
from .loops import torque as _tl
from .loops.pipeline import run_chunks
from .pack.model import gait_supported, pack_gait, packed
from .runtime.threads import pipelined

__all__ = ["compiled_loop", "supported"]


def _parts(controller):
    """(law, inner controller, gait, turn (offset, start, ramp), Heading or None) of a supported controller,
    else None. Exact types: a subclass may change any method, so it runs the Python loop."""
    heading = None
    if type(controller) is Heading:
        heading, controller = controller, controller.inner
    if type(controller) is CPG:
        return _tl.CPG_LAW, controller, None, (0.0, 0.0, 0.0), heading
    if type(controller) is PD:
        law = _tl.PD_LAW
    elif type(controller) is ComputedTorque and controller.model is None:
        law = _tl.COMPUTED_TORQUE
    else:
        return None
    gait, turn = controller.gait, (0.0, 0.0, 0.0)
    if type(gait) is TurnBias:
        gait, turn = gait.gait, (gait.offset, gait.start, gait.ramp_time)
    return (law, controller, gait, turn, heading) if gait_supported(gait) else None


def supported(controller) -> bool:
    """Whether the compiled loop runs ``controller``: PD or ComputedTorque tracking a packed gait, the CPG,
    and Heading steering any of them."""
    return _parts(controller) is not None


def pack_control(parts, n, actuators) -> _tl.Control:
    """The :class:`eelsim.fast.loops.torque.Control` record of a supported controller (``parts`` of
    :func:`_parts`) on n modules under ``actuators`` (whose limits and springs are per-axis (3,) arrays
    already, control.actuators)."""
    law, inner, _, turn, heading = parts
    act, passive, zero3 = actuators, actuators.passive, np.zeros(3)
    kp, kd = (gains(f"{type(inner).__name__}.{k}", getattr(inner, k), n) for k in ("kp", "kd"))
    f = dict(law=int(law), motor_output=inner.output == "motor", kp=kp, kd=kd,
             torque_limited=act.torque_limit is not None,
             torque_limit=zero3 if act.torque_limit is None else np.asarray(act.torque_limit, dtype=np.float64),
             speed_limited=act.speed_limit is not None,
             speed_limit=zero3 if act.speed_limit is None else np.asarray(act.speed_limit, dtype=np.float64),
             passive=np.zeros(n, dtype=np.bool_) if passive is None else passive.mask(n),
             stiffness=zero3 if passive is None else np.asarray(passive.stiffness, dtype=np.float64),
             damping=zero3 if passive is None else np.asarray(passive.damping, dtype=np.float64),
             turn_offset=float(turn[0]), turn_start=float(turn[1]), turn_ramp=float(turn[2]),
             heading=False, heading_kp=0.0, heading_ki=0.0, heading_kd=0.0, heading_max_offset=0.0,
             heading_period=0.0, waypoint_mode=False, heading_target=0.0, waypoint=np.zeros(2),
             cpg_frequency=0.0, cpg_offset=0.0, cpg_coupling=0.0, cpg_convergence=0.0, cpg_axis=0,
             cpg_amplitudes=np.zeros(n), cpg_lags=np.zeros(1))
    if heading is not None:
        h = heading
        f.update(heading=True, heading_kp=float(h.kp), heading_ki=float(h.ki), heading_kd=float(h.kd),
                 heading_max_offset=float(h.max_offset), heading_period=float(h.period),
                 heading_target=0.0 if h.heading is None else float(h.heading))
        if h.waypoint is not None:
            f.update(waypoint_mode=True, waypoint=np.array(h.waypoint, dtype=np.float64))
    if law == _tl.CPG_LAW:
        d = inner.drive
        f.update(cpg_frequency=float(d.frequency), cpg_offset=float(d.offset), cpg_coupling=float(inner.coupling),
                 cpg_convergence=float(inner.convergence), cpg_axis=int(AXES[inner.axis]),
                 cpg_amplitudes=np.array(d.amplitudes(n), dtype=np.float64))
        if n > 1:
            f.update(cpg_lags=np.array(d.lags(n), dtype=np.float64))
    return _tl.Control(**f)


def compiled_loop(system, plan, y, tick):
    """The SimulationResult of the RK4 run of ``plan``, or None when the controller is not supported or
    the run fails (the Python loop then re-runs it and raises the exact error)."""
    parts = _parts(system.controller)
    model, n, act = system.model, system.n, system.actuators
    if parts is None or system.m != (3 if parts[4] is not None else 0) + (3 * n if parts[0] == _tl.CPG_LAW else 0):
        return None
    gait = parts[2]
    pk = packed(model)
    waves, amps = pack_gait(TravellingWave() if gait is None else gait, model)  # the CPG reads no gait
    ctl = pack_control(parts, n, act)
    motor = ctl.motor_output
    N = len(plan.records)
    out_t, out_y = np.empty(N), np.empty((N, len(y)))
    out_cmd, out_app, out_ref = np.empty((N, n, 3)), np.empty((N, n, 3)), np.empty((N, n, 3))
    out_fwd = np.empty((N, forward_layout(n)[1]))
    out_gam = np.full((N, n, 3), np.nan)
    out_pos, out_rot = np.empty((N, n + 1, 3)), np.empty((N, n + 1, 3, 3))
    y = np.array(y, dtype=float)
    if not _run(pk, waves, amps, ctl, y, plan, tick, motor,
                (out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam, out_pos, out_rot)):
        return None
    layout = forward_layout(n)[0]
    fields = {}
    for name, (o, rows, cols) in layout.items():  # the forward dynamics' series: views of the samples
        fields[name] = out_fwd[:, o:o + rows * cols].reshape(N, rows, cols)
    fields["head_acceleration"] = fields["body_accelerations"][:, 0]
    if model.modules:
        fields["motor_torques"] = out_gam
    else:
        for name in ("motor_angles", "motor_rates", "motor_accelerations"):
            del fields[name]
    return assemble(model, out_t, out_y, fields, out_cmd, out_app, out_ref, poses=(out_rot, out_pos))


def _run(pk, waves, amps, ctl, y, plan, tick, motor, outs):
    """The compiled loop over the plan, in chunks (:func:`eelsim.fast.loops.pipeline.run_chunks`: for the
    progress bar and, when :func:`eelsim.fast.runtime.threads.pipelined`, a second thread that completes
    the samples one chunk behind, as a prescribed swim's). False when the loop or a sample fails."""
    out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam, out_pos, out_rot = outs
    pipeline = pipelined(len(plan.records))
    records, fail, r0 = plan.records, np.zeros(1, dtype=np.int64), [0]

    def advance(a, b, last):
        rec = records[(records >= a) & ((records <= b) if last else (records < b))] - a
        sl = slice(r0[0], r0[0] + len(rec))
        st = _tl.run_torque(pk.buf, pk.hdr, waves, amps, ctl, y, plan.t0, plan.dt, plan.start_step + a, b - a, rec,
                            out_t[sl], out_y[sl], out_cmd[sl], out_app[sl], out_ref[sl], out_fwd[sl], out_gam[sl],
                            out_pos[sl], out_rot[sl], fail, pipeline)
        if st == 0:
            r0[0] += len(rec)
        return st, r0[0]

    def complete(r_a, r_b):
        return _ts.complete_samples(pk.buf, pk.hdr, r_a, r_b, out_y, out_fwd, out_gam, out_pos, out_rot, motor)

    st, code = run_chunks(plan.nsteps, plan.dt, tick, advance, complete if pipeline else None)
    return st == 0 and code == 0
