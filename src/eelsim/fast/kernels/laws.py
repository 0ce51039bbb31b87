"""Θ, Θ̇, Θ̈ of a packed motion law (:mod:`eelsim.fast.pack.laws`) at one time: one kernel for every
built-in law and combination of laws.

Reference twins: :meth:`eelsim.TravellingWave.evaluate` (41)–(42), :meth:`eelsim.AsymmetricWave.evaluate`,
:meth:`eelsim.JointOffset.evaluate` (and :class:`eelsim.control.TurnBias`), :meth:`eelsim.SampledGait.evaluate`,
:meth:`eelsim.GaitSum.evaluate` and :meth:`eelsim.GaitSequence.evaluate`, each term in the same order
(tests/test_laws.py compares them per call).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ..pack.laws import ASYMMETRIC, BLEND, OFFSET, SAMPLES, SUM, WAVE
from ..runtime.cache import JIT, KERNEL

__all__ = ["Law", "law_eval", "new_law", "ramp"]

Law = namedtuple("Law", ["ops", "vals", "stack"])
"""A packed law: its table (ops, vals) and the evaluation stack (depth, 3, n, 3) of Θ, Θ̇, Θ̈ entries."""

_TWO_PI = 2 * np.pi


@njit(**JIT)
def new_law(ops, vals):
    """The :data:`Law` of a table, with its stack allocated."""
    return Law(ops, vals, np.zeros((max(ops[0, 1], 1), 3, ops[0, 2], 3)))


@njit(**JIT)
def ramp(t, tf):
    """f, ḟ, f̈ of the quintic ramp (robot.gait.quintic_ramp), with CPython's pow for the powers."""
    if tf <= 0 or t >= tf:
        return 1.0, 0.0, 0.0
    if t <= 0:
        return 0.0, 0.0, 0.0
    u = t / tf
    f = math.pow(u, 3.0) * (10 - 15 * u + 6 * math.pow(u, 2.0))
    fd = 30 * math.pow(u, 2.0) * math.pow(1 - u, 2.0) / tf
    fdd = 60 * u * (1 - 3 * u + 2 * math.pow(u, 2.0)) / math.pow(tf, 2.0)
    return f, fd, fdd


@njit(**JIT)
def _from(t, tf):
    """The ramp switched on at t = 0 (0 before, also when tf = 0): JointOffset's and TurnBias's."""
    return (0.0, 0.0, 0.0) if t < 0.0 else ramp(t, tf)


@njit(**KERNEL)
def _wave(v, a, asym, t, o0, o1, o2):
    """Θ_k[axis] = Q(X_{k+1}) − Q(X_k) of a wave (TravellingWave, or AsymmetricWave with ``asym``) into o0,
    o1, o2 (Θ, Θ̇, Θ̈).
    sin, cos of a_k − ωt come from those of a_k (packed) and of ωt: two calls per wave, not two per body."""
    n = o0.shape[0]
    period, ax, kap = v[a + 3], int(v[a + 5]), v[a + 7]
    f, fd, fdd = ramp(t, v[a + 4])
    om = _TWO_PI / period
    om2 = math.pow(om, 2.0)
    b = _TWO_PI * (t / period)
    sb, cb = math.sin(b), math.cos(b)
    e0, s0, c0 = a + 8, a + 9 + n, a + 10 + 2 * n
    q0 = qd0 = qdd0 = 0.0
    for k in range(n + 1):
        sa, ca = v[s0 + k], v[c0 + k]
        S, C = sa * cb - ca * sb, ca * cb + sa * sb
        E = v[e0 + k]
        if asym:  # AsymmetricWave._q: g = sin a + κ sin² a
            g = S + kap * (S * S)
            gd = -om * (C + 2 * kap * S * C)
            gdd = -om2 * (S - 2 * kap * (C * C - S * S))
            q, qd, qdd = E * f * g, E * (fd * g + f * gd), E * (fdd * g + 2 * fd * gd + f * gdd)
        else:  # TravellingWave.wave
            q = f * E * S
            qd = E * (fd * S - f * om * C)
            qdd = E * (fdd * S - 2 * fd * om * C - f * om2 * S)
        if k > 0:
            o0[k - 1, ax] = q - q0
            o1[k - 1, ax] = qd - qd0
            o2[k - 1, ax] = qdd - qdd0
        q0, qd0, qdd0 = q, qd, qdd


@njit(**KERNEL)
def _offset(v, a, t, o0, o1, o2):
    """JointOffset._delta_at on the weighted modules' ``axis`` into out."""
    ax, delta = int(v[a]), v[a + 1]
    f, fd, fdd = _from(t - v[a + 2], v[a + 3])
    if v[a + 4] != 0.0:
        g, gd, gdd = _from(t - v[a + 5], v[a + 3])
        f, fd, fdd = f - g, fd - gd, fdd - gdd
    for j in range(o0.shape[0]):
        if v[a + 6 + j] != 0.0:
            o0[j, ax] = delta * f
            o1[j, ax] = delta * fd
            o2[j, ax] = delta * fdd


