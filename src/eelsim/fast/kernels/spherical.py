"""Steps ii and iii of the compiled articulated-body algorithm at a spherical joint, in registers.

With no rotor inertia on the joint (M_w = 0, so D = C), the articulated inertia a body passes to its
parent keeps only its translational block, I^a_k = [[A − B C⁻¹ Bᵀ, 0], [0, 0]], and the moment of its
bias and of the joint wrench is the joint's own n_k = ^kΩ^{−T} τ_Θk (docs/model.md §18). So one 3×3
sandwich moves I^a_k to the parent instead of three, and the joint's wrench needs only its force
rows. With the rotors of motor-driven joints (:func:`project_rotors`) the whole I^a_k is moved.
"""

from __future__ import annotations

from numba import njit

from ..runtime.cache import INLINE
from .inertia import block, set_transformed_blocks, set_transformed_point_inertia
from .passes import wrench_to_parent
from .rotations import omega_child_of, omega_child_t_times

__all__ = ["moment", "joint_torque_from_rotation", "inv_sym3", "project_free", "project_rotors", "solve_joint"]


@njit(**INLINE)
def moment(oi, tau, j):
    """n_k = Ω⁻ᵀ τ_Θk (Ω⁻¹ = ``oi``, a row-major 9-tuple)."""
    return (oi[0] * tau[j, 0] + oi[3] * tau[j, 1] + oi[6] * tau[j, 2],
            oi[1] * tau[j, 0] + oi[4] * tau[j, 1] + oi[7] * tau[j, 2],
            oi[2] * tau[j, 0] + oi[5] * tau[j, 1] + oi[8] * tau[j, 2])


@njit(**INLINE)
def joint_torque_from_rotation(R, cp, f, j, out):
    """τ_Θ = ^kΩᵀ n_k of module j + 1 (kernels.generalized_force) with ^kΩ read off R[j] = ^kR_{k−1} (its
    first column is (cφ cψ, −cφ sψ, sφ)) and cp = cos φ, for a caller that has R already: no trigonometry."""
    out[0], out[1], out[2] = omega_child_t_times(omega_child_of(R, j, cp), (f[j, 3], f[j, 4], f[j, 5]))


@njit(**INLINE)
def inv_sym3(a, b, c, d, e, g):
    """Inverse of the symmetric [[a, b, c], [b, d, e], [c, e, g]] by its adjugate: an exactly symmetric 9-tuple."""
    c00, c01, c02 = d * g - e * e, c * e - b * g, b * e - c * d
    c11, c12, c22 = a * g - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    i00, i01, i02, i11, i12, i22 = c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det
    return (i00, i01, i02, i01, i11, i12, i02, i12, i22)


