"""Compiled RK4 loop of a torque-driven swim under a built-in tracking controller (docs/control.md §6).

The loop of :mod:`eelsim.sim.torque` step for step — the same state y = [head (13), Θ (3n), Θ̇ (3n), c (m)],
the same stages at the same times, the same quaternion renormalisation — for ``PD`` and ``ComputedTorque``
tracking any built-in motion law (its table, :mod:`eelsim.fast.pack.laws`), for the ``CPG`` (its oscillators
integrated with the robot), and for ``Heading`` steering any of them; joint or motor output, with the
actuators' limits and passive modules. Every stage: the heading PID
(:func:`eelsim.fast.kernels.control.heading_pid`), the reference (:func:`eelsim.fast.kernels.laws.law_eval` or
:func:`eelsim.fast.kernels.control.cpg`), the controller law, the actuators, then the forward dynamics
(:func:`eelsim.fast.kernels.articulated.articulated`). The controller's state sits after Θ̇ in y, as in the
Python loop: [ψ̄₁, ψ̄₂, ∫e] of the heading PID, then the CPG's [φ (n), r (n), ṙ (n)]. Samples
(:mod:`eelsim.fast.loops.samples`) keep what :func:`eelsim.sim.torque.assemble` needs for the result. Failures
return a code, from which :func:`eelsim.fast.torque_run.raise_failure` raises the error.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ...sim.state import MAX_JOINT_RATE, STATE_SIZE
from ..kernels.articulated import articulated, motor_jacobian, reflect_motors
from ..kernels.control import cpg, heading_pid, limit
from ..kernels.laws import law_eval, new_law
from ..kernels.motors import LANE_SCRATCH, lean_motors, legs_rate_map
from ..kernels.passes import (
    Work,
    composite_inertias,
    composite_stage,
    extra_views,
    inverse_dynamics_oriented_entry,
    joint_terms,
    new_work,
    twists_biases,
    work_groups,
    work_views,
)
from ..kernels.spherical import joint_torque_from_rotation
from ..pack.model import H_LEG, H_LEGS, H_N, LEG_IA, LEG_WIDTH
from ..runtime.cache import INLINE, JIT, KERNEL, OFF, ON, ZERO
from .prescribed import check_state, rk4_update, state_rates
from .samples import completion_scratch, record

__all__ = ["run_torque", "step_time", "PD_LAW", "COMPUTED_TORQUE", "CPG_LAW", "Control", "CONTROL_FIELDS",
           "TorqueWork"]

PD_LAW, COMPUTED_TORQUE, CPG_LAW = 0, 1, 2
CONTROL_FIELDS = (
    "law",  # int: PD_LAW, COMPUTED_TORQUE or CPG_LAW
    "motor_output",  # bool: the command is the motors' Γ (else the joints' τ_Θ)
    "kp", "kd",  # (n, 3) gains of the PD (the inner controller's)
    "torque_limited", "torque_limit",  # bool, (3,) Γmax per axis (control.actuators.Actuators)
    "speed_limited", "speed_limit",  # bool, (3,) q̇max per axis (the DC motor's envelope)
    "passive", "stiffness", "damping",  # (n,) bool: unpowered modules; (3,), (3,) their springs and dampers
    "heading",  # bool: a Heading PID steers the inner controller
    "heading_kp", "heading_ki", "heading_kd", "heading_max_offset", "heading_period",
    "waypoint_mode", "heading_target", "waypoint",  # bool, float, (2,): steer to a point, else to a heading
    "cpg_frequency", "cpg_offset", "cpg_coupling", "cpg_convergence", "cpg_axis",  # CPG (control.cpg.CPG)
    "cpg_amplitudes", "cpg_lags",  # (n,) R, (max(n − 1, 1),) phase lags
    "own_model", "ct_buf", "ct_hdr", "ct_flat_size",  # a computed torque's own model: bool, packed, work size
    "kv",  # (3,) the PD's velocity feed-forward K_v Θ̇_ref (control.tracking.PD)
)
Control = namedtuple("Control", CONTROL_FIELDS)
OPTIONS: dict = {"kv": np.zeros(3)}
"""Control fields a controller's primitive record may set by name (eelsim.control.primitives), with the
value the loop reads when the record does not: one new option is its field here, its use in the stage,
and its field on the record."""
TorqueWork = namedtuple("TorqueWork", [
    "thr", "thdr", "thddr",  # (n, 3) the reference Θ_ref, Θ̇_ref, Θ̈_ref
    "cmd", "app", "tau", "Mr",  # (n, 3) commanded and applied torques, τ_Θ; (n, 3, 3) reflected rotor inertia
    "q", "qd", "qdd0", "H",  # (n, 3) motor angles, rates, q̈ at Θ̈ = 0; (n, 3, 3) the legs' rate map
    "scratch",  # (4, n, 3): [0] τ_cmd of a motor-output computed torque, [3] Γ⁰
    "IA", "pA", "Dinv", "u", "thdd", "Oi",  # the articulated-body pass and its Θ̈, ^kΩ⁻¹
    "acc_cmd",  # (n, 3) the PD's (or computed torque's) commanded Θ̈
    "wk", "wk2",  # the passes' work (kernels.passes.Work): this stage's, and the inverse dynamics at Θ̈_cmd
    "trig", "R0", "lanes",  # (n, 4) cos/sin of θ, φ; (3, 3) scratch; the legs' SIMD lane scratch
    "ct_flat"])  # the inverse-dynamics work of a computed torque's own model (control.ct_hdr)
"""The work arrays of one compiled torque-driven swim, allocated once by :func:`run_torque`."""
"""The controller of a compiled torque-driven swim (packed by :func:`eelsim.fast.torque_run.pack_control`)."""
_S = STATE_SIZE


@njit(**INLINE)
def _static_motor(H, j, t0, t1, t2):
    """H^{−T} τ of module j + 1: the motor torques that hold τ_Θ through the legs' statics. H's third row
    is (1, 0, 0) (the roll motor turns the module: motors._set_rate_map), so Hᵀ x = τ is the 2×2 system of
    its last two rows for x_0, x_1, then x_2 = τ_0 − H_00 x_0 − H_10 x_1."""
    a, b, c, d = H[j, 0, 1], H[j, 1, 1], H[j, 0, 2], H[j, 1, 2]
    det = a * d - b * c
    x0 = (d * t1 - b * t2) / det
    x1 = (a * t2 - c * t1) / det
    return x0, x1, t0 - H[j, 0, 0] * x0 - H[j, 1, 0] * x1


@njit(**KERNEL)
def _shared_inverse(buf, hdr, nu, trig, acc_cmd, quat, wk, wk2):
    """Step i at Θ̈ = 0 into ``wk`` (what the forward dynamics of this stage reads; the joint terms are
    there already), then the inverse dynamics at Θ̈_cmd into ``wk2`` from it: R, w, V_k and β_k do not
    depend on Θ̈ (the fluid's drag quadrature in β runs once), and γ_k(Θ̈) = c_k + [0; ^kΩ Θ̈] (5)–(7)."""
    n = hdr[H_N]
    R = wk.R_child_parent
    twists_biases(buf, hdr, nu, wk, quat)
    c, g, b = wk.gamma, wk2.gamma, wk2.betac
    for j in range(n):
        # ^kΩ = [[cφ cψ, sψ, 0], [−cφ sψ, cψ, 0], [sφ, 0, 1]] read off R's first column (forward._omega_inverse)
        cp = trig[j, 2]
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


@njit(**KERNEL)
def _own_inverse(ctl, nu, th, thd, acc_cmd, quat, flat, motor, cmd, tcmd):
    """A computed torque with a model of its own (control.tracking.ComputedTorque.torques): that model's
    inverse dynamics at Θ̈_cmd gives the command, τ_Θ, or with motor output its Γ (its legs, rotors and
    friction) with τ_Θ into ``tcmd``. Returns 0, 1 (its J^c_0 not SPD) or 10 + a leg code."""
    hdr = ctl.ct_hdr
    st = inverse_dynamics_oriented_entry(ctl.ct_buf, hdr, nu, th, thd, acc_cmd, quat, flat, OFF, motor)
    if st != 0:
        return st
    ex = extra_views(work_groups(flat, hdr), hdr)
    for j in range(th.shape[0]):
        for i in range(3):
            tcmd[j, i] = ex.generalized_forces[j, i]
            cmd[j, i] = ex.motor_torques[j, i] if motor else tcmd[j, i]
    return 0


@njit(**KERNEL)
def _stage(buf, hdr, law, ctl, lean, t, y, dy, w, first, recording):
    """ẏ at (t, y) into dy; the sample's quantities in the work arrays ``w``. ``first``: a step's first
    stage (the legs must reach Θ there, as in the Python loop); ``recording``: its sample is recorded
    (then the sample's own pass of the legs, in eelsim.fast.loops.samples, is that check). ``lean``:
    :func:`eelsim.fast.kernels.motors.lean_motors` (Γ⁰ = 0, M_r = 0: the legs' rate map H is all a motor-output
    stage needs). Returns 0 or a failure code."""
    thr, thdr, thddr, cmd, app, tau, Mr = w.thr, w.thdr, w.thddr, w.cmd, w.app, w.tau, w.Mr
    q, qd, qdd0, H, scratch, acc_cmd = w.q, w.qd, w.qdd0, w.H, w.scratch, w.acc_cmd
    IA, pA, Dinv, u, thdd, Oi, wk, wk2 = w.IA, w.pA, w.Dinv, w.u, w.thdd, w.Oi, w.wk, w.wk2
    trig, R0, lanes = w.trig, w.R0, w.lanes
    kp, kd, passive = ctl.kp, ctl.kd, ctl.passive
    tcmd = scratch[0] if ctl.law == COMPUTED_TORQUE else acc_cmd  # the τ_Θ a motor-output command is solved from
    n = hdr[H_N]
    th = y[_S:_S + 3 * n].reshape((n, 3))
    thd = y[_S + 3 * n:_S + 6 * n].reshape((n, 3))
    nu = y[7:13]
    quat = y[3:7]  # the head's attitude, for gravity (docs/model.md §21)
    c0, delta = _S + 6 * n, 0.0  # the controller's state; the turn offset a Heading asks for
    if ctl.heading:
        delta = heading_pid(ctl, y, c0, dy)
        c0 += 3
    if ctl.law == CPG_LAW:
        cpg(ctl, y, c0, delta, thr, thdr, thddr, dy)
    else:
        law_eval(law, t, thr, thdr, thddr)
        if delta != 0.0:  # control.tracking.offset_reference: δ on every yaw setpoint (not its rates)
            for j in range(n):
                thr[j, 2] += delta
    R = wk.R_child_parent
    for j in range(n):  # thdd doubles as the Θ̈ = 0 of step i until the forward dynamics writes it
        for i in range(3):
            thdd[j, i] = 0.0
    joint_terms(th, thd, thdd, R, wk.rel_omega, wk.rel_omega_dot, trig)  # R, w, ẇ at Θ̈ = 0: γ_k = c_k
    motor = ctl.motor_output
    rotors = motor and not lean
    if motor:  # q̇ and H at this state (also refuses a pose the legs cannot reach); q̈⁰ and Γ⁰ with rotors
        if lean:
            code = legs_rate_map(buf, hdr, R, trig, thd, H, qd, ON, lanes)
        else:
            code = motor_jacobian(buf, hdr, th, thd, thdd, q, qd, qdd0, H, scratch[3], OFF)  # thdd: zeros here
        if code != 0:
            return 10 + code
    elif first and not recording and hdr[H_LEGS] != 0:  # as the Python loop: the legs must reach Θ at every step
        code = legs_rate_map(buf, hdr, R, trig, thd, H, qd, OFF, lanes)
        if code != 0:
            return 10 + code
    for j in range(n):
        for i in range(3):
            acc_cmd[j, i] = kp[j, i] * (thr[j, i] - th[j, i]) + kd[j, i] * (thdr[j, i] - thd[j, i])
            if ctl.law == PD_LAW:
                acc_cmd[j, i] += ctl.kv[i] * thdr[j, i]
    ct = ctl.law == COMPUTED_TORQUE
    shared = ct and not ctl.own_model  # its inverse dynamics shares step i with this stage's forward dynamics
    if ct:
        for j in range(n):
            for i in range(3):
                acc_cmd[j, i] += thddr[j, i]
    if ct and ctl.own_model:
        code = _own_inverse(ctl, nu, th, thd, acc_cmd, quat, w.ct_flat, motor, cmd, tcmd)
        if code != 0:
            return code
    elif shared:
        _shared_inverse(buf, hdr, nu, trig, acc_cmd, quat, wk, wk2)
        for j in range(n):  # τ_Θ = Ωᵀ n_k of the inverse dynamics at Θ̈_cmd
            joint_torque_from_rotation(R, trig[j, 2], wk2.wrenches, j, cmd[j])
        if motor:  # its Γ = H^{−T} τ_Θ + I_a (H Θ̈_cmd) + Γ⁰ (docs/model.md §18), from this stage's legs
            ol = hdr[H_LEG]
            for j in range(n):
                s0, s1, s2 = _static_motor(H, j, cmd[j, 0], cmd[j, 1], cmd[j, 2])
                if not rotors:
                    for i in range(3):
                        tcmd[j, i] = cmd[j, i]
                    cmd[j, 0], cmd[j, 1], cmd[j, 2] = s0, s1, s2
                    continue
                row = ol + LEG_WIDTH * j
                a0, a1, a2 = acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2]
                for i, s in enumerate((s0, s1, s2)):
                    cmd[j, i] = (s + buf[row + LEG_IA + i] * (H[j, i, 0] * a0 + H[j, i, 1] * a1 + H[j, i, 2] * a2)
                                 + scratch[3][j, i])
    elif motor:  # PD through the legs' statics: Γ = H^{−T} τ
        for j in range(n):
            cmd[j, 0], cmd[j, 1], cmd[j, 2] = _static_motor(H, j, acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2])
    else:
        for j in range(n):
            for i in range(3):
                cmd[j, i] = acc_cmd[j, i]
    limit(cmd, qd if motor else thd, ctl, app)
    if shared and _delivered(cmd, app, passive):
        # the actuators deliver the computed torque: its forward dynamics is the inverse dynamics it came
        # from (forward ∘ inverse = identity, docs/model.md §18), Θ̈ = Θ̈_cmd and wk2's V̇_k and f_k
        for j in range(n):
            if abs(trig[j, 2]) < 1e-3:  # the forward dynamics' RPY singularity (articulated's code 2)
                return 2
        _take_inverse(wk, wk2, acc_cmd, thdd, n)
    else:
        for j in range(n):  # the passive springs act on the joints directly
            for i in range(3):
                tau[j, i] = -(ctl.stiffness[i] * th[j, i] + ctl.damping[i] * thd[j, i]) if passive[j] else 0.0
                if not motor:
                    tau[j, i] += app[j, i]
        if rotors:  # H and Γ⁰ from the start of the stage (the state has not changed since)
            reflect_motors(buf, hdr, app, scratch[3], H, tau, Mr)
        elif motor:  # τ_Θ += Hᵀ Γ (Γ⁰ = 0 and no M_r without rotor inertia or friction; H's third row is e_1)
            for j in range(n):
                finite = abs(cmd[j, 0]) + abs(cmd[j, 1]) + abs(cmd[j, 2]) < math.inf
                if finite and _module_delivered(cmd, app, passive, j):
                    # Γ = Γ_cmd = H^{−T} τ_cmd: Hᵀ Γ is τ_cmd, without the round trip's rounding (which would
                    # move a planar swim off its plane by ~1e-19 rad and off the planar shortcuts); as the
                    # Python loop does (sim.torque.TorqueSystem._delivered). A non-finite Γ poisons the state.
                    for a in range(3):
                        tau[j, a] += tcmd[j, a]
                    continue
                tau[j, 0] += (H[j, 0, 0] * app[j, 0] + H[j, 1, 0] * app[j, 1]) + app[j, 2]
                for a in (1, 2):
                    tau[j, a] += H[j, 0, a] * app[j, 0] + H[j, 1, a] * app[j, 1]
        ready = 2 if shared else 1  # what of step i wk holds already (articulated's ``ready``)
        st = articulated(buf, hdr, nu, th, thd, tau, Mr, rotors, wk, IA, pA, Dinv, u, thdd, Oi, quat, ready)
        if st != 0:
            return st
    state_rates(y, wk.body_accelerations, R0, dy)  # ẏ of the head from V̇_0 (R0: scratch)
    for j in range(n):
        for i in range(3):
            dy[_S + 3 * j + i] = thd[j, i]
            dy[_S + 3 * n + 3 * j + i] = thdd[j, i]
    return 0


