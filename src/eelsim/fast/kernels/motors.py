"""Compiled motor angles, rates, accelerations and torques of the parallel modules.

The same formulas as :mod:`eelsim.mechanism.legs` (paper appendix, docs/model.md §8, §9), one
module at a time, for any :class:`~eelsim.mechanism.ModuleGeometry` (opposed mounting
included). The leg rows come from :func:`eelsim.fast.pack.model.pack_model`. Failures are not raised
here: a status code flags the first failing module, and the caller re-runs the reference at that
instant to raise the reference's exact :class:`~eelsim.WorkspaceError` or
:class:`~eelsim.SingularityError`.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from ...mechanism.friction import COULOMB_VELOCITY
from ...mechanism.geometry import SINGULAR_TOL
from ..pack.model import (
    H_LANES,
    H_LEG,
    H_LEGS,
    H_N,
    LANE_PARAMS,
    LANES,
    LEG_BRANCH,
    LEG_CRANK,
    LEG_FS,
    LEG_FV,
    LEG_IA,
    LEG_OPPOSED,
    LEG_PIVOT,
    LEG_PLATFORM,
    LEG_ROD,
    LEG_WIDTH,
)
from ..runtime.cache import INLINE, KERNEL, OFF, ON
from .rotations import cos_sin, omega_parent_dot_times, omega_parent_times, rpy_matrix

__all__ = ["motor_terms", "motor_terms_jacobian", "legs_rate_map", "LANE_SCRATCH", "lean_motors", "loop_equation", "OK",
           "PITCH_SINGULAR", "OUT_OF_WORKSPACE", "LEG_SINGULAR", "MotorIn", "MotorOut"]

MotorIn = namedtuple("MotorIn", ["th", "thd", "thdd", "moments"])
"""What the motor terms are computed at: Θ, Θ̇, Θ̈ and the joint moments ^kn_k, each (n, 3)."""
MotorOut = namedtuple("MotorOut", ["q", "qd", "qdd", "torque"])
"""The motor angles, rates, accelerations and torques Γ, each (n, 3), written in place."""

OK, PITCH_SINGULAR, OUT_OF_WORKSPACE, LEG_SINGULAR = 0, 1, 2, 3
_TOL = SINGULAR_TOL


@njit(**INLINE)
def _platform_point(R, row, off):
    """^{k−1}P_Ci = ^{k−1}R_k ^kP_Ci (43) for the rotation R (9-tuple) of the mechanism's pose."""
    x, y, z = row[off], row[off + 1], row[off + 2]
    return ((R[0] * x + R[1] * y) + R[2] * z, (R[3] * x + R[4] * y) + R[5] * z, (R[6] * x + R[7] * y) + R[8] * z)


@njit(**INLINE)
def _leg_geometry(row, i, Rm, s, co):
    """Leg i (0, 1) of the mechanism at motor angle q (s, co = sin q, cos q): the platform point P,
    B', B'' (the crank's first and second derivatives in q), u = B − P, u·B' and row i of
    ^{k−1}J_k^{−1}, (P × u)/(u·B')."""
    c, e = row[LEG_CRANK], 1.0 if i == 0 else -1.0
    P = _platform_point(Rm, row, LEG_PLATFORM + 3 * i)
    A0, A1, A2 = row[LEG_PIVOT + 3 * i], row[LEG_PIVOT + 3 * i + 1], row[LEG_PIVOT + 3 * i + 2]
    B = (A0 + c * (-e * s), A1 + c * co, A2 + c * 0.0)
    B1 = (c * (-e * co), c * -s, c * 0.0)
    B2 = (c * (e * s), c * -co, c * 0.0)
    u = (B[0] - P[0], B[1] - P[1], B[2] - P[2])
    ub = (u[0] * B1[0] + u[1] * B1[1]) + u[2] * B1[2]
    iu = 1.0 / ub  # one division for the row
    jr = ((P[1] * u[2] - P[2] * u[1]) * iu, (P[2] * u[0] - P[0] * u[2]) * iu, (P[0] * u[1] - P[1] * u[0]) * iu)
    return P, B1, B2, u, ub, jr


