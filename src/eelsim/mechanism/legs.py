"""Inverse geometric and kinematic models of the parallel modules, and the motor torques.

Module k is the mechanism of :mod:`eelsim.mechanism.geometry` (legs 1, 2: cranks and rods; leg 3:
a roll shaft, q_3 = θ), opposed mounting included. Module arrays are (n, ·), row k−1 = module k.
Public functions validate their arguments; the ``_``-prefixed kernels do not.

References: paper appendix, eq. (43)–(52); docs/model.md §8, §9.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rotations import module_rotation, omega_rpy_parent, omega_rpy_parent_dot, rotate_module
from ..core.spatial import cross
from ..errors import SingularityError, WorkspaceError
from .friction import friction_torques
from .geometry import LEG_SIGNS, SINGULAR_TOL, GeometryArrays, GeometryLike, frozen, geometry_arrays

__all__ = ["motor_angles", "inverse_jacobian", "motor_rates", "motor_accelerations", "module_jacobian",
           "motor_torques", "MotorMotion", "motor_motion", "loop_equation", "feasibility", "module_array"]

_S = frozen(np.array([1.0, -1.0, -1.0]))  # Rx(π): the opposition mirror
_SWAP = frozen(np.array([1, 0, 2]))  # leg 1 ↔ leg 2 (an index array, not a list, so it cannot be mutated)
_E = LEG_SIGNS


def module_array(name, value, n=None):
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and a.shape[0] != n):
        want = "(n, 3)" if n is None else f"({n}, 3)"
        raise ValueError(f"{name}: expected shape {want}, one row per module, got {a.shape}"
                         + ("; use x[None] for a single module" if a.shape == (3,) else ""))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got non-finite entries in rows "
                         f"{np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()}")
    return a


# small kernels (no checks); x has shape (..., 3), with S applied to the opposed rows
def _mirror(x, opp):
    return np.where(opp[:, None], x * _S, x)


def _swap(q, opp):
    return np.where(opp[:, None], q[..., _SWAP], q)


def _platform_points(g, theta_m):
    """^{k−1}P_Ci = ^{k−1}R_k ^kP_Ci, eq. (43). (..., n, 2, 3), origin O_k."""
    return rotate_module(theta_m[..., None, :], g.Pk)


def _crank(g, q12):
    """B_i, B_i' = ∂B_i/∂q_i and B_i'' in Σ_{k−1}, each (..., n, 2, 3)."""
    c, e, s, co = g.c[:, None], _E, np.sin(q12), np.cos(q12)
    z = np.zeros_like(s)
    B = g.A + c[..., None] * np.stack([-e * s, co, z], -1)
    B1 = c[..., None] * np.stack([-e * co, -s, z], -1)
    B2 = c[..., None] * np.stack([e * s, -co, z], -1)
    return B, B1, B2


def loop_equation(g: GeometryArrays, theta_m):
    """Coefficients of each leg's loop equation a cos q + b sin q = h, each (..., n, 2).

    ‖A_i + c s_i(q) − P_Ci‖² = L² with s_i = (−e_i sin q, cos q, 0) gives a = 2c d_y, b = −2c e_i d_x,
    h = L² − ‖d‖² − c², d = A_i − P_Ci (``theta_m``: the pose the mechanism sees, SΘ when opposed).
    The discriminant a² + b² − h² is < 0 out of reach, and u_i·B_i' = −σ_i √disc / 2 on the solution.
    """
    d = g.A - _platform_points(g, theta_m)
    c = g.c[:, None]
    return 2 * c * d[..., 1], -2 * c * _E * d[..., 0], g.L[:, None] ** 2 - np.sum(d * d, -1) - c**2


def _solve_legs(g, theta_m):
    """Legs 1, 2 by atan2: q (..., n, 2) and the discriminant a² + b² − h² (..., n, 2).

    The branch σ_i fixed at home is kept until the boundary disc = 0.
    """
    a, b, h = loop_equation(g, theta_m)
    disc = a * a + b * b - h * h
    # tan(q/2) = (h − a)/(b − σ√disc): the root of branch σ in the form without cancellation,
    # whose numerator is the closure residual at q = 0 (so q = 0 at home to rounding)
    den = b - g.sigma * np.sqrt(np.maximum(disc, 0.0))
    return 2 * np.arctan2((h - a) * np.copysign(1.0, den), np.abs(den)), disc