@njit(**INLINE)
def _module_delivered(cmd, app, passive, j):
    """Whether the actuators apply module j + 1's command unchanged (not passive, no limit bites)."""
    return not passive[j] and app[j, 0] == cmd[j, 0] and app[j, 1] == cmd[j, 1] and app[j, 2] == cmd[j, 2]


@njit(**INLINE)
def _delivered(cmd, app, passive):
    """Whether the actuators apply the command unchanged on every joint (no limit bites, no passive module)."""
    for j in range(cmd.shape[0]):
        if not _module_delivered(cmd, app, passive, j):
            return False
    return True


@njit(**INLINE)
def _take_inverse(wk, wk2, acc_cmd, thdd, n):
    """The forward dynamics' outputs from the inverse dynamics in wk2: V̇_k, f_k and Θ̈ = Θ̈_cmd."""
    for k in range(n + 1):
        for i in range(6):
            wk.body_accelerations[k, i] = wk2.body_accelerations[k, i]
    for j in range(n):
        for i in range(6):
            wk.wrenches[j, i] = wk2.wrenches[j, i]
        for i in range(3):
            thdd[j, i] = acc_cmd[j, i]


@njit(cache=True, nogil=True, error_model="numpy")
def step_time(t0, k, dt):
    """t0 + k dt rounded as CPython computes it (no fused multiply-add: the fast-math kernels would
    contract it, and a step-like law then switches one step apart from the Python loop)."""
    return t0 + k * dt


