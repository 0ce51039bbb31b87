"""Compiled RK4 loop of a torque-driven swim under a built-in tracking controller (docs/control.md §6).

The loop of :mod:`eelsim.sim.torque` step for step — the same state y = [head (13), Θ (3n), Θ̇ (3n), c (m)],
the same stages at the same times, the same quaternion renormalisation — for ``PD`` and
``ComputedTorque`` tracking a packed gait (TravellingWave, GaitSum of them; optionally a
``TurnBias``), for the ``CPG`` (its oscillators integrated with the robot), and for ``Heading``
steering any of them; joint or motor output, with the actuators' limits and passive modules. Every
stage: the heading PID (:func:`_heading`), the reference (:func:`eelsim.fast.loop.gait_eval` or
:func:`_cpg`), the controller law, the actuators, then the forward dynamics
(:func:`eelsim.fast.forward.articulated`). The controller's state sits after Θ̇ in y, as in the
Python loop: [ψ̄₁, ψ̄₂, ∫e] of the heading PID, then the CPG's [φ (n), r (n), ṙ (n)]. Samples keep
what the Python side needs to assemble the result (:func:`eelsim.sim.torque` ``_assemble``).
Failures return a status; the caller re-runs the Python loop, which raises the exact error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..sim.state import MAX_JOINT_RATE, STATE_SIZE
from .cache import INLINE, JIT
from .fluid import fluid_full
from .forward import articulated, motor_jacobian, reflect_motors
from .kernels import (
    Work,
    composite_inertias,
    composite_stage,
    generalized_force,
    joint_terms,
    new_work,
    twists_biases,
    work_views,
)
from .layout import H_LEG, H_LEGS, H_N, H_X, LEG_WIDTH
from .loop import _ramp, check_state, gait_eval, head_rates, rk4_update
from .motors import motor_terms
from .spherical import inv3

__all__ = ["run_torque", "complete_samples", "step_time", "PD_LAW", "COMPUTED_TORQUE", "CPG_LAW", "CTL_SIZE",
           "HEADING", "CPG"]

PD_LAW, COMPUTED_TORQUE, CPG_LAW = 0, 1, 2
# ctl (float64): [law, motor output, has torque limit, has speed limit, Γmax (3), q̇max (3),
#                 turn offset, turn start, turn ramp,
#                 heading on, K_p, K_i, K_d, max offset, filter period, waypoint mode, target heading, waypoint (2),
#                 CPG frequency, CPG offset, coupling w, convergence a, CPG axis]
# cpar (float64, 2n − 1): the CPG's amplitudes R (n) and phase lags (n − 1)
CTL_SIZE = 28
HEADING, CPG = 13, 23  # the first slots of the heading PID's and the CPG's parameters in ctl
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
def _wrap(a):
    """a wrapped to (−π, π] (control.heading.wrap_angle; numba's float % floors as Python's)."""
    return math.pi - (math.pi - a) % (2 * math.pi)


@njit(**JIT)
def _heading(ctl, y, m0, dy):
    """Heading's PID (control.heading.Heading._pid): its three rates into dy[m0:m0 + 3]; returns δ."""
    h = HEADING
    f1, f2, integral = y[m0], y[m0 + 1], y[m0 + 2]
    tau_f = ctl[h + 5] / 2
    x, yq, z, w = y[3], y[4], y[5], y[6]  # control.base.nose_heading of the head quaternion
    yaw = math.atan2(-2.0 * (x * yq + w * z) + 0.0, -(1.0 - 2.0 * (yq * yq + z * z)))
    d1 = _wrap(yaw - f1) / tau_f
    d2 = (f1 - f2) / tau_f
    target = ctl[h + 7] if ctl[h + 6] == 0.0 else math.atan2(ctl[h + 9] - y[1], ctl[h + 8] - y[0])
    e = _wrap(target - f2)
    raw = ctl[h + 1] * e + ctl[h + 2] * integral - ctl[h + 3] * d2
    turn = min(max(raw, -ctl[h + 4]), ctl[h + 4])
    saturated = raw != turn and (raw > 0) == (e > 0)
    dy[m0], dy[m0 + 1], dy[m0 + 2] = d1, d2, 0.0 if saturated else e
    return -turn


