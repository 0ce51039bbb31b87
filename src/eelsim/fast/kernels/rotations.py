"""Compiled copies of the rotations of :mod:`eelsim.core.rotations` (tests tie each to its reference).

Small inlined helpers returning tuples, so that the kernels keep everything in registers.
"""

from __future__ import annotations

import math

from numba import njit

from ..runtime.cache import INLINE

__all__ = ["cos_sin", "rpy_matrix", "omega_parent_times", "omega_parent_dot_times", "quat_matrix"]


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