@njit(**KERNEL)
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
def run_torque(buf, hdr, ops, vals, ctl, y, t0, dt, s0, nsteps, rec_step, out_t, out_y, out_cmd, out_app, out_ref,
               out_fwd, out_gam, out_pos, out_rot, fail, defer):
    """RK4 steps 0 … nsteps (times t0 + (s0 + i) dt); y (13 + 6n + m,) updated in place. Sample r (at step
    rec_step[r]) stores t, y, the commanded and applied torques, Θ_ref, the forward dynamics' flat
    output (the layout of eelsim.dynamics.results.forward_layout) and the motor torques (the applied
    ones, or with a joint-output controller and legs those that deliver its τ_Θ, eelsim.fast.kernels.motors).
    With ``defer`` a sample leaves the rest (τ_Θ, the fluid wrenches' J^a V̇, the world poses, the motor
    terms) to :func:`eelsim.fast.loops.samples.complete_samples`, which a second thread runs one chunk
    behind. Returns 0 or a failure code, with fail[0] the step."""
    n = hdr[H_N]
    size = y.shape[0]
    w = TorqueWork(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                   np.empty((n, 3)), np.zeros((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                   np.empty((n, 3, 3)), np.empty((4, n, 3)), np.empty((n + 1, 6, 6)),
                   np.empty((n + 1, 6)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 9)),
                   np.empty((n, 3)), work_views(new_work(hdr), hdr), work_views(new_work(hdr), hdr), np.empty((n, 4)),
                   np.empty((3, 3)), np.empty(LANE_SCRATCH), np.empty(ctl.ct_flat_size))
    ks = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    outs = (out_t, out_y, out_cmd, out_app, out_ref, out_fwd, out_gam, out_pos, out_rot)
    return _steps(buf, hdr, new_law(ops, vals), ctl, lean_motors(buf, hdr), y, t0, dt, s0, nsteps, rec_step, outs, fail,
                  defer, w, ks, completion_scratch(n))


@njit(**KERNEL)
def _steps(buf, hdr, law, ctl, lean, y, t0, dt, s0, nsteps, rec_step, outs, fail, defer, w, ks, cs):
    """The steps of :func:`run_torque` in the work arrays it allocated (no reference counting here)."""
    n = hdr[H_N]
    size = y.shape[0]
    k1, k2, k3, k4, yt = ks
    h2, h6 = dt / 2, dt / 6
    r = ZERO
    for i in range(nsteps + 1):
        t = step_time(t0, s0 + i, dt)
        st = _check(y, n)
        if st != 0:
            fail[0] = i
            return st
        recording = r < rec_step.shape[0] and rec_step[r] == i
        st = _stage(buf, hdr, law, ctl, lean, t, y, k1, w, ON, recording)
        if st != 0:
            fail[0] = i
            return 20 + st
        if recording:
            st = record(buf, hdr, r, t, y, w, ctl.motor_output, outs, cs, defer)
            if st != 0:
                fail[0] = i
                return 20 + st
            r += 1
        if i == nsteps:
            break
        for m in range(size):
            yt[m] = y[m] + h2 * k1[m]
        st = _stage(buf, hdr, law, ctl, lean, t + dt / 2, yt, k2, w, OFF, OFF)
        for m in range(size):
            yt[m] = y[m] + h2 * k2[m]
        st = st or _stage(buf, hdr, law, ctl, lean, t + dt / 2, yt, k3, w, OFF,
                          OFF)
        for m in range(size):
            yt[m] = y[m] + dt * k3[m]
        st = st or _stage(buf, hdr, law, ctl, lean,
                          step_time(t0, s0 + i + 1, dt), yt, k4, w, OFF, OFF)
        if st != 0:
            fail[0] = i
            return 20 + st
        rk4_update(y, k1, k2, k3, k4, h6)
    return 0
