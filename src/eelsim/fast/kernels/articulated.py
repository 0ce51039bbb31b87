"""Compiled forward dynamics: the articulated-body algorithm of :mod:`eelsim.dynamics.forward`.

The same three passes, one body at a time over plain arrays: step i is the inverse dynamics' own
(:func:`eelsim.fast.kernels.passes.twists_biases`, at Θ̈ = 0, so γ_k = c_k); step ii projects each
articulated inertia through its spherical joint by 3×3 blocks,

    I^a_k = [[A − B D⁻¹ Bᵀ, B D⁻¹ M_w], [M_w D⁻¹ Bᵀ, C D⁻¹ M_w]],   D = C + M_w,

and moves it to the parent with the composite transform of eq. (23), in registers
(:mod:`eelsim.fast.kernels.spherical`: only the translational block without rotors); step iii solves the
head by Cholesky and each joint by its 3×3 D. With motor torques, the rotors' M_r and the friction come from the motor
kernel (:func:`eelsim.fast.kernels.motors.motor_terms_jacobian`): q̈⁰ = q̈ at Θ̈ = 0, H = J⁻¹ ^{k−1}Ω (q̇ = H Θ̇,
so q̈ = H Θ̈ + q̈⁰) from the same pass of the legs, and Γ(n = 0, Θ̈ = 0) = I_a q̈⁰ + friction.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ..pack.model import H_D, H_JT, H_LEG, H_N, H_ROWS, LEG_IA, LEG_WIDTH
from ..runtime.cache import INLINE, JIT, KERNEL, ON, ZERO
from .fluid import fluid_full
from .motors import MotorIn, MotorOut, motor_terms_jacobian
from .passes import (
    IDENTITY,
    _cholesky,
    _cholesky_solve,
    generalized_force,
    joint_terms,
    transport_acceleration,
    twists_biases,
    work_groups,
    work_views,
)
from .rotations import omega_child_inverse, omega_child_of
from .spherical import moment, project_free, project_rotors, solve_joint

__all__ = ["forward_entry", "forward_oriented_entry", "articulated", "joint_space_motors", "motor_jacobian",
           "reflect_motors", "Joints", "Articulated"]

Joints = namedtuple("Joints", [
    "th", "thd",  # (n, 3) Θ, Θ̇
    "tau",  # (n, 3) the net joint forces τ_Θ
    "Mr", "rotors"])  # (n, 3, 3) the rotors' reflected inertia, read when ``rotors`` (bool)
"""What the forward dynamics is asked at: the joints' state and the forces on them."""
Articulated = namedtuple("Articulated", [
    "IA", "pA",  # (n + 1, 6, 6), (n + 1, 6) the articulated inertias and biases (step ii)
    "Dinv", "u",  # (n, 3, 3), (n, 3) each joint's D⁻¹ and u_k
    "thdd",  # (n, 3) Θ̈ (step iii's output)
    "Oi"])  # (n, 9) ^kΩ⁻¹ row-major, kept from step ii for step iii
"""The scratch and the Θ̈ of one articulated-body pass."""


