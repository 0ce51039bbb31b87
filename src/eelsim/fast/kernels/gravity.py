"""Compiled gravity–buoyancy biases (docs/model.md §21; the reference is :mod:`eelsim.dynamics.gravity`)."""

from __future__ import annotations

from numba import njit

from ..pack.model import H_GDATA, H_N
from ..runtime.cache import INLINE

__all__ = ["gravity_biases"]


@njit(**INLINE)
def gravity_biases(buf, hdr, R, betac, quat):
    """β_k −= F_gk = [Δm_k g_k; ΔMS_k × g_k] (docs/model.md §21): g_0 = R_w0ᵀ [0, 0, −g] from the head
    quaternion (the last row of its rotation), g_k = ^kR_{k−1} g_{k−1}."""
    n = hdr[H_N]
    o = hdr[H_GDATA]  # [g, Δm (n+1), ΔMS (n+1, 3)]
    g = buf[o]
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    gx, gy, gz = -g * (2 * (x * z - y * w)), -g * (2 * (y * z + x * w)), -g * (1 - 2 * (x * x + y * y))
    for k in range(n + 1):
        if k > 0:
            j = k - 1
            gx, gy, gz = (R[j, 0, 0] * gx + R[j, 0, 1] * gy + R[j, 0, 2] * gz,
                          R[j, 1, 0] * gx + R[j, 1, 1] * gy + R[j, 1, 2] * gz,
                          R[j, 2, 0] * gx + R[j, 2, 1] * gy + R[j, 2, 2] * gz)
        dm = buf[o + 1 + k]
        p = o + 2 + n + 3 * k
        m0, m1, m2 = buf[p], buf[p + 1], buf[p + 2]
        betac[k, 0], betac[k, 1], betac[k, 2] = betac[k, 0] - dm * gx, betac[k, 1] - dm * gy, betac[k, 2] - dm * gz
        betac[k, 3], betac[k, 4] = betac[k, 3] - (m1 * gz - m2 * gy), betac[k, 4] - (m2 * gx - m0 * gz)
        betac[k, 5] -= m0 * gy - m1 * gx