@njit(**KERNEL)
def _samples(v, a, t, o0, o1, o2):
    """SampledGait.evaluate from the spline's pieces: held (zero rates) outside [t0, t1]."""
    t0, t1, k, m = v[a], v[a + 1], int(v[a + 2]), int(v[a + 3])
    n3 = 3 * o0.shape[0]
    inside = t0 <= t <= t1
    tc = min(max(t, t0), t1)
    br = a + 4
    lo, hi = 0, m - 1  # the last piece i with break_i ≤ tc
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if v[br + mid] <= tc:
            lo = mid
        else:
            hi = mid - 1
    x = tc - v[br + lo]
    c0 = br + m + 1 + lo * (k + 1) * n3
    for col in range(n3):
        p = v[c0 + col]
        d1 = d2 = 0.0
        for d in range(1, k + 1):  # Horner for p, p′, p″/2
            d2 = d2 * x + d1
            d1 = d1 * x + p
            p = p * x + v[c0 + d * n3 + col]
        j, i = col // 3, col % 3
        o0[j, i] = p
        o1[j, i] = d1 if inside else 0.0
        o2[j, i] = 2 * d2 if inside else 0.0


@njit(**KERNEL)
def _blend(st, base, m, v, b, t):
    """GaitSequence.evaluate over the stack entries base … base + m − 1 (its laws), into entry base."""
    i = 0
    for s in range(1, m):
        if t >= v[b + 1 + s]:
            i = s
    cur = st[base + i]
    if i == 0 or t >= v[b + 1 + i] + v[b]:
        if i > 0:
            _copy(cur, st[base])
        return
    g, gd, gdd = ramp(t - v[b + 1 + i], v[b])
    prev = st[base + i - 1]
    for j in range(cur.shape[1]):
        for c in range(3):
            p0, p1, p2 = prev[0, j, c], prev[1, j, c], prev[2, j, c]
            d0, d1 = cur[0, j, c] - p0, cur[1, j, c] - p1
            st[base, 0, j, c] = p0 + g * d0
            st[base, 1, j, c] = p1 + g * d1 + gd * d0
            st[base, 2, j, c] = p2 + g * (cur[2, j, c] - p2) + 2 * gd * d1 + gdd * d0


@njit(**KERNEL)
def _copy(src, dst):
    """dst = src, entry by entry."""
    for e in range(3):
        for j in range(src.shape[1]):
            for i in range(3):
                dst[e, j, i] = src[e, j, i]


@njit(**KERNEL)
def _add(src, dst):
    """dst += src, entry by entry."""
    for e in range(3):
        for j in range(src.shape[1]):
            for i in range(3):
                dst[e, j, i] += src[e, j, i]


@njit(**KERNEL)
def _primitive(code, v, a, t, o0, o1, o2):
    """One primitive into o0, o1, o2 (Θ, Θ̇, Θ̈, (n, 3)), zeroed first."""
    for j in range(o0.shape[0]):
        for i in range(3):
            o0[j, i] = o1[j, i] = o2[j, i] = 0.0
    if code == WAVE or code == ASYMMETRIC:
        _wave(v, a, code == ASYMMETRIC, t, o0, o1, o2)
    elif code == OFFSET:
        _offset(v, a, t, o0, o1, o2)
    elif code == SAMPLES:
        _samples(v, a, t, o0, o1, o2)


@njit(**KERNEL)
def law_eval(law, t, th, thd, thdd):
    """Θ, Θ̇, Θ̈ (n, 3) of the packed law at time t (row by row of its postfix table; a law of one
    primitive, the plain wave among them, straight into the outputs)."""
    ops, v, st = law.ops, law.vals, law.stack
    if ops[0, 0] == 2:
        _primitive(ops[1, 0], v, ops[1, 1], t, th, thd, thdd)
        return
    sp = 0
    for r in range(1, ops[0, 0]):
        code, a = ops[r, 0], ops[r, 1]
        if code == SUM:  # GaitSum: ((Θ_0 + Θ_1) + Θ_2) …, as Python's sum
            base = sp - a
            for s in range(base + 1, sp):
                _add(st[s], st[base])
            sp = base + 1
        elif code == BLEND:
            _blend(st, sp - a, a, v, ops[r, 2], t)
            sp = sp - a + 1
        else:
            _primitive(code, v, a, t, st[sp, 0], st[sp, 1], st[sp, 2])
            sp += 1
    if sp == 0:
        return
    for j in range(th.shape[0]):
        for i in range(3):
            th[j, i] = st[0, 0, j, i]
            thd[j, i] = st[0, 1, j, i]
            thdd[j, i] = st[0, 2, j, i]