@njit(**INLINE)
def project_free(buf, ojt, wk, ab, k, joint):
    """Step ii at a spherical joint without rotors (M_w = 0, D = C): I^a_k = [[A − B C⁻¹ Bᵀ, 0], [0, 0]]
    and p^a_k = [p^A_f + Â c_f + B C⁻¹ u; n_k] (C C⁻¹ u = u, so its moment is the joint's own n_k), moved
    to the parent by :func:`~eelsim.fast.kernels.inertia.set_transformed_point_inertia`. ``wk``: the passes'
    work (R, β, γ), ``ab``: kernels.articulated.Articulated, joint = (d_k, n_k (3)), J_k at buf[ojt:]."""
    R, beta, gam = wk.R_child_parent, wk.betac, wk.gamma
    IA, pA, Dinv, u = ab.IA, ab.pA, ab.Dinv, ab.u
    dk, n0, n1, n2 = joint
    j = k - 1
    di = inv_sym3(IA[k, 3, 3], IA[k, 3, 4], IA[k, 3, 5], IA[k, 4, 4], IA[k, 4, 5], IA[k, 5, 5])
    for a in range(3):
        for b in range(3):
            Dinv[j, a, b] = di[3 * a + b]
    u0, u1, u2 = n0 - pA[k, 3], n1 - pA[k, 4], n2 - pA[k, 5]
    u[j, 0], u[j, 1], u[j, 2] = u0, u1, u2
    # BD = B C⁻¹, row by row
    b0 = (IA[k, 0, 3], IA[k, 0, 4], IA[k, 0, 5])
    b1 = (IA[k, 1, 3], IA[k, 1, 4], IA[k, 1, 5])
    b2 = (IA[k, 2, 3], IA[k, 2, 4], IA[k, 2, 5])
    e0 = (b0[0] * di[0] + b0[1] * di[3] + b0[2] * di[6], b0[0] * di[1] + b0[1] * di[4] + b0[2] * di[7],
          b0[0] * di[2] + b0[1] * di[5] + b0[2] * di[8])
    e1 = (b1[0] * di[0] + b1[1] * di[3] + b1[2] * di[6], b1[0] * di[1] + b1[1] * di[4] + b1[2] * di[7],
          b1[0] * di[2] + b1[1] * di[5] + b1[2] * di[8])
    e2 = (b2[0] * di[0] + b2[1] * di[3] + b2[2] * di[6], b2[0] * di[1] + b2[1] * di[4] + b2[2] * di[7],
          b2[0] * di[2] + b2[1] * di[5] + b2[2] * di[8])
    # Â = A − BD Bᵀ (upper triangle, mirrored: exactly symmetric)
    h00 = IA[k, 0, 0] - (e0[0] * b0[0] + e0[1] * b0[1] + e0[2] * b0[2])
    h01 = IA[k, 0, 1] - (e0[0] * b1[0] + e0[1] * b1[1] + e0[2] * b1[2])
    h02 = IA[k, 0, 2] - (e0[0] * b2[0] + e0[1] * b2[1] + e0[2] * b2[2])
    h11 = IA[k, 1, 1] - (e1[0] * b1[0] + e1[1] * b1[1] + e1[2] * b1[2])
    h12 = IA[k, 1, 2] - (e1[0] * b2[0] + e1[1] * b2[1] + e1[2] * b2[2])
    h22 = IA[k, 2, 2] - (e2[0] * b2[0] + e2[1] * b2[1] + e2[2] * b2[2])
    c0, c1, c2 = gam[j, 0], gam[j, 1], gam[j, 2]
    y0 = pA[k, 0] + (h00 * c0 + h01 * c1 + h02 * c2) + (e0[0] * u0 + e0[1] * u1 + e0[2] * u2)
    y1 = pA[k, 1] + (h01 * c0 + h11 * c1 + h12 * c2) + (e1[0] * u0 + e1[1] * u1 + e1[2] * u2)
    y2 = pA[k, 2] + (h02 * c0 + h12 * c1 + h22 * c2) + (e2[0] * u0 + e2[1] * u1 + e2[2] * u2)
    # parent: I^A_{k−1} = J_{k−1} + Tᵀ I^a_k T (23), p^A_{k−1} = β_{k−1} + Tᵀ p^a
    set_transformed_point_inertia(R, dk, (h00, h01, h02, h01, h11, h12, h02, h12, h22), IA, j, buf, ojt + 36 * j)
    w0, w1, w2, w3, w4, w5 = wrench_to_parent(R, j, dk, (y0, y1, y2, n0, n1, n2))
    pA[j, 0], pA[j, 1], pA[j, 2] = beta[j, 0] + w0, beta[j, 1] + w1, beta[j, 2] + w2
    pA[j, 3], pA[j, 4], pA[j, 5] = beta[j, 3] + w3, beta[j, 4] + w4, beta[j, 5] + w5


@njit(**INLINE)
def solve_joint(ab, tau, acc, f, k, free):
    """Step iii at joint k, acc[k] = a'_k on entry: s = D⁻¹ (u − [Bᵀ, C] a'), V̇_k = a' + [0; s],
    Θ̈ = Ω⁻¹ s (into ab.thdd) and f_k = I^A_k V̇_k + p^A_k; at a ``free`` joint (no rotors) only its force
    rows, the moment being the joint's own n_k (the joint transmits it: C s = u − [Bᵀ, C] a' gives it to
    rounding). ``ab``: kernels.articulated.Articulated."""
    IA, pA, Dinv, u, Oi, thdd = ab.IA, ab.pA, ab.Dinv, ab.u, ab.Oi, ab.thdd
    j = k - 1
    r0, r1, r2 = u[j, 0], u[j, 1], u[j, 2]
    for m in range(6):
        r0 -= IA[k, 3, m] * acc[k, m]
        r1 -= IA[k, 4, m] * acc[k, m]
        r2 -= IA[k, 5, m] * acc[k, m]
    s0 = Dinv[j, 0, 0] * r0 + Dinv[j, 0, 1] * r1 + Dinv[j, 0, 2] * r2
    s1 = Dinv[j, 1, 0] * r0 + Dinv[j, 1, 1] * r1 + Dinv[j, 1, 2] * r2
    s2 = Dinv[j, 2, 0] * r0 + Dinv[j, 2, 1] * r1 + Dinv[j, 2, 2] * r2
    acc[k, 3] += s0
    acc[k, 4] += s1
    acc[k, 5] += s2
    oi = Oi[j]
    thdd[j, 0] = oi[0] * s0 + oi[1] * s1 + oi[2] * s2
    thdd[j, 1] = oi[3] * s0 + oi[4] * s1 + oi[5] * s2
    thdd[j, 2] = oi[6] * s0 + oi[7] * s1 + oi[8] * s2
    for i in range(3 if free else 6):
        s = pA[k, i]
        for m in range(6):
            s += IA[k, i, m] * acc[k, m]
        f[j, i] = s
    if free:
        o = (oi[0], oi[1], oi[2], oi[3], oi[4], oi[5], oi[6], oi[7], oi[8])
        f[j, 3], f[j, 4], f[j, 5] = moment(o, tau, j)


