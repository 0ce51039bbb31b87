"""Compiled copies of the rotations of :mod:`eelsim.core.rotations` (tests tie each to its reference).

Small inlined helpers returning tuples, so that the kernels keep everything in registers.
"""

from __future__ import annotations

import math

from numba import njit

from ..runtime.cache import INLINE

__all__ = ["cos_sin", "rpy_matrix", "omega_child", "omega_child_of", "omega_child_dot", "omega_child_times",
           "omega_child_t_times", "omega_child_inverse", "omega_parent_times", "omega_parent_dot_times", "quat_matrix"]


# below it, (1, x) are cos x and sin x correctly rounded: x²/2 < 2⁻⁵⁵ is under half the spacing of the
# doubles below 1, and x³/6 under half an ulp of x (glibc returns the same values, sin(±0) = ±0)
_SMALL_ANGLE = 2.0**-27


@njit(**INLINE)
def cos_sin(x):
    """cos x, sin x; (1, x) without a call for |x| < 2⁻²⁷ (≈ 7.5e-9 rad): the angles a planar gait leaves at
    zero or at the level of rounding."""
    if abs(x) < _SMALL_ANGLE:
        return 1.0, x
    return math.cos(x), math.sin(x)


@njit(**INLINE)
def rpy_matrix(ct, st, cp, sp, cs, ss):
    """^{k−1}R_k = Rx(θ) Ry(φ) Rz(ψ) (eq. 1) as a row-major 9-tuple, from the cosines and sines."""
    return (cp * cs, -cp * ss, sp, st * sp * cs + ct * ss, -st * sp * ss + ct * cs, -st * cp,
            -ct * sp * cs + st * ss, ct * sp * ss + st * cs, ct * cp)


# ^kΩ (eq. 12) is written here once: the kernels take it as its five entries that are not 0 or 1,
# o = (o00, o01, o10, o11, o20) of [[o00, o01, 0], [o10, o11, 0], [o20, 0, 1]].


@njit(**INLINE)
def omega_child(cp, sp, cs, ss):
    """^kΩ = [[cφ cψ, sψ, 0], [−cφ sψ, cψ, 0], [sφ, 0, 1]] (core.rotations.omega_rpy_child) as o."""
    return cp * cs, ss, -cp * ss, cs, sp


@njit(**INLINE)
def omega_child_of(R, j, cp):
    """^kΩ as o, read off R[j] = ^kR_{k−1}, whose first column is ^kΩ's (cφ cψ, −cφ sψ, sφ), and cp = cos φ:
    no trigonometry for a caller that has R."""
    o00, o10 = R[j, 0, 0], R[j, 1, 0]
    return o00, -o10 / cp, o10, o00 / cp, R[j, 2, 0]


@njit(**INLINE)
def omega_child_dot(cp, sp, cs, ss, dph, dps):
    """d/dt ^kΩ along Θ̇ = (·, dph, dps) (core.rotations.omega_rpy_child_dot) as o."""
    return -sp * cs * dph - cp * ss * dps, cs * dps, sp * ss * dph - cp * cs * dps, -ss * dps, cp * dph


@njit(**INLINE)
def omega_child_times(o, x):
    """^kΩ x for the 3-tuple x (o as :func:`omega_child`'s); the third row's 1 is o's implicit one."""
    o00, o01, o10, o11, o20 = o
    x0, x1, x2 = x
    return o00 * x0 + o01 * x1, o10 * x0 + o11 * x1, o20 * x0 + x2


@njit(**INLINE)
def omega_child_t_times(o, x):
    """^kΩᵀ x for the 3-tuple x: τ_Θ = ^kΩᵀ n_k (eq. 12's dual)."""
    o00, o01, o10, o11, o20 = o
    x0, x1, x2 = x
    return (o00 * x0 + o10 * x1) + o20 * x2, o01 * x0 + o11 * x1, x2


@njit(**INLINE)
def omega_child_inverse(o, cp):
    """^kΩ⁻¹ as a row-major 9-tuple from o and cp = cos φ = det Ω:
    Ω⁻¹ = [[cψ/cφ, −sψ/cφ, 0], [sψ, cψ, 0], [−sφ cψ/cφ, sφ sψ/cφ, 1]] (o11 = cψ, o01 = sψ, o20 = sφ)."""
    a, b, sp = o[3], o[1], o[4]
    ac, bc = a / cp, b / cp
    return (ac, -bc, 0.0, b, a, 0.0, -sp * ac, sp * bc, 1.0)


@njit(**INLINE)
def omega_parent_times(c, x):
    """^{k−1}Ω x (eq. 13) for the 3-tuple x, Ω = [[1, 0, Sφ], [0, Cθ, −SθCφ], [0, Sθ, CθCφ]], from
    c = (cos θ, sin θ, cos φ, sin φ)."""
    ct, st, cp, sp = c
    x0, x1, x2 = x
    return x0 + sp * x2, ct * x1 - st * cp * x2, st * x1 + ct * cp * x2


@njit(**INLINE)
def omega_parent_dot_times(c, dth, dph, x):
    """(d/dt ^{k−1}Ω) x along Θ̇ = (dth, dph, ·), c as :func:`omega_parent_times`'s."""
    ct, st, cp, sp = c
    x0, x1, x2 = x
    return (cp * dph * x2, -st * dth * x1 + (-ct * cp * dth + st * sp * dph) * x2,
            ct * dth * x1 + (-st * cp * dth - ct * sp * dph) * x2)


@njit(**INLINE)
def quat_matrix(x, y, z, w, R):
    """R (3, 3) = the rotation of the unit quaternion (x, y, z, w) (core.rotations.quat_to_matrix)."""
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
