"""Compiled three-pass inverse dynamics and strip-fluid wrenches over plain arrays.

The same algorithm as :mod:`eelsim.dynamics.passes` (paper section IV.B, docs/model.md §5–§7, §11),
written as loops over one body at a time so numba compiles it to straight-line code: no 6×6 screw
matrices are formed (^kT_{k−1} is applied through ^kR_{k−1} and d_k), the composite inertia
transform (23) uses its block structure, and J^c_0 is solved by Cholesky. The model comes as
``(buf, hdr)`` from :func:`eelsim.fast.pack.model.pack_model`; the work arrays are named views
(:data:`Work`) of one flat buffer whose layout the header gives.

Only two fast-math flags are on (:data:`eelsim.fast.runtime.cache.JIT`): ``contract`` (fused multiply-adds)
and ``reassoc`` (sums may be reordered, so reductions vectorise); never ``nnan``/``ninf``, so NaN
checks keep working. The reference and this path agree to rounding (about 1e-14 relative).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ..pack.model import (
    EXTRA_FIELDS,
    H_D,
    H_EXTRA,
    H_GRAVITY,
    H_I,
    H_JT,
    H_LEGS,
    H_MS,
    H_N,
    H_REACTIVE,
    H_ROWS,
    H_WORK,
    PASS_FIELDS,
)
from ..runtime.cache import INLINE, JIT, KERNEL, OFF, ON
from .fluid import fluid_full, fluid_velocity
from .gravity import gravity_biases
from .inertia import set_transformed_inertia
from .motors import MotorIn, MotorOut, motor_terms
from .rotations import cos_sin, omega_child, omega_child_dot, omega_child_t_times, omega_child_times, rpy_matrix

__all__ = ["Work", "Extra", "new_work", "work_groups", "work_views", "extra_views", "passes", "joint_stage",
           "joint_terms", "velocity_stage", "twists_biases", "composite_inertias", "composite_stage",
           "transport_acceleration", "wrench_to_parent", "check_inputs", "generalized_force", "head_acceleration_entry",
           "head_acceleration_oriented_entry", "inverse_dynamics_entry", "inverse_dynamics_oriented_entry", "IDENTITY",
           "Motion", "CHECK", "MOTORS"]

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])  # the head quaternion when none is given (a constant in compiled code)

Work = namedtuple("Work", PASS_FIELDS)
"""The work arrays of the three passes, by name (views of one flat buffer)."""
Extra = namedtuple("Extra", EXTRA_FIELDS)
Motion = namedtuple("Motion", ["th", "thd", "thdd"])
"""Θ, Θ̇, Θ̈ (n, 3) of the modules at one stage."""
"""The other fields of InverseDynamicsResult, filled by :func:`inverse_dynamics_entry` only."""


@njit(**INLINE)
def new_work(hdr):
    """The four empty work buffers of one evaluation: rows of 6, 3, 3×3 and 6×6 values."""
    r = H_ROWS
    return (np.empty((hdr[r], 6)), np.empty((hdr[r + 1], 3)), np.empty((hdr[r + 2], 3, 3)),
            np.empty((hdr[r + 3], 6, 6)))


@njit(**INLINE)
def work_groups(flat, hdr):
    """The four work buffers as views of one flat array laid out as :func:`eelsim.dynamics.results.groups`."""
    r = H_ROWS
    a, b, c = hdr[r] * 6, hdr[r + 1] * 3, hdr[r + 2] * 9
    return (flat[:a].reshape((hdr[r], 6)), flat[a:a + b].reshape((hdr[r + 1], 3)),
            flat[a + b:a + b + c].reshape((hdr[r + 2], 3, 3)),
            flat[a + b + c:a + b + c + hdr[r + 3] * 36].reshape((hdr[r + 3], 6, 6)))


@njit(**INLINE)
def work_views(w, hdr):
    """The :data:`Work` views of the work buffers ``w`` (:func:`new_work`), in the order of PASS_FIELDS:
    slices along the first axis, which cost nothing (tests check each shape against the result layout)."""
    w6, w3, w33, w66 = w
    n = hdr[H_N]
    b = n + 1
    o = H_WORK
    return Work(w33[hdr[o]:hdr[o] + n], w6[hdr[o + 1]:hdr[o + 1] + b], w6[hdr[o + 2]:hdr[o + 2] + n],
                w3[hdr[o + 3]:hdr[o + 3] + n], w3[hdr[o + 4]:hdr[o + 4] + n], w6[hdr[o + 5]:hdr[o + 5] + b],
                w6[hdr[o + 6]:hdr[o + 6] + b], w6[hdr[o + 7]:hdr[o + 7] + n], w6[hdr[o + 8]:hdr[o + 8] + b],
                w66[hdr[o + 9]:hdr[o + 9] + b], w66[hdr[o + 10]])


@njit(**INLINE)
def extra_views(w, hdr):
    """The :data:`Extra` views of the work buffers, in the order of EXTRA_FIELDS."""
    w6, w3, _, w66 = w
    n = hdr[H_N]
    o = H_EXTRA
    return Extra(w6[hdr[o]:hdr[o] + n + 1], w3[hdr[o + 1]:hdr[o + 1] + n], w66[hdr[o + 2]:hdr[o + 2] + n],
                 w3[hdr[o + 3]:hdr[o + 3] + n], w3[hdr[o + 4]:hdr[o + 4] + n], w3[hdr[o + 5]:hdr[o + 5] + n],
                 w3[hdr[o + 6]:hdr[o + 6] + n], w3[hdr[o + 7]:hdr[o + 7] + n])


@njit(**INLINE)
def joint_terms(th, thd, thdd, R, wr, wdr, trig=None):
    """^kR_{k−1} = (Rx Ry Rz)^T (1), ^kw_k = ^kΩ Θ̇ (12) and d/dt ^kw_k (7) of every module; with ``trig``
    (n, 4) also (cos θ, sin θ, cos φ, sin φ), which the legs' rate map reuses (motors.legs_rate_map)."""
    for j in range(th.shape[0]):
        ct, st = cos_sin(th[j, 0])
        cp, sp = cos_sin(th[j, 1])
        cs, ss = cos_sin(th[j, 2])
        if trig is not None:
            trig[j, 0], trig[j, 1], trig[j, 2], trig[j, 3] = ct, st, cp, sp
        r = rpy_matrix(ct, st, cp, sp, cs, ss)
        for i in range(3):
            for m in range(3):
                R[j, m, i] = r[3 * i + m]  # the transpose
        dth, dph, dps = thd[j, 0], thd[j, 1], thd[j, 2]
        o = omega_child(cp, sp, cs, ss)
        e00, e01, e10, e11, e20 = omega_child_dot(cp, sp, cs, ss, dph, dps)
        wr[j, 0], wr[j, 1], wr[j, 2] = omega_child_times(o, (dth, dph, dps))
        a0, a1, a2 = omega_child_times(o, (thdd[j, 0], thdd[j, 1], thdd[j, 2]))
        wdr[j, 0] = (e00 * dth + e01 * dph) + a0
        wdr[j, 1] = (e10 * dth + e11 * dph) + a1
        wdr[j, 2] = (e20 * dth) + a2


