"""Python entry points of the fast path, with the signatures, results and errors of the reference.

:func:`head_acceleration`, :func:`inverse_dynamics` and :func:`simulate` take the same arguments as
:mod:`eelsim.dynamics.passes` and :mod:`eelsim.sim.reference` and return the same types. Validation
costs less than the kernel: the compiled entry checks shapes and finiteness and returns a status
code; only when it fails does the readable check run, to raise the reference's error.
"""

from __future__ import annotations

import numpy as np

from ..core.validation import check_joint_arrays, check_out, joint_arrays
from ..dynamics.gravity import head_orientation_arg
from ..dynamics.passes import motor_terms as reference_motor_terms
from ..dynamics.results import InverseDynamicsResult
from ..errors import SimulationDivergedError
from ..sim.options import is_controller, prescribed_only
from ..sim.progress import progress_callback
from ..sim.reference import prepare
from ..sim.results import SimulationResult
from ..sim.rk4 import rk4
from ..sim.state import ORIENTATION, POSITION, TWIST, check_state
from ..sim.torque import simulate_torque
from .arrays import c_array as _c
from .arrays import packed_model as _packed_model
from .forward_entry import TORQUE_BACKEND, compiled_forward_kernel, forward_dynamics
from .kernels import passes as _k
from .kernels import workspace as _workspace
from .loops import prescribed as _loop
from .loops.pipeline import run_chunks
from .pack.laws import law_supported, pack_law
from .pack.model import PACKED, packed
from .runtime.threads import pipelined

__all__ = ["head_acceleration", "head_acceleration_packed", "compiled_head_acceleration", "inverse_dynamics",
           "forward_dynamics", "compiled_forward_kernel", "simulate", "run_rk4", "to_result", "explain_motor_failures",
           "PACKED"]

_KERNELS = {}  # entry kernels, compile-disabled after their first (canonical) compilation


def _kernel(name):
    """The compiled entry ``name``, compiled once for float64 C arrays; later calls with other types
    raise TypeError at once instead of compiling a new specialisation."""
    k = _KERNELS.get(name)
    if k is None:
        k = getattr(_k, name)
        if not k.signatures:  # first use in this process: compile (or load from the cache) on canonical types
            return None
        k.disable_compile()
        _KERNELS[name] = k
    return k


def _inputs(n, args, check):
    """The four dynamics arguments as float64 C arrays, or the reference's error for bad ones (shapes
    are always checked, since the kernels index by them; finiteness only with ``check``)."""
    arrs = check_joint_arrays(n, *args) if check else joint_arrays(n, *args)
    return tuple(_c(a) for a in arrs)


def _call(name, pk, args, extra, check):
    """The entry kernel on (buf, hdr, *args, *extra); arguments that are not float64 C arrays are
    converted (or refused with the reference's error) first."""
    k = _kernel(name)
    if k is not None:
        try:
            return k(pk.buf, pk.hdr, *args, *extra)
        except TypeError:
            pass
    return getattr(_k, name)(pk.buf, pk.hdr, *_inputs(pk.n, args, check), *extra)


def head_acceleration(model, head_twist, theta, theta_dot, theta_ddot, *, check=True, out=None,
                      head_orientation=None) -> np.ndarray:
    """:func:`eelsim.dynamics.passes.head_acceleration` by the compiled passes (same arguments, same result)."""
    if head_orientation is None:
        return head_acceleration_packed(_packed_model(model), head_twist, theta, theta_dot, theta_ddot, bool(check),
                                        out)
    pk = _packed_model(model)
    quat = _c(head_orientation_arg(head_orientation, check))
    if out is not None:
        check_out(out)
    res = np.empty(6)
    args = (head_twist, theta, theta_dot, theta_ddot)
    st = _call("head_acceleration_oriented_entry", pk, args, (quat, res), check)
    if st == 2 or (st == 3 and check):
        _inputs(pk.n, args, check)  # raises the reference's error
    if out is None:
        return res
    out[:] = res
    return out


