"""One stage of the compiled torque-driven loop (:mod:`eelsim.fast.loops.torque`): the records it reads and
the controller, the actuators and the forward dynamics at (t, y) (docs/control.md §6).

As :meth:`eelsim.control.base.Controller.torques` then :func:`eelsim.dynamics.forward.forward_dynamics`: the
heading PID (:func:`eelsim.fast.kernels.control.heading_pid`), the reference
(:func:`eelsim.fast.kernels.laws.law_eval` or :func:`eelsim.fast.kernels.control.cpg`), the legs, the
controller law, the actuators (:func:`eelsim.fast.kernels.control.limit`), then the forward dynamics
(:func:`eelsim.fast.kernels.articulated.articulated`). The controller's state sits after Θ̇ in y, as in the
Python loop: [ψ̄₁, ψ̄₂, ∫e] of the heading PID, then the CPG's [φ (n), r (n), ṙ (n)].
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ...sim.state import STATE_SIZE
from ..kernels.articulated import Joints, articulated, motor_jacobian, reflect_motors
from ..kernels.control import cpg, heading_pid, limit
from ..kernels.laws import law_eval
from ..kernels.motors import MotorOut, legs_rate_map
from ..kernels.passes import (
    MOTORS,
    Work,
    composite_inertias,
    composite_stage,
    extra_views,
    inverse_dynamics_oriented_entry,
    joint_terms,
    twists_biases,
    work_groups,
)
from ..kernels.rotations import omega_child_of, omega_child_times
from ..kernels.spherical import joint_torque_from_rotation
from ..pack.model import H_LEG, H_LEGS, H_N, LEG_IA, LEG_WIDTH
from ..runtime.cache import INLINE, KERNEL, OFF, ON
from .prescribed import state_rates

__all__ = ["stage", "PD_LAW", "COMPUTED_TORQUE", "CPG_LAW", "HELD_LAW", "Control", "CONTROL_FIELDS", "OPTIONS",
           "TorqueWork", "Stage"]

PD_LAW, COMPUTED_TORQUE, CPG_LAW, HELD_LAW = 0, 1, 2, 3
CONTROL_FIELDS = (
    "law",  # int: PD_LAW, COMPUTED_TORQUE, CPG_LAW or HELD_LAW (the motion law's table is the command)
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
    "stops", "stop_law", "stop_depth",  # bool; (4, n, 3) lo, hi, k, c; float: the joint stops (control.actuators.
    # Stops, STOP_DEPTH), one array: each member of the record costs every call that takes it
)
Control = namedtuple("Control", CONTROL_FIELDS)
"""The controller of a compiled torque-driven swim (packed by :func:`eelsim.fast.torque_run.pack_control`)."""
OPTIONS: dict = {"kv": np.zeros(3)}
"""Control fields a controller's primitive record may set by name (eelsim.control.primitives), with the
value the loop reads when the record does not: one new option is its field here, its use in the stage,
and its field on the record."""
TorqueWork = namedtuple("TorqueWork", [
    "thr", "thdr", "thddr",  # (n, 3) the reference Θ_ref, Θ̇_ref, Θ̈_ref
    "cmd", "app", "tau", "Mr",  # (n, 3) commanded and applied torques, τ_Θ; (n, 3, 3) reflected rotor inertia
    "q", "qd", "qdd0", "H",  # (n, 3) motor angles, rates, q̈ at Θ̈ = 0; (n, 3, 3) the legs' rate map
    "scratch",  # (4, n, 3): [0] τ_cmd of a motor-output computed torque, [3] Γ⁰
    "ab",  # the articulated-body pass and its Θ̈ (kernels.articulated.Articulated)
    "acc_cmd",  # (n, 3) the PD's (or computed torque's) commanded Θ̈
    "wk", "wk2",  # the passes' work (kernels.passes.Work): this stage's, and the inverse dynamics at Θ̈_cmd
    "trig", "R0", "lanes",  # (n, 4) cos/sin of θ, φ; (3, 3) scratch; the legs' SIMD lane scratch
    "ct_flat",  # the inverse-dynamics work of a computed torque's own model (control.ct_hdr)
    "cs"])  # a sample's completion scratch (loops.samples.completion_scratch)
"""The work arrays of one compiled torque-driven swim, allocated once by loops.torque.run_torque."""
Stage = namedtuple("Stage", [
    "buf", "hdr",  # the packed model (eelsim.fast.pack.model)
    "law",  # the motion law's table (kernels.laws.Law)
    "ctl",  # the controller (Control)
    "lean"])  # bool: motors without rotor inertia or friction (kernels.motors.lean_motors)
"""What every stage of one compiled torque-driven swim reads."""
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


@njit(**INLINE)
def _shared_inverse(s, y, w):
    """Step i at Θ̈ = 0 into ``w.wk`` (what the forward dynamics of this stage reads; the joint terms are
    there already), then the inverse dynamics at Θ̈_cmd into ``w.wk2`` from it: R, w, V_k and β_k do not
    depend on Θ̈ (the fluid's drag quadrature in β runs once), and γ_k(Θ̈) = c_k + [0; ^kΩ Θ̈] (5)–(7)."""
    buf, hdr, nu, quat = s.buf, s.hdr, y[7:13], y[3:7]
    trig, acc_cmd, wk, wk2 = w.trig, w.acc_cmd, w.wk, w.wk2
    n = hdr[H_N]
    R = wk.R_child_parent
    twists_biases(buf, hdr, nu, wk, quat)
    c, g, b = wk.gamma, wk2.gamma, wk2.betac
    for j in range(n):
        w0, w1, w2 = omega_child_times(omega_child_of(R, j, trig[j, 2]), (acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2]))
        for i in range(3):
            g[j, i] = c[j, i]
        g[j, 3], g[j, 4], g[j, 5] = c[j, 3] + w0, c[j, 4] + w1, c[j, 5] + w2
    for k in range(n + 1):
        for i in range(6):
            b[k, i] = wk.betac[k, i]
    inv = Work(R, wk.body_twists, g, wk.rel_omega, wk2.rel_omega_dot, wk.fluid_velocity_wrenches,
               wk2.body_accelerations, wk2.wrenches, b, wk2.Jc, wk2.L)
    composite_inertias(buf, hdr, inv)
    composite_stage(buf, hdr, inv, True)