@njit(**INLINE)
def _leg_acceleration(g, qd, w, wd):
    """q̈_i of the leg of geometry ``g`` (:func:`_leg_geometry`) at rate qd, from the second derivative
    of ‖B_i − P_Ci‖² = L² (platform rates w, ẇ in the mechanism frame)."""
    P, B1, B2, u, ub = g[0], g[1], g[2], g[3], g[4]
    Pd = (w[1] * P[2] - w[2] * P[1], w[2] * P[0] - w[0] * P[2], w[0] * P[1] - w[1] * P[0])
    Pdd = ((wd[1] * P[2] - wd[2] * P[1]) + (w[1] * Pd[2] - w[2] * Pd[1]),
           (wd[2] * P[0] - wd[0] * P[2]) + (w[2] * Pd[0] - w[0] * Pd[2]),
           (wd[0] * P[1] - wd[1] * P[0]) + (w[0] * Pd[1] - w[1] * Pd[0]))
    ud = (B1[0] * qd - Pd[0], B1[1] * qd - Pd[1], B1[2] * qd - Pd[2])
    q2 = qd * qd
    uu = (ud[0] * ud[0] + ud[1] * ud[1]) + ud[2] * ud[2]
    up = (u[0] * (B2[0] * q2 - Pdd[0]) + u[1] * (B2[1] * q2 - Pdd[1])) + u[2] * (B2[2] * q2 - Pdd[2])
    return -(uu + up) / ub


@njit(**INLINE)
def loop_equation(row, i, Rm):
    """(a, b, h) of leg i's loop equation a cos q + b sin q = h at the mechanism pose Rm (9-tuple)
    (mechanism.legs.loop_equation)."""
    L, c, e = row[LEG_ROD], row[LEG_CRANK], 1.0 if i == 0 else -1.0
    P = _platform_point(Rm, row, LEG_PLATFORM + 3 * i)
    o = LEG_PIVOT + 3 * i
    d0, d1, d2 = row[o] - P[0], row[o + 1] - P[1], row[o + 2] - P[2]
    return 2 * c * d1, -2 * c * e * d0, (L**2 - ((d0 * d0 + d1 * d1) + d2 * d2)) - c**2


@njit(**INLINE)
def _solve_legs(row, i, Rm, want_q):
    """Motor angle of leg i by atan2 on branch σ_i (NaN unless ``want_q``: the rates and torques need only
    its sine and cosine); returns (q, disc, √max(disc, 0), sin q, cos q) (mechanism.legs._solve_legs)."""
    a, b, h = loop_equation(row, i, Rm)
    disc = a * a + b * b - h * h
    root = math.sqrt(max(disc, 0.0))
    den = b - row[LEG_BRANCH + i] * root
    y, x = (h - a) * math.copysign(1.0, den), abs(den)
    # q = 2 atan2(y, x): sin q and cos q follow from tan(q/2) = y/x without two more calls
    ir2 = 1.0 / (x * x + y * y)
    return 2 * math.atan2(y, x) if want_q else math.nan, disc, root, 2 * x * y * ir2, (x * x - y * y) * ir2


@njit(**INLINE)
def _solve3t(J, b):
    """x with J^T x = b for a 3×3 J (9-tuple, row-major): x = adj(J^T) b / det J (well conditioned here)."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = J[0], J[3], J[6], J[1], J[4], J[7], J[2], J[5], J[8]
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    x0 = (c00 * b[0] + (a02 * a21 - a01 * a22) * b[1] + (a01 * a12 - a02 * a11) * b[2]) / det
    x1 = (c01 * b[0] + (a00 * a22 - a02 * a20) * b[1] + (a02 * a10 - a00 * a12) * b[2]) / det
    x2 = (c02 * b[0] + (a01 * a20 - a00 * a21) * b[1] + (a00 * a11 - a01 * a10) * b[2]) / det
    return x0, x1, x2


@njit(**KERNEL)
def motor_terms(buf, hdr, x, out):
    """q, q̇, q̈ and Γ (:data:`MotorOut`) of every module at x (:data:`MotorIn`); returns the first failure
    code. Codes: 0 ok, 1 |cos φ| < 1e-3, 2 a leg out of reach, 3 a leg singularity |u_i·B_i'| < 1e-3 L c.
    Rows of failing modules hold NaN.
    """
    q = out.q
    no_h = q.reshape((q.shape[0], 3, 1))  # never written (want_h False): numba types the branch, so a 3-D view
    return _modules(buf, hdr, x, out, no_h, OFF, ON)


@njit(**KERNEL)
def motor_terms_jacobian(buf, hdr, x, out, H, want_q):
    """:func:`motor_terms`, and H (n, 3, 3) with q̇ = H Θ̇ (so q̈ = H Θ̈ + q̈⁰): rows 1, 2 are
    J⁻¹ ^{k−1}Ω(Θ) (eq. 13, 46–52, the rates' own map), row 3 picks θ̇ (the roll motor turns the
    module directly). One pass of the legs instead of one per column of H. Without ``want_q`` the
    two legs' motor angles are NaN (a torque-driven stage needs only their rates)."""
    return _modules(buf, hdr, x, out, H, ON, want_q)


