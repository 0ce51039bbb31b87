"""The three-pass inverse dynamics of a free-floating hybrid eel (paper section IV.B): the reference.

Reads side by side with the paper (docs/model.md §7):

1. :func:`forward_velocities`  — step i: ^kT_{k−1}, V_k, γ_k (2)–(8) and β_k (20), (37).
2. :func:`backward_composite`  — step ii: J^c_k (23), β^c_k (24), V̇_0 (26).
3. :func:`forward_wrenches`    — step iii: V̇_k (8), f_k (22), then the motor torques (§8).

:func:`inverse_dynamics` runs the three; :func:`head_acceleration` the first two. These are the
readable definitions; :func:`eelsim.inverse_dynamics` runs the compiled copy (:mod:`eelsim.fast`)
by default, which agrees with them to rounding.
"""

from __future__ import annotations

import numpy as np

from ..core.rotations import omega_rpy_child
from ..core.spatial import inertial_bias
from ..core.validation import check_joint_arrays, check_out, joint_arrays
from ..mechanism import legs
from .gravity import gravity_wrenches, head_orientation_arg
from .kinematics import BodyKinematics, accelerations, forward_kinematics
from .results import InverseDynamicsResult

__all__ = ["inverse_dynamics", "head_acceleration", "forward_velocities", "backward_composite", "forward_wrenches",
           "motor_terms"]


def forward_velocities(model, head_twist, theta, theta_dot, theta_ddot, head_orientation=None):
    """Step i: kinematics (2)–(8) and β_k = f'_ek + [ω×(ω×MS); ω×(Iω)] (20), (37), minus the
    gravity–buoyancy wrench F_gk when the model has gravity (docs/model.md §21; at g = 0 that code
    does not run). ``head_orientation``: the head quaternion (x, y, z, w) (None: the identity).

    Returns ``(kin, beta, f_fluid_velocity)`` with ``beta`` and ``f_fluid_velocity`` (n+1, 6).
    """
    kin = forward_kinematics(model.joint_offsets, head_twist, theta, theta_dot, theta_ddot)
    terms = model.fluid_terms
    fe = np.zeros(kin.twist.shape) if terms is None else terms.velocity_wrench(kin.twist)
    beta = fe + inertial_bias(kin.twist[:, 3:], model.first_moment, model.inertia)
    if model.gravity != 0.0:
        beta -= gravity_wrenches(model, kin.R_child_parent, head_orientation_arg(head_orientation, False))
    return kin, beta, fe


def backward_composite(model, kin: BodyKinematics, beta):
    """Step ii: composite inertias (23), biases (24) and the head acceleration (26).

    Returns ``(Jc, betac, head_acceleration)`` with Jc (n+1, 6, 6) and betac (n+1, 6).
    """
    Jc = np.array(model.inertia_total)
    betac = np.array(beta)
    n = model.n_modules
    for k in range(n, 0, -1):
        T = kin.T[k - 1]
        Jc[k - 1] += T.T @ Jc[k] @ T  # (23)
        betac[k - 1] += T.T @ (betac[k] + Jc[k] @ kin.gamma[k - 1])  # (24)
    # (26): f_0 = 0 since the head is free; J^c_0 is symmetric positive definite
    head_acc = -np.linalg.solve(Jc[0], betac[0])
    return Jc, betac, head_acc


def forward_wrenches(kin: BodyKinematics, Jc, betac, head_acc):
    """Step iii: V̇_k = ^kT_{k−1} V̇_{k−1} + γ_k (8) and f_k = J^c_k V̇_k + β^c_k (22)."""
    acc = accelerations(kin.R_child_parent, kin.offsets, kin.gamma, head_acc)
    f = np.einsum("kij,kj->ki", Jc[1:], acc[1:]) + betac[1:]  # (22)
    return acc, f


def motor_terms(model, theta, theta_dot, theta_ddot, moments, time=None):
    """q, q̇, q̈, Γ (each (n, 3)) of the model's legs from the joint motion and moments ^kn_k (docs/model.md §8).

    All four are None when the model has no leg geometry. Raises WorkspaceError or SingularityError.
    """
    if not model.modules:
        return None, None, None, None
    mm = legs.motor_motion(model.modules, theta, theta_dot, theta_ddot, time=time)
    gamma = legs.motor_torques(model.modules, theta, mm.q, mm.q_dot, mm.q_ddot, moments, time=time)
    return mm.q, mm.q_dot, mm.q_ddot, gamma


def inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, *, time=None, check=True,
                     motors=True, head_orientation=None) -> InverseDynamicsResult:
    """Head acceleration, joint wrenches and motor torques of a free-floating hybrid eel.

    Parameters
    ----------
    model : EelModel
    head_twist : (6,)    ^0V_0 = [v_0; ω_0] of the head in Σ_0 [m/s, rad/s].
    theta, theta_dot, theta_ddot : (n, 3)  Θ_k, Θ̇_k, Θ̈_k of every module (columns θ, φ, ψ).
    time : float, optional  only used to name the instant in a workspace/singularity error.
    check : bool         validate finiteness and types (the simulator skips it; shapes are always checked).
    motors : bool        compute the leg quantities (q, q̇, q̈, Γ) when the model has leg geometry.
    head_orientation : (4,), optional  the head's attitude, a quaternion (x, y, z, w) Σ_w ← Σ_0
                         (default: the identity); gravity needs it (docs/model.md §21). With
                         ``check`` its norm must be 1 within 1e-6 (it is then normalised).

    Returns
    -------
    InverseDynamicsResult

    Raises
    ------
    ValueError   wrong shapes or non-finite values (with ``check``).
    WorkspaceError, SingularityError   a leg cannot reach the pose, or a module is singular.

    References
    ----------
    Paper section IV.B, eq. (2)–(8), (17)–(26), (36)–(38); docs/model.md §7, §8, §21.
    """
    n = model.n_modules
    if check:
        head_twist, theta, theta_dot, theta_ddot = check_joint_arrays(n, head_twist, theta, theta_dot, theta_ddot)
    else:
        head_twist, theta, theta_dot, theta_ddot = joint_arrays(n, head_twist, theta, theta_dot, theta_ddot)
    q = head_orientation_arg(head_orientation, check)
    kin, beta, fe = forward_velocities(model, head_twist, theta, theta_dot, theta_ddot, q)
    Jc, betac, head_acc = backward_composite(model, kin, beta)
    acc, f = forward_wrenches(kin, Jc, betac, head_acc)
    fluid_full = fe
    if model.fluid_terms is not None:
        fluid_full = fe + np.einsum("kij,kj->ki", model.fluid_terms.added_inertia, acc)
    moments = f[:, 3:]
    tau = np.einsum("kji,kj->ki", omega_rpy_child(theta), moments)
    mot = motor_terms(model, theta, theta_dot, theta_ddot, moments, time) if motors else (None,) * 4
    return InverseDynamicsResult.from_arrays(
        n, body_accelerations=acc, wrenches=f, body_twists=kin.twist, fluid_wrenches=fluid_full,
        fluid_velocity_wrenches=fe, generalized_forces=tau, R_child_parent=kin.R_child_parent, T=kin.T,
        offsets=kin.offsets, gamma=kin.gamma, rel_omega=kin.rel_omega, rel_omega_dot=kin.rel_omega_dot,
        **dict(zip(("motor_angles", "motor_rates", "motor_accelerations", "motor_torques"), mot, strict=True)))


def head_acceleration(model, head_twist, theta, theta_dot, theta_ddot, *, check=True, out=None,
                      head_orientation=None) -> np.ndarray:
    """Head acceleration V̇_0 of eq. (26) by steps i–ii (no joint wrenches, no motor terms).

    Parameters: as :func:`inverse_dynamics`; ``out`` (6,) float64, written in place and returned.

    Returns
    -------
    (6,)  [v̇_0; ω̇_0], classical (absolute acceleration of O_0), in Σ_0.
    """
    n = model.n_modules
    if out is not None:
        check_out(out)
    if check:
        head_twist, theta, theta_dot, theta_ddot = check_joint_arrays(n, head_twist, theta, theta_dot, theta_ddot)
    else:
        head_twist, theta, theta_dot, theta_ddot = joint_arrays(n, head_twist, theta, theta_dot, theta_ddot)
    q = head_orientation_arg(head_orientation, check)
    kin, beta, _ = forward_velocities(model, head_twist, theta, theta_dot, theta_ddot, q)
    acc = backward_composite(model, kin, beta)[2]
    if out is None:
        return acc
    out[:] = acc
    return out