@njit(**KERNEL)
def passes(buf, hdr, nu, m, wk, full, quat):
    """Steps i–ii (and iii when ``full``) of section IV.B at the :data:`Motion` m; V̇_0 lands in
    wk.body_accelerations[0]. ``quat`` (4,): the head quaternion (x, y, z, w), read only with gravity.
    Returns 0, or 1 when J^c_0 is not positive definite (V̇_0 is then NaN)."""
    joint_stage(buf, hdr, m.th, m.thd, m.thdd, wk)
    return velocity_stage(buf, hdr, nu, wk, full, quat)


@njit(**INLINE)
def joint_stage(buf, hdr, th, thd, thdd, wk):
    """The part of steps i–ii that depends on the joint motion only: R, w, ẇ, J^c_k (23), chol(J^c_0)."""
    joint_terms(th, thd, thdd, wk.R_child_parent, wk.rel_omega, wk.rel_omega_dot)
    composite_inertias(buf, hdr, wk)


@njit(**INLINE)
def composite_inertias(buf, hdr, wk):
    """J^c_k (23), tail to head, and chol(J^c_0), from R in wk: what depends on Θ alone."""
    R, Jc = wk.R_child_parent, wk.Jc
    n = hdr[H_N]
    od, ojt = hdr[H_D], hdr[H_JT]
    for i in range(6):
        for m in range(6):
            Jc[n, i, m] = buf[ojt + 36 * n + 6 * i + m]
    for k in range(n, 0, -1):
        set_transformed_inertia(R, buf[od + k - 1], Jc, k, buf, ojt + 36 * (k - 1))
    _cholesky(Jc, wk.L)