@njit(**KERNEL)
def articulated(buf, hdr, nu, quat, jt, wk, ab, ready):
    """V̇_0 (into wk.body_accelerations[0]), V̇_k, Θ̈ (ab.thdd) and f_k (wk.wrenches) under the net joint
    forces jt.tau (:data:`Joints`), with the rotors' jt.Mr when jt.rotors; ``quat`` (4,) the head
    quaternion (x, y, z, w), for gravity; ``ab`` (:data:`Articulated`) the pass's scratch; ``ready``: how
    much of step i at Θ̈ = 0 wk already holds, 0 none, 1 the joint terms (R, w, ẇ: a torque-driven stage
    reads R for the legs first), 2 all of it (also V_k, c_k, β_k: a computed-torque stage shares them with
    its inverse dynamics). Returns 0, 1 when the head's articulated inertia is not positive definite, 2 at
    an RPY singularity (|cos φ| < 1e-3)."""
    th, thd, tau, Mr, rotors = jt.th, jt.thd, jt.tau, jt.Mr, jt.rotors
    IA, pA, thdd, Oi = ab.IA, ab.pA, ab.thdd, ab.Oi
    n = hdr[H_N]
    od, ojt = hdr[H_D], hdr[H_JT]
    R, acc, f, gam = wk.R_child_parent, wk.body_accelerations, wk.wrenches, wk.gamma
    if ready == 0:
        for j in range(n):  # thdd doubles as the Θ̈ = 0 of step i until step iii writes it
            for i in range(3):
                thdd[j, i] = 0.0
        joint_terms(th, thd, thdd, R, wk.rel_omega, wk.rel_omega_dot)  # ẇ at Θ̈ = 0: γ_k = c_k
    if ready < 2:
        twists_biases(buf, hdr, nu, wk, quat)
    beta = wk.betac
    # step ii: I^A_n = J_n; then tail to head
    for i in range(6):
        for m in range(6):
            IA[n, i, m] = buf[ojt + 36 * n + 6 * i + m]
        pA[n, i] = beta[n, i]
    for k in range(n, 0, -1):
        j = k - 1
        cp = math.cos(th[j, 1])
        if abs(cp) < 1e-3:  # the RPY singularity: Ω⁻¹ does not exist
            return 2
        oi = omega_child_inverse(omega_child_of(R, j, cp), cp)  # Ω⁻¹; Ω⁻ᵀ = its transpose (kept for step iii)
        for i in range(9):
            Oi[j, i] = oi[i]
        # n_k = Ω⁻ᵀ τ and M_w = Ω⁻ᵀ M_r Ω⁻¹
        n0, n1, n2 = moment(oi, tau, j)
        if rotors:
            project_rotors(buf, ojt, wk, ab, Mr, oi, k, (buf[od + j], n0, n1, n2))
        else:
            project_free(buf, ojt, wk, ab, k, (buf[od + j], n0, n1, n2))
    # step iii: the head (f_0 = 0), then each joint
    L = wk.L
    _cholesky(IA, L)
    _cholesky_solve(L, pA, acc)
    if not L[0, 0] == L[0, 0]:
        return 1
    for k in range(1, n + 1):
        j = k - 1
        transport_acceleration(R, buf[od + j], gam, acc, k)
        solve_joint(ab, tau, acc, f, k, not rotors)
    return 0


@njit(**KERNEL)
def motor_jacobian(buf, hdr, th, thd, zero, out, H, want_q):
    """out = (q, q̇, q̈⁰, Γ⁰) (:data:`~eelsim.fast.kernels.motors.MotorOut`, each (n, 3)) with Γ⁰ = I_a q̈⁰ +
    friction, and H (n, 3, 3) with q̇ = H Θ̇, by the motor kernel at Θ̈ = 0 (``zero``: (n, 3) zeros, only
    read), H from the legs' rate map in the same pass
    (:func:`~eelsim.fast.kernels.motors.motor_terms_jacobian`; it was the difference of q̈ at the unit Θ̈ of each
    axis, three more passes); without ``want_q`` the legs' motor angles are NaN. Returns the kernel's
    failure code (0 = fine)."""
    return motor_terms_jacobian(buf, hdr, MotorIn(th, thd, zero, zero), out, H, want_q)


@njit(**JIT)
def joint_space_motors(buf, hdr, jt, gamma, q, qd, qdd0, H):
    """The motors seen from the joints (jt: :data:`Joints`): adds H^T (Γ − I_a q̈⁰ − friction) to jt.tau
    and sets jt.Mr = H^T I_a H, q, q̇, q̈⁰, H (n, 3, 3). Returns the motor kernel's failure code (0 = fine)."""
    n = hdr[H_N]
    g0 = np.empty((n, 3))
    code = motor_jacobian(buf, hdr, jt.th, jt.thd, np.zeros((n, 3)), MotorOut(q, qd, qdd0, g0), H, ON)
    if code != 0:
        return code
    reflect_motors(buf, hdr, gamma, g0, H, jt.tau, jt.Mr)
    return 0


