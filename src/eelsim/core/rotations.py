"""Rotations: the module rotation of eq. (1), the RPY rate matrices of eq. (12)–(13), quaternions.

The one readable copy of each formula; the compiled copies in :mod:`eelsim.fast` are tied to these
by tests (tests/test_kinematics.py). All functions broadcast over leading axes.

References: paper eq. (1), (11)–(13); docs/model.md §3, §4, §14.
"""

from __future__ import annotations

import numpy as np

__all__ = ["module_rotation", "rotate_module", "omega_rpy_parent", "omega_rpy_parent_dot", "omega_rpy_child",
           "omega_rpy_child_dot", "quat_to_matrix", "quat_rate"]


def _angles(theta):
    """cos and sin of θ, φ, ψ, each (...,)."""
    th, ph, ps = np.moveaxis(np.asarray(theta, dtype=float), -1, 0)
    return np.cos(th), np.sin(th), np.cos(ph), np.sin(ph), np.cos(ps), np.sin(ps)


def module_rotation(theta: np.ndarray) -> np.ndarray:
    """^{k−1}R_k = Rx(θ) Ry(φ) Rz(ψ), eq. (1). ``theta`` (..., 3) → (..., 3, 3)."""
    ct, st, cp, sp, cs, ss = _angles(theta)
    R = np.empty(ct.shape + (3, 3))
    R[..., 0, 0] = cp * cs
    R[..., 0, 1] = -cp * ss
    R[..., 0, 2] = sp
    R[..., 1, 0] = st * sp * cs + ct * ss
    R[..., 1, 1] = -st * sp * ss + ct * cs
    R[..., 1, 2] = -st * cp
    R[..., 2, 0] = -ct * sp * cs + st * ss
    R[..., 2, 1] = ct * sp * ss + st * cs
    R[..., 2, 2] = ct * cp
    return R


def rotate_module(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """^{k−1}R_k v = Rx(θ) (Ry(φ) (Rz(ψ) v)), eq. (1) applied one axis at a time (no matrix formed:
    the workspace search applies it to many vectors). ``theta`` (..., 3), ``v`` (..., 3), broadcast."""
    ct, st, cp, sp, cs, ss = _angles(theta)
    v = np.asarray(v, dtype=float)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    x, y = cs * x - ss * y, ss * x + cs * y  # Rz(ψ)
    x, z = cp * x + sp * z, cp * z - sp * x  # Ry(φ)
    y, z = ct * y - st * z, st * y + ct * z  # Rx(θ)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def omega_rpy_parent(theta: np.ndarray) -> np.ndarray:
    """^{k−1}Ω_RPY of eq. (13): ^{k−1}w_k = ^{k−1}Ω Θ̇_k. (..., 3) → (..., 3, 3)."""
    ct, st, cp, sp, _, _ = _angles(theta)
    W = np.zeros(ct.shape + (3, 3))
    W[..., 0, 0] = 1.0
    W[..., 0, 2] = sp
    W[..., 1, 1] = ct
    W[..., 1, 2] = -st * cp
    W[..., 2, 1] = st
    W[..., 2, 2] = ct * cp
    return W


def omega_rpy_parent_dot(theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """d/dt ^{k−1}Ω_RPY along Θ̇. (..., 3), (..., 3) → (..., 3, 3)."""
    ct, st, cp, sp, _, _ = _angles(theta)
    dth, dph, _ = np.moveaxis(np.asarray(theta_dot, dtype=float), -1, 0)
    W = np.zeros(ct.shape + (3, 3))
    W[..., 0, 2] = cp * dph
    W[..., 1, 1] = -st * dth
    W[..., 1, 2] = -ct * cp * dth + st * sp * dph
    W[..., 2, 1] = ct * dth
    W[..., 2, 2] = -st * cp * dth - ct * sp * dph
    return W


def omega_rpy_child(theta: np.ndarray) -> np.ndarray:
    """^kΩ_RPY of eq. (12): ^kw_k = ^kΩ Θ̇_k, ^kΩ = ^kR_{k−1} ^{k−1}Ω. (..., 3) → (..., 3, 3)."""
    _, _, cp, sp, cs, ss = _angles(theta)
    W = np.zeros(cp.shape + (3, 3))
    W[..., 0, 0] = cp * cs
    W[..., 0, 1] = ss
    W[..., 1, 0] = -cp * ss
    W[..., 1, 1] = cs
    W[..., 2, 0] = sp
    W[..., 2, 2] = 1.0
    return W


def omega_rpy_child_dot(theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """d/dt ^kΩ_RPY along Θ̇ (docs/model.md §4). (..., 3), (..., 3) → (..., 3, 3)."""
    _, _, cp, sp, cs, ss = _angles(theta)
    _, dph, dps = np.moveaxis(np.asarray(theta_dot, dtype=float), -1, 0)
    W = np.zeros(cp.shape + (3, 3))
    W[..., 0, 0] = -sp * cs * dph - cp * ss * dps
    W[..., 0, 1] = cs * dps
    W[..., 1, 0] = sp * ss * dph - cp * cs * dps
    W[..., 1, 1] = -ss * dps
    W[..., 2, 0] = cp * dph
    return W


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) stored scalar-last (x, y, z, w)."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    R = np.empty(x.shape + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_rate(q: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """q̇ = ½ q ⊗ [ω; 0] for q = (x, y, z, w) and ω in the body frame (docs/model.md §14). (4,), (3,) → (4,)."""
    x, y, z, s = q
    a, b, c = omega
    return 0.5 * np.array([s * a + y * c - z * b, s * b + z * a - x * c, s * c + x * b - y * a, -x * a - y * b - z * c])