@njit(**KERNEL)
def _own_inverse(ctl, y, th, thd, w):
    """A computed torque with a model of its own (control.tracking.ComputedTorque.torques): that model's
    inverse dynamics at Θ̈_cmd gives the command, τ_Θ, or with motor output its Γ (its legs, rotors and
    friction) with τ_Θ into w.scratch[0]. Returns 0, 1 (its J^c_0 not SPD) or 10 + a leg code."""
    acc_cmd, flat, motor = w.acc_cmd, w.ct_flat, ctl.motor_output
    cmd, tcmd = w.cmd, w.scratch[0]
    hdr = ctl.ct_hdr
    st = inverse_dynamics_oriented_entry(ctl.ct_buf, hdr, y[3:13], th, thd, acc_cmd, flat, MOTORS if motor else 0)
    if st != 0:
        return st
    ex = extra_views(work_groups(flat, hdr), hdr)
    for j in range(th.shape[0]):
        for i in range(3):
            tcmd[j, i] = ex.generalized_forces[j, i]
            cmd[j, i] = ex.motor_torques[j, i] if motor else tcmd[j, i]
    return 0


@njit(**INLINE)
def stage(s, t, y, dy, w, first, recording, step):
    """ẏ at (t, y) into dy; the sample's quantities in the work arrays ``w`` (:data:`TorqueWork`); ``s`` the
    swim's :data:`Stage`. ``first``: a step's first stage (the legs must reach Θ there, as in the Python
    loop); ``recording``: its sample is recorded (then the sample's own pass of the legs, in
    eelsim.fast.loops.samples, is that check); ``step``: the global step (rk4_loop's sensor-noise counter,
    unused by the built-in controllers). As control.base.Controller.torques then
    dynamics.forward.forward_dynamics: the reference, the legs, the command, the actuators, the
    forward dynamics. Returns 0 or a failure code."""
    n = s.hdr[H_N]
    th = y[_S:_S + 3 * n].reshape((n, 3))
    thd = y[_S + 3 * n:_S + 6 * n].reshape((n, 3))
    _reference(s, t, y, dy, w)
    code = _joints_and_legs(s, th, thd, w, first, recording)
    if code == 0:
        code = _command(s, y, th, thd, w)
    if code != 0:
        return code
    limit(w.cmd, w.qd if s.ctl.motor_output else thd, s.ctl, w.app)
    code = _dynamics(s, y, th, thd, w)
    if code != 0:
        return code
    state_rates(y, w.wk.body_accelerations, w.R0, dy)  # ẏ of the head from V̇_0 (R0: scratch)
    thdd = w.ab.thdd
    for j in range(n):
        for i in range(3):
            dy[_S + 3 * j + i] = thd[j, i]
            dy[_S + 3 * n + 3 * j + i] = thdd[j, i]
    if s.ctl.stops:  # y ends with the energy the stops' dampers dissipated (sim.torque.TorqueSystem.d)
        dy[y.shape[0] - 1] = _stop_dissipation(s.ctl, th, thd, n)
    return 0