_HA = None  # the compiled head-acceleration entry, once compiled for float64 C arrays


def head_acceleration_packed(pk, head_twist, theta, theta_dot, theta_ddot, check, out):
    """:func:`head_acceleration` of a packed model: the per-call path of :func:`eelsim.head_acceleration`."""
    given = out
    if given is not None:
        check_out(given)
    out = np.empty(6)  # a caller's out= is written only on success, as the reference does
    try:
        st = _HA(pk.buf, pk.hdr, head_twist, theta, theta_dot, theta_ddot, out)
    except TypeError:  # not yet compiled, or arguments that are not float64 C arrays
        st = _first_or_slow(pk, (head_twist, theta, theta_dot, theta_ddot), out, check)
    if st == 2 or (st == 3 and check):  # wrong shapes, or a non-finite result from non-finite inputs?
        _inputs(pk.n, (head_twist, theta, theta_dot, theta_ddot), check)  # raises the reference's error
    if given is None:
        return out
    given[:] = out
    return given


def _first_or_slow(pk, args, out, check):
    global _HA
    st = _call("head_acceleration_entry", pk, args, (out,), check)
    _HA = _kernel("head_acceleration_entry")
    return st


def compiled_head_acceleration():
    """The compiled entry ``(buf, hdr, nu, theta, theta_dot, theta_ddot, out) -> status`` once it
    is compiled in this process (None before): for callers that keep the per-call path to one frame;
    any status but 0 (or a TypeError for arrays of another type) means: call :func:`head_acceleration_packed`."""
    return _HA


def inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, *, time=None, check=True,
                     motors=True, head_orientation=None) -> InverseDynamicsResult:
    """:func:`eelsim.dynamics.passes.inverse_dynamics` by the compiled passes (same arguments, same result)."""
    pk = _packed_model(model)
    w = np.empty(pk.work_size)
    args = (head_twist, theta, theta_dot, theta_ddot)
    check, motors = bool(check), bool(motors)
    flags = (_k.CHECK if check else 0) | (_k.MOTORS if motors else 0)
    if head_orientation is None:  # the common entry: no attitude to unbox
        st = _call("inverse_dynamics_entry", pk, args, (w, flags), check)
    else:  # head = [q; ν], as the state's y[3:13]
        quat = _c(head_orientation_arg(head_orientation, check))
        nu, th, thd, thdd = _inputs(pk.n, args, check)
        st = _k.inverse_dynamics_oriented_entry(pk.buf, pk.hdr, np.concatenate((quat, nu)), th, thd, thdd, w, flags)
    if st == 2:
        _inputs(pk.n, args, check)  # raises the reference's error
    res = InverseDynamicsResult(w, pk.n, motors and pk.has_legs, "fast", pk.work_rows)
    if st >= 10:  # a module out of its workspace or singular: the reference raises its exact error
        th, thd, thdd = (np.asarray(a, dtype=float) for a in (theta, theta_dot, theta_ddot))
        mot = reference_motor_terms(model, th, thd, thdd, res.joint_moments, time)
        for view, value in zip((res.motor_angles, res.motor_rates, res.motor_accelerations, res.motor_torques), mot,
                               strict=True):
            view[:] = value  # not raised (rounding at a threshold): keep the reference's values
    return res


def workspace_search(model):
    """The compiled margin search of ``model``'s legs (see :func:`eelsim.robot.gait_check.check_gait`)."""
    return _workspace.search(packed(model))


