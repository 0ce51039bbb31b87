"""Python entry points of the compiled forward dynamics, and the compiled pieces of a torque-driven swim.

:func:`forward_dynamics` has the signature, result and errors of
:func:`eelsim.dynamics.forward.forward_dynamics`; :data:`TORQUE_BACKEND` hands the compiled forward
dynamics, legs, inverse dynamics, motor terms, head-state rate and the compiled loop of the built-in
controllers to :func:`eelsim.sim.torque.simulate_torque`.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.forward import articulated_body as reference_articulated_body
from ..dynamics.forward import forward_arguments
from ..dynamics.gravity import head_orientation_arg
from ..dynamics.passes import inverse_dynamics as reference_inverse_dynamics
from ..dynamics.passes import motor_terms as reference_motor_terms
from ..dynamics.results import ForwardDynamicsResult, InverseDynamicsResult
from ..mechanism.actuation import JointActuation, joint_actuation
from ..mechanism.geometry import geometry_arrays
from .arrays import c_array as _c
from .arrays import packed_model as _packed_model
from .kernels import articulated as _fwd
from .kernels import motors as _motors
from .kernels import passes as _k
from .loops import prescribed as _loop
from .pack.model import packed

__all__ = ["forward_dynamics", "compiled_forward", "compiled_forward_kernel", "compiled_actuation", "TORQUE_BACKEND"]


def forward_dynamics(model, head_twist, theta, theta_dot, tau=None, *, motor_torques=None, time=None,
                     check=True, head_orientation=None) -> ForwardDynamicsResult:
    """:func:`eelsim.dynamics.forward.forward_dynamics` by the compiled articulated-body passes (same
    arguments, same result to rounding; errors re-raised by the reference at the failing state).

    The compiled entry checks shapes and finiteness itself; only a refused call runs the readable
    checks, to raise their error."""
    pk = _packed_model(model)
    if tau is not None and motor_torques is not None or (motor_torques is not None and not pk.has_legs):
        forward_arguments(model, head_twist, theta, theta_dot, tau, motor_torques, check)  # raises
    quat = None if head_orientation is None else head_orientation_arg(head_orientation, check)
    try:
        return compiled_forward(model, pk, head_twist, theta, theta_dot, tau, motor_torques, time, bool(check), quat)
    except _BadInput:
        forward_arguments(model, head_twist, theta, theta_dot, tau, motor_torques, check)  # raises the error
        raise RuntimeError("internal: the compiled forward dynamics refused arguments the reference accepts") \
            from None


class _BadInput(Exception):
    pass


def compiled_forward(model, pk, head_twist, theta, theta_dot, tau, motor_torques, time=None, check=False, quat=None):
    """The compiled forward dynamics (``tau``, ``motor_torques``: (n, 3) or None; both may be given;
    ``quat`` the head quaternion (4,) or None for the identity); a failure (singularity, workspace)
    re-runs the reference to raise. Raises _BadInput for arguments the kernel refuses (shapes,
    non-finite with ``check``, or not float64 C arrays)."""
    n = pk.n
    z = pk.zero_rows
    motors = motor_torques is not None
    flat = np.empty(pk.forward_size)
    args = (head_twist, theta, theta_dot, z if tau is None else tau, motor_torques if motors else z)
    flags = int(motors) | (2 if check else 0)
    if quat is not None:  # the attitude's own entry (gravity, docs/model.md §21)
        try:
            conv = tuple(_c(a) for a in args)
        except (TypeError, ValueError):  # not numbers: the caller's checks say which
            raise _BadInput from None
        if conv[0].ndim != 1 or any(a.ndim != 2 for a in conv[1:]):
            raise _BadInput
        head = np.concatenate((_c(quat), conv[0]))  # [q; ν], as the state's y[3:13]
        st = _fwd.forward_oriented_entry(pk.buf, pk.hdr, head, *conv[1:], flags, flat)
        return _forward_result(model, st, flat, head_twist, theta, theta_dot, tau, motor_torques, time, quat)
    kernel = _FWD or _kernel_fwd()
    st = None
    if kernel is not None:
        try:
            st = kernel(pk.buf, pk.hdr, *args, flags, flat)
        except TypeError:  # not float64 C-contiguous writable arrays (Fortran order, read-only, lists, …)
            st = None
    if st is None:  # converted once (the first call in this process compiles on these canonical types)
        try:
            conv = tuple(_c(a) for a in args)
        except (TypeError, ValueError):  # not numbers: the caller's checks say which
            raise _BadInput from None
        if conv[0].ndim != 1 or any(a.ndim != 2 for a in conv[1:]):  # never compile another specialisation
            raise _BadInput
        st = (_FWD or _fwd.forward_entry)(pk.buf, pk.hdr, *conv, flags, flat)
        _kernel_fwd()
    if st == 0:  # the common case inline: a Python call costs this per-call path ≈0.2 µs
        return ForwardDynamicsResult(flat, n, None if tau is None else np.array(tau, dtype=float),
                                     np.array(motor_torques, dtype=float) if motors else None, "fast")
    return _forward_result(model, st, flat, head_twist, theta, theta_dot, tau, motor_torques, time, None)


def _forward_result(model, st, flat, head_twist, theta, theta_dot, tau, motor_torques, time, quat):
    """The ForwardDynamicsResult of the kernel's output ``flat`` and status ``st``."""
    if st == 3:
        raise _BadInput
    if st != 0:  # the reference raises the exact error (or, at a rounding threshold, returns its values)
        return reference_articulated_body(model, np.asarray(head_twist, dtype=float), np.asarray(theta, dtype=float),
                                          np.asarray(theta_dot, dtype=float), tau, motor_torques, time=time,
                                          head_orientation=quat)
    return ForwardDynamicsResult(flat, model.n_modules, None if tau is None else np.array(tau, dtype=float),
                                 None if motor_torques is None else np.array(motor_torques, dtype=float), "fast")