@njit(**INLINE)
def _stop_penetration(law, th, j, i):
    """p of axis i of module j + 1 past its stops (control.actuators.Stops.penetration)."""
    x, lo, hi = th[j, i], law[0, j, i], law[1, j, i]
    return x - hi if x > hi else (x - lo if x < lo else 0.0)


@njit(**INLINE)
def _stop_dissipation(ctl, th, thd, n):
    """Σ c min(|p|/depth, 1) ṗ², control.actuators.Stops.dissipation in its order of operations."""
    law, total = ctl.stop_law, 0.0
    for j in range(n):
        for i in range(3):
            p = _stop_penetration(law, th, j, i)
            total += law[3, j, i] * min(abs(p) / ctl.stop_depth, 1.0) * thd[j, i] * thd[j, i] if p != 0.0 else 0.0
    return total


@njit(**INLINE)
def _on_stops(ctl, th, n):
    """Whether any joint is past one of its stops."""
    if ctl.stops:
        for j in range(n):
            for i in range(3):
                if _stop_penetration(ctl.stop_law, th, j, i) != 0.0:
                    return True
    return False


@njit(**INLINE)
def _reference(s, t, y, dy, w):
    """Θ_ref, Θ̇_ref, Θ̈_ref into w.thr, w.thdr, w.thddr: the CPG's or the motion law's, with the turn offset
    δ of a Heading PID on every yaw setpoint (control.tracking.offset_reference; not on its rates); the
    rates of the controller's state (after Θ̇ in y: the PID's, then the CPG's) into dy."""
    ctl = s.ctl
    n = s.hdr[H_N]
    c0, delta = _S + 6 * n, 0.0
    if ctl.heading:
        delta = heading_pid(ctl, y, c0, dy)
        c0 += 3
    if ctl.law == CPG_LAW:
        cpg(ctl, y, c0, delta, w.thr, w.thdr, w.thddr, dy)
        return
    law_eval(s.law, t, w.thr, w.thdr, w.thddr)
    if delta != 0.0:
        for j in range(n):
            w.thr[j, 2] += delta


@njit(**INLINE)
def _joints_and_legs(s, th, thd, w, first, recording):
    """The joint terms at Θ̈ = 0 (R, w, ẇ: γ_k = c_k) into w.wk; with motor output q̇ and H at this state
    (which also refuses a pose the legs cannot reach; q̈⁰ and Γ⁰ with rotors), else the legs' check at a
    step's first stage, as the Python loop. Returns 0 or 10 + a leg code."""
    buf, hdr = s.buf, s.hdr
    thdd, R, trig = w.ab.thdd, w.wk.R_child_parent, w.trig
    for j in range(hdr[H_N]):  # thdd doubles as the Θ̈ = 0 of step i until the forward dynamics writes it
        for i in range(3):
            thdd[j, i] = 0.0
    joint_terms(th, thd, thdd, R, w.wk.rel_omega, w.wk.rel_omega_dot, trig)
    code = 0
    if s.ctl.motor_output and s.lean:
        code = legs_rate_map(buf, hdr, (R, trig), thd, w.H, w.qd, ON, w.lanes)
    elif s.ctl.motor_output:  # thdd: zeros here
        code = motor_jacobian(buf, hdr, th, thd, thdd, MotorOut(w.q, w.qd, w.qdd0, w.scratch[3]), w.H, OFF)
    elif first and not recording and hdr[H_LEGS] != 0:
        code = legs_rate_map(buf, hdr, (R, trig), thd, w.H, w.qd, OFF, w.lanes)
    return 0 if code == 0 else 10 + code