def feasibility(g: GeometryArrays, theta):
    """Signed distance to the unreachable/singular set, (..., n): feasible iff ≥ SINGULAR_TOL.

    The min over legs of sign(disc)·½√|disc|/(L c) (= |u_i·B_i'|/(L c) when reachable) and of
    |cos φ|. It is continuous, so a singular set that a ray only touches is a local minimum (what the
    workspace search of :mod:`eelsim.mechanism.workspace` relies on).
    """
    theta = np.asarray(theta, dtype=float)
    a, b, h = loop_equation(g, _mirror(theta, g.opp))
    disc = a * a + b * b - h * h
    legs = np.sign(disc) * 0.5 * np.sqrt(np.abs(disc)) / (g.L * g.c)[:, None]
    return np.minimum(legs.min(-1), np.abs(np.cos(theta[..., 1])))


def _raise(cls, bad, theta, time, leg, what):
    """Raise cls for the first module flagged in bad (n,), naming module, leg, pose and time."""
    j = int(np.flatnonzero(bad)[0])
    legs = np.broadcast_to(leg, bad.shape)
    pose = tuple(float(x) for x in theta[j])
    t = "" if time is None else f" at t = {float(time):.6g} s"
    more = "" if bad.sum() == 1 else f" ({int(bad.sum()) - 1} more module(s) also fail)"
    raise cls(f"module {j + 1}, leg {int(legs[j])}: {what} at pose Θ_{j + 1} = [θ, φ, ψ] = "
              f"[{pose[0]:.6g}, {pose[1]:.6g}, {pose[2]:.6g}] rad{t}{more}",
              module=j + 1, leg=int(legs[j]), pose=pose, time=time)


def _check_pitch(theta, time):
    bad = np.abs(np.cos(theta[:, 1])) < SINGULAR_TOL
    if bad.any():
        _raise(SingularityError, bad, theta, time, 3, "RPY singularity |cos φ| < 1e-3 (Ω of eq. 13 is singular)")


def _raise_legs(cls, bad, g, theta, time, what):
    """_raise for a (n, 2) mask of mechanism legs, reported with robot-frame motor labels."""
    leg = 1 + np.argmax(bad, -1)
    _raise(cls, bad.any(-1), theta, time, np.where(g.opp, 3 - leg, leg), what)


_LEG_SINGULAR = "leg singularity |u_i·B_i'| < 1e-3 L·crank (|D_i| < 1e-3 L on the default geometry)"


def _check_legs(g, ub, theta, time):
    """SingularityError if |u_i·B_i'| < tol·L·c (i.e. |D_i| < 1e-3 L for the default geometry)."""
    near = np.abs(ub) < SINGULAR_TOL * (g.L * g.c)[:, None]
    if near.any():
        _raise_legs(SingularityError, near, g, theta, time, _LEG_SINGULAR)


def _igm_atan2(g, theta, time=None):
    """General inverse geometric model, q (n, 3), raising on workspace/singularity."""
    _check_pitch(theta, time)
    q12, disc = _solve_legs(g, _mirror(theta, g.opp))
    if (disc < 0).any():
        _raise_legs(WorkspaceError, disc < 0, g, theta, time, "the leg cannot reach the pose (outside the workspace)")
    _check_legs(g, 0.5 * np.sqrt(disc), theta, time)  # |u_i·B_i'| = √disc / 2 on the solution
    return _swap(np.concatenate([q12, theta[:, :1]], -1), g.opp)


def _igm_closed_form(g, theta):
    """Corrected closed form (43)–(45) of docs/model.md §9.2; default proportions only (no checks).

    Uses the root Q_i = 2α_i3 / (−α_i2 − e_i √Δ_i), algebraically equal to (45) but free of its
    cancellation near home. NaN outside the workspace.
    """
    theta_m = _mirror(theta, g.opp)
    P = _platform_points(g, theta_m) / g.L[:, None, None]  # P_Ci / L
    Px, Py, Pz, r2 = P[..., 0], P[..., 1], P[..., 2], np.sqrt(2.0)
    a1 = r2 * (r2 + Py + _E * Pz + r2 * Px)
    a2 = 2 * r2 * _E * (1 + Px)
    a3 = r2 * (r2 - Py + _E * Pz + r2 * Px)
    disc = a2 * a2 - 4 * a1 * a3
    Q = 2 * a3 / (-a2 - _E * np.sqrt(np.maximum(disc, 0.0)))
    q12 = np.where(disc >= 0, 2 * np.arctan(Q), np.nan)
    return _swap(np.concatenate([q12, theta[:, :1]], -1), g.opp)


