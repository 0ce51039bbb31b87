"""Compiled RK4 loop of a torque-driven swim under a built-in tracking controller (docs/control.md §6).

The loop of :mod:`eelsim.sim.torque` step for step — the same state y = [head (13), Θ (3n), Θ̇ (3n)],
the same stages at the same times, the same quaternion renormalisation — for ``PD`` and
``ComputedTorque`` tracking a packed gait (TravellingWave, GaitSum of them; optionally a
``TurnBias``), joint or motor output, with the actuators' limits and passive modules. Every stage:
the gait (:func:`eelsim.fast.loop.gait_eval`), the controller law, the actuators, then the forward
dynamics (:func:`eelsim.fast.forward.articulated`). Samples keep what the Python side needs to
assemble the result (:func:`eelsim.sim.torque` ``_assemble``). Failures return a status; the caller
re-runs the Python loop, which raises the exact error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..sim.state import MAX_JOINT_RATE, STATE_SIZE
from .cache import JIT
from .fluid import fluid_full
from .forward import _inv3, articulated, motor_jacobian, reflect_motors
from .kernels import generalized_force, joint_stage, new_work, velocity_stage, work_views
from .layout import H_LEGS, H_N, H_X
from .loop import _ramp, check_state, gait_eval, head_rates, rk4_update
from .motors import motor_terms

__all__ = ["run_torque", "step_time", "PD_LAW", "COMPUTED_TORQUE"]

PD_LAW, COMPUTED_TORQUE = 0, 1
# ctl (float64): [law, motor output, has torque limit, has speed limit, Γmax (3), q̇max (3),
#                 turn offset, turn start, turn ramp]
_S = STATE_SIZE


@njit(**JIT)
def _reference(waves, amps, X, ctl, t, thr, thdr, thddr):
    gait_eval(waves, amps, X, t, thr, thdr, thddr)
    off = ctl[10]
    if off != 0.0:  # TurnBias: δ f(t − start) on every yaw (0 before the start)
        s = t - ctl[11]
        f, fd, fdd = (0.0, 0.0, 0.0) if s < 0.0 else _ramp(s, ctl[12])
        for j in range(thr.shape[0]):
            thr[j, 2] += off * f
            thdr[j, 2] += off * fd
            thddr[j, 2] += off * fdd


@njit(**JIT)
def _limit(cmd, speed, ctl, passive, out):
    """The actuators (control.actuators.Actuators.apply): passive modules unpowered, then the DC envelope."""
    n = cmd.shape[0]
    for j in range(n):
        for i in range(3):
            c = 0.0 if passive[j] else cmd[j, i]
            if ctl[2] != 0.0 or ctl[3] != 0.0:
                hi = ctl[4 + i] if ctl[2] != 0.0 else math.inf
                top, bottom = hi, hi
                if ctl[3] != 0.0:
                    drive = min(max(1.0 - abs(speed[j, i]) / ctl[7 + i], 0.0), 1.0)
                    cut = hi * drive if math.isfinite(hi) else (math.inf if drive > 0 else 0.0)
                    if speed[j, i] > 0:
                        top = cut
                    if speed[j, i] < 0:
                        bottom = cut
                c = min(max(c, -bottom), top)
            out[j, i] = c


@njit(**JIT)
def _stage(buf, hdr, waves, amps, X, ctl, kp, kd, passive, K, C, t, y, dy, w, first=False):
    """ẏ at (t, y) into dy; the sample's quantities in the work arrays ``w``. Returns 0 or a failure code."""
    (thr, thdr, thddr, cmd, app, tau, Mr, q, qd, qdd0, H, scratch, IA, Pa, pA, Dinv, u, thdd, Oi, acc_cmd,
     wk, wk2, small) = w
    n = hdr[H_N]
    th = y[_S:_S + 3 * n].reshape((n, 3))
    thd = y[_S + 3 * n:_S + 6 * n].reshape((n, 3))
    nu = y[7:13]
    quat = y[3:7]  # the head's attitude, for gravity (docs/model.md §21)
    _reference(waves, amps, X, ctl, t, thr, thdr, thddr)
    motor = ctl[1] != 0.0
    if motor:  # q, q̇, q̈⁰ and H at this state (also refuses a pose the legs cannot reach)
        g0 = scratch[3]
        code = motor_jacobian(buf, hdr, th, thd, q, qd, qdd0, H, g0)
        if code != 0:
            return 10 + code
    elif first and hdr[H_LEGS] != 0:  # as the Python loop: the legs must reach Θ at every step
        zero = acc_cmd  # zeroed just below anyway: Θ̈ = 0 and n = 0 for the reach check
        for j in range(n):
            for i in range(3):
                zero[j, i] = 0.0
        code = motor_terms(buf, hdr, th, thd, zero, zero, scratch[0], scratch[1], scratch[2], scratch[3])
        if code != 0:
            return 10 + code
    for j in range(n):
        for i in range(3):
            acc_cmd[j, i] = kp[j, i] * (thr[j, i] - th[j, i]) + kd[j, i] * (thdr[j, i] - thd[j, i])
    if ctl[0] == COMPUTED_TORQUE:
        for j in range(n):
            for i in range(3):
                acc_cmd[j, i] += thddr[j, i]
        joint_stage(buf, hdr, th, thd, acc_cmd, wk2)
        velocity_stage(buf, hdr, nu, wk2, True, quat)
        f = wk2.wrenches
        if motor:
            code = motor_terms(buf, hdr, th, thd, acc_cmd, f[:, 3:], scratch[0], scratch[1], scratch[2], cmd)
            if code != 0:
                return 10 + code
        else:
            for j in range(n):
                generalized_force(th, f, j, cmd[j])
    elif motor:  # PD through the legs' statics: Γ = H^{−T} τ
        for j in range(n):
            hi = _inv3((H[j, 0, 0], H[j, 0, 1], H[j, 0, 2], H[j, 1, 0], H[j, 1, 1], H[j, 1, 2], H[j, 2, 0], H[j, 2, 1],
                        H[j, 2, 2]))
            for i in range(3):  # (H⁻¹)ᵀ τ
                cmd[j, i] = (hi[i] * acc_cmd[j, 0] + hi[3 + i] * acc_cmd[j, 1]) + hi[6 + i] * acc_cmd[j, 2]
    else:
        for j in range(n):
            for i in range(3):
                cmd[j, i] = acc_cmd[j, i]
    _limit(cmd, qd if motor else thd, ctl, passive, app)
    for j in range(n):  # the passive springs act on the joints directly
        for i in range(3):
            tau[j, i] = -(K[i] * th[j, i] + C[i] * thd[j, i]) if passive[j] else 0.0
            if not motor:
                tau[j, i] += app[j, i]
    if motor:  # H and Γ⁰ from the start of the stage (the state has not changed since)
        reflect_motors(buf, hdr, app, scratch[3], H, tau, Mr)
    st = articulated(buf, hdr, nu, th, thd, tau, Mr, motor, wk, IA, Pa, pA, Dinv, u, thdd, Oi, small, quat)
    if st != 0:
        return st
    head_rates(y, wk.body_accelerations[0], dy)
    for j in range(n):
        for i in range(3):
            dy[_S + 3 * j + i] = thd[j, i]
            dy[_S + 3 * n + 3 * j + i] = thdd[j, i]
    return 0