def simulate(model, driver, duration: float = 20.0, dt: float = 5e-3, *, method: str = "rk4",
             record_every: int = 1, initial_state=None, t0: float = 0.0, rtol: float = 1e-9,
             atol: float = 1e-12, progress=False, check_workspace: bool = True,
             start_step: int = 0, actuators=None, initial_theta=None, initial_theta_dot=None) -> SimulationResult:
    """:func:`eelsim.simulate` on the compiled fast path (RK4 only; parameters, results and errors as
    the reference's)."""
    if is_controller(driver):
        if method != "rk4":
            raise ValueError(f"method: a torque-driven swim integrates with 'rk4' only, got {method!r}")
        _packed_model(model)
        return simulate_torque(model, driver, duration, dt, record_every=record_every, initial_state=initial_state,
                               t0=t0, progress=progress, start_step=start_step, actuators=actuators,
                               initial_theta=initial_theta, initial_theta_dot=initial_theta_dot,
                               backend=TORQUE_BACKEND)
    prescribed_only(actuators, initial_theta, initial_theta_dot)
    gait = driver
    if method != "rk4":
        raise ValueError(f"method: the fast path integrates with 'rk4' only, got {method!r}; use "
                         "backend='reference' (or 'auto') for the adaptive methods")
    pk = _packed_model(model)  # refuses a model it cannot run, before any work
    plan = prepare(model, gait, duration, dt, method, record_every, initial_state, t0, rtol, atol, start_step,
                   check_workspace, search=_workspace.search(pk) if pk.has_legs else None)
    bar, tick = progress_callback(progress, plan.nsteps * plan.dt)
    try:
        return run_rk4(model, gait, plan, tick)
    finally:
        if bar is not None:
            bar.close()


def run_rk4(model, gait, plan, tick=None) -> SimulationResult:
    """The RK4 run of a validated plan (:class:`eelsim.sim.options.RunPlan`) on the fast path.

    ``tick(seconds)`` is called after each chunk of steps with the simulated time it advanced.
    Step i runs at t0 + (start_step + i)·dt.
    """
    pk = packed(model)
    s0 = plan.start_step
    rec = plan.records + s0  # the loop counts steps globally: times round exactly as in one long run
    out = _loop.allocate(pk.n, len(rec), True, pk.has_legs)
    y = np.array(plan.y0, dtype=np.float64)
    fail, ptr = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    end = s0 + plan.nsteps
    if law_supported(gait):
        ops, vals = pack_law(gait, model)
        st = _run_compiled(pk, ops, vals, y, plan.t0, plan.dt, s0, end, rec, ptr, out, fail, tick)
        gait_kind = "compiled"
    else:
        ptr[0], st = _run_python_gait(model, gait, pk, plan, y, out, tick), 0
        gait_kind = "python"
    explain_motor_failures(model, out, int(ptr[0]))
    if st != 0:
        t = plan.t0 + int(fail[0]) * plan.dt
        check_state(t, y)  # raises the reference's SimulationDivergedError
        raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s", time=t, quantity="state")
    result = to_result(out, pk.has_legs)
    result.info.update(method="rk4", dt=plan.dt, backend="fast", gait=gait_kind, record_every=plan.record_every,
                       model_fingerprint=model.fingerprint)
    return result


def _run_compiled(pk, ops, vals, y, t0, dt, s0, nsteps, rec, ptr, out, fail, tick):
    """The compiled loop in chunks (:func:`eelsim.fast.loops.pipeline.run_chunks`); with two threads,
    a second thread adds the world poses and the motor terms to the samples one chunk behind the
    integration (``complete_records``), and first faults in fresh output memory."""
    pipeline = pipelined(len(rec))
    level = 1 if pipeline else 2  # 1: the loop stores the samples, the second thread completes them

    def advance(a, b, last):  # the loop's steps are global: s0 + a … s0 + b, its last one recorded
        st = _loop.run(pk.buf, pk.hdr, (ops, vals), y, _loop.Steps(t0, dt, 0, s0 + a, s0 + b + last, nsteps, rec, ptr,
                                                                    level), out, fail)
        return st, int(ptr[0])

    def complete(r0, r1):
        _loop.complete_records(pk.buf, pk.hdr, r0, r1, out)

    prefault = None if _loop.allocate.reused else (lambda: _populate(out[:9]))
    return run_chunks(nsteps - s0, dt, tick, advance, complete if pipeline else None, prefault)[0]


_MADV_POPULATE_WRITE = 23