def motor_angles(geometry: GeometryLike, theta, *, time=None) -> np.ndarray:
    """Inverse geometric model q_k(Θ_k) of every module (appendix A).

    Parameters
    ----------
    geometry : ModuleGeometry or sequence of n ModuleGeometry
    theta : (n, 3)
        Θ_k = [θ, φ, ψ] [rad], row k−1 = module k.
    time : float, optional
        Simulation time [s], only quoted in error messages.

    Returns
    -------
    q : (n, 3)
        Motor angles [rad]; q_3 = θ. Branch: the assembly mode with q = 0 at home.

    Raises
    ------
    SingularityError
        |cos φ_k| < 1e-3 (checked first, leg 3), or a reachable leg with |u_i·B_i'| < 1e-3 L c.
    WorkspaceError
        A leg cannot reach the pose. Both carry module (1-based), leg (motor label), pose and time;
        the first failing module is reported.

    References
    ----------
    Paper eq. (43)–(45) (α corrected, docs/model.md §9.2); solved here with atan2 for any geometry.
    """
    theta = module_array("theta", theta)
    return _igm_atan2(geometry_arrays(geometry, len(theta)), theta, time)


def _jinv_kernel(g, theta_m, q_m, theta, time):
    """^{k−1}J_k^{−1} of the unmirrored mechanism, (n, 3, 3); rows i = (P_Ci × u_i)/(u_i·B_i')."""
    P = _platform_points(g, theta_m)
    B, B1, _ = _crank(g, q_m[:, :2])
    u = B - P
    ub = np.sum(u * B1, -1)
    _check_legs(g, ub, theta, time)
    th, ph = theta_m[:, 0], theta_m[:, 1]
    row3 = np.stack([np.ones_like(th), np.sin(th) * np.tan(ph), -np.cos(th) * np.tan(ph)], -1)  # (52)
    return np.concatenate([cross(P, u) / ub[..., None], row3[:, None]], 1)


def inverse_jacobian(geometry: GeometryLike, theta, q, *, time=None) -> np.ndarray:
    """^{k−1}J_k^{−1}, mapping ^{k−1}w_k (in Σ_{k−1}) to q̇_k: q̇ = J⁻¹ w, shape (n, 3, 3).

    ``q`` (n, 3) must be motor_angles(geometry, theta). Rows 1, 2 use the general form
    q̇_i = u_i·(w × P_Ci)/(u_i·B_i'), u_i = B_i − P_Ci, equal to (50) on the default geometry;
    row 3 is [1, Sθ tanφ, −Cθ tanφ], corrected (52). Raises SingularityError as motor_angles.

    References
    ----------
    Paper eq. (46)–(52); docs/model.md §9.3.
    """
    theta = module_array("theta", theta)
    q = module_array("q", q, len(theta))
    return _jinv(geometry_arrays(geometry, len(theta)), theta, q, time)


def _jinv(g, theta, q, time):
    _check_pitch(theta, time)
    J = _jinv_kernel(g, _mirror(theta, g.opp), _swap(q, g.opp), theta, time)
    return np.where(g.opp[:, None, None], J[:, _SWAP, :] * _S, J)  # P J⁻¹(SΘ) S


def motor_rates(geometry: GeometryLike, theta, theta_dot, q, *, time=None) -> np.ndarray:
    """q̇_k = ^{k−1}J_k^{−1} ^{k−1}Ω Θ̇_k, shape (n, 3) [rad/s]; q̇_3 = θ̇. docs/model.md §9.3."""
    theta = module_array("theta", theta)
    theta_dot = module_array("theta_dot", theta_dot, len(theta))
    w = np.einsum("kij,kj->ki", omega_rpy_parent(theta), theta_dot)  # ^{k-1}w_k, eq. (13)
    qd = np.einsum("kij,kj->ki", inverse_jacobian(geometry, theta, q, time=time), w)
    qd[:, 2] = theta_dot[:, 0]  # exact, rather than the rounded row (52)·w
    return qd