@njit(**INLINE)
def _modules(buf, hdr, x, out, H, want_h, want_q):
    """Every module's motor terms (and H with ``want_h``); the first failure code."""
    n = hdr[H_N]
    first = OK
    for j in range(n):
        code = _module(buf, hdr[H_LEG] + LEG_WIDTH * j, j, x, out, H, want_h, want_q)
        if code != OK and first == OK:
            first = code
    return first


@njit(**INLINE)
def _legs(row, Rm, cp, want_q):
    """Both legs of a mechanism at its pose Rm (9-tuple; cp = cos φ): the failure code (pitch, reach,
    singularity, in that order), the motor angles (NaN unless ``want_q``) and each leg's geometry."""
    code = OK
    if abs(cp) < _TOL:
        code = PITCH_SINGULAR
    qa, da, ra, sa, ca = _solve_legs(row, 0, Rm, want_q)
    qb, db, rb, sb, cb = _solve_legs(row, 1, Rm, want_q)
    Lc = row[LEG_ROD] * row[LEG_CRANK]
    if code == OK and (da < 0 or db < 0):
        code = OUT_OF_WORKSPACE
    if code == OK and (0.5 * ra < _TOL * Lc or 0.5 * rb < _TOL * Lc):  # ra = √da here (da ≥ 0)
        code = LEG_SINGULAR
    ga, gb = _leg_geometry(row, 0, Rm, sa, ca), _leg_geometry(row, 1, Rm, sb, cb)
    if code == OK and (abs(ga[4]) < _TOL * Lc or abs(gb[4]) < _TOL * Lc):
        code = LEG_SINGULAR
    return code, qa, qb, ga, gb


@njit(**INLINE)
def _rate_rows(ga, gb, ct, st, cp, sp, sg, opp):
    """Robot-frame ^{k−1}J_k^{−1} (9-tuple, rows = the motors): the legs' rows (P × u)/(u·B'), then (52)'s
    corrected (1, Sθ tφ, −Cθ tφ) with the mechanism's φ; on opposed modules P J⁻¹(SΘ) S (rows 1 ↔ 2,
    columns × S)."""
    tp = (sg * sp) / cp
    r1, r2 = (gb[5], ga[5]) if opp else (ga[5], gb[5])
    return (r1[0], sg * r1[1], sg * r1[2], r2[0], sg * r2[1], sg * r2[2], 1.0, sg * (st * tp), sg * (-ct * tp))


@njit(**INLINE)
def _rate_map(Jr, ct, st, cp, sp):
    """Rows 1, 2 of ∂q̇/∂Θ̇ (a 6-tuple, row-major): the rows of Jr times the columns of ^{k−1}Ω(Θ) (13),
    (1, 0, 0), (0, Cθ, Sθ) and (Sφ, −SθCφ, CθCφ) (rotations.omega_parent_times)."""
    o21, o22 = -st * cp, ct * cp
    return (Jr[0], Jr[1] * ct + Jr[2] * st, (Jr[0] * sp + Jr[1] * o21) + Jr[2] * o22,
            Jr[3], Jr[4] * ct + Jr[5] * st, (Jr[3] * sp + Jr[4] * o21) + Jr[5] * o22)


@njit(**INLINE)
def _set_rate_map(Jr, ct, st, cp, sp, HJ, j):
    """HJ[j] = ∂q̇/∂Θ̇: rows 1, 2 = Jr rows · ^{k−1}Ω(Θ) (13), row 3 picks θ̇ (the roll motor turns the module)."""
    h = _rate_map(Jr, ct, st, cp, sp)
    HJ[j, 0, 0], HJ[j, 0, 1], HJ[j, 0, 2] = h[0], h[1], h[2]
    HJ[j, 1, 0], HJ[j, 1, 1], HJ[j, 1, 2] = h[3], h[4], h[5]
    HJ[j, 2, 0], HJ[j, 2, 1], HJ[j, 2, 2] = 1.0, 0.0, 0.0