@njit(**KERNEL)
def reflect_motors(buf, hdr, gamma, g0, H, tau, Mr):
    """tau += H^T (Γ − Γ⁰) and M_r = H^T I_a H, from H and Γ⁰ = I_a q̈⁰ + friction of :func:`motor_jacobian`."""
    n = hdr[H_N]
    ol = hdr[H_LEG]
    for j in range(n):
        row = ol + LEG_WIDTH * j
        for a in range(3):
            s = 0.0
            for i in range(3):
                s += H[j, i, a] * (gamma[j, i] - g0[j, i])
            tau[j, a] += s
            for b in range(3):
                s = 0.0
                for i in range(3):
                    s += H[j, i, a] * buf[row + LEG_IA + i] * H[j, i, b]
                Mr[j, a, b] = s


@njit(**INLINE)
def _rows_ok(a, n, check):
    """Shape (n, 3), and with ``check`` finite values."""
    if a.shape[0] != n or a.shape[1] != 3:
        return False
    if check:
        for j in range(n):
            for i in range(3):
                if not math.isfinite(a[j, i]):
                    return False
    return True


@njit(**JIT)
def _inputs_ok(n, nu, th, thd, tau, gamma, check):
    """The shapes (6,), (n, 3) ×4, and with ``check`` finite values."""
    if nu.shape[0] != 6:
        return False
    if check:
        for i in range(6):
            if not math.isfinite(nu[i]):
                return False
    return _rows_ok(th, n, check) and _rows_ok(thd, n, check) and _rows_ok(tau, n, check) and \
        _rows_ok(gamma, n, check)


@njit(**INLINE)
def _carve(out, n):
    a = 3 * n
    b = a + 6 * (n + 1)
    c = b + 6 * n
    d = c + 9 * n
    e = d + 6 * (n + 1)
    g = e + 6 * (n + 1)
    return (out[:a].reshape((n, 3)), out[a:b].reshape((n + 1, 6)), out[b:c].reshape((n, 6)),
            out[c:c + 3 * n].reshape((n, 3)), out[c + 3 * n:c + 6 * n].reshape((n, 3)),
            out[c + 6 * n:d].reshape((n, 3)), out[d:e].reshape((n + 1, 6)), out[e:g].reshape((n + 1, 6)),
            out[g:g + 3 * n].reshape((n, 3)))


# The two entries are called from Python once per eelsim.forward_dynamics: they take the caller's arrays
# one by one (9 arguments, one over the kernels' limit), since a record costs its unboxing on every call
# (a 2-tuple of arrays: +0.65 µs a call, against ≈0.14 µs per array argument, measured).
@njit(**JIT)
def forward_entry(buf, hdr, nu, th, thd, tau_in, gamma, flags, out):
    """:func:`_forward` with the head at the identity attitude."""
    quat = np.empty(4)  # writable, as the other entry's: one compiled articulated() for both, so equal bits
    quat[:] = IDENTITY
    return _forward(buf, hdr, (nu, quat), th, thd, (tau_in, gamma), flags, out)


@njit(**JIT)
def forward_oriented_entry(buf, hdr, head, th, thd, tau_in, gamma, flags, out):
    """:func:`_forward` with the head's attitude: head (10,) = [q; ν], the quaternion (x, y, z, w) then the
    twist, as y[3:13] of the state (eelsim.sim.state), for gravity (a separate entry: the common one
    unboxes no attitude)."""
    if head.shape[0] != 10:
        return 3
    quat = np.empty(4)
    quat[:] = head[0:4]
    return _forward(buf, hdr, (head[4:10], quat), th, thd, (tau_in, gamma), flags, out)


