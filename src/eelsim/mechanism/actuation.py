"""The motors seen from the joints: friction, and the rotors reflected into Θ-space (docs/model.md §8, §15).

In eelsim's convention ^kJ_k maps q̇_k to ^kw_k (the platform's angular velocity relative to its
base, in Σ_k) and ^kw_k = ^kΩ Θ̇_k (12). Write H_k for the map Θ̇_k → q̇_k:

    q̇ = H Θ̇,   H = ^{k−1}J_k^{−1} ^{k−1}Ω   (row 3 exactly [1, 0, 0]: q_3 = θ),
    q̈ = H Θ̈ + q̈⁰,   q̈⁰ = q̈(Θ, Θ̇, Θ̈ = 0)   (the velocity bias Ḣ Θ̇, from the loop equation).

The inverse torque equation Γ = ^kJ^T ^kn + I_a q̈ + F_v q̇ + F_s s(q̇) and τ_Θ = ^kΩ^T ^kn with
^kJ = ^kΩ H^{−1} give, for the joint equation of the forward dynamics,

    τ_Θ = H^T (Γ − F_v q̇ − F_s s(q̇)) − M_r Θ̈ − b_r,   M_r = H^T I_a H,   b_r = H^T I_a q̈⁰,

so the rotors add the 3×3 inertia M_r to the joint's articulated inertia and b_r to its bias.
s is the regularised Coulomb sign of :mod:`eelsim.mechanism.friction`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rotations import omega_rpy_parent
from .friction import friction_torques
from .geometry import GeometryLike, geometry_arrays
from .legs import inverse_jacobian, motor_accelerations, motor_angles, motor_rates

__all__ = ["JointActuation", "joint_actuation"]


@dataclass(frozen=True)
class JointActuation:
    """The motors of every module at one state, seen from the joints (each array (n, 3) or (n, 3, 3)).

    q, q_dot : motor angles and rates;  H : q̇ = H Θ̇;  q_ddot_bias : q̈⁰ = q̈ at Θ̈ = 0;
    rotor_inertia : M_r = H^T I_a H;  rotor_bias : b_r = H^T I_a q̈⁰;  friction : F_v q̇ + F_s s(q̇).
    """

    q: np.ndarray
    q_dot: np.ndarray
    H: np.ndarray
    q_ddot_bias: np.ndarray
    rotor_inertia: np.ndarray
    rotor_bias: np.ndarray
    friction: np.ndarray
    Ia: np.ndarray

    def joint_torques(self, motor_torques) -> np.ndarray:
        """H^T (Γ − friction): the motors' torques as generalized forces on Θ (n, 3), rotors excluded."""
        return np.einsum("kji,kj->ki", self.H, np.asarray(motor_torques, dtype=float) - self.friction)

    def motor_accelerations(self, theta_ddot) -> np.ndarray:
        """q̈ = H Θ̈ + q̈⁰ (n, 3)."""
        return np.einsum("kij,kj->ki", self.H, theta_ddot) + self.q_ddot_bias

    def static_motor_torques(self, tau) -> np.ndarray:
        """Γ = H^{−T} τ_Θ (n, 3): the motor torques that hold τ_Θ with rotors and friction ignored
        (a joint-space controller's output mapped to the motors)."""
        return np.linalg.solve(np.swapaxes(self.H, -1, -2), np.asarray(tau, dtype=float)[..., None])[..., 0]


def joint_actuation(geometry: GeometryLike, theta, theta_dot, *, time=None) -> JointActuation:
    """H, q̈⁰, M_r, b_r and the friction of every module at (Θ, Θ̇), each (n, ·).

    Raises WorkspaceError or SingularityError as :func:`eelsim.mechanism.legs.motor_angles`.
    """
    theta = np.asarray(theta, dtype=float)
    n = len(theta)
    g = geometry_arrays(geometry, n)
    q = motor_angles(geometry, theta, time=time)
    qd = motor_rates(geometry, theta, theta_dot, q, time=time)
    H = inverse_jacobian(geometry, theta, q, time=time) @ omega_rpy_parent(theta)
    H[:, 2, :] = (1.0, 0.0, 0.0)  # q̇_3 = θ̇ exactly (row (52) times Ω is [1, 0, 0] up to rounding)
    q0 = motor_accelerations(geometry, theta, theta_dot, np.zeros_like(theta), q, qd, time=time)
    Ia = g.Ia
    Mr = np.einsum("kji,kj,kjl->kil", H, Ia, H)
    br = np.einsum("kji,kj->ki", H, Ia * q0)
    return JointActuation(q, qd, H, q0, Mr, br, friction_torques(g.Fv, g.Fs, qd), Ia)
