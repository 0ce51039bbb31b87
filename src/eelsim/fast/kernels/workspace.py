"""Compiled copy of the workspace search of :mod:`eelsim.mechanism.workspace`, ray by ray.

The same grid scan (halved for short rays, one sample past s_max), the same golden-section
refinement of interior local minima of the feasibility measure before the first failing sample,
the same choice of the earliest failing bracket and the same bisection; tests tie its margins to
the reference's (tests/test_fast.py). :func:`eelsim.simulate` runs the pre-check of a gait with it
on the fast backend.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ...mechanism.geometry import SINGULAR_TOL
from ...mechanism.workspace import POSE_STEP
from ..pack.model import H_LEG, LEG_WIDTH
from ..runtime.cache import INLINE, JIT
from .motors import loop_equation
from .rotations import rpy_matrix

__all__ = ["feasibility", "ray_margins"]

_GOLDEN = (math.sqrt(5.0) - 1) / 2


@njit(**INLINE)
def feasibility(buf, o, s, t0, t1, t2):
    """The measure of mechanism.legs.feasibility at the pose s·(t0, t1, t2) of the module whose leg row
    starts at buf[o]: min over legs of sign(disc)·½√|disc|/(L c), and |cos φ|."""
    sg = -1.0 if buf[o + 4] != 0.0 else 1.0  # opposed: the mechanism sees (θ, −φ, −ψ)
    th, ph, ps = s * t0, s * t1, s * t2
    cp = math.cos(ph)
    Rm = rpy_matrix(math.cos(th), math.sin(th), cp, sg * math.sin(ph), math.cos(ps), sg * math.sin(ps))
    out = abs(cp)
    Lc = buf[o] * buf[o + 1]
    for i in range(2):
        a, b, h = loop_equation(buf[o:o + LEG_WIDTH], i, Rm)
        disc = a * a + b * b - h * h
        m = math.copysign(0.5 * math.sqrt(abs(disc)), disc) / Lc if disc != 0.0 else 0.0
        out = min(out, m)
    return out


@njit(**INLINE)
def _grid_size(t0, t1, t2, s_max, samples):
    """Scan samples of one ray (mechanism.workspace._grid_sizes)."""
    reach = s_max * max(abs(t0), abs(t1), abs(t2))
    K, k = samples, samples
    while (k - 1) % 2 == 0 and (k - 1) // 2 + 1 >= 5:
        k = (k - 1) // 2 + 1
        if reach <= POSE_STEP * (k - 1):
            K = k
    return K


@njit(**INLINE)
def _golden(buf, o, t0, t1, t2, a, b, iterations):
    """The failing scale found by golden section of the measure on [a, b], or NaN."""
    for _ in range(iterations):
        c1, c2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        m1, m2 = feasibility(buf, o, c1, t0, t1, t2), feasibility(buf, o, c2, t0, t1, t2)
        if m1 < SINGULAR_TOL:
            return c1
        if m2 < SINGULAR_TOL:
            return c2
        if m1 < m2:
            b = c2
        else:
            a = c1
    x = 0.5 * (a + b)
    return x if feasibility(buf, o, x, t0, t1, t2) < SINGULAR_TOL else math.nan


@njit(**JIT)
def _one_ray(buf, o, t0, t1, t2, s_max, samples, iterations):
    """(lo, hi) of one ray, as mechanism.workspace.ray_margins: the earliest failing bracket, bisected."""
    k = _grid_size(t0, t1, t2, s_max, samples)
    ds = s_max / (k - 1)
    lo, hi, failed = s_max, s_max, False
    m_prev2 = m_prev = math.inf
    for j in range(k + 1):  # k samples on [0, s_max] and one beyond, so that the last one is interior
        if failed and ds * max(j - 2, 0) >= hi:
            break  # no later bracket can fail earlier than the one found
        m = feasibility(buf, o, ds * j, t0, t1, t2)
        if m < SINGULAR_TOL:  # the first failing sample: its bracket, unless a touch failed earlier
            if not failed or ds * j < hi:
                lo, hi, failed = ds * max(j - 1, 0), ds * j, True
            break
        if j >= 2 and m_prev < m_prev2 and m_prev <= m:  # an interior local minimum at j − 1
            found = _golden(buf, o, t0, t1, t2, ds * (j - 2), ds * j, iterations)
            if found == found and (not failed or found < hi):  # a touch inside [s_{j−2}, s_j]
                lo, hi, failed = ds * (j - 2), found, True
        m_prev2, m_prev = m_prev, m
    if failed:
        for _ in range(iterations):  # bisection of the first failure
            mid = 0.5 * (lo + hi)
            if feasibility(buf, o, mid, t0, t1, t2) >= SINGULAR_TOL:
                lo = mid
            else:
                hi = mid
    return min(lo, s_max), hi


@njit(**dict(JIT, parallel=True, nogil=False))
def ray_margins(buf, hdr, theta, module, search, lo, hi, inside):
    """(lo, hi) of every ray (M,) and whether the pose itself is feasible (s = 1), in parallel over
    rays; ray r is Θ = theta[r] on module module[r] (0-based); search = (s_max, samples, iterations)."""
    s_max, samples, iterations = search
    o0 = hdr[H_LEG]
    for r in prange(theta.shape[0]):
        o = o0 + LEG_WIDTH * module[r]
        t0, t1, t2 = theta[r, 0], theta[r, 1], theta[r, 2]
        lo[r], hi[r] = _one_ray(buf, o, t0, t1, t2, s_max, samples, iterations)
        inside[r] = feasibility(buf, o, 1.0, t0, t1, t2) >= SINGULAR_TOL


def search(pk):
    """The ray search of :func:`eelsim.robot.gait_check.check_gait` on the packed model ``pk``:
    ``search(rays (M, 3), modules (M,), s_max, samples, iterations) -> (lo, hi, inside)``."""
    def run(rays, modules, s_max, samples, iterations):
        M = len(rays)
        lo, hi, inside = np.empty(M), np.empty(M), np.empty(M, dtype=np.bool_)
        ray_margins(pk.buf, pk.hdr, np.ascontiguousarray(rays, dtype=np.float64),
                    np.ascontiguousarray(modules, dtype=np.int64), (float(s_max), int(samples), int(iterations)),
                    lo, hi, inside)
        return lo, hi, inside
    return run