@njit(**JIT)
def _cpg(ctl, cpar, y, c0, delta, thr, thdr, thddr, dy):
    """The CPG (control.cpg.CPG) at its state y[c0:c0 + 3n] = [φ, r, ṙ]: the setpoints Θ_ref, Θ̇_ref (Θ̈_ref = 0)
    on its axis, with the turn offset δ, and its rates [φ̇, ṙ, r̈] into dy[c0:c0 + 3n]."""
    n = thr.shape[0]
    g = CPG
    wgt, a, ax = ctl[g + 2], ctl[g + 3], int(ctl[g + 4])
    off = ctl[g + 1] + delta
    for j in range(n):  # φ̇_j = 2πf + the head-side pull, then the tail-side pull (CPG.phase_rates' order)
        dy[c0 + j] = 2 * np.pi * ctl[g]
    for j in range(1, n):
        dy[c0 + j] += wgt * y[c0 + n + j - 1] * math.sin(y[c0 + j - 1] - y[c0 + j] - cpar[n + j - 1])
    for j in range(n - 1):
        dy[c0 + j] += wgt * y[c0 + n + j + 1] * math.sin(y[c0 + j + 1] - y[c0 + j] + cpar[n + j])
    for j in range(n):
        phi, r, rd = y[c0 + j], y[c0 + n + j], y[c0 + 2 * n + j]
        for i in range(3):
            thr[j, i] = thdr[j, i] = thddr[j, i] = 0.0
        cph, sph = math.cos(phi), math.sin(phi)
        thr[j, ax] = r * cph + off
        thdr[j, ax] = rd * cph - r * sph * dy[c0 + j]
        dy[c0 + n + j] = rd
        dy[c0 + 2 * n + j] = a * (a / 4 * (cpar[j] - r) - rd)


@njit(**INLINE)
def _static_motor(H, j, t0, t1, t2):
    """H^{−T} τ of module j + 1: the motor torques that hold τ_Θ through the legs' statics."""
    hi = inv3((H[j, 0, 0], H[j, 0, 1], H[j, 0, 2], H[j, 1, 0], H[j, 1, 1], H[j, 1, 2], H[j, 2, 0], H[j, 2, 1],
                H[j, 2, 2]))
    return ((hi[0] * t0 + hi[3] * t1) + hi[6] * t2, (hi[1] * t0 + hi[4] * t1) + hi[7] * t2,
            (hi[2] * t0 + hi[5] * t1) + hi[8] * t2)