@njit(**INLINE)
def velocity_stage(buf, hdr, nu, wk, full, quat):
    """The rest of steps i–ii (twists, γ, β, β^c (24), V̇_0 (26)) and step iii when ``full``."""
    twists_biases(buf, hdr, nu, wk, quat)
    return composite_stage(buf, hdr, wk, full)


@njit(**INLINE)
def twists_biases(buf, hdr, nu, wk, quat):
    """Step i: the twists V_k (3), γ_k (5)–(8) and β_k (20), (37) (into wk.betac), from the joint terms in wk;
    with gravity, minus its wrenches (:func:`gravity_biases`, head quaternion ``quat``)."""
    R, V, gam, wr, wdr = wk.R_child_parent, wk.body_twists, wk.gamma, wk.rel_omega, wk.rel_omega_dot
    betac, fe = wk.betac, wk.fluid_velocity_wrenches
    n = hdr[H_N]
    nb = n + 1
    od, oms, oin = hdr[H_D], hdr[H_MS], hdr[H_I]
    # step i: twists (3) and biases γ (5)–(8), body by body
    for i in range(6):
        V[0, i] = nu[i]
    for k in range(1, nb):
        j = k - 1
        w0, w1, w2 = wr[j, 0], wr[j, 1], wr[j, 2]
        # V_k = [R(v + ω × p); R ω] + [0; w_k], p = [d_k, 0, 0]  (3)
        dk = buf[od + j]
        vx, vy, vz = V[j, 0], V[j, 1] + V[j, 5] * dk, V[j, 2] - V[j, 4] * dk
        ox, oy, oz = V[j, 3], V[j, 4], V[j, 5]
        for i in range(3):
            V[k, i] = R[j, i, 0] * vx + R[j, i, 1] * vy + R[j, i, 2] * vz
        rw0 = R[j, 0, 0] * ox + R[j, 0, 1] * oy + R[j, 0, 2] * oz
        rw1 = R[j, 1, 0] * ox + R[j, 1, 1] * oy + R[j, 1, 2] * oz
        rw2 = R[j, 2, 0] * ox + R[j, 2, 1] * oy + R[j, 2, 2] * oz
        V[k, 3], V[k, 4], V[k, 5] = rw0 + w0, rw1 + w1, rw2 + w2
        # ξ_k (6) + a_k ẇ_k (5): [R (ω × (ω × p)); (R ω) × w + ẇ]
        c1, c2 = oz * dk, -(oy * dk)  # ω × p = [0, ω_z d, −ω_y d]
        x0, x1, x2 = oy * c2 - oz * c1, -(ox * c2), ox * c1
        for i in range(3):
            gam[j, i] = R[j, i, 0] * x0 + R[j, i, 1] * x1 + R[j, i, 2] * x2
        gam[j, 3] = (rw1 * w2 - rw2 * w1) + wdr[j, 0]
        gam[j, 4] = (rw2 * w0 - rw0 * w2) + wdr[j, 1]
        gam[j, 5] = (rw0 * w1 - rw1 * w0) + wdr[j, 2]
    # β_k = f'_ek + [ω × (ω × MS); ω × (I ω)]  (20), (37)
    if hdr[H_REACTIVE] != 0:
        fluid_velocity(buf, hdr, V, fe)
    else:
        for k in range(nb):
            for i in range(6):
                fe[k, i] = 0.0
    for k in range(nb):
        ox, oy, oz = V[k, 3], V[k, 4], V[k, 5]
        p = oms + 3 * k
        m0, m1, m2 = buf[p], buf[p + 1], buf[p + 2]
        y0, y1, y2 = oy * m2 - oz * m1, oz * m0 - ox * m2, ox * m1 - oy * m0
        p = oin + 9 * k
        i0 = buf[p] * ox + buf[p + 1] * oy + buf[p + 2] * oz
        i1 = buf[p + 3] * ox + buf[p + 4] * oy + buf[p + 5] * oz
        i2 = buf[p + 6] * ox + buf[p + 7] * oy + buf[p + 8] * oz
        betac[k, 0] = fe[k, 0] + (oy * y2 - oz * y1)
        betac[k, 1] = fe[k, 1] + (oz * y0 - ox * y2)
        betac[k, 2] = fe[k, 2] + (ox * y1 - oy * y0)
        betac[k, 3] = fe[k, 3] + (oy * i2 - oz * i1)
        betac[k, 4] = fe[k, 4] + (oz * i0 - ox * i2)
        betac[k, 5] = fe[k, 5] + (ox * i1 - oy * i0)
    if hdr[H_GRAVITY] != 0:  # at g = 0 nothing of gravity runs
        gravity_biases(buf, hdr, R, betac, quat)


