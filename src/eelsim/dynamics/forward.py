"""The forward dynamics of a free-floating hybrid eel: the articulated-body algorithm (the reference).

Given the head twist, Θ, Θ̇ and the joints' generalized forces τ_Θ (or the motors' Γ), find the head
acceleration V̇_0 and Θ̈ in O(n). Featherstone's ABA with 3-dof joints ("Rigid Body Dynamics
Algorithms", 2008, §7.3, table 7.1, the free-floating base of §9.2), written in the paper's
quantities (docs/model.md §15):

* joint k's motion subspace: V_k = ^kT_{k−1} V_{k−1} + S_k Θ̇_k with S_k = a_k ^kΩ (6×3), eq. (3), (12);
* c_k = γ_k at Θ̈ = 0 (eq. 5, 6), so V̇_k = ^kT_{k−1} V̇_{k−1} + c_k + a_k s_k, s_k = ^kΩ Θ̈_k;
* body k's equation f_k − ^{k+1}T_k^T f_{k+1} = J_k V̇_k + β_k, with J_k = inertia_total (body plus
  the fluid's added inertia J^a_k, eq. 38) and β_k of eq. (20), (37) (the fluid's velocity wrench in it);
* joint k's equation S_k^T f_k = τ_Θk, i.e. ^kΩ^T ^kn_k = τ_Θk (as in :func:`inverse_dynamics`).

Three passes, as the inverse dynamics' (:mod:`eelsim.dynamics.passes`):

1. :func:`forward_velocities` (shared): twists V_k, c_k, β_k;
2. :func:`backward_articulated`: articulated inertias I^A_k and biases p^A_k, k = n … 0, in which
   J^c_k of eq. (23) becomes I^A_k (the joint's freedom projected out);
3. :func:`forward_accelerations`: V̇_0 = −(I^A_0)^{−1} p^A_0 (the head is free: f_0 = 0, as eq. 26),
   then Θ̈_k, V̇_k and f_k = I^A_k V̇_k + p^A_k, k = 1 … n.

With ``motor_torques`` the legs' rotors add M_r to each joint's 3×3 inertia and b_r to its bias
(:mod:`eelsim.mechanism.actuation`), and friction is subtracted from Γ.
"""

from __future__ import annotations

import numpy as np

from ..core.rotations import omega_rpy_child
from ..core.validation import finite_array
from ..errors import SingularityError
from ..mechanism.actuation import joint_actuation
from ..mechanism.geometry import SINGULAR_TOL
from .gravity import head_orientation_arg
from .passes import forward_velocities
from .results import ForwardDynamicsResult

__all__ = ["forward_dynamics", "forward_arguments", "articulated_body", "backward_articulated", "forward_accelerations",
           "joint_forces"]