@njit(**JIT)
def _shared_inverse(buf, hdr, nu, th, thd, acc_cmd, quat, wk, wk2, zero):
    """Step i at Θ̈ = 0 into ``wk`` (what the forward dynamics of this stage reads), then the inverse
    dynamics at Θ̈_cmd into ``wk2`` from it: R, w, V_k and β_k do not depend on Θ̈ (the fluid's drag
    quadrature in β runs once), and γ_k(Θ̈) = c_k + [0; ^kΩ Θ̈] (5)–(7). ``zero`` (n, 3) is overwritten."""
    n = hdr[H_N]
    for j in range(n):
        for i in range(3):
            zero[j, i] = 0.0
    R = wk.R_child_parent
    joint_terms(th, thd, zero, R, wk.rel_omega, wk.rel_omega_dot)
    twists_biases(buf, hdr, nu, wk, quat)
    c, g, b = wk.gamma, wk2.gamma, wk2.betac
    for j in range(n):
        # ^kΩ = [[cφ cψ, sψ, 0], [−cφ sψ, cψ, 0], [sφ, 0, 1]] read off R's first column (forward._omega_inverse)
        cp = math.cos(th[j, 1])
        o00, o10, o20 = R[j, 0, 0], R[j, 1, 0], R[j, 2, 0]
        o01, o11 = -o10 / cp, o00 / cp
        a0, a1, a2 = acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2]
        for i in range(3):
            g[j, i] = c[j, i]
        g[j, 3] = c[j, 3] + (o00 * a0 + o01 * a1)
        g[j, 4] = c[j, 4] + (o10 * a0 + o11 * a1)
        g[j, 5] = c[j, 5] + (o20 * a0 + a2)
    for k in range(n + 1):
        for i in range(6):
            b[k, i] = wk.betac[k, i]
    inv = Work(R, wk.body_twists, g, wk.rel_omega, wk2.rel_omega_dot, wk.fluid_velocity_wrenches,
               wk2.body_accelerations, wk2.wrenches, b, wk2.Jc, wk2.L)
    composite_inertias(buf, hdr, inv)
    composite_stage(buf, hdr, inv, True)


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
def _stage(buf, hdr, waves, amps, X, ctl, cpar, kp, kd, passive, K, C, t, y, dy, w, first=False, recording=False):
    """ẏ at (t, y) into dy; the sample's quantities in the work arrays ``w``. ``first``: a step's first
    stage (the legs must reach Θ there, as in the Python loop); ``recording``: its sample is recorded
    (then :func:`_record`'s own pass of the legs is that check). Returns 0 or a failure code."""
    thr, thdr, thddr, cmd, app, tau, Mr, q, qd, qdd0, H, scratch, IA, pA, Dinv, u, thdd, Oi, acc_cmd, wk, wk2 = w
    n = hdr[H_N]
    th = y[_S:_S + 3 * n].reshape((n, 3))
    thd = y[_S + 3 * n:_S + 6 * n].reshape((n, 3))
    nu = y[7:13]
    quat = y[3:7]  # the head's attitude, for gravity (docs/model.md §21)
    c0, delta = _S + 6 * n, 0.0  # the controller's state; the turn offset a Heading asks for
    if ctl[HEADING] != 0.0:
        delta = _heading(ctl, y, c0, dy)
        c0 += 3
    if ctl[0] == CPG_LAW:
        _cpg(ctl, cpar, y, c0, delta, thr, thdr, thddr, dy)
    else:
        _reference(waves, amps, X, ctl, t, thr, thdr, thddr)
        if delta != 0.0:  # control.tracking.offset_reference: δ on every yaw setpoint (not its rates)
            for j in range(n):
                thr[j, 2] += delta
    motor = ctl[1] != 0.0
    if motor:  # q, q̇, q̈⁰ and H at this state (also refuses a pose the legs cannot reach)
        g0 = scratch[3]
        code = motor_jacobian(buf, hdr, th, thd, q, qd, qdd0, H, g0, recording)  # q: only for the sample
        if code != 0:
            return 10 + code
    elif first and not recording and hdr[H_LEGS] != 0:  # as the Python loop: the legs must reach Θ at every step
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
    ct = ctl[0] == COMPUTED_TORQUE
    if ct:
        for j in range(n):
            for i in range(3):
                acc_cmd[j, i] += thddr[j, i]
        _shared_inverse(buf, hdr, nu, th, thd, acc_cmd, quat, wk, wk2, scratch[2])
        for j in range(n):  # τ_Θ = Ωᵀ n_k of the inverse dynamics at Θ̈_cmd
            generalized_force(th, wk2.wrenches, j, cmd[j])
        if motor:  # its Γ = H^{−T} τ_Θ + I_a (H Θ̈_cmd) + Γ⁰ (docs/model.md §18), from this stage's legs
            ol = hdr[H_LEG]
            for j in range(n):
                s0, s1, s2 = _static_motor(H, j, cmd[j, 0], cmd[j, 1], cmd[j, 2])
                row = ol + LEG_WIDTH * j
                a0, a1, a2 = acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2]
                for i, s in enumerate((s0, s1, s2)):
                    cmd[j, i] = (s + buf[row + 17 + i] * (H[j, i, 0] * a0 + H[j, i, 1] * a1 + H[j, i, 2] * a2)
                                 + scratch[3][j, i])
    elif motor:  # PD through the legs' statics: Γ = H^{−T} τ
        for j in range(n):
            cmd[j, 0], cmd[j, 1], cmd[j, 2] = _static_motor(H, j, acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2])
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
    st = articulated(buf, hdr, nu, th, thd, tau, Mr, motor, wk, IA, pA, Dinv, u, thdd, Oi, quat, ct)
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
    for m in range(_S, y.shape[0]):  # Θ, Θ̇ and the controller's state
        if not math.isfinite(y[m]):
            return 1
    for m in range(_S + 3 * n, _S + 6 * n):
        if abs(y[m]) > MAX_JOINT_RATE:
            return 3
    return 0


