"""Spatial (screw) algebra with ``[linear; angular]`` 6-vectors.

Pure operators, one per function, as in Featherstone's spatial_v2. Twists are
``V = [v; ω]`` (velocity of the frame origin, angular velocity), wrenches
``f = [force; moment about the frame origin]``, both projected in the same frame.

References: paper eq. (2), (9), (17), (18); docs/model.md §2, §5, §6.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross", "skew", "screw_transform", "spatial_inertia", "inertial_bias", "apply_screw_transform"]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis, (..., 3); np.cross costs ~10× more on small arrays (hot path)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    if np.ndim(a0) == 0 and np.ndim(b0) == 0:  # single vectors: np.array beats np.stack
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    return np.stack(np.broadcast_arrays(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def skew(u: np.ndarray) -> np.ndarray:
    """Skew matrix û with û v = u × v. ``u`` has shape (..., 3); returns (..., 3, 3)."""
    u = np.asarray(u, dtype=float)
    out = np.zeros(u.shape + (3,))
    out[..., 0, 1] = -u[..., 2]
    out[..., 0, 2] = u[..., 1]
    out[..., 1, 0] = u[..., 2]
    out[..., 1, 2] = -u[..., 0]
    out[..., 2, 0] = -u[..., 1]
    out[..., 2, 1] = u[..., 0]
    return out


def screw_transform(R_child_parent: np.ndarray, p_parent_child: np.ndarray) -> np.ndarray:
    """Screw transformation ^kT_{k−1} of eq. (2).

    Parameters
    ----------
    R_child_parent : (..., 3, 3)
        ^kR_{k−1}, rotation taking Σ_{k−1} components to Σ_k components.
    p_parent_child : (..., 3)
        ^{k−1}P_k, origin O_k seen from O_{k−1}, in Σ_{k−1}.

    Returns
    -------
    (..., 6, 6)
        [[R, −R P̂], [0, R]]: maps a twist at O_{k−1} in Σ_{k−1} to the same rigid motion at O_k
        in Σ_k. Its transpose maps a wrench at O_k (Σ_k) to the same wrench at O_{k−1} (Σ_{k−1}).
    """
    R = np.asarray(R_child_parent, dtype=float)
    T = np.zeros(R.shape[:-2] + (6, 6))
    T[..., :3, :3] = R
    T[..., 3:, 3:] = R
    T[..., :3, 3:] = -R @ skew(p_parent_child)
    return T


def apply_screw_transform(R: np.ndarray, p: np.ndarray, V: np.ndarray) -> np.ndarray:
    """^kT_{k−1} V without forming the 6×6 matrix: [R(v + ω × p); R ω] (eq. 2).

    ``R`` (..., 3, 3), ``p`` (..., 3), ``V`` (..., 6) → (..., 6), over any leading axes.
    """
    v, w = V[..., :3], V[..., 3:]
    mv = lambda M, x: np.einsum("...ij,...j->...i", M, x)  # noqa: E731
    return np.concatenate([mv(R, v + cross(w, p)), mv(R, w)], axis=-1)


def spatial_inertia(mass, first_moment, inertia) -> np.ndarray:
    """Spatial inertia J of eq. (18) about the frame origin.

    ``mass`` (...,), ``first_moment`` MS (..., 3) and ``inertia`` I_O (..., 3, 3), all about the
    frame origin and in that frame. Returns (..., 6, 6) = [[M I, −M̂S], [M̂S, I_O]].
    """
    mass = np.asarray(mass, dtype=float)
    MS = skew(first_moment)
    J = np.zeros(mass.shape + (6, 6))
    J[..., :3, :3] = mass[..., None, None] * np.eye(3)
    J[..., :3, 3:] = -MS
    J[..., 3:, :3] = MS
    J[..., 3:, 3:] = inertia
    return J


def inertial_bias(omega, first_moment, inertia) -> np.ndarray:
    """Velocity-product part of eq. (17): [ω × (ω × MS); ω × (I ω)], shape (..., 6)."""
    omega = np.asarray(omega, dtype=float)
    lin = cross(omega, cross(omega, np.asarray(first_moment, dtype=float)))
    ang = cross(omega, np.einsum("...ij,...j->...i", inertia, omega))
    return np.concatenate([lin, ang], axis=-1)
