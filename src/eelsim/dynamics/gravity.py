"""Gravity and buoyancy as external wrenches on the bodies (docs/model.md §21).

Gravity g points along −z_w. Body k weighs m_k g at its centre of mass and is lifted by ρ_f V_k g at
its centre of buoyancy B_k; about O_k, in Σ_k, with g_k = ^kR_w [0, 0, −g] the net wrench on body k is

    F_gk = [Δm_k g_k; ΔMS_k × g_k],   Δm_k = (ρ_b − ρ_f) V_k + Σ m_b,   ΔMS_k = (ρ_b − ρ_f) V_k B_k + Σ m_b p_b,

formed from the density difference, so a neutrally buoyant body with coincident centres has exactly
F_gk = 0. It enters the recursion of section IV.B as an external wrench: β_k of eq. (20) becomes
β_k − F_gk (β holds the wrenches the body exerts on its surroundings, as the fluid's f'_ek), so
the composite bias (24), the head's V̇_0 (26) and the joint wrenches (22) carry it, and so do the
articulated biases of the forward dynamics. g_k needs the head's attitude: g_0 = R_w0ᵀ [0, 0, −g]
from the head quaternion, then g_k = ^kR_{k−1} g_{k−1}.
"""

from __future__ import annotations

import numpy as np

from ..core.validation import finite_array

__all__ = ["IDENTITY", "QUATERNION_TOL", "head_orientation_arg", "gravity_in_head", "gravity_wrenches"]

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])  # Σ_0 = Σ_w
QUATERNION_TOL = 1e-6  # |‖q‖ − 1| accepted (then divided by ‖q‖); a larger error is refused


def head_orientation_arg(value, check=True) -> np.ndarray:
    """The head quaternion (x, y, z, w) as a float array (4,); None is the identity.

    With ``check``: shape (4,), finite, and |‖q‖ − 1| ≤ 1e-6 (then normalised: q / ‖q‖); a
    ValueError naming ``head_orientation`` otherwise. Without it (the simulators' inner calls,
    whose intermediate RK4 stages hold a quaternion slightly off the unit sphere, as the state
    rate uses it) only the shape is checked and q is used as given.
    """
    if value is None:
        return IDENTITY
    if not check:
        q = np.asarray(value, dtype=float)
        if q.shape != (4,):  # shapes are always checked (the compiled kernels index by them)
            raise ValueError(f"head_orientation: expected shape (4,) (a quaternion x, y, z, w), got {q.shape}")
        return q
    q = finite_array("head_orientation", value, (4,), " (a quaternion x, y, z, w, scalar-last)")
    norm = float(np.sqrt(q @ q))
    if abs(norm - 1.0) > QUATERNION_TOL:
        raise ValueError(f"head_orientation: expected a unit quaternion (x, y, z, w) with |‖q‖ − 1| ≤ "
                         f"{QUATERNION_TOL:g}, got {q.tolist()} (norm {norm:.9g})")
    return q / norm


def gravity_in_head(gravity, q) -> np.ndarray:
    """g_0 = R_w0ᵀ [0, 0, −g] (3,): gravity in Σ_0 from the head quaternion q (x, y, z, w), whose
    rotation's last row is [2(xz − yw), 2(yz + xw), 1 − 2(x² + y²)] (core.rotations.quat_to_matrix)."""
    x, y, z, w = q
    return -gravity * np.array([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)])


def gravity_wrenches(model, R_child_parent, q) -> np.ndarray:
    """F_gk (n+1, 6): the gravity–buoyancy wrench on each body, about O_k in Σ_k (docs/model.md §21).

    ``R_child_parent`` (n, 3, 3) = ^kR_{k−1}; ``q`` the head quaternion (x, y, z, w).
    """
    nb = model.n_bodies
    g = np.empty((nb, 3))
    g[0] = gravity_in_head(model.gravity, q)
    for k in range(1, nb):
        g[k] = R_child_parent[k - 1] @ g[k - 1]
    F = np.empty((nb, 6))
    F[:, :3] = model.net_mass[:, None] * g
    F[:, 3:] = np.cross(model.net_first_moment, g)
    return F
