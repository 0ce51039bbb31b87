"""Motor friction: viscous plus a regularised Coulomb term (docs/model.md §8).

The Coulomb sign is smoothed, s(q̇) = tanh(q̇/ε), so that the torque-driven simulation's RK4 does
not chatter at q̇ = 0 (stick–slip is out of scope); ε = :data:`COULOMB_VELOCITY`. The inverse and
the forward dynamics use this one law, so forward ∘ inverse is the identity with friction too.
"""

from __future__ import annotations

import numpy as np

__all__ = ["COULOMB_VELOCITY", "coulomb_sign", "friction_torques"]

COULOMB_VELOCITY = 1e-2
"""Velocity scale ε [rad/s] of s(q̇) = tanh(q̇/ε): |s| > 0.995 above 3ε = 0.03 rad/s (the paper's gait
drives the motors at up to ≈1 rad/s). Smaller ε stiffens the ODE: F_s/ε over the joint inertia."""


def coulomb_sign(q_dot):
    """s(q̇) = tanh(q̇ / ε): 0 at rest, ±1 when slipping."""
    return np.tanh(np.asarray(q_dot, dtype=float) / COULOMB_VELOCITY)


def friction_torques(Fv, Fs, q_dot):
    """F_v q̇ + F_s s(q̇): the torque each motor spends on friction [N m], (…, n, 3)."""
    return Fv * q_dot + Fs * coulomb_sign(q_dot)