def motor_accelerations(
    geometry: GeometryLike, theta, theta_dot, theta_ddot, q, q_dot, *, time=None
) -> np.ndarray:
    """q̈_k from the second derivative of ‖B_i − P_Ci‖² = L², shape (n, 3) [rad/s²].

    q̈_i = −(u̇_i·u̇_i + u_i·(B_i'' q̇_i² − P̈_Ci)) / (u_i·B_i'), u̇_i = B_i' q̇_i − w × P_Ci,
    P̈_Ci = ẇ × P_Ci + w × (w × P_Ci), ẇ = ^{k−1}Ω̇ Θ̇ + ^{k−1}Ω Θ̈ (all in Σ_{k−1}); q̈_3 = θ̈.
    ``q``, ``q_dot`` (n, 3) must be consistent with Θ, Θ̇. Raises SingularityError.

    References
    ----------
    docs/model.md §9.3 (derivative of the appendix's loop equation).
    """
    theta = module_array("theta", theta)
    n = len(theta)
    theta_dot, theta_ddot = module_array("theta_dot", theta_dot, n), module_array("theta_ddot", theta_ddot, n)
    q, q_dot = module_array("q", q, n), module_array("q_dot", q_dot, n)
    g = geometry_arrays(geometry, n)
    _check_pitch(theta, time)
    # work in the mechanism's own frames (identity unless opposed)
    th, thd, thdd = (_mirror(x, g.opp) for x in (theta, theta_dot, theta_ddot))
    qm, qdm = _swap(q, g.opp)[:, :2], _swap(q_dot, g.opp)[:, :2]
    Om = omega_rpy_parent(th)
    w = np.einsum("kij,kj->ki", Om, thd)
    wd = np.einsum("kij,kj->ki", omega_rpy_parent_dot(th, thd), thd) + np.einsum("kij,kj->ki", Om, thdd)
    P = _platform_points(g, th)
    w2 = np.broadcast_to(w[:, None], P.shape)
    Pd = cross(w2, P)
    Pdd = cross(np.broadcast_to(wd[:, None], P.shape), P) + cross(w2, Pd)
    B, B1, B2 = _crank(g, qm)
    u = B - P
    ub = np.sum(u * B1, -1)
    _check_legs(g, ub, theta, time)
    ud = B1 * qdm[..., None] - Pd
    qdd = -(np.sum(ud * ud, -1) + np.sum(u * (B2 * qdm[..., None] ** 2 - Pdd), -1)) / ub
    return _swap(np.concatenate([qdd, theta_ddot[:, :1]], -1), g.opp)


def module_jacobian(geometry: GeometryLike, theta, q, *, time=None) -> np.ndarray:
    """^kJ_k = ^kR_{k−1} (^{k−1}J_k^{−1})^{−1}, mapping q̇_k to ^kw_k (in Σ_k), shape (n, 3, 3).

    References
    ----------
    docs/model.md §8 (torque equation after paper eq. 26).
    """
    Jinv = inverse_jacobian(geometry, theta, q, time=time)
    R = module_rotation(np.asarray(theta, dtype=float))
    # X = R^T Jinv^{-1}  <=>  Jinv^T X^T = R
    return np.swapaxes(np.linalg.solve(np.swapaxes(Jinv, -1, -2), R), -1, -2)


def motor_torques(
    geometry: GeometryLike, theta, q, q_dot, q_ddot, joint_moment, *, time=None
) -> np.ndarray:
    """Γ_k = ^kJ_k^T ^kn_k + I_ak q̈_k + F_vk q̇_k + F_sk s(q̇_k), shape (n, 3) [N m].

    Parameters
    ----------
    geometry : ModuleGeometry or sequence of n
    theta, q, q_dot, q_ddot : (n, 3)
        Pose [rad] and consistent motor angles, rates and accelerations.
    joint_moment : (n, 3)
        ^kn_k, the moment part of f_k (exerted on body k by body k−1, about O_k, in Σ_k) [N m].

    Notes
    -----
    ^kJ_k^T ^kn_k = (^{k−1}J_k^{−1})^{−T} ^{k−1}n_k is solved, not inverted. Frictionless and
    without rotor inertia, Γ·q̇ = ^kn_k·^kw_k (virtual power). s is the regularised Coulomb sign
    tanh(q̇/ε) of :mod:`eelsim.mechanism.friction`.

    References
    ----------
    docs/model.md §8.
    """
    theta = module_array("theta", theta)
    n = len(theta)
    q_dot, q_ddot = module_array("q_dot", q_dot, n), module_array("q_ddot", q_ddot, n)
    nk = module_array("joint_moment", joint_moment, n)
    q = module_array("q", q, n)
    g = geometry_arrays(geometry, n)
    Jinv = _jinv(g, theta, q, time)
    n_parent = np.einsum("kij,kj->ki", module_rotation(theta), nk)  # ^{k-1}n_k
    gamma = np.linalg.solve(np.swapaxes(Jinv, -1, -2), n_parent[..., None])[..., 0]
    return gamma + g.Ia * q_ddot + friction_torques(g.Fv, g.Fs, q_dot)


@dataclass(frozen=True)
class MotorMotion:
    """Motor angles q [rad], rates q_dot [rad/s], accelerations q_ddot [rad/s²], each (n, 3)."""

    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray


def motor_motion(geometry: GeometryLike, theta, theta_dot, theta_ddot, *, time=None) -> MotorMotion:
    """q, q̇, q̈ of every module from Θ, Θ̇, Θ̈ (n, 3); raises as motor_angles. docs/model.md §9."""
    q = motor_angles(geometry, theta, time=time)
    qd = motor_rates(geometry, theta, theta_dot, q, time=time)
    return MotorMotion(q, qd, motor_accelerations(geometry, theta, theta_dot, theta_ddot, q, qd, time=time))