@njit(**INLINE)
def composite_stage(buf, hdr, wk, full):
    """Step ii: composite biases β^c_k (24) from β_k in wk.betac, V̇_0 (26); step iii when ``full``."""
    R, gam, betac, Jc, acc, f, Lc = (wk.R_child_parent, wk.gamma, wk.betac, wk.Jc, wk.body_accelerations,
                                     wk.wrenches, wk.L)
    n = hdr[H_N]
    od = hdr[H_D]
    # step ii: composite biases (24), tail to head (J^c_k from joint_stage)
    for k in range(n, 0, -1):
        j = k - 1
        dk = buf[od + j]
        # y = β^c_k + J^c_k γ_k, then T^T y = [R^T y_f; p̂ (R^T y_f) + R^T y_m]
        y0, y1, y2, y3, y4, y5 = (_row_dot(Jc, k, 0, gam, j) + betac[k, 0], _row_dot(Jc, k, 1, gam, j) + betac[k, 1],
                                  _row_dot(Jc, k, 2, gam, j) + betac[k, 2], _row_dot(Jc, k, 3, gam, j) + betac[k, 3],
                                  _row_dot(Jc, k, 4, gam, j) + betac[k, 4], _row_dot(Jc, k, 5, gam, j) + betac[k, 5])
        w0, w1, w2, w3, w4, w5 = wrench_to_parent(R, j, dk, (y0, y1, y2, y3, y4, y5))
        betac[j, 0] += w0
        betac[j, 1] += w1
        betac[j, 2] += w2
        betac[j, 3] += w3
        betac[j, 4] += w4
        betac[j, 5] += w5
    # (26): V̇_0 = −(J^c_0)^{-1} β^c_0 (f_0 = 0), with the Cholesky factor of joint_stage
    _cholesky_solve(Lc, betac, acc)
    if full:
        _forward_wrenches(buf, hdr, R, gam, Jc, betac, acc, f)
    return 0 if Lc[0, 0] == Lc[0, 0] else 1


@njit(**INLINE)
def wrench_to_parent(R, j, dk, y):
    """^kT_{k−1}ᵀ y for a wrench y (6-tuple) at O_k in Σ_k: [Rᵀ y_f; p̂ (Rᵀ y_f) + Rᵀ y_m] at O_{k−1} in
    Σ_{k−1}, R = R[j] = ^kR_{k−1}, p = [d_k, 0, 0]; a 6-tuple."""
    y0, y1, y2, y3, y4, y5 = y
    f0 = R[j, 0, 0] * y0 + R[j, 1, 0] * y1 + R[j, 2, 0] * y2
    f1 = R[j, 0, 1] * y0 + R[j, 1, 1] * y1 + R[j, 2, 1] * y2
    f2 = R[j, 0, 2] * y0 + R[j, 1, 2] * y1 + R[j, 2, 2] * y2
    n0 = R[j, 0, 0] * y3 + R[j, 1, 0] * y4 + R[j, 2, 0] * y5
    n1 = R[j, 0, 1] * y3 + R[j, 1, 1] * y4 + R[j, 2, 1] * y5
    n2 = R[j, 0, 2] * y3 + R[j, 1, 2] * y4 + R[j, 2, 2] * y5
    return f0, f1, f2, n0, n1 - dk * f2, n2 + dk * f1


@njit(**INLINE)
def _row_dot(J, k, i, g, j):
    """Σ_m J[k, i, m] g[j, m] over the 6 columns."""
    return (J[k, i, 0] * g[j, 0] + J[k, i, 1] * g[j, 1] + J[k, i, 2] * g[j, 2] + J[k, i, 3] * g[j, 3]
            + J[k, i, 4] * g[j, 4] + J[k, i, 5] * g[j, 5])