@njit(**INLINE)
def _mirrored(r, sg):
    """The mechanism's pose S ^{k−1}R_k S (9-tuple) from ^kR_{k−1} (9-tuple, row-major; S = diag(1, sg, sg))."""
    return (r[0], sg * r[3], sg * r[6], sg * r[1], r[4], r[7], sg * r[2], r[5], r[8])


# the scratch of legs_rate_map, rows of LANES: its inputs ^kR_{k−1} (9, row-major), cos θ, sin θ, cos φ, sin φ,
# Θ̇ (3); its outputs H's first two rows (6), q̇_1, q̇_2, the failure code
_R, _TRIG, _THD, _H, _QD, _CODE = 0, 9, 13, 16, 22, 24
LANE_SCRATCH = 25 * LANES
FEW = 6  # below it the modules go one by one (measured: 0.14 µs for 2 modules, against 0.31 µs in lanes)


@njit(**INLINE)
def _lane_row(T, l):
    """The leg row (its first LANE_PARAMS entries, a tuple) of lane l of a block T of the lane table."""
    B = LANES
    return (T[l], T[B + l], T[2 * B + l], T[3 * B + l], T[4 * B + l], T[5 * B + l], T[6 * B + l], T[7 * B + l],
            T[8 * B + l], T[9 * B + l], T[10 * B + l], T[11 * B + l], T[12 * B + l], T[13 * B + l], T[14 * B + l],
            T[15 * B + l], T[16 * B + l])


@njit(**INLINE)
def _lanes(T, S):
    """The legs of the LANES modules of one block (lane table T, scratch S): each lane is one module's
    :func:`_legs` and :func:`_rate_map`, and no lane branches, so the compiler runs LANES of them at once
    in SIMD registers."""
    B = LANES
    for l in range(B):
        row = _lane_row(T, l)
        opp = row[LEG_OPPOSED] != 0.0
        sg = -1.0 if opp else 1.0
        ct, st, cp, sp = S[_TRIG * B + l], S[(_TRIG + 1) * B + l], S[(_TRIG + 2) * B + l], S[(_TRIG + 3) * B + l]
        r = (S[l], S[B + l], S[2 * B + l], S[3 * B + l], S[4 * B + l], S[5 * B + l], S[6 * B + l], S[7 * B + l],
             S[8 * B + l])
        code, _, _, ga, gb = _legs(row, _mirrored(r, sg), cp, False)
        h = _rate_map(_rate_rows(ga, gb, ct, st, cp, sp, sg, opp), ct, st, cp, sp)
        S[_H * B + l], S[(_H + 1) * B + l], S[(_H + 2) * B + l] = h[0], h[1], h[2]
        S[(_H + 3) * B + l], S[(_H + 4) * B + l], S[(_H + 5) * B + l] = h[3], h[4], h[5]
        t0, t1, t2 = S[_THD * B + l], S[(_THD + 1) * B + l], S[(_THD + 2) * B + l]
        S[_QD * B + l] = (h[0] * t0 + h[1] * t1) + h[2] * t2
        S[(_QD + 1) * B + l] = (h[3] * t0 + h[4] * t1) + h[5] * t2
        S[_CODE * B + l] = code


@njit(**INLINE)
def _one_by_one(buf, hdr, R, trig, thd, H, qd, want_h):
    """:func:`legs_rate_map` one module at a time."""
    first = OK
    for j in range(hdr[H_N]):
        o = hdr[H_LEG] + LEG_WIDTH * j
        row = buf[o:o + LEG_WIDTH]
        opp = row[LEG_OPPOSED] != 0.0
        sg = -1.0 if opp else 1.0
        ct, st, cp, sp = trig[j, 0], trig[j, 1], trig[j, 2], trig[j, 3]
        r = (R[j, 0, 0], R[j, 0, 1], R[j, 0, 2], R[j, 1, 0], R[j, 1, 1], R[j, 1, 2], R[j, 2, 0], R[j, 2, 1], R[j, 2, 2])
        code, _, _, ga, gb = _legs(row, _mirrored(r, sg), cp, False)
        if code != OK and first == OK:
            first = code
        if want_h:
            _set_rate_map(_rate_rows(ga, gb, ct, st, cp, sp, sg, opp), ct, st, cp, sp, H, j)
            for i in range(2):
                qd[j, i] = (H[j, i, 0] * thd[j, 0] + H[j, i, 1] * thd[j, 1]) + H[j, i, 2] * thd[j, 2]
            qd[j, 2] = thd[j, 0]
    return first


