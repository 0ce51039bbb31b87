"""Compiled fluid terms: the drag by quadrature and the reactive velocity terms of the strip models.

The same formulas as :mod:`eelsim.fluid.strip` (docs/model.md §11, docs/fluid_models.md), per body,
reading the packed arrays by flat offsets (array views cost a reference count each in compiled code).
Which terms run is written in the header by :func:`eelsim.fast.pack.model.pack_model` from the model's
:class:`~eelsim.fluid.FastFluid`: ``hdr[H_REACTIVE]`` (1 Morison, 2 Kirchhoff) and ``hdr[H_TAIL]``.
"""

from __future__ import annotations

import math

from numba import njit

from ..pack.model import H_DRAG, H_JA, H_M1, H_M2, H_N, H_NODE_START, H_NODES, H_REACTIVE, H_TAIL, H_TAILDATA
from ..runtime.cache import INLINE, KERNEL

__all__ = ["fluid_velocity", "fluid_full"]


@njit(**KERNEL)
def fluid_velocity(buf, hdr, V, fe):
    """f'_ek = f_dragk + β_k (37) of every body into fe (n+1, 6) (docs/model.md §11.2–§11.3).

    β_k is the compiled reactive term hdr[H_REACTIVE] (1: β_am of eq. 40, 2: Kirchhoff's), plus
    Lighthill's tail term when hdr[H_TAIL] is 1.

    Reads ``buf`` by flat offsets: array views cost a reference count each in compiled code.
    """
    on, od, om1, om2 = hdr[H_NODES], hdr[H_DRAG], hdr[H_M1], hdr[H_M2]
    M = hdr[H_NODE_START + hdr[H_N] + 1]  # nodes in all: s, weight, C_ld2 r, C_ld3 r in blocks of M
    for k in range(hdr[H_N] + 1):
        vx, vy, vz, wx, wy, wz = V[k, 0], V[k, 1], V[k, 2], V[k, 3], V[k, 4], V[k, 5]
        # drag (31)–(32) integrated by Gauss–Legendre, eq. (35); the axial force and the roll moment
        # are |v_x| v_x and |ω_x| ω_x times the precomputed sums Σ w C_ld1 r and Σ w C_ad1 r⁴
        d1 = d2 = d4 = d5 = 0.0
        if vz == 0.0 and wy == 0.0:  # in-plane motion of this body: V_n3 = 0, ‖V_n‖ = |V_n2| exactly
            for i in range(hdr[H_NODE_START + k], hdr[H_NODE_START + k + 1]):
                s = buf[on + i]
                vn2 = vy + s * wz
                g2 = buf[on + M + i] * (buf[on + 2 * M + i] * abs(vn2) * vn2)
                d1 += g2
                d5 += s * g2
        else:
            for i in range(hdr[H_NODE_START + k], hdr[H_NODE_START + k + 1]):
                s, q = buf[on + i], buf[on + M + i]
                vn2 = vy + s * wz
                vn3 = vz - s * wy
                vn = math.sqrt(vn2 * vn2 + vn3 * vn3)
                g2 = q * (buf[on + 2 * M + i] * vn * vn2)
                g3 = q * (buf[on + 3 * M + i] * vn * vn3)
                d1 += g2
                d2 += g3
                d4 += s * g3
                d5 += s * g2
        d0 = abs(vx) * vx * buf[od + 2 * k]
        d3 = abs(wx) * wx * buf[od + 2 * k + 1]
        if hdr[H_REACTIVE] == 2:
            b0, b1, b2, b3, b4, b5 = _kirchhoff(buf, hdr[H_JA] + 36 * k, vx, vy, vz, wx, wy, wz)
        else:  # β_am = [m_1 (ω×(ω×e1)); e1 × (m_2 (ω×(ω×e1)))], eq. (40)
            c0, c1, c2 = -(wy * wy + wz * wz), wx * wy, wx * wz
            o1, o2 = om1 + 3 * k, om2 + 3 * k
            b0, b1, b2 = buf[o1] * c0, buf[o1 + 1] * c1, buf[o1 + 2] * c2
            b3, b4, b5 = 0.0, -(buf[o2 + 2] * c2), buf[o2 + 1] * c1
        fe[k, 0], fe[k, 1], fe[k, 2] = b0 + d0, b1 + d1, b2 + d2
        fe[k, 3], fe[k, 4], fe[k, 5] = b3 + d3, b4 - d4, b5 + d5
    if hdr[H_TAIL] != 0:
        _tail_into(buf, hdr, V, fe)


