"""Compiled fluid terms: the drag by quadrature and the reactive velocity terms of the strip models.

The same formulas as :mod:`eelsim.fluid.strip` (docs/model.md §11, docs/fluid_models.md), per body,
reading the packed arrays by flat offsets (array views cost a reference count each in compiled code).
Which terms run is written in the header by :func:`eelsim.fast.layout.pack_model` from the model's
:class:`~eelsim.fluid.FastFluid`: ``hdr[H_REACTIVE]`` (1 Morison, 2 Kirchhoff) and ``hdr[H_TAIL]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .cache import INLINE, JIT
from .layout import H_JA, H_M1, H_M2, H_N, H_NODE_START, H_NODES, H_REACTIVE, H_TAIL, H_TAILDATA, NODE_WIDTH

__all__ = ["fluid_velocity", "fluid_full"]


@njit(**JIT)
def fluid_velocity(buf, hdr, V, fe):
    """f'_ek = f_dragk + β_k (37) of every body into fe (n+1, 6) (docs/model.md §11.2–§11.3).

    β_k is the compiled reactive term hdr[H_REACTIVE] (1: β_am of eq. 40, 2: Kirchhoff's), plus
    Lighthill's tail term when hdr[H_TAIL] is 1.

    Reads ``buf`` by flat offsets: array views cost a reference count each in compiled code.
    """
    on, om1, om2 = hdr[H_NODES], hdr[H_M1], hdr[H_M2]
    for k in range(hdr[H_N] + 1):
        vx, vy, vz, wx, wy, wz = V[k, 0], V[k, 1], V[k, 2], V[k, 3], V[k, 4], V[k, 5]
        # drag (31)–(32) integrated by Gauss–Legendre, eq. (35); nodes [s, weight, C_ld1..3 r, C_ad1 r⁴]
        d0 = d1 = d2 = d3 = d4 = d5 = 0.0
        avt = abs(vx) * vx
        awt = abs(wx) * wx
        for i in range(hdr[H_NODE_START + k], hdr[H_NODE_START + k + 1]):
            p = on + NODE_WIDTH * i
            s, q = buf[p], buf[p + 1]
            vn2 = vy + s * wz
            vn3 = vz - s * wy
            vn = math.sqrt(vn2 * vn2 + vn3 * vn3)
            f2 = buf[p + 3] * vn * vn2
            f3 = buf[p + 4] * vn * vn3
            d0 += q * (buf[p + 2] * avt)
            d1 += q * f2
            d2 += q * f3
            d3 += q * (buf[p + 5] * awt)
            qs = q * s
            d4 += qs * f3
            d5 += qs * f2
        # β_am = [m_1 (ω×(ω×e1)); e1 × (m_2 (ω×(ω×e1)))]
        c0, c1, c2 = -(wy * wy + wz * wz), wx * wy, wx * wz
        o1, o2 = om1 + 3 * k, om2 + 3 * k
        fe[k, 0] = buf[o1] * c0 + d0
        fe[k, 1] = buf[o1 + 1] * c1 + d1
        fe[k, 2] = buf[o1 + 2] * c2 + d2
        fe[k, 3] = 0.0 + d3
        fe[k, 4] = -(buf[o2 + 2] * c2) + -d4
        fe[k, 5] = buf[o2 + 1] * c1 + d5
        if hdr[H_REACTIVE] == 2:  # replace β_am by the Kirchhoff velocity term
            _kirchhoff_into(buf, hdr, k, V, fe)
    if hdr[H_TAIL] != 0:
        _tail_into(buf, hdr, V, fe)


@njit(**INLINE)
def _kirchhoff_into(buf, hdr, k, V, fe):
    """fe[k] += β_K − β_am with β_K = V ×* (J^a V) − J^a [ω × v; 0] (eelsim.fluid.kirchhoff_bias)."""
    oa = hdr[H_JA] + 36 * k
    vx, vy, vz, wx, wy, wz = V[k, 0], V[k, 1], V[k, 2], V[k, 3], V[k, 4], V[k, 5]
    h = np.empty(6)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += buf[oa + 6 * i + j] * V[k, j]
        h[i] = acc
    cx, cy, cz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx  # ω × v
    bK = np.empty(6)
    bK[0] = wy * h[2] - wz * h[1]
    bK[1] = wz * h[0] - wx * h[2]
    bK[2] = wx * h[1] - wy * h[0]
    bK[3] = (vy * h[2] - vz * h[1]) + (wy * h[5] - wz * h[4])
    bK[4] = (vz * h[0] - vx * h[2]) + (wz * h[3] - wx * h[5])
    bK[5] = (vx * h[1] - vy * h[0]) + (wx * h[4] - wy * h[3])
    for i in range(6):
        bK[i] -= buf[oa + 6 * i] * cx + buf[oa + 6 * i + 1] * cy + buf[oa + 6 * i + 2] * cz
    # the Morison term β_am written above by fluid_velocity is taken out again
    om1, om2 = hdr[H_M1] + 3 * k, hdr[H_M2] + 3 * k
    c0, c1, c2 = -(wy * wy + wz * wz), wx * wy, wx * wz
    fe[k, 0] += bK[0] - buf[om1] * c0
    fe[k, 1] += bK[1] - buf[om1 + 1] * c1
    fe[k, 2] += bK[2] - buf[om1 + 2] * c2
    fe[k, 3] += bK[3]
    fe[k, 4] += bK[4] + buf[om2 + 2] * c2
    fe[k, 5] += bK[5] - buf[om2 + 1] * c1


@njit(**INLINE)
def _tail_into(buf, hdr, V, fe):
    """fe[n] += Lighthill's tail wrench at O_n (eelsim.fluid.tail_wrench)."""
    n = hdr[H_N]
    ot = hdr[H_TAILDATA]
    ell = buf[ot + 3]
    vx, vy, vz, wy, wz = V[n, 0], V[n, 1], V[n, 2], V[n, 4], V[n, 5]
    tx, ty, tz = vx, vy + ell * wz, vz - ell * wy  # V_T = v + ω × ℓ e1
    px, py, pz = buf[ot] * tx, buf[ot + 1] * ty, buf[ot + 2] * tz
    fx, fy, fz = -tx * px, -tx * py, -tx * pz
    fx += 0.5 * (tx * px + ty * py + tz * pz)
    fe[n, 0] += fx
    fe[n, 1] += fy
    fe[n, 2] += fz
    fe[n, 4] += -ell * fz
    fe[n, 5] += ell * fy


@njit(**JIT)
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