def compiled_actuation(model, theta, theta_dot, time=None) -> JointActuation:
    """:func:`eelsim.mechanism.actuation.joint_actuation` by the compiled motor kernel (the torque loop's
    legs); a failure re-runs the reference to raise its WorkspaceError or SingularityError."""
    pk = _packed_model(model)
    n = pk.n
    th, thd = _c(theta), _c(theta_dot)
    q, qd, qdd0, g0, H = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    if _fwd.motor_jacobian(pk.buf, pk.hdr, th, thd, pk.zero_rows, _motors.MotorOut(q, qd, qdd0, g0), H, True) != 0:
        return joint_actuation(model.modules, th, thd, time=time)
    Ia = geometry_arrays(model.modules, n).Ia
    return JointActuation(q, qd, H, qdd0, np.einsum("kji,kj,kjl->kil", H, Ia, H), np.einsum("kji,kj->ki", H, Ia * qdd0),
                          g0 - Ia * qdd0, Ia)


_FWD = None  # forward_entry once compiled for float64 C arrays


def compiled_forward_kernel():
    """The compiled entry ``(buf, hdr, nu, theta, theta_dot, tau, gamma, flags, out) -> status`` once it is
    compiled in this process (None before), for the per-call path of :func:`eelsim.forward_dynamics`;
    any status but 0 (or a TypeError for arrays of another type) means: call :func:`forward_dynamics`."""
    return _FWD


def _kernel_fwd():
    """forward_entry once compiled for float64 C arrays (then other types raise TypeError), else None."""
    global _FWD
    if _FWD is None:
        k = _fwd.forward_entry
        if not k.signatures:
            return None
        k.disable_compile()
        _FWD = k
    return _FWD


def _torque_forward(model, head_twist, theta, theta_dot, tau, motor_torques, time, actuation, head_orientation=None):
    quat = head_orientation if model.gravity != 0.0 else None  # at g = 0 the attitude is not read
    return compiled_forward(model, packed(model), head_twist, theta, theta_dot, tau, motor_torques, time,
                            quat=quat)


def _torque_inverse(model, head_twist, theta, theta_dot, theta_ddot, time, motors, head_orientation=None):
    """The compiled inverse dynamics (for ComputedTorque); a failing state re-runs the reference to raise."""
    pk = packed(model)
    w = np.empty(pk.work_size)
    args = (pk.buf, pk.hdr, _c(head_twist), _c(theta), _c(theta_dot), _c(theta_ddot))
    flags = _k.MOTORS if motors else 0
    if head_orientation is None or model.gravity == 0.0:  # the attitude is read only with gravity
        st = _k.inverse_dynamics_entry(*args, w, flags)
    else:  # head = [q; ν], as the state's y[3:13]
        head = np.concatenate((_c(head_orientation), args[2]))
        st = _k.inverse_dynamics_oriented_entry(args[0], args[1], head, *args[3:], w, flags)
    if st != 0:
        return reference_inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, time=time, check=False,
                                          motors=motors, head_orientation=head_orientation)
    return InverseDynamicsResult(w, pk.n, bool(motors) and pk.has_legs, "fast", pk.work_rows)


def _torque_motors(model, theta, theta_dot, theta_ddot, moments, time):
    pk = packed(model)
    n = pk.n
    out = [np.empty((n, 3)) for _ in range(4)]
    x = _motors.MotorIn(_c(theta), _c(theta_dot), _c(theta_ddot), _c(moments))
    if _motors.motor_terms(pk.buf, pk.hdr, x, _motors.MotorOut(*out)) != 0:
        return reference_motor_terms(model, theta, theta_dot, theta_ddot, moments, time)  # raises
    return tuple(out)


def _torque_rate(head, head_acceleration):
    dy = np.empty(13)
    _loop.head_rates(head, head_acceleration, dy)
    return dy


def _torque_loop(system, plan, y, tick):
    from .torque_run import compiled_loop

    return compiled_loop(system, plan, y, tick)


TORQUE_BACKEND = dict(forward=_torque_forward, actuation=compiled_actuation, inverse=_torque_inverse,
                      motors=_torque_motors, rate=_torque_rate, backend="fast", loop=_torque_loop)
"""The compiled forward dynamics and legs for :func:`eelsim.sim.torque.simulate_torque`, and its compiled
loop (:mod:`eelsim.fast.torque_run`) for the built-in controllers; any other controller runs the Python
RK4 loop around these pieces (≈25–60× a prescribed step)."""
