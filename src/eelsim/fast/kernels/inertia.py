"""Compiled composite-inertia transform of eq. (23), J^c_{k−1} = J^tot_{k−1} + ^kT_{k−1}^T J^c_k ^kT_{k−1},
by 3×3 blocks held in registers (row-major 9-tuples), with the symmetric blocks formed exactly
symmetric and a cheaper form for a pure yaw (the paper's planar gait).
"""

from __future__ import annotations

from numba import njit

from ..runtime.cache import INLINE

__all__ = ["block", "set_transformed_inertia", "set_transformed_blocks", "set_transformed_point_inertia"]


@njit(**INLINE)
def _sandwich(r, x):
    """R^T X R for 3×3 R and X given as row-major 9-tuples; returns a row-major 9-tuple."""
    t0 = x[0] * r[0] + x[1] * r[3] + x[2] * r[6]
    t1 = x[0] * r[1] + x[1] * r[4] + x[2] * r[7]
    t2 = x[0] * r[2] + x[1] * r[5] + x[2] * r[8]
    t3 = x[3] * r[0] + x[4] * r[3] + x[5] * r[6]
    t4 = x[3] * r[1] + x[4] * r[4] + x[5] * r[7]
    t5 = x[3] * r[2] + x[4] * r[5] + x[5] * r[8]
    t6 = x[6] * r[0] + x[7] * r[3] + x[8] * r[6]
    t7 = x[6] * r[1] + x[7] * r[4] + x[8] * r[7]
    t8 = x[6] * r[2] + x[7] * r[5] + x[8] * r[8]
    return (r[0] * t0 + r[3] * t3 + r[6] * t6, r[0] * t1 + r[3] * t4 + r[6] * t7, r[0] * t2 + r[3] * t5 + r[6] * t8,
            r[1] * t0 + r[4] * t3 + r[7] * t6, r[1] * t1 + r[4] * t4 + r[7] * t7, r[1] * t2 + r[4] * t5 + r[7] * t8,
            r[2] * t0 + r[5] * t3 + r[8] * t6, r[2] * t1 + r[5] * t4 + r[8] * t7, r[2] * t2 + r[5] * t5 + r[8] * t8)


@njit(**INLINE)
def block(J, k, i0, j0):
    """J[k, i0:i0+3, j0:j0+3] as a row-major 9-tuple."""
    return (J[k, i0, j0], J[k, i0, j0 + 1], J[k, i0, j0 + 2], J[k, i0 + 1, j0], J[k, i0 + 1, j0 + 1],
            J[k, i0 + 1, j0 + 2], J[k, i0 + 2, j0], J[k, i0 + 2, j0 + 1], J[k, i0 + 2, j0 + 2])


@njit(**INLINE)
def _sandwich_z(c, s, x):
    """R^T X R for R = [[c, s, 0], [−s, c, 0], [0, 0, 1]] (^kR_{k−1} of a pure yaw): the terms of
    :func:`_sandwich` whose factors are not zero."""
    t0, t1 = x[0] * c - x[1] * s, x[0] * s + x[1] * c
    t3, t4 = x[3] * c - x[4] * s, x[3] * s + x[4] * c
    t6, t7 = x[6] * c - x[7] * s, x[6] * s + x[7] * c
    return (c * t0 - s * t3, c * t1 - s * t4, c * x[2] - s * x[5],
            s * t0 + c * t3, s * t1 + c * t4, s * x[2] + c * x[5],
            t6, t7, x[8])


@njit(**INLINE)
def _symmetric(x):
    """The symmetric 9-tuple with the upper triangle of x (for sandwiches of symmetric blocks)."""
    return (x[0], x[1], x[2], x[1], x[4], x[5], x[2], x[5], x[8])


@njit(**INLINE)
def _sandwich_sym(r, x):
    """R^T X R for a symmetric X (row-major 9-tuple; its lower triangle is not read): exactly symmetric."""
    x0, x1, x2, x4, x5, x8 = x[0], x[1], x[2], x[4], x[5], x[8]
    t0, t1, t2 = x0 * r[0] + x1 * r[3] + x2 * r[6], x0 * r[1] + x1 * r[4] + x2 * r[7], x0 * r[2] + x1 * r[5] + x2 * r[8]
    t3, t4, t5 = x1 * r[0] + x4 * r[3] + x5 * r[6], x1 * r[1] + x4 * r[4] + x5 * r[7], x1 * r[2] + x4 * r[5] + x5 * r[8]
    t6, t7, t8 = x2 * r[0] + x5 * r[3] + x8 * r[6], x2 * r[1] + x5 * r[4] + x8 * r[7], x2 * r[2] + x5 * r[5] + x8 * r[8]
    s00 = r[0] * t0 + r[3] * t3 + r[6] * t6
    s01 = r[0] * t1 + r[3] * t4 + r[6] * t7
    s02 = r[0] * t2 + r[3] * t5 + r[6] * t8
    s11 = r[1] * t1 + r[4] * t4 + r[7] * t7
    s12 = r[1] * t2 + r[4] * t5 + r[7] * t8
    s22 = r[2] * t2 + r[5] * t5 + r[8] * t8
    return (s00, s01, s02, s01, s11, s12, s02, s12, s22)