@njit(**JIT)
def run_torque(buf, hdr, waves, amps, ctl, cpar, kp, kd, passive, K, C, y, t0, dt, s0, nsteps, rec_step, out_t,
               out_y, out_cmd, out_app, out_ref, out_fwd, out_gam, fail, defer):
    """RK4 steps 0 … nsteps (times t0 + (s0 + i) dt); y (13 + 6n + m,) updated in place. Sample r (at step
    rec_step[r]) stores t, y, the commanded and applied torques, Θ_ref, the forward dynamics' flat
    output (the layout of eelsim.dynamics.results.forward_layout) and the motor torques (the applied
    ones, or with a joint-output controller and legs those that deliver its τ_Θ, eelsim.fast.motors).
    With ``defer`` a sample leaves τ_Θ, the joint-output motor terms and the fluid wrenches' J^a V̇ to
    :func:`complete_samples` (a second thread runs it one chunk behind). Returns 0 or a failure code,
    with fail[0] the step."""
    n = hdr[H_N]
    X = buf[hdr[H_X]:hdr[H_X] + n + 1]
    size = y.shape[0]
    w = (np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
         np.empty((n, 3)), np.zeros((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
         np.empty((n, 3, 3)), np.empty((4, n, 3)), np.empty((n + 1, 6, 6)),
         np.empty((n + 1, 6)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 9)),
         np.empty((n, 3)), work_views(new_work(hdr), hdr), work_views(new_work(hdr), hdr))
    k1, k2, k3, k4, yt = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    h2, h6 = dt / 2, dt / 6
    r = 0
    for i in range(nsteps + 1):
        t = step_time(t0, s0 + i, dt)
        st = _check(y, n)
        if st != 0:
            fail[0] = i
            return st
        recording = r < rec_step.shape[0] and rec_step[r] == i
        st = _stage(buf, hdr, waves, amps, X, ctl, cpar, kp, kd, passive, K, C, t, y, k1, w, True, recording)
        if st != 0:
            fail[0] = i
            return 20 + st
        if recording:
            st = _record(buf, hdr, r, t, y, w, ctl[1] != 0.0, out_t, out_y, out_cmd, out_app, out_ref, out_fwd,
                         out_gam, defer)
            if st != 0:
                fail[0] = i
                return 20 + st
            r += 1
        if i == nsteps:
            break
        for m in range(size):
            yt[m] = y[m] + h2 * k1[m]
        st = _stage(buf, hdr, waves, amps, X, ctl, cpar, kp, kd, passive, K, C, t + dt / 2, yt, k2, w)
        for m in range(size):
            yt[m] = y[m] + h2 * k2[m]
        st = st or _stage(buf, hdr, waves, amps, X, ctl, cpar, kp, kd, passive, K, C, t + dt / 2, yt, k3, w)
        for m in range(size):
            yt[m] = y[m] + dt * k3[m]
        st = st or _stage(buf, hdr, waves, amps, X, ctl, cpar, kp, kd, passive, K, C, step_time(t0, s0 + i + 1, dt),
                          yt, k4, w)
        if st != 0:
            fail[0] = i
            return 20 + st
        rk4_update(y, k1, k2, k3, k4, h6)
    return 0


@njit(**JIT)
def _record(buf, hdr, r, t, y, w, motor, out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam, defer):
    thr, cmd, app, q, qd, qdd0, H, thdd, wk = w[0], w[3], w[4], w[7], w[8], w[9], w[10], w[16], w[19]
    n = hdr[H_N]
    out_t[r] = t
    for m in range(y.shape[0]):
        out_y[r, m] = y[m]
    for j in range(n):
        for i in range(3):
            out_cmd[r, j, i], out_app[r, j, i], out_ref[r, j, i] = cmd[j, i], app[j, i], thr[j, i]
    o = out_fwd[r]
    # the flat layout of forward_layout: Θ̈, V̇, f, q, q̇, q̈, V, f_e, τ_Θ
    a, b, c = 3 * n, 9 * n + 6, 15 * n + 6
    d, e = 24 * n + 6, 30 * n + 12
    for j in range(n):
        for i in range(3):
            o[3 * j + i] = thdd[j, i]
            if motor:  # q, q̇ and q̈ = H Θ̈ + q̈⁰ of this stage
                o[c + 3 * j + i] = q[j, i]
                o[c + 3 * n + 3 * j + i] = qd[j, i]
                o[c + 6 * n + 3 * j + i] = qdd0[j, i] + (H[j, i, 0] * thdd[j, 0] + H[j, i, 1] * thdd[j, 1]
                                                         + H[j, i, 2] * thdd[j, 2])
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
    return _complete(buf, hdr, r, out_y, out_fwd, out_gam, motor)


@njit(**JIT)
def complete_samples(buf, hdr, r0, r1, out_y, out_fwd, out_gam, motor):
    """:func:`_complete` of samples r0 … r1 − 1 (the second thread of a pipelined run); the first failure code."""
    for r in range(r0, r1):
        code = _complete(buf, hdr, r, out_y, out_fwd, out_gam, motor)
        if code != 0:
            return code
    return 0


@njit(**INLINE)
def _complete(buf, hdr, r, out_y, out_fwd, out_gam, motor):
    """The rest of sample r from what :func:`_record` stored: τ_Θ = Ωᵀ n_k, the fluid wrenches
    J^a V̇ + f'_e and, for a joint-output controller with legs, the motor terms of the joint motion and
    moments (as reference_motors). Returns 0 or 10 + the motor kernel's code."""
    n = hdr[H_N]
    o = out_fwd[r]
    a, b, c = 3 * n, 9 * n + 6, 15 * n + 6
    e, g = 30 * n + 12, 36 * n + 18
    th = out_y[r, _S:_S + 3 * n].reshape((n, 3))
    f = o[b:b + 6 * n].reshape((n, 6))
    for j in range(n):
        generalized_force(th, f, j, o[g + 3 * j:g + 3 * j + 3])
    fe = o[e:e + 6 * (n + 1)].reshape((n + 1, 6))
    fluid_full(buf, hdr, fe, o[a:a + 6 * (n + 1)].reshape((n + 1, 6)), fe)  # elementwise: in place is exact
    if not motor and hdr[H_LEGS] != 0:
        code = motor_terms(buf, hdr, th, out_y[r, _S + 3 * n:_S + 6 * n].reshape((n, 3)), o[:3 * n].reshape((n, 3)),
                           f[:, 3:], o[c:c + 3 * n].reshape((n, 3)), o[c + 3 * n:c + 6 * n].reshape((n, 3)),
                           o[c + 6 * n:c + 9 * n].reshape((n, 3)), out_gam[r])
        if code != 0:
            return 10 + code
    return 0