@njit(**KERNEL)
def legs_rate_map(buf, hdr, frames, thd, H, qd, want_h, S):
    """The legs of every module at the joint terms of a stage, frames = (^kR_{k−1} = R (n, 3, 3), ``trig``
    (n, 4)) from :func:`eelsim.fast.kernels.passes.joint_terms` (no trigonometry here): with ``want_h`` H (n, 3, 3) and
    q̇ = H Θ̇ (n, 3), as :func:`motor_terms_jacobian` (without the accelerations, angles and torques,
    which a motor-output stage of a model without rotor inertia or friction does not need); without, only
    the check that the legs reach the pose. Returns the first failure code. ``S``: LANE_SCRATCH floats.

    LANES modules at a time (:func:`_lanes`, on the lane table hdr[H_LANES] of eelsim.fast.pack.model): their
    inputs gathered into S, the spare lanes of the last block computing the last module again. Fewer than
    FEW modules go one by one (a block of 16 lanes costs more than they do)."""
    R, trig = frames
    n = hdr[H_N]
    B = LANES
    first = OK
    if hdr[H_LEGS] == 0:
        return OK
    if n < FEW:
        return _one_by_one(buf, hdr, R, trig, thd, H, qd, want_h)
    for j0 in range(0, n, B):
        for l in range(B):
            j = min(j0 + l, n - 1)
            for a in range(3):
                for b in range(3):
                    S[(_R + 3 * a + b) * B + l] = R[j, a, b]
            for a in range(4):
                S[(_TRIG + a) * B + l] = trig[j, a]
            for a in range(3):
                S[(_THD + a) * B + l] = thd[j, a]
        o = hdr[H_LANES] + j0 * LANE_PARAMS  # block j0 // B
        _lanes(buf[o:o + B * LANE_PARAMS], S)
        for l in range(min(B, n - j0)):
            j = j0 + l
            code = int(S[_CODE * B + l])
            if code != OK and first == OK:
                first = code
            if want_h:
                H[j, 0, 0], H[j, 0, 1], H[j, 0, 2] = S[_H * B + l], S[(_H + 1) * B + l], S[(_H + 2) * B + l]
                H[j, 1, 0], H[j, 1, 1], H[j, 1, 2] = S[(_H + 3) * B + l], S[(_H + 4) * B + l], S[(_H + 5) * B + l]
                H[j, 2, 0], H[j, 2, 1], H[j, 2, 2] = 1.0, 0.0, 0.0
                qd[j, 0], qd[j, 1], qd[j, 2] = S[_QD * B + l], S[(_QD + 1) * B + l], thd[j, 0]
    return first


