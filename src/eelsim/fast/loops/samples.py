"""Samples of the compiled torque-driven loop (:mod:`eelsim.fast.loops.torque`): what a recorded step
stores from its first stage (:func:`record`), and the rest of each sample (:func:`complete_samples`, on
a second thread one chunk behind the loop when the run is pipelined): τ_Θ, the fluid wrenches' J^a V̇,
the bodies' world poses and the motor terms."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ...sim.state import STATE_SIZE
from ..kernels.fluid import fluid_full
from ..kernels.motors import MotorIn, MotorOut, motor_terms
from ..kernels.passes import joint_terms
from ..kernels.spherical import joint_torque_from_rotation
from ..pack.model import H_LEGS, H_N
from ..runtime.cache import INLINE, JIT, KERNEL
from .prescribed import world_poses

__all__ = ["record", "record_head", "completion_scratch", "complete_samples", "Samples"]

_S = STATE_SIZE

Samples = namedtuple("Samples", [
    "t", "y",  # (N,), (N, 13 + 6n + m) the sample times and states
    "cmd", "app", "ref",  # (N, n, 3) the commanded and applied torques, Θ_ref
    "fwd",  # (N, ·) the forward dynamics' flat output (dynamics.results.forward_layout)
    "gam",  # (N, n, 3) the motor torques
    "pos", "rot"])  # (N, n + 1, 3), (N, n + 1, 3, 3) the bodies' world poses
"""The recorded series of a compiled torque-driven swim, by name."""


@njit(**KERNEL)
def record(s, r, t, y, w, out, cs, defer):
    """Sample r of ``out`` (:data:`Samples`) from the work arrays ``w`` of the step's first stage
    (loops.torque._stage; ``s`` its loops.torque.Stage): t, y, the commanded and applied torques, Θ_ref and
    the forward dynamics' outputs; the rest with :func:`_complete` now, or later on the second thread with
    ``defer``."""
    buf, hdr, motor = s.buf, s.hdr, s.ctl.motor_output
    thr, cmd, app, thdd, wk = w.thr, w.cmd, w.app, w.ab.thdd, w.wk  # a loops.torque.TorqueWork
    out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam = out.t, out.y, out.cmd, out.app, out.ref, out.fwd, \
        out.gam
    n = hdr[H_N]
    out_t[r] = t
    for m in range(y.shape[0]):
        out_y[r, m] = y[m]
    for j in range(n):
        for i in range(3):
            out_cmd[r, j, i], out_app[r, j, i], out_ref[r, j, i] = cmd[j, i], app[j, i], thr[j, i]
    o = out_fwd[r]
    # the flat layout of forward_layout: Θ̈, V̇, f, q, q̇, q̈, V, f_e, τ_Θ
    a, b = 3 * n, 9 * n + 6
    d, e = 24 * n + 6, 30 * n + 12
    for j in range(n):
        for i in range(3):
            o[3 * j + i] = thdd[j, i]
            if motor:
                out_gam[r, j, i] = app[j, i]
        for i in range(6):
            o[b + 6 * j + i] = wk.wrenches[j, i]
    for k in range(n + 1):
        for i in range(6):
            o[a + 6 * k + i] = wk.body_accelerations[k, i]
            o[d + 6 * k + i] = wk.body_twists[k, i]
            o[e + 6 * k + i] = wk.fluid_velocity_wrenches[k, i]  # f'_e: J^a V̇ is added by _complete
    if defer:
        return 0
    return _complete(buf, hdr, r, out, motor, cs)


@njit(**KERNEL)
def record_head(r, t, y, wk, out):
    """Sample r of a compact batch result: t, the state y, the head's V̇_0 into out.fwd[r, :6] and the
    tail's axial speed u = V_n·x_n (Lighthill's tail check) into out.fwd[r, 6] (the batch allocates fwd
    (N, 7) for them), from the stage's work ``wk``."""
    out.t[r] = t
    for m in range(y.shape[0]):
        out.y[r, m] = y[m]
    for i in range(6):
        out.fwd[r, i] = wk.body_accelerations[0, i]
    out.fwd[r, 6] = wk.body_twists[wk.body_twists.shape[0] - 1, 0]
    return 0


@njit(**INLINE)
def completion_scratch(n):
    """The scratch of :func:`_complete`: Γ (n, 3), ^kR_{k−1} (n, 3, 3), w, ẇ (n, 3), R_w0 (3, 3) and the
    joints' sines and cosines (n, 4)."""
    return (np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((3, 3)),
            np.empty((n, 4)))


@njit(**JIT)
def complete_samples(buf, hdr, r0, r1, out, motor):
    """:func:`_complete` of samples r0 … r1 − 1 of ``out`` (:data:`Samples`; the second thread of a pipelined
    run); the first failure code."""
    cs = completion_scratch(hdr[H_N])
    for r in range(r0, r1):
        code = _complete(buf, hdr, r, out, motor, cs)
        if code != 0:
            return code
    return 0


@njit(**INLINE)
def _complete(buf, hdr, r, out, motor, cs):
    """The rest of sample r from what :func:`record` stored: τ_Θ = Ωᵀ n_k, the fluid wrenches
    J^a V̇ + f'_e, the bodies' world poses (as a prescribed swim's samples) and, with legs, the motor
    angles, rates and accelerations of the joint motion and the motor torques that deliver its moments
    (as reference_motors); a motor-output controller keeps its applied Γ (the torques then go to the
    scratch). ``cs``: :func:`completion_scratch`. Returns 0 or 10 + the motor kernel's code."""
    spare, Rk, wr, wdr, R0, trig = cs
    out_y, out_gam = out.y, out.gam
    n = hdr[H_N]
    o = out.fwd[r]
    a, b, c = 3 * n, 9 * n + 6, 15 * n + 6
    e, g = 30 * n + 12, 36 * n + 18
    th = out_y[r, _S:_S + 3 * n].reshape((n, 3))
    thd = out_y[r, _S + 3 * n:_S + 6 * n].reshape((n, 3))
    joint_terms(th, thd, o[:3 * n].reshape((n, 3)), Rk, wr, wdr, trig)  # ^kR_{k−1} of the sample (w, ẇ unused)
    f = o[b:b + 6 * n].reshape((n, 6))
    for j in range(n):
        joint_torque_from_rotation(Rk, trig[j, 2], f, j, o[g + 3 * j:g + 3 * j + 3])
    fe = o[e:e + 6 * (n + 1)].reshape((n + 1, 6))
    fluid_full(buf, hdr, fe, o[a:a + 6 * (n + 1)].reshape((n + 1, 6)), fe)  # elementwise: in place is exact
    world_poses(buf, hdr, out_y[r], Rk, R0, out.pos[r], out.rot[r])
    if hdr[H_LEGS] != 0:
        x = MotorIn(th, thd, o[:3 * n].reshape((n, 3)), f[:, 3:])
        y = MotorOut(o[c:c + 3 * n].reshape((n, 3)), o[c + 3 * n:c + 6 * n].reshape((n, 3)),
                     o[c + 6 * n:c + 9 * n].reshape((n, 3)), spare if motor else out_gam[r])
        code = motor_terms(buf, hdr, x, y)
        if code != 0:
            return 10 + code
    return 0