@njit(**INLINE)
def _forward(buf, hdr, state, th, thd, torques, flags, out):
    """Into the flat ``out`` (the layout of :func:`eelsim.dynamics.results.forward_layout`): Θ̈, V̇ (n+1, 6), f (n, 6),
    q, q̇, q̈ (with motors), the twists V (n+1, 6), the fluid wrenches (n+1, 6) and τ_Θ = Ω^T n_k (n, 3)
    at state = (ν (6,), q (4,)) under torques = (τ_Θ, the motor torques Γ) (n, 3) each. ``flags``: 1 = use
    the motor torques, 2 = check finiteness (shapes always). Returns 0, 1 (head inertia not SPD), 2 (RPY
    singularity), 3 (bad shapes, or non-finite values when checked), 10 + the motor code (workspace/leg
    singularity)."""
    nu, quat = state
    tau_in, gamma = torques
    n = hdr[H_N]
    use_motors, check = (flags & 1) != 0, (flags & 2) != 0
    if out.shape[0] != 39 * n + 18 or not _inputs_ok(n, nu, th, thd, tau_in, gamma, check):
        return 3
    thdd, acc_out, f_out, q, qd, qdd, V_out, fluid_out, gen_out = _carve(out, n)
    r = H_ROWS
    ws = 6 * hdr[r] + 3 * hdr[r + 1] + 9 * hdr[r + 2] + 36 * hdr[r + 3]
    m = n if use_motors else 0
    flat = np.empty(ws + 42 * (n + 1) + 24 * n + 21 * m)  # one allocation for all the scratch
    wk = work_views(work_groups(flat[:ws], hdr), hdr)
    o = ws
    IA = flat[o:o + 36 * (n + 1)].reshape((n + 1, 6, 6))
    o += 36 * (n + 1)
    pA = flat[o:o + 6 * (n + 1)].reshape((n + 1, 6))
    o += 6 * (n + 1)
    Dinv = flat[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    u = flat[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    Oi = flat[o:o + 9 * n].reshape((n, 9))
    o += 9 * n
    tau = flat[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    for j in range(n):
        for i in range(3):
            tau[j, i] = tau_in[j, i]
    # the rotors' M_r, H and q̈⁰ (every entry written by joint_space_motors; empty without motors)
    Mr, H = flat[o:o + 9 * m].reshape((m, 3, 3)), flat[o + 9 * m:o + 18 * m].reshape((m, 3, 3))
    qdd0 = flat[o + 18 * m:o + 21 * m].reshape((m, 3))
    jt = Joints(th, thd, tau, Mr, use_motors)
    if use_motors:
        code = joint_space_motors(buf, hdr, jt, gamma, q, qd, qdd0, H)
        if code != 0:
            return 10 + code
    st = articulated(buf, hdr, nu, quat, jt, wk, Articulated(IA, pA, Dinv, u, thdd, Oi), ZERO)
    fluid_full(buf, hdr, wk.fluid_velocity_wrenches, wk.body_accelerations, fluid_out)
    for k in range(n + 1):
        for i in range(6):
            acc_out[k, i] = wk.body_accelerations[k, i]
            V_out[k, i] = wk.body_twists[k, i]
    for j in range(n):
        for i in range(6):
            f_out[j, i] = wk.wrenches[j, i]
        if use_motors:
            generalized_force(th, f_out, j, gen_out[j])
        else:  # Ωᵀ n_k with n_k = Ω⁻ᵀ τ (the free joint's moment, solve_joint): τ itself
            for i in range(3):
                gen_out[j, i] = tau[j, i]
        if use_motors:
            for i in range(3):
                qdd[j, i] = qdd0[j, i] + H[j, i, 0] * thdd[j, 0] + H[j, i, 1] * thdd[j, 1] + H[j, i, 2] * thdd[j, 2]
    return st