@njit(**INLINE)
def _command(s, y, th, thd, w):
    """The controller's command into w.cmd (τ_Θ, or the motors' Γ with motor output) from Θ̈_cmd: the PD's
    K_p e + K_d ė (+ K_v Θ̇_ref), the computed torque's Θ̈_ref + that, through its own model's inverse
    dynamics or this stage's shared one. Returns 0 or the own model's failure code."""
    ctl = s.ctl
    n = s.hdr[H_N]
    kp, kd, acc_cmd, cmd = ctl.kp, ctl.kd, w.acc_cmd, w.cmd
    if ctl.law == HELD_LAW:  # held torques (control.held): the table's value at t, τ_Θ or Γ as it is
        for j in range(n):
            for i in range(3):
                cmd[j, i] = w.thr[j, i]
                acc_cmd[j, i] = 0.0
        return 0
    for j in range(n):
        for i in range(3):
            acc_cmd[j, i] = kp[j, i] * (w.thr[j, i] - th[j, i]) + kd[j, i] * (w.thdr[j, i] - thd[j, i])
            if ctl.law == PD_LAW:
                acc_cmd[j, i] += ctl.kv[i] * w.thdr[j, i]
    if ctl.law == COMPUTED_TORQUE:
        for j in range(n):
            for i in range(3):
                acc_cmd[j, i] += w.thddr[j, i]
        if ctl.own_model:
            return _own_inverse(ctl, y, th, thd, w)
        _shared_inverse(s, y, w)
        R, trig = w.wk.R_child_parent, w.trig
        for j in range(n):  # τ_Θ = Ωᵀ n_k of the inverse dynamics at Θ̈_cmd
            joint_torque_from_rotation(R, trig[j, 2], w.wk2.wrenches, j, cmd[j])
        if ctl.motor_output:
            _computed_motors(s, w)
    elif ctl.motor_output:  # PD through the legs' statics: Γ = H^{−T} τ
        for j in range(n):
            cmd[j, 0], cmd[j, 1], cmd[j, 2] = _static_motor(w.H, j, acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2])
    else:
        for j in range(n):
            for i in range(3):
                cmd[j, i] = acc_cmd[j, i]
    return 0


@njit(**INLINE)
def _computed_motors(s, w):
    """A computed torque's Γ = H^{−T} τ_Θ + I_a (H Θ̈_cmd) + Γ⁰ (docs/model.md §18) from this stage's legs,
    its τ_Θ (in w.cmd) kept in w.scratch[0] without rotors."""
    buf, H, cmd, acc_cmd, tcmd, g0 = s.buf, w.H, w.cmd, w.acc_cmd, w.scratch[0], w.scratch[3]
    ol = s.hdr[H_LEG]
    for j in range(s.hdr[H_N]):
        s0, s1, s2 = _static_motor(H, j, cmd[j, 0], cmd[j, 1], cmd[j, 2])
        if s.lean:
            for i in range(3):
                tcmd[j, i] = cmd[j, i]
            cmd[j, 0], cmd[j, 1], cmd[j, 2] = s0, s1, s2
            continue
        row = ol + LEG_WIDTH * j
        a0, a1, a2 = acc_cmd[j, 0], acc_cmd[j, 1], acc_cmd[j, 2]
        for i, x in enumerate((s0, s1, s2)):
            cmd[j, i] = x + buf[row + LEG_IA + i] * (H[j, i, 0] * a0 + H[j, i, 1] * a1 + H[j, i, 2] * a2) + g0[j, i]