def _populate(arrays):
    """Fault in the pages of the output arrays ahead of the loop, without writing to them.

    A fresh 100 MB result costs a page fault per page on first write (about 0.2 s in a VM); done
    here by the second thread, the loop does not wait for them. Linux ≥ 5.14 (madvise
    MADV_POPULATE_WRITE); elsewhere a no-op.
    """
    import ctypes
    import mmap
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        madvise = ctypes.CDLL(None, use_errno=True).madvise
    except (OSError, AttributeError):
        return
    page = mmap.PAGESIZE
    for a in arrays:
        if a.nbytes < 1 << 20:
            continue
        start = a.ctypes.data - a.ctypes.data % page
        madvise(ctypes.c_void_p(start), ctypes.c_size_t(a.nbytes + a.ctypes.data - start), _MADV_POPULATE_WRITE)


def _run_python_gait(model, gait, pk, plan, y, out, tick):
    """The Python RK4 (:func:`eelsim.sim.rk4.rk4`) around the compiled stage, for motion laws the loop
    cannot compile, from the state ``y``; the recorded steps go straight into ``out``. Returns how many
    were recorded (a diverged state raises the reference's SimulationDivergedError)."""
    n = pk.n
    wk = _k.work_views(_k.new_work(pk.hdr), pk.hdr)
    R0, tj = np.empty((3, 3)), np.full(1, np.nan)  # tj: unused by _loop.stage
    written = [0]

    def motion(t):
        m = gait.evaluate(t, model)
        arrs = tuple(_c(a) for a in m)
        # shapes guard the compiled code; NaN propagates as in the reference
        if any(a.shape != (n, 3) for a in arrs):
            check_joint_arrays(n, np.zeros(6), *m)
        return arrs

    def first(t, y, record):
        w, k = _loop.SwimWork(wk, _loop.Motion(*motion(t)), R0, tj), np.empty_like(y)
        _loop.stage(pk.buf, pk.hdr, y, w, k, record)
        if record:
            _loop.record(pk.buf, pk.hdr, written[0], t, y, w, 2, out)
            written[0] += 1
        return k, None

    def stage(t, y):
        k = np.empty_like(y)
        _loop.stage(pk.buf, pk.hdr, y, _loop.SwimWork(wk, _loop.Motion(*motion(t)), R0, tj), k, False)
        return k

    try:
        rk4(plan, y, first, stage, check_state, tick)
    except SimulationDivergedError:
        explain_motor_failures(model, out, written[0])  # a leg that failed before the divergence is first
        raise
    return written[0]


def explain_motor_failures(model, out, n_rec):
    """Re-run the reference motor terms at the first flagged sample: raises its exact error."""
    codes = out.motor_status
    if codes.size == 0:
        return
    for r in np.flatnonzero(codes[:n_rec]):
        q, qd, qdd, G = reference_motor_terms(model, out.theta[r], out.theta_dot[r], out.theta_ddot[r],
                                              out.wrenches[r][:, 3:], float(out.time[r]))
        # not raised (a rounding-level difference at a threshold): keep the reference values
        out.motor_angles[r], out.motor_rates[r], out.motor_accelerations[r], out.motor_torques[r] = q, qd, qdd, G


def to_result(out, legs: bool) -> SimulationResult:
    """A :class:`SimulationResult` viewing the arrays of ``out`` (:data:`eelsim.fast.loops.prescribed.Records`)."""
    Y = out.state
    motor = {name: getattr(out, name) if legs else None
             for name in ("motor_angles", "motor_rates", "motor_accelerations", "motor_torques")}
    return SimulationResult(
        time=out.time, head_position=Y[:, POSITION], head_orientation=Y[:, ORIENTATION], head_twist=Y[:, TWIST],
        head_acceleration=out.head_acceleration, theta=out.theta, theta_dot=out.theta_dot, theta_ddot=out.theta_ddot,
        wrenches=out.wrenches, fluid_wrenches=out.fluid_wrenches, body_twists=out.body_twists,
        body_positions=out.body_positions, body_rotations=out.body_rotations, **motor)