@njit(cache=True, nogil=True, error_model="numpy")
def step_time(t0, k, dt):
    """t0 + k dt rounded as CPython computes it (no fused multiply-add: the fast-math kernels would
    contract it, and a step-like law then switches one step apart from the Python loop)."""
    return t0 + k * dt


@njit(**JIT)
def _check(y, n):
    """0, or 1 (non-finite), 2 (head speed), 3 (joint rate): as sim.torque.TorqueSystem.check."""
    st = check_state(y)
    if st != 0:
        return st
    for m in range(_S, _S + 6 * n):
        if not math.isfinite(y[m]):
            return 1
    for m in range(_S + 3 * n, _S + 6 * n):
        if abs(y[m]) > MAX_JOINT_RATE:
            return 3
    return 0


@njit(**JIT)
def run_torque(buf, hdr, waves, amps, ctl, kp, kd, passive, K, C, y, t0, dt, s0, nsteps, rec_step, out_t, out_y,
               out_cmd, out_app, out_ref, out_fwd, out_gam, fail):
    """RK4 steps 0 … nsteps (times t0 + (s0 + i) dt); y (13 + 6n,) updated in place. Sample r (at step
    rec_step[r]) stores t, y, the commanded and applied torques, Θ_ref, the forward dynamics' flat
    output (the layout of eelsim.dynamics.results.forward_layout) and the motor torques (the applied
    ones, or with a joint-output controller and legs those that deliver its τ_Θ, eelsim.fast.motors).
    Returns 0 or a failure code, with fail[0] the step."""
    n = hdr[H_N]
    X = buf[hdr[H_X]:hdr[H_X] + n + 1]
    size = y.shape[0]
    w = (np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
         np.empty((n, 3)), np.zeros((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
         np.empty((n, 3, 3)), np.empty((4, n, 3)), np.empty((n + 1, 6, 6)), np.empty((n + 1, 6, 6)),
         np.empty((n + 1, 6)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 9)),
         np.empty((n, 3)), work_views(new_work(hdr), hdr), work_views(new_work(hdr), hdr), np.empty(42))
    k1, k2, k3, k4, yt = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    h2, h6 = dt / 2, dt / 6
    r = 0
    for i in range(nsteps + 1):
        t = step_time(t0, s0 + i, dt)
        st = _check(y, n)
        if st != 0:
            fail[0] = i
            return st
        st = _stage(buf, hdr, waves, amps, X, ctl, kp, kd, passive, K, C, t, y, k1, w, True)
        if st != 0:
            fail[0] = i
            return 20 + st
        if r < rec_step.shape[0] and rec_step[r] == i:
            st = _record(buf, hdr, r, t, y, w, ctl[1] != 0.0, out_t, out_y, out_cmd, out_app, out_ref, out_fwd,
                         out_gam)
            if st != 0:
                fail[0] = i
                return 20 + st
            r += 1
        if i == nsteps:
            break
        for m in range(size):
            yt[m] = y[m] + h2 * k1[m]
        st = _stage(buf, hdr, waves, amps, X, ctl, kp, kd, passive, K, C, t + dt / 2, yt, k2, w)
        for m in range(size):
            yt[m] = y[m] + h2 * k2[m]
        st = st or _stage(buf, hdr, waves, amps, X, ctl, kp, kd, passive, K, C, t + dt / 2, yt, k3, w)
        for m in range(size):
            yt[m] = y[m] + dt * k3[m]
        st = st or _stage(buf, hdr, waves, amps, X, ctl, kp, kd, passive, K, C, step_time(t0, s0 + i + 1, dt), yt,
                          k4, w)
        if st != 0:
            fail[0] = i
            return 20 + st
        rk4_update(y, k1, k2, k3, k4, h6)
    return 0


@njit(**JIT)
def _record(buf, hdr, r, t, y, w, motor, out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam):
    thr, cmd, app, q, qd, qdd0, H, thdd, wk = w[0], w[3], w[4], w[7], w[8], w[9], w[10], w[17], w[20]
    n = hdr[H_N]
    out_t[r] = t
    for m in range(y.shape[0]):
        out_y[r, m] = y[m]
    for j in range(n):
        for i in range(3):
            out_cmd[r, j, i], out_app[r, j, i], out_ref[r, j, i] = cmd[j, i], app[j, i], thr[j, i]
    o = out_fwd[r]
    th = y[_S:_S + 3 * n].reshape((n, 3))
    # the flat layout of forward_layout: Θ̈, V̇, f, q, q̇, q̈, V, f_e, τ_Θ
    a, b, c = 3 * n, 9 * n + 6, 15 * n + 6
    d, e, g = 24 * n + 6, 30 * n + 12, 36 * n + 18
    for j in range(n):
        for i in range(3):
            o[3 * j + i] = thdd[j, i]
            if motor:  # q, q̇ and q̈ = H Θ̈ + q̈⁰ of this stage
                o[c + 3 * j + i] = q[j, i]
                o[c + 3 * n + 3 * j + i] = qd[j, i]
                o[c + 6 * n + 3 * j + i] = qdd0[j, i] + (H[j, i, 0] * thdd[j, 0] + H[j, i, 1] * thdd[j, 1]
                                                         + H[j, i, 2] * thdd[j, 2])
                out_gam[r, j, i] = app[j, i]
        f = wk.wrenches
        generalized_force(th, f, j, o[g + 3 * j:g + 3 * j + 3])
        for i in range(6):
            o[b + 6 * j + i] = f[j, i]
    if not motor and hdr[H_LEGS] != 0:  # the motor terms of the joint motion and moments (as reference_motors)
        code = motor_terms(buf, hdr, th, y[_S + 3 * n:_S + 6 * n].reshape((n, 3)), thdd, wk.wrenches[:, 3:],
                           o[c:c + 3 * n].reshape((n, 3)), o[c + 3 * n:c + 6 * n].reshape((n, 3)),
                           o[c + 6 * n:c + 9 * n].reshape((n, 3)), out_gam[r])
        if code != 0:
            return 10 + code
    fe = np.empty((n + 1, 6))
    fluid_full(buf, hdr, wk.fluid_velocity_wrenches, wk.body_accelerations, fe)
    for k in range(n + 1):
        for i in range(6):
            o[a + 6 * k + i] = wk.body_accelerations[k, i]
            o[d + 6 * k + i] = wk.body_twists[k, i]
            o[e + 6 * k + i] = fe[k, i]
    return 0