@njit(**KERNEL)
def _module(buf, o, j, x, out, HJ, want_h, want_q):
    """Motor terms of module j + 1 (leg row at buf[o:o + LEG_WIDTH]) at x (:data:`MotorIn`) into ``out``
    (:data:`MotorOut`); arrays indexed, not sliced; with ``want_h`` also HJ[j] = ∂q̇/∂Θ̇ (n, 3, 3)."""
    TH, THD, THDD, NK = x.th, x.thd, x.thdd, x.moments
    Q, QD, QDD, TQ = out.q, out.qd, out.qdd, out.torque
    row = buf[o:o + LEG_WIDTH]
    th = (TH[j, 0], TH[j, 1], TH[j, 2])
    thd = (THD[j, 0], THD[j, 1], THD[j, 2])
    thdd = (THDD[j, 0], THDD[j, 1], THDD[j, 2])
    nk = (NK[j, 0], NK[j, 1], NK[j, 2])
    opp = row[LEG_OPPOSED] != 0.0
    sg = -1.0 if opp else 1.0  # S = Rx(π) = diag(1, −1, −1) on the opposed modules
    thdm = (thd[0], sg * thd[1], sg * thd[2])
    thddm = (thdd[0], sg * thdd[1], sg * thdd[2])
    ct, st = cos_sin(th[0])
    cp, sp = cos_sin(th[1])
    cs, ss = cos_sin(th[2])
    # the mirrored pose (θ, −φ, −ψ) has the cosines of the pose and the sines of θ, sg·φ, sg·ψ
    Rm = rpy_matrix(ct, st, cp, sg * sp, cs, sg * ss)
    code, qa, qb, ga, gb = _legs(row, Rm, cp, want_q)
    # mechanism-frame rates: ^{k−1}w = Ω(Θ_m) Θ̇_m (13), ẇ = Ω̇ Θ̇_m + Ω Θ̈_m
    spm = sg * sp
    w = omega_parent_times((ct, st, cp, spm), thdm)
    wd1 = omega_parent_dot_times((ct, st, cp, spm), thdm[0], thdm[1], thdm)
    wd2 = omega_parent_times((ct, st, cp, spm), thddm)
    wd = (wd1[0] + wd2[0], wd1[1] + wd2[1], wd1[2] + wd2[2])
    Jr = _rate_rows(ga, gb, ct, st, cp, sp, sg, opp)
    # robot-frame ^{k−1}w_k from the unmirrored pose, then q̇ (rates first, since q̈ needs them)
    wr = omega_parent_times((ct, st, cp, sp), thd)
    qd0 = Jr[0] * wr[0] + Jr[1] * wr[1] + Jr[2] * wr[2]
    qd1 = Jr[3] * wr[0] + Jr[4] * wr[1] + Jr[5] * wr[2]
    qd2 = thd[0]
    # q̈ in the mechanism frame with the mechanism's own labels
    qdm_a, qdm_b = (qd1, qd0) if opp else (qd0, qd1)
    qdd_a, qdd_b = _leg_acceleration(ga, qdm_a, w, wd), _leg_acceleration(gb, qdm_b, w, wd)
    q0, q1 = (qb, qa) if opp else (qa, qb)
    qdd0, qdd1 = (qdd_b, qdd_a) if opp else (qdd_a, qdd_b)
    Q[j, 0], Q[j, 1], Q[j, 2] = q0, q1, th[0]
    QD[j, 0], QD[j, 1], QD[j, 2] = qd0, qd1, qd2
    QDD[j, 0], QDD[j, 1], QDD[j, 2] = qdd0, qdd1, thdd[0]
    # Γ = J⁻ᵀ ^{k−1}n_k + I_a q̈ + F_v q̇ + F_s s(q̇), ^{k−1}n_k = ^{k−1}R_k ^kn_k
    R = Rm if not opp else rpy_matrix(ct, st, cp, sp, cs, ss)
    npar = (R[0] * nk[0] + R[1] * nk[1] + R[2] * nk[2], R[3] * nk[0] + R[4] * nk[1] + R[5] * nk[2],
            R[6] * nk[0] + R[7] * nk[1] + R[8] * nk[2])
    g = _solve3t(Jr, npar)
    TQ[j, 0] = _motor_torque(row, 0, g[0], qd0, qdd0)
    TQ[j, 1] = _motor_torque(row, 1, g[1], qd1, qdd1)
    TQ[j, 2] = _motor_torque(row, 2, g[2], qd2, thdd[0])
    if want_h:  # q̇_{1,2} = Jr_{1,2} · Ω(Θ) Θ̇ (the robot-frame rates above), q̇_3 = θ̇
        _set_rate_map(Jr, ct, st, cp, sp, HJ, j)
    if code != OK:
        for i in range(3):
            Q[j, i] = QD[j, i] = QDD[j, i] = TQ[j, i] = math.nan
    return code


@njit(**INLINE)
def lean_motors(buf, hdr):
    """Whether no motor has rotor inertia or friction (every leg row's I_a, F_v, F_s, the entries
    :func:`_motor_torque` reads, is zero): then Γ⁰ = 0 and M_r = 0, and H is all a stage needs."""
    if hdr[H_LEGS] != 0:
        for j in range(hdr[H_N]):
            for i in range(LEG_IA, LEG_FS + 3):
                if buf[hdr[H_LEG] + LEG_WIDTH * j + i] != 0.0:
                    return False
    return True


@njit(**INLINE)
def _motor_torque(row, i, g, x, xdd):
    """((J⁻ᵀn)_i + I_a q̈) + F_v q̇ + F_s tanh(q̇/ε) (the regularised sign of eelsim.mechanism.friction)."""
    fs = row[LEG_FS + i]
    sgn = math.tanh(x / COULOMB_VELOCITY) if fs != 0.0 else 0.0  # tanh costs ≈20 ns; F_s = 0 by default
    return ((g + row[LEG_IA + i] * xdd) + row[LEG_FV + i] * x) + fs * sgn
