"""The built-in controllers' compiled formulas, each the twin of its Python method (docs/control.md §2–§5):
:func:`heading_pid` of :meth:`eelsim.control.Heading._pid`, :func:`cpg` of the CPG's reference and rates
(:class:`eelsim.control.CPG`), :func:`limit` of :meth:`eelsim.control.Actuators.apply` (tests/test_laws.py
compares them per call). ``c`` is the loop's controller record (:class:`eelsim.fast.loops.torque.Control`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..runtime.cache import INLINE, JIT, KERNEL

__all__ = ["heading_pid", "cpg", "limit", "wrap"]


@njit(**JIT)
def wrap(a):
    """a wrapped to (−π, π] (control.heading.wrap_angle; numba's float % floors as Python's)."""
    return math.pi - (math.pi - a) % (2 * math.pi)


@njit(**KERNEL)
def heading_pid(c, y, m0, dy):
    """Heading's PID (control.heading.Heading._pid): its three rates into dy[m0:m0 + 3]; returns δ."""
    f1, f2, integral = y[m0], y[m0 + 1], y[m0 + 2]
    tau_f = c.heading_period / 2
    x, yq, z, w = y[3], y[4], y[5], y[6]  # control.base.nose_heading of the head quaternion
    yaw = math.atan2(-2.0 * (x * yq + w * z) + 0.0, -(1.0 - 2.0 * (yq * yq + z * z)))
    d1 = wrap(yaw - f1) / tau_f
    d2 = (f1 - f2) / tau_f
    target = math.atan2(c.waypoint[1] - y[1], c.waypoint[0] - y[0]) if c.waypoint_mode else c.heading_target
    e = wrap(target - f2)
    raw = c.heading_kp * e + c.heading_ki * integral - c.heading_kd * d2
    turn = min(max(raw, -c.heading_max_offset), c.heading_max_offset)
    saturated = raw != turn and (raw > 0) == (e > 0)
    dy[m0], dy[m0 + 1], dy[m0 + 2] = d1, d2, 0.0 if saturated else e
    return -turn


@njit(**KERNEL)
def cpg(c, y, c0, delta, thr, thdr, thddr, dy):
    """The CPG (control.cpg.CPG) at its state y[c0:c0 + 3n] = [φ, r, ṙ]: the setpoints Θ_ref, Θ̇_ref (Θ̈_ref = 0)
    on its axis, with the turn offset δ, and its rates [φ̇, ṙ, r̈] into dy[c0:c0 + 3n]."""
    n = thr.shape[0]
    wgt, a, ax, lags = c.cpg_coupling, c.cpg_convergence, c.cpg_axis, c.cpg_lags
    off = c.cpg_offset + delta
    for j in range(n):  # φ̇_j = 2πf + the head-side pull, then the tail-side pull (CPG.phase_rates' order)
        dy[c0 + j] = 2 * np.pi * c.cpg_frequency
    for j in range(1, n):  # pair (j − 1, j): its sine pulls j, and (sine being odd) minus it pulls j − 1
        sn = math.sin(y[c0 + j - 1] - y[c0 + j] - lags[j - 1])
        dy[c0 + j] += wgt * y[c0 + n + j - 1] * sn
        thdr[j - 1, 0] = sn  # kept until the tail-side pulls are added (thdr is rewritten below)
    for j in range(n - 1):
        dy[c0 + j] += wgt * y[c0 + n + j + 1] * -thdr[j, 0]
    for j in range(n):
        phi, r, rd = y[c0 + j], y[c0 + n + j], y[c0 + 2 * n + j]
        for i in range(3):
            thr[j, i] = thdr[j, i] = thddr[j, i] = 0.0
        cph, sph = math.cos(phi), math.sin(phi)
        thr[j, ax] = r * cph + off
        thdr[j, ax] = rd * cph - r * sph * dy[c0 + j]
        dy[c0 + n + j] = rd
        dy[c0 + 2 * n + j] = a * (a / 4 * (c.cpg_amplitudes[j] - r) - rd)


@njit(**INLINE)
def limit(cmd, speed, ctl, out):
    """The actuators (control.actuators.Actuators.apply): passive modules unpowered, then the DC envelope."""
    n = cmd.shape[0]
    for j in range(n):
        for i in range(3):
            c = 0.0 if ctl.passive[j] else cmd[j, i]
            if ctl.torque_limited or ctl.speed_limited:
                hi = ctl.torque_limit[i] if ctl.torque_limited else math.inf
                top, bottom = hi, hi
                if ctl.speed_limited:
                    drive = min(max(1.0 - abs(speed[j, i]) / ctl.speed_limit[i], 0.0), 1.0)
                    cut = hi * drive if math.isfinite(hi) else (math.inf if drive > 0 else 0.0)
                    if speed[j, i] > 0:
                        top = cut
                    if speed[j, i] < 0:
                        bottom = cut
                c = min(max(c, -bottom), top)
            out[j, i] = c
