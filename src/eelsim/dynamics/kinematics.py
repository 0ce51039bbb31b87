"""The recursive kinematics of section III: twists, acceleration biases and accelerations, eq. (2)–(8).

Every function broadcasts over leading axes (e.g. time), so the three passes (one instant) and the
energy books (a whole swim) share one copy of each recursion. Module arrays are (..., n, ·) with
row k−1 = module k; body arrays are (..., n+1, ·) with row k = body k.

References: paper eq. (1)–(13); docs/model.md §3–§5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rotations import module_rotation, omega_rpy_child, omega_rpy_child_dot
from ..core.spatial import apply_screw_transform, cross, screw_transform

__all__ = ["BodyKinematics", "joint_terms", "twists", "bias_accelerations", "accelerations", "forward_kinematics",
           "body_poses"]


@dataclass(frozen=True)
class BodyKinematics:
    """Output of the first forward pass (section IV.B step i).

    Attributes
    ----------
    R_child_parent : (n, 3, 3)   ^kR_{k−1}, row k−1 = module k.
    T : (n, 6, 6)                ^kT_{k−1} of eq. (2).
    offsets : (n, 3)             ^{k−1}P_k = [d_k, 0, 0].
    twist : (n+1, 6)             ^kV_k = [v_k; ω_k] in Σ_k, row 0 = head.
    gamma : (n, 6)               ^kγ_k of eq. (5): V̇_k = T V̇_{k−1} + γ_k.
    rel_omega : (n, 3)           ^kw_k, platform angular velocity relative to its base, in Σ_k.
    rel_omega_dot : (n, 3)       d/dt(^kw_k).
    """

    R_child_parent: np.ndarray
    T: np.ndarray
    offsets: np.ndarray
    twist: np.ndarray
    gamma: np.ndarray
    rel_omega: np.ndarray
    rel_omega_dot: np.ndarray


def _mv(M, x):
    return np.einsum("...ij,...j->...i", M, x)


def joint_terms(theta, theta_dot, theta_ddot):
    """^kR_{k−1} = (Rx Ry Rz)^T (1), ^kw_k = ^kΩ Θ̇_k (12) and d/dt ^kw_k = ^kΩ̇ Θ̇ + ^kΩ Θ̈ (7).

    (..., n, 3) ×3 → R (..., n, 3, 3), w (..., n, 3), ẇ (..., n, 3).
    """
    R = np.swapaxes(module_rotation(theta), -1, -2)
    Om = omega_rpy_child(theta)
    w = _mv(Om, theta_dot)
    wd = _mv(omega_rpy_child_dot(theta, theta_dot), theta_dot) + _mv(Om, theta_ddot)
    return R, w, wd


def _offsets(joint_offsets, shape):
    P = np.zeros(shape)
    P[..., 0] = joint_offsets
    return P


def twists(R, P, head_twist, w):
    """V_k = ^kT_{k−1} V_{k−1} + a_k ^kw_k (3), k = 1..n, from V_0 = ``head_twist``: (..., n+1, 6)."""
    n = R.shape[-3]
    V = np.empty(R.shape[:-3] + (n + 1, 6))
    V[..., 0, :] = head_twist
    for k in range(1, n + 1):
        V[..., k, :] = apply_screw_transform(R[..., k - 1, :, :], P[..., k - 1, :], V[..., k - 1, :])
        V[..., k, 3:] += w[..., k - 1, :]
    return V


def bias_accelerations(R, P, V, w, wd):
    """γ_k = a_k ẇ_k + ξ_k (5), ξ_k = [R (ω_{k−1} × (ω_{k−1} × P)); (R ω_{k−1}) × w_k] (6): (..., n, 6)."""
    wp = V[..., :-1, 3:]  # ω_{k−1} of the previous body
    lin = _mv(R, cross(wp, cross(wp, P)))
    ang = cross(_mv(R, wp), w) + wd
    return np.concatenate([lin, ang], axis=-1)


def accelerations(R, P, gamma, head_acceleration):
    """V̇_k = ^kT_{k−1} V̇_{k−1} + γ_k (8), k = 1..n, from V̇_0: classical, (..., n+1, 6)."""
    n = R.shape[-3]
    acc = np.empty(gamma.shape[:-2] + (n + 1, 6))
    acc[..., 0, :] = head_acceleration
    for k in range(1, n + 1):
        T_acc = apply_screw_transform(R[..., k - 1, :, :], P[..., k - 1, :], acc[..., k - 1, :])
        acc[..., k, :] = T_acc + gamma[..., k - 1, :]
    return acc


def forward_kinematics(joint_offsets, head_twist, theta, theta_dot, theta_ddot) -> BodyKinematics:
    """Recursive twists and acceleration biases, eq. (2)–(8), for k = 1..n (step i of section IV.B).

    Parameters
    ----------
    joint_offsets : (n,)   d_k, distance O_{k−1} → O_k along x_{k−1} [m].
    head_twist : (6,)      ^0V_0 = [v_0; ω_0] in Σ_0.
    theta, theta_dot, theta_ddot : (n, 3)   Θ_k, Θ̇_k, Θ̈_k (columns θ, φ, ψ).
    """
    R, w, wd = joint_terms(theta, theta_dot, theta_ddot)
    P = _offsets(joint_offsets, w.shape)
    V = twists(R, P, head_twist, w)
    return BodyKinematics(R, screw_transform(R, P), P, V, bias_accelerations(R, P, V, w, wd), w, wd)


def body_poses(joint_offsets, theta, head_rotation=None, head_position=None):
    """World poses of all bodies: (R_wk (n+1, 3, 3), p_wk (n+1, 3)).

    ``head_rotation`` R_w0 (3, 3) and ``head_position`` p_w0 (3,) default to the identity and 0.
    Works with a leading batch axis on ``theta`` (..., n, 3) and the head pose (..., 3, 3), (..., 3).
    """
    theta = np.asarray(theta, dtype=float)
    batch = theta.shape[:-2]
    n = theta.shape[-2]
    Rm = module_rotation(theta)
    Rw = np.empty(batch + (n + 1, 3, 3))
    pw = np.empty(batch + (n + 1, 3))
    Rw[..., 0, :, :] = np.eye(3) if head_rotation is None else head_rotation
    pw[..., 0, :] = 0.0 if head_position is None else head_position
    d = np.asarray(joint_offsets, dtype=float)
    for k in range(1, n + 1):
        pw[..., k, :] = pw[..., k - 1, :] + Rw[..., k - 1, :, 0] * d[k - 1]
        Rw[..., k, :, :] = Rw[..., k - 1, :, :] @ Rm[..., k - 1, :, :]
    return Rw, pw