@njit(**INLINE)
def _dynamics(s, y, th, thd, w):
    """The forward dynamics of this stage under the applied torques w.app: V̇_k, f_k into w.wk, Θ̈ into
    w.ab.thdd. When the actuators deliver a computed torque unchanged, its forward dynamics is the
    inverse dynamics it came from (forward ∘ inverse = identity, docs/model.md §18): Θ̈ = Θ̈_cmd and wk2's
    V̇_k and f_k. Returns 0 or the articulated-body pass's code."""
    ctl = s.ctl
    n = s.hdr[H_N]
    shared = ctl.law == COMPUTED_TORQUE and not ctl.own_model
    if shared and _delivered(w.cmd, w.app, ctl.passive) and not _on_stops(ctl, th, n):
        for j in range(n):
            if abs(w.trig[j, 2]) < 1e-3:  # the forward dynamics' RPY singularity (articulated's code 2)
                return 2
        _take_inverse(w.wk, w.wk2, w.acc_cmd, w.ab.thdd, n)
        return 0
    rotors = ctl.motor_output and not s.lean
    _joint_forces(s, th, thd, w, rotors)
    ready = 2 if shared else 1  # what of step i wk holds already (articulated's ``ready``)
    return articulated(s.buf, s.hdr, y[7:13], y[3:7], Joints(th, thd, w.tau, w.Mr, rotors), w.wk, w.ab, ready)


@njit(**INLINE)
def _joint_forces(s, th, thd, w, rotors):
    """τ_Θ on the joints into w.tau: the passive springs and dampers and the joint stops, plus the applied
    torques (joint output) or Hᵀ Γ (motor output; with rotors also M_r, from the start of the stage's H and
    Γ⁰). The stops as control.actuators.Stops.torques, in the same order of operations."""
    ctl, tau, app, cmd, H = s.ctl, w.tau, w.app, w.cmd, w.H
    motor, passive = ctl.motor_output, ctl.passive
    n = s.hdr[H_N]
    for j in range(n):
        for i in range(3):
            tau[j, i] = -(ctl.stiffness[i] * th[j, i] + ctl.damping[i] * thd[j, i]) if passive[j] else 0.0
            if ctl.stops:
                law = ctl.stop_law
                p = _stop_penetration(law, th, j, i)
                if p != 0.0:
                    c = law[3, j, i] * min(abs(p) / ctl.stop_depth, 1.0)
                    tau[j, i] += -(law[2, j, i] * p + c * thd[j, i])
            if not motor:
                tau[j, i] += app[j, i]
    if rotors:
        reflect_motors(s.buf, s.hdr, app, w.scratch[3], H, tau, w.Mr)
        return
    if not motor:
        return
    # τ_Θ += Hᵀ Γ (Γ⁰ = 0 and no M_r without rotor inertia or friction; H's third row is e_1)
    tcmd = w.scratch[0] if ctl.law == COMPUTED_TORQUE else w.acc_cmd  # the τ_Θ the command was solved from
    for j in range(n):
        finite = abs(cmd[j, 0]) + abs(cmd[j, 1]) + abs(cmd[j, 2]) < math.inf
        if finite and ctl.law != HELD_LAW and _module_delivered(cmd, app, passive, j):
            # Γ = Γ_cmd = H^{−T} τ_cmd: Hᵀ Γ is τ_cmd, without the round trip's rounding (which would move a
            # planar swim off its plane by ~1e-19 rad and off the planar shortcuts); as the Python loop does
            # (sim.torque.TorqueSystem._delivered). A non-finite Γ poisons the state.
            for a in range(3):
                tau[j, a] += tcmd[j, a]
            continue
        tau[j, 0] += (H[j, 0, 0] * app[j, 0] + H[j, 1, 0] * app[j, 1]) + app[j, 2]
        for a in (1, 2):
            tau[j, a] += H[j, 0, a] * app[j, 0] + H[j, 1, a] * app[j, 1]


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