@njit(**KERNEL)
def _cholesky(Jc, L):
    """L L^T = J^c_0 (6×6, symmetric positive definite); L is NaN when J^c_0 is not."""
    for i in range(6):
        for j in range(i + 1):
            s = Jc[0, i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            if i == j:
                if not s > 0.0:
                    L[:, :] = np.nan
                    return
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]


@njit(**KERNEL)
def _cholesky_solve(L, betac, acc):
    """acc[0] = −(L L^T)^{-1} β^c_0 (26)."""
    for i in range(6):
        s = betac[0, i]
        for p in range(i):
            s -= L[i, p] * acc[0, p]
        acc[0, i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = acc[0, i]
        for p in range(i + 1, 6):
            s -= L[p, i] * acc[0, p]
        acc[0, i] = s / L[i, i]
    for i in range(6):
        acc[0, i] = -acc[0, i]


@njit(**INLINE)
def transport_acceleration(R, dk, gam, acc, k):
    """acc[k] = ^kT_{k−1} acc[k−1] + γ_k (8), T applied through R = ^kR_{k−1} and p = [d_k, 0, 0]."""
    j = k - 1
    ax, ay, az = acc[j, 0], acc[j, 1] + acc[j, 5] * dk, acc[j, 2] - acc[j, 4] * dk
    bx, by, bz = acc[j, 3], acc[j, 4], acc[j, 5]
    for i in range(3):
        acc[k, i] = (R[j, i, 0] * ax + R[j, i, 1] * ay + R[j, i, 2] * az) + gam[j, i]
        acc[k, 3 + i] = (R[j, i, 0] * bx + R[j, i, 1] * by + R[j, i, 2] * bz) + gam[j, 3 + i]


@njit(**KERNEL)
def _forward_wrenches(buf, hdr, R, gam, Jc, betac, acc, f):
    """Step iii: V̇_k = ^kT_{k−1} V̇_{k−1} + γ_k (8) and f_k = J^c_k V̇_k + β^c_k (22)."""
    od = hdr[H_D]
    for k in range(1, hdr[H_N] + 1):
        j = k - 1
        transport_acceleration(R, buf[od + j], gam, acc, k)
        for i in range(6):
            f[j, i] = (Jc[k, i, 0] * acc[k, 0] + Jc[k, i, 1] * acc[k, 1] + Jc[k, i, 2] * acc[k, 2]
                       + Jc[k, i, 3] * acc[k, 3] + Jc[k, i, 4] * acc[k, 4] + Jc[k, i, 5] * acc[k, 5]) + betac[k, i]


@njit(**INLINE)
def generalized_force(th, f, j, out):
    """out (3,) = τ_Θ = ^kΩ^T ^kn_k of module j + 1 from its wrench row f[j] (^kΩ of eq. 12)."""
    cp, sp = math.cos(th[j, 1]), math.sin(th[j, 1])
    cs, ss = math.cos(th[j, 2]), math.sin(th[j, 2])
    out[0], out[1], out[2] = omega_child_t_times(omega_child(cp, sp, cs, ss), (f[j, 3], f[j, 4], f[j, 5]))


@njit(**JIT)
def check_inputs(n, nu, th, thd, thdd, finite):
    """0 when the shapes are (6,), (n, 3) ×3 (and, with ``finite``, every value is finite), else 1."""
    if nu.shape[0] != 6 or th.shape[0] != n or thd.shape[0] != n or thdd.shape[0] != n:
        return 1
    if th.shape[1] != 3 or thd.shape[1] != 3 or thdd.shape[1] != 3:
        return 1
    if not finite:
        return 0
    for i in range(6):
        if not math.isfinite(nu[i]):
            return 1
    for j in range(n):
        for i in range(3):
            if not (math.isfinite(th[j, i]) and math.isfinite(thd[j, i]) and math.isfinite(thdd[j, i])):
                return 1
    return 0


@njit(**INLINE)
def _head_acceleration(buf, hdr, nu, th, thd, thdd, quat, out):
    n = hdr[H_N]
    if check_inputs(n, nu, th, thd, thdd, OFF) != 0 or out.shape[0] != 6 or quat.shape[0] != 4:
        return 2
    finite = True
    for i in range(6):  # the head's linear velocity does not reach the result in vacuum: check it here
        finite = finite and math.isfinite(nu[i])
    wk = work_views(new_work(hdr), hdr)
    st = passes(buf, hdr, nu, Motion(th, thd, thdd), wk, OFF, quat)
    for i in range(6):
        out[i] = wk.body_accelerations[0, i]
        finite = finite and math.isfinite(out[i])
    return st if finite else 3


@njit(**JIT)
def head_acceleration_entry(buf, hdr, nu, th, thd, thdd, out):
    """out (6,) = V̇_0 of eq. (26), the head at the identity attitude (what gravity sees). Returns 2 for
    wrong shapes, 3 when the head twist or the result is not finite (a non-finite Θ, Θ̇ or Θ̈ always
    makes the result so; the caller then checks the inputs), 1 if J^c_0 is not SPD, else 0. Checking
    the six outputs costs less than checking the 9n inputs."""
    return _head_acceleration(buf, hdr, nu, th, thd, thdd, IDENTITY, out)


@njit(**JIT)
def head_acceleration_oriented_entry(buf, hdr, nu, th, thd, thdd, quat, out):
    """:func:`head_acceleration_entry` with the head quaternion ``quat`` (4,) (x, y, z, w), for gravity."""
    return _head_acceleration(buf, hdr, nu, th, thd, thdd, quat, out)


CHECK, MOTORS = 1, 2  # the flags of the inverse-dynamics entries


@njit(**JIT)
def inverse_dynamics_entry(buf, hdr, nu, th, thd, thdd, flat, flags):
    """All three passes into the flat work buffer: every field of InverseDynamicsResult (the head at the
    identity attitude). ``flags``: CHECK (finite inputs), MOTORS (the motor terms). Returns 2 for bad
    inputs, 1 if J^c_0 is not SPD, 10 + the motor failure code (motors.py) when a module leaves its
    workspace or is singular, else 0."""
    return _inverse_dynamics(buf, hdr, (nu, IDENTITY), Motion(th, thd, thdd), flat, flags)


@njit(**JIT)
def inverse_dynamics_oriented_entry(buf, hdr, head, th, thd, thdd, flat, flags):
    """:func:`inverse_dynamics_entry` with the head's attitude: head (10,) = [q; ν], the quaternion (x, y,
    z, w) then the twist, as y[3:13] of the state (eelsim.sim.state), for gravity."""
    if head.shape[0] != 10:
        return 2
    return _inverse_dynamics(buf, hdr, (head[4:10], head[0:4]), Motion(th, thd, thdd), flat, flags)


@njit(**INLINE)
def _inverse_dynamics(buf, hdr, state, m, flat, flags):
    """The entries' passes; state = (ν (6,), q (4,))."""
    nu, quat = state
    th, thd, thdd = m.th, m.thd, m.thdd
    check, motors = (flags & CHECK) != 0, (flags & MOTORS) != 0
    n = hdr[H_N]
    r = H_ROWS
    if check_inputs(n, nu, th, thd, thdd, check) != 0 or quat.shape[0] != 4 or \
            flat.shape[0] != 6 * hdr[r] + 3 * hdr[r + 1] + 9 * hdr[r + 2] + 36 * hdr[r + 3]:
        return 2
    w = work_groups(flat, hdr)
    wk, ex = work_views(w, hdr), extra_views(w, hdr)
    st = passes(buf, hdr, nu, m, wk, ON, quat)
    fluid_full(buf, hdr, wk.fluid_velocity_wrenches, wk.body_accelerations, ex.fluid_wrenches)
    R, f, T, P, tau = wk.R_child_parent, wk.wrenches, ex.T, ex.offsets, ex.generalized_forces
    for j in range(n):
        d = buf[hdr[H_D] + j]
        P[j, 0], P[j, 1], P[j, 2] = d, 0.0, 0.0
        for i in range(6):
            for m in range(6):
                T[j, i, m] = 0.0
        for i in range(3):
            for m in range(3):
                T[j, i, m] = R[j, i, m]
                T[j, 3 + i, 3 + m] = R[j, i, m]
            # −R p̂ = [0, −d R[:, 2], d R[:, 1]]
            T[j, i, 4] = -(R[j, i, 2] * d)
            T[j, i, 5] = R[j, i, 1] * d
        generalized_force(th, f, j, tau[j])
    if st == 0 and motors and hdr[H_LEGS] != 0:
        code = motor_terms(buf, hdr, MotorIn(th, thd, thdd, f[:, 3:]),
                           MotorOut(ex.motor_angles, ex.motor_rates, ex.motor_accelerations, ex.motor_torques))
        if code != 0:
            return 10 + code
    return st