def backward_articulated(model, kin, beta, moments, joint_inertia=None):
    """Step 2: I^A_k (n+1, 6, 6), p^A_k (n+1, 6), and each joint's D_k (n, 3, 3), u_k (n, 3).

    A spherical joint's subspace S_k = a_k ^kΩ spans every rotation (Ω invertible off cos φ = 0), so
    the joint is solved for s_k = ^kΩ Θ̈_k (V̇_k = ^kT_{k−1} V̇_{k−1} + c_k + a_k s_k), with the joint
    moment n_k = ^kΩ^{−T} τ_Θk (``moments``) and the rotors' inertia on s, M_w = Ω^{−T} M_r Ω^{−1}
    (``joint_inertia``, None: no rotors). With I^A_k = [[A, B], [Bᵀ, C]] (3×3 blocks) and
    D_k = C + M_w, the articulated inertia passed to the parent, I^A − [B; C] D⁻¹ [Bᵀ, C], is

        I^a_k = [[A − B D⁻¹ Bᵀ, B D⁻¹ M_w], [M_w D⁻¹ Bᵀ, C D⁻¹ M_w]],

    formed without the cancellation C − C D⁻¹ C (whose rounding, left in the blocks that are exactly
    zero without rotors, grows along the chain: 2e-8 relative error in Θ̈ at n = 12).
    ``kin.gamma`` must be c_k (Θ̈ = 0).
    """
    n = model.n_modules
    IA = np.array(model.inertia_total)
    pA = np.array(beta)
    D = np.empty((n, 3, 3))
    u = np.empty((n, 3))
    for k in range(n, 0, -1):
        j = k - 1
        A, B, C = IA[k, :3, :3], IA[k, :3, 3:], IA[k, 3:, 3:]
        D[j] = C if joint_inertia is None else C + joint_inertia[j]
        u[j] = moments[j] - pA[k, 3:]
        Ia = np.zeros((6, 6))
        Ia[:3, :3] = A - B @ np.linalg.solve(D[j], B.T)
        if joint_inertia is not None:
            X = np.linalg.solve(D[j], joint_inertia[j])  # D⁻¹ M_w
            Ia[:3, 3:], Ia[3:, :3], Ia[3:, 3:] = B @ X, X.T @ B.T, C @ X
        pa = pA[k] + Ia @ kin.gamma[j] + IA[k, :, 3:] @ np.linalg.solve(D[j], u[j])
        T = kin.T[j]
        IA[j] += T.T @ Ia @ T  # cf. (23)
        pA[j] += T.T @ pa  # cf. (24)
    return IA, pA, D, u


def forward_accelerations(kin, IA, pA, D, u):
    """Step 3: V̇_0 = −(I^A_0)^{−1} p^A_0, then s_k = D_k^{−1}(u_k − [Bᵀ, C] a'_k) with
    a'_k = ^kT_{k−1} V̇_{k−1} + c_k, V̇_k = a'_k + a_k s_k and f_k = I^A_k V̇_k + p^A_k.
    Returns (acc (n+1, 6), s (n, 3), f (n, 6))."""
    n = len(D)
    acc = np.empty((n + 1, 6))
    acc[0] = -np.linalg.solve(IA[0], pA[0])
    s = np.empty((n, 3))
    for k in range(1, n + 1):
        j = k - 1
        a = kin.T[j] @ acc[j] + kin.gamma[j]
        s[j] = np.linalg.solve(D[j], u[j] - IA[k, 3:, :] @ a)
        acc[k] = a
        acc[k, 3:] += s[j]
    f = np.einsum("kij,kj->ki", IA[1:], acc[1:]) + pA[1:]
    return acc, s, f


def _check_pitch(theta, time):
    bad = np.abs(np.cos(theta[:, 1])) < SINGULAR_TOL
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        t = "" if time is None else f" at t = {float(time):.6g} s"
        pose = tuple(float(x) for x in theta[j])
        raise SingularityError(f"module {j + 1}: RPY singularity |cos φ| < {SINGULAR_TOL:g} (Ω of eq. 12 is singular, "
                               f"Θ̈ undetermined) at pose Θ_{j + 1} = [{pose[0]:.6g}, {pose[1]:.6g}, {pose[2]:.6g}] "
                               f"rad{t}",
                               module=j + 1, leg=3, pose=pose, time=time)


def joint_forces(model, theta, theta_dot, tau=None, motor_torques=None, *, time=None, actuation=None):
    """The net generalized force on each joint and the legs' actuation: (τ, actuation or None).

    ``tau``: τ_Θ directly (no rotors, no friction); ``motor_torques``: Γ through the legs,
    τ = H^T (Γ − friction) − b_r, with M_r = ``actuation.rotor_inertia`` on the joint (a :class:`JointActuation`).
    Both may be given (a passive spring on the joints beside the motors); neither is zero torque.
    ``actuation``: the JointActuation at (Θ, Θ̇) when the caller has it already.
    """
    n = model.n_modules
    total = np.zeros((n, 3)) if tau is None else np.array(tau, dtype=float)
    if motor_torques is None:
        return total, None
    act = joint_actuation(model.modules, theta, theta_dot, time=time) if actuation is None else actuation
    total += act.joint_torques(motor_torques) - act.rotor_bias
    return total, act