@njit(**INLINE)
def _set_block(J, k, i0, j0, x, buf, o):
    """J[k, i0:i0+3, j0:j0+3] = B + X, B the 6×6 block stored row-major at buf[o:o + 36], X a 9-tuple."""
    for i in range(3):
        p = o + 6 * (i0 + i) + j0
        J[k, i0 + i, j0] = buf[p] + x[3 * i]
        J[k, i0 + i, j0 + 1] = buf[p + 1] + x[3 * i + 1]
        J[k, i0 + i, j0 + 2] = buf[p + 2] + x[3 * i + 2]


@njit(**INLINE)
def _set_blocks(J, j, a, u, lr, buf, o):
    """J[j] = J^tot_j + [[a, u], [uᵀ, lr]] (9-tuples), J^tot_j at buf[o:o + 36]."""
    _set_block(J, j, 0, 0, a, buf, o)
    _set_block(J, j, 0, 3, u, buf, o)
    _set_block(J, j, 3, 0, (u[0], u[3], u[6], u[1], u[4], u[7], u[2], u[5], u[8]), buf, o)
    _set_block(J, j, 3, 3, lr, buf, o)

@njit(**INLINE)
def set_transformed_inertia(R, d, Jc, k, buf, o):
    """J^c_{k−1} = J^tot_{k−1} + ^kT_{k−1}^T J^c_k ^kT_{k−1} (23), T = [[R, −R p̂], [0, R]], R = R[k−1],
    p = [d, 0, 0], J^tot_{k−1} at buf[o:o + 36].

    With A' = R^T A R, B' = R^T B R, D' = R^T D R for J^c_k = [[A, B], [B^T, D]] and U = B' − A' p̂:
    T^T J T = [[A', U], [U^T, p̂ U − B'^T p̂ + D']], and since B'^T = U^T − p̂ A' (A' symmetric)
    the lower-right block is p̂ U − U^T p̂ + p̂ A' p̂ + D' (p̂ X = d [0; −X₂; X₁] row-wise,
    X p̂ = d [0, X[:,2], −X[:,1]] column-wise). A' and D' are formed exactly symmetric.
    """
    set_transformed_blocks(R, k - 1, d, (block(Jc, k, 0, 0), block(Jc, k, 0, 3), block(Jc, k, 3, 3)), Jc, buf, o)


@njit(**INLINE)
def set_transformed_blocks(R, j, d, blocks, J, buf, o):
    """J[j] = J^tot_j + ^{j+1}T_jᵀ [[A, B], [Bᵀ, D]] ^{j+1}T_j (the transform of (23)) for the 3×3 blocks
    (A, B, D) = ``blocks`` given as row-major 9-tuples (A, D symmetric; a general rotation reads only their
    upper triangles), R = R[j], p = [d, 0, 0], J^tot_j at buf[o:o + 36]; see :func:`set_transformed_inertia`."""
    A, B, D = blocks
    r = block(R, j, 0, 0)
    if r[2] == 0.0 and r[5] == 0.0 and r[6] == 0.0 and r[7] == 0.0:  # a pure yaw (θ = φ = 0): R about z only
        a = _symmetric(_sandwich_z(r[0], r[1], A))
        b = _sandwich_z(r[0], r[1], B)
        e = _symmetric(_sandwich_z(r[0], r[1], D))
    else:
        a = _sandwich_sym(r, A)
        b = _sandwich(r, B)
        e = _sandwich_sym(r, D)
    u = (b[0], b[1] - d * a[2], b[2] + d * a[1], b[3], b[4] - d * a[5], b[5] + d * a[4],
         b[6], b[7] - d * a[8], b[8] + d * a[7])
    dd = d * d
    l01 = -d * u[6] + e[1]
    l02 = d * u[3] + e[2]
    l12 = ((-d * u[8] + d * u[4]) + dd * a[7]) + e[5]
    lr = (e[0], l01, l02, l01, ((-d * u[7] - d * u[7]) - dd * a[8]) + e[4], l12,
          l02, l12, ((d * u[5] + d * u[5]) - dd * a[4]) + e[8])
    _set_blocks(J, j, a, u, lr, buf, o)


@njit(**INLINE)
def set_transformed_point_inertia(R, d, ah, J, j, buf, o):
    """J[j] = J^tot_j + ^{j+1}T_jᵀ [[Â, 0], [0, 0]] ^{j+1}T_j, R = R[j], p = [d, 0, 0], Â symmetric (9-tuple;
    its lower triangle is not read), J^tot_j at buf[o:o + 36]: the transform of an articulated inertia
    whose joint is a free spherical one (only its translational block is left, docs/model.md §18).

    With A' = Rᵀ Â R the blocks of :func:`set_transformed_inertia` at B = D = 0 are
    [[A', −A' p̂], [p̂ A', −p̂ A' p̂]]: one sandwich instead of three.
    """
    r = block(R, j, 0, 0)
    if r[2] == 0.0 and r[5] == 0.0 and r[6] == 0.0 and r[7] == 0.0:  # a pure yaw
        a = _symmetric(_sandwich_z(r[0], r[1], ah))
    else:
        a = _sandwich_sym(r, ah)
    u = (0.0, -d * a[2], d * a[1], 0.0, -d * a[5], d * a[4], 0.0, -d * a[8], d * a[7])
    dd = d * d
    _set_blocks(J, j, a, u, (0.0, 0.0, 0.0, 0.0, dd * a[8], -dd * a[5], 0.0, -dd * a[5], dd * a[4]), buf, o)