@njit(**INLINE)
def _kirchhoff(buf, oa, vx, vy, vz, wx, wy, wz):
    """β_K = V ×* (J^a V) − J^a [ω × v; 0] of one body, J^a at buf[oa:oa + 36] (eelsim.fluid.kirchhoff_bias)."""
    V = (vx, vy, vz, wx, wy, wz)
    h0 = _row6(buf, oa, 0, V)
    h1 = _row6(buf, oa, 1, V)
    h2 = _row6(buf, oa, 2, V)
    h3 = _row6(buf, oa, 3, V)
    h4 = _row6(buf, oa, 4, V)
    h5 = _row6(buf, oa, 5, V)
    cx, cy, cz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx  # ω × v
    # V ×* h = [ω × p; v × p + ω × L] for h = J^a V = [p; L]
    return ((wy * h2 - wz * h1) - _row3(buf, oa, 0, cx, cy, cz),
            (wz * h0 - wx * h2) - _row3(buf, oa, 1, cx, cy, cz),
            (wx * h1 - wy * h0) - _row3(buf, oa, 2, cx, cy, cz),
            ((vy * h2 - vz * h1) + (wy * h5 - wz * h4)) - _row3(buf, oa, 3, cx, cy, cz),
            ((vz * h0 - vx * h2) + (wz * h3 - wx * h5)) - _row3(buf, oa, 4, cx, cy, cz),
            ((vx * h1 - vy * h0) + (wx * h4 - wy * h3)) - _row3(buf, oa, 5, cx, cy, cz))


@njit(**INLINE)
def _row6(buf, o, i, x):
    """Row i of the 6×6 block at buf[o:o + 36] times the 6-tuple x."""
    x0, x1, x2, x3, x4, x5 = x
    p = o + 6 * i
    return (((((buf[p] * x0 + buf[p + 1] * x1) + buf[p + 2] * x2) + buf[p + 3] * x3) + buf[p + 4] * x4)
            + buf[p + 5] * x5)


@njit(**INLINE)
def _row3(buf, o, i, x0, x1, x2):
    """The first three columns of row i of the 6×6 block at buf[o:o + 36] times x."""
    p = o + 6 * i
    return buf[p] * x0 + buf[p + 1] * x1 + buf[p + 2] * x2


@njit(**INLINE)
def _tail_into(buf, hdr, V, fe):
    """fe[n] += Lighthill's tail wrench at O_n, with the roll flux of i_a(ℓ_n) (eelsim.fluid.tail_wrench)."""
    n = hdr[H_N]
    ot = hdr[H_TAILDATA]  # [m_a(ℓ_n) diagonal, ℓ_n, i_a(ℓ_n)]
    ell = buf[ot + 3]
    vx, vy, vz, wx, wy, wz = V[n, 0], V[n, 1], V[n, 2], V[n, 3], V[n, 4], V[n, 5]
    tx, ty, tz = vx, vy + ell * wz, vz - ell * wy  # V_T = v + ω × ℓ e1
    px, py, pz = buf[ot] * tx, buf[ot + 1] * ty, buf[ot + 2] * tz
    pr = buf[ot + 4] * wx  # π_T = i_a ω_x: 0 in a planar swim, so the roll parts add exact zeros
    fx, fy, fz = -tx * px, -tx * py, -tx * pz
    fx += 0.5 * ((tx * px + ty * py + tz * pz) + wx * pr)
    fe[n, 0] += fx
    fe[n, 1] += fy
    fe[n, 2] += fz
    fe[n, 3] += -tx * pr
    fe[n, 4] += -ell * fz
    fe[n, 5] += ell * fy


@njit(**KERNEL)
def fluid_full(buf, hdr, fe, acc, out):
    """Full f_ek = J^a_k V̇_k + f'_ek (36)–(37) of every body into out (n+1, 6)."""
    nb = hdr[H_N] + 1
    oja = hdr[H_JA]
    for k in range(nb):
        for i in range(6):
            if hdr[H_REACTIVE] == 0:
                out[k, i] = 0.0
                continue
            s = 0.0
            for m in range(6):
                s += buf[oja + 36 * k + 6 * i + m] * acc[k, m]
            out[k, i] = fe[k, i] + s
