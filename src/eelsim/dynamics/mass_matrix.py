"""The joint-space mass matrix of the free-floating eel: the composite-rigid-body algorithm (the reference).

In the generalized velocity u = [ν; Θ̇_1; …; Θ̇_n] (ν = ^0V_0 = [v_0; ω_0] in Σ_0, then each module's
Θ̇_k = (θ̇_k, φ̇_k, ψ̇_k)), the twists are linear in u, V_k = ^kT_{k−1} V_{k−1} + S_k Θ̇_k with
S_k = a_k ^kΩ (eq. 3, 11, 12), so the kinetic energy of the bodies and of the fluid's added mass is

    ½ uᵀ M(Θ) u = ½ Σ_k V_kᵀ J^tot_k V_k,   J^tot_k = J_k + J^a_k   (eq. 18, 38; docs/model.md §6, §11.3, §19).

M is found by Featherstone's composite-rigid-body algorithm ("Rigid Body Dynamics Algorithms", 2008,
§6.2, with the floating base of §9.2) in O(n²): the composite inertias J^c_k of eq. (23) (the same
backward sweep as the inverse dynamics' step ii), then for each module j the wrench columns
F = J^c_j S_j carried down the chain by ^kT_{k−1}ᵀ, whose projections on S_i (i < j) and, at the
head, F itself give the off-diagonal blocks. Rotor inertia of the legs is not included.
"""

from __future__ import annotations

import numpy as np

from ..core.rotations import module_rotation, omega_rpy_child
from ..core.spatial import screw_transform

__all__ = ["mass_matrix", "composite_inertias"]


def composite_inertias(inertia_total, T):
    """J^c_k = J^tot_k + ^{k+1}T_kᵀ J^c_{k+1} ^{k+1}T_k, k = n … 0 (eq. 23): (n+1, 6, 6).

    ``inertia_total`` (n+1, 6, 6) the bodies' J^tot_k; ``T`` (n, 6, 6) with row k−1 = ^kT_{k−1} (eq. 2).
    """
    Jc = np.array(inertia_total, dtype=float)
    for k in range(len(T), 0, -1):
        Jc[k - 1] += T[k - 1].T @ Jc[k] @ T[k - 1]
    return Jc


def mass_matrix(model, theta) -> np.ndarray:
    """M(Θ), (6 + 3n, 6 + 3n), symmetric: ½ uᵀ M u is the body + fluid kinetic energy (no argument checks).

    Parameters and coordinates: see :func:`eelsim.mass_matrix`. ``model.inertia_total`` holds J^tot_k,
    so a model without a fluid (J^a = 0) gives the rigid robot's mass matrix.
    """
    theta = np.asarray(theta, dtype=float)
    n = model.n_modules
    R = np.swapaxes(module_rotation(theta), -1, -2)  # ^kR_{k−1} = (Rx Ry Rz)ᵀ, eq. (1)
    P = np.zeros((n, 3))
    P[:, 0] = model.joint_offsets  # ^{k−1}P_k = [d_k, 0, 0]
    T = screw_transform(R, P)  # ^kT_{k−1}, eq. (2)
    Om = omega_rpy_child(theta)  # ^kΩ, eq. (12): S_k = a_k ^kΩ has zero linear rows
    Jc = composite_inertias(model.inertia_total, T)
    M = np.zeros((6 + 3 * n, 6 + 3 * n))
    M[:6, :6] = 0.5 * (Jc[0] + Jc[0].T)  # rounding of (23) leaves ~1 ulp of asymmetry
    for j in range(1, n + 1):
        cj = slice(3 + 3 * j, 6 + 3 * j)
        F = Jc[j][:, 3:] @ Om[j - 1]  # J^c_j S_j: 6×3, wrenches at O_j in Σ_j
        D = Om[j - 1].T @ F[3:]
        M[cj, cj] = 0.5 * (D + D.T)
        for i in range(j - 1, -1, -1):
            F = T[i].T @ F  # the same wrenches at O_i in Σ_i (^{i+1}T_iᵀ, §5)
            if i == 0:
                M[:6, cj] = F  # the head's six velocities: S_0 = I_6
            else:
                M[3 + 3 * i:6 + 3 * i, cj] = Om[i - 1].T @ F[3:]
    iu = np.triu_indices_from(M, 1)
    M.T[iu] = M[iu]  # mirror the upper triangle: exactly symmetric
    return M