def forward_dynamics(model, head_twist, theta, theta_dot, tau=None, *, motor_torques=None, time=None,
                     check=True, head_orientation=None) -> ForwardDynamicsResult:
    """Head acceleration, Θ̈ and joint wrenches under joint forces τ_Θ or motor torques Γ (reference).

    Parameters and results: see :func:`eelsim.forward_dynamics`. Exactly one of ``tau`` and
    ``motor_torques``, or neither (zero torque).
    """
    head_twist, theta, theta_dot, tau, motor_torques = forward_arguments(model, head_twist, theta, theta_dot, tau,
                                                                         motor_torques, check)
    q = head_orientation_arg(head_orientation, check)
    return articulated_body(model, head_twist, theta, theta_dot, tau, motor_torques, time=time, head_orientation=q)


def _shaped(name, value, shape):
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    return a


def forward_arguments(model, head_twist, theta, theta_dot, tau, motor_torques, check):
    """The arguments of :func:`forward_dynamics` as float arrays, validated (shapes always; finiteness with
    ``check``); ValueError naming the argument."""
    n = model.n_modules
    arr = finite_array if check else _shaped
    head_twist, theta, theta_dot = arr("head_twist", head_twist, (6,)), arr("theta", theta, (n, 3)), \
        arr("theta_dot", theta_dot, (n, 3))
    if tau is not None and motor_torques is not None:
        raise ValueError("forward_dynamics: give tau (generalized forces on Θ) or motor_torques (through the legs), "
                         "not both")
    if tau is not None:
        tau = arr("tau", tau, (n, 3))
    if motor_torques is not None:
        if not model.modules:
            raise ValueError("motor_torques: this model has no leg geometry (robot.leg_length); give tau instead")
        motor_torques = arr("motor_torques", motor_torques, (n, 3))
    return head_twist, theta, theta_dot, tau, motor_torques


def articulated_body(model, head_twist, theta, theta_dot, tau=None, motor_torques=None, *, time=None,
                     actuation=None, head_orientation=None):
    """:func:`forward_dynamics` without argument checks; ``tau`` and ``motor_torques`` may both be given
    (``actuation`` as :func:`joint_forces`; ``head_orientation`` the head quaternion, gravity's, §21)."""
    _check_pitch(theta, time)
    kin, beta, fe = forward_velocities(model, head_twist, theta, theta_dot, np.zeros_like(theta), head_orientation)
    total, act = joint_forces(model, theta, theta_dot, tau, motor_torques, time=time, actuation=actuation)
    Mr = None if act is None else act.rotor_inertia
    Om = omega_rpy_child(theta)
    Om_inv = np.linalg.inv(Om)
    moments = np.einsum("kji,kj->ki", Om_inv, total)  # n_k = Ω^{−T} τ_Θk
    Mw = None if Mr is None else np.swapaxes(Om_inv, -1, -2) @ Mr @ Om_inv
    IA, pA, D, u = backward_articulated(model, kin, beta, moments, Mw)
    acc, sk, f = forward_accelerations(kin, IA, pA, D, u)
    thdd = np.einsum("kij,kj->ki", Om_inv, sk)  # Θ̈_k = Ω^{−1} s_k
    fluid = fe if model.fluid_terms is None else fe + np.einsum("kij,kj->ki", model.fluid_terms.added_inertia, acc)
    q = qd = qdd = None
    if act is not None:
        q, qd, qdd = act.q, act.q_dot, act.motor_accelerations(thdd)
    return ForwardDynamicsResult.from_arrays(
        model.n_modules, theta_ddot=thdd, wrenches=f, body_accelerations=acc, body_twists=kin.twist,
        fluid_wrenches=fluid, generalized_forces=np.einsum("kji,kj->ki", Om, f[:, 3:]),
        joint_torques=None if tau is None else np.array(tau, dtype=float),
        motor_torques=None if motor_torques is None else np.array(motor_torques, dtype=float),
        motor_angles=q, motor_rates=qd, motor_accelerations=qdd)