@njit(**INLINE)
def _mul(a, b):
    """a b for 3×3 matrices as row-major 9-tuples."""
    return (a[0] * b[0] + a[1] * b[3] + a[2] * b[6], a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            a[0] * b[2] + a[1] * b[5] + a[2] * b[8], a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
            a[3] * b[1] + a[4] * b[4] + a[5] * b[7], a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            a[6] * b[0] + a[7] * b[3] + a[8] * b[6], a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            a[6] * b[2] + a[7] * b[5] + a[8] * b[8])


@njit(**INLINE)
def _transpose(a):
    return (a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8])


@njit(**INLINE)
def _sym(a):
    """(a + aᵀ)/2: exactly symmetric."""
    b, c, e = 0.5 * (a[1] + a[3]), 0.5 * (a[2] + a[6]), 0.5 * (a[5] + a[7])
    return (a[0], b, c, b, a[4], e, c, e, a[8])


@njit(**INLINE)
def _mv(a, x0, x1, x2):
    """a x (3-tuple)."""
    return (a[0] * x0 + a[1] * x1 + a[2] * x2, a[3] * x0 + a[4] * x1 + a[5] * x2, a[6] * x0 + a[7] * x1 + a[8] * x2)


@njit(**INLINE)
def project_rotors(buf, ojt, wk, ab, Mr, oi, k, joint):
    """Step ii at a spherical joint with the rotors' inertia M_w = Ω⁻ᵀ M_r Ω⁻¹ on s (D = C + M_w), in
    registers: I^a_k = [[A − B D⁻¹ Bᵀ, B X], [Xᵀ Bᵀ, C X]] with X = D⁻¹ M_w, and
    p^a_k = p^A_k + I^a_k c_k + [B; C] D⁻¹ u_k (docs/model.md §18), moved to the parent by
    :func:`~eelsim.fast.kernels.inertia.set_transformed_blocks`. ``oi`` = Ω⁻¹ (9-tuple); the other
    arguments as :func:`project_free`'s."""
    R, beta, gam = wk.R_child_parent, wk.betac, wk.gamma
    IA, pA, Dinv, u = ab.IA, ab.pA, ab.Dinv, ab.u
    dk, n0, n1, n2 = joint
    j = k - 1
    mw = _sym(_mul(_transpose(oi), _mul(block(Mr, j, 0, 0), oi)))
    A, B, C = block(IA, k, 0, 0), block(IA, k, 0, 3), block(IA, k, 3, 3)
    di = inv_sym3(C[0] + mw[0], 0.5 * (C[1] + C[3]) + mw[1], 0.5 * (C[2] + C[6]) + mw[2], C[4] + mw[4],
                  0.5 * (C[5] + C[7]) + mw[5], C[8] + mw[8])
    for a in range(3):
        for b in range(3):
            Dinv[j, a, b] = di[3 * a + b]
    u0, u1, u2 = n0 - pA[k, 3], n1 - pA[k, 4], n2 - pA[k, 5]
    u[j, 0], u[j, 1], u[j, 2] = u0, u1, u2
    bdb = _mul(_mul(B, di), _transpose(B))
    ah = (A[0] - bdb[0], A[1] - bdb[1], A[2] - bdb[2], A[1] - bdb[1], A[4] - bdb[4], A[5] - bdb[5],
          A[2] - bdb[2], A[5] - bdb[5], A[8] - bdb[8])  # the upper triangle, mirrored
    X = _mul(di, mw)
    bx, cx = _mul(B, X), _sym(_mul(C, X))
    du = _mv(di, u0, u1, u2)
    c0, c1, c2, c3, c4, c5 = gam[j, 0], gam[j, 1], gam[j, 2], gam[j, 3], gam[j, 4], gam[j, 5]
    f1, f2, f3 = _mv(ah, c0, c1, c2), _mv(bx, c3, c4, c5), _mv(B, du[0], du[1], du[2])
    m1, m2, m3 = _mv(_transpose(bx), c0, c1, c2), _mv(cx, c3, c4, c5), _mv(C, du[0], du[1], du[2])
    y = (pA[k, 0] + f1[0] + f2[0] + f3[0], pA[k, 1] + f1[1] + f2[1] + f3[1], pA[k, 2] + f1[2] + f2[2] + f3[2],
         pA[k, 3] + m1[0] + m2[0] + m3[0], pA[k, 4] + m1[1] + m2[1] + m3[1], pA[k, 5] + m1[2] + m2[2] + m3[2])
    set_transformed_blocks(R, j, dk, (ah, bx, cx), IA, buf, ojt + 36 * j)
    w0, w1, w2, w3, w4, w5 = wrench_to_parent(R, j, dk, y)
    pA[j, 0], pA[j, 1], pA[j, 2] = beta[j, 0] + w0, beta[j, 1] + w1, beta[j, 2] + w2
    pA[j, 3], pA[j, 4], pA[j, 5] = beta[j, 3] + w3, beta[j, 4] + w4, beta[j, 5] + w5
