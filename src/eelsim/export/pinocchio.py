"""The rigid robot as a Pinocchio model, and eelsim's state and accelerations in Pinocchio's convention.

Pinocchio's free-flyer velocity is [v; ω] in the head frame, like eelsim's ^0V_0, but its
accelerations are spatial: the classical v̇ = a_lin + ω × v (:func:`classical_head_acceleration`).
Its configuration quaternion is scalar-last (x, y, z, w), like eelsim's.

References: paper eq. (1), (2), (18); docs/model.md §3, §10, §15 check 5.
"""

from __future__ import annotations

import numpy as np

from .common import body_inertias, check_model
from .common import finite as _array

__all__ = ["to_pinocchio", "pinocchio_state", "classical_head_acceleration"]


def _pinocchio():
    try:
        import pinocchio
    except ImportError as exc:
        raise ImportError("the Pinocchio export needs Pinocchio: pip install \"eelsim[bench]\" (or pip install pin)"
                          ) from exc
    return pinocchio


def to_pinocchio(model):
    """The rigid robot as a ``pinocchio.Model`` (fluid and legs left out, gravity zero).

    Joints, in order: ``head`` (free flyer, the root), then per module k ``m{k}_roll``,
    ``m{k}_pitch``, ``m{k}_yaw`` (RX placed at [d_k, 0, 0] in Σ_{k−1}, then RY, RZ at O_k); body k's
    inertia is appended to the yaw joint, so joint id 3k + 1 carries body k (head: id 1).
    nq = 7 + 3n, nv = 6 + 3n; see :func:`pinocchio_state` for the state mapping.

    Raises
    ------
    ImportError  Pinocchio is not installed.
    TypeError  ``model`` is not an :class:`eelsim.EelModel`.
    """
    mass, com, inertia = body_inertias(model)
    pin = _pinocchio()
    pm = pin.Model()
    pm.gravity = pin.Motion.Zero()  # neutral buoyancy: no gravity, as in eelsim
    parent = pm.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "head")
    pm.appendBodyToJoint(parent, pin.Inertia(mass[0], com[0], inertia[0]), pin.SE3.Identity())
    for k in range(1, model.n_modules + 1):
        place = pin.SE3(np.eye(3), np.array([model.joint_offsets[k - 1], 0.0, 0.0]))
        jx = pm.addJoint(parent, pin.JointModelRX(), place, f"m{k}_roll")
        jy = pm.addJoint(jx, pin.JointModelRY(), pin.SE3.Identity(), f"m{k}_pitch")
        parent = pm.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), f"m{k}_yaw")
        pm.appendBodyToJoint(parent, pin.Inertia(mass[k], com[k], inertia[k]), pin.SE3.Identity())
    return pm


def _head_quaternion(head_orientation):
    """Quaternion (x, y, z, w) of a head orientation given as a quaternion (4,) or a rotation (3, 3)."""
    if head_orientation is None:
        return np.array([0.0, 0.0, 0.0, 1.0])
    a = np.asarray(head_orientation, dtype=float)
    if a.shape == (3, 3):
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(a).as_quat()  # scalar-last
    a = _array("head_orientation", a, (4,))
    norm = np.linalg.norm(a)
    if not abs(norm - 1.0) < 1e-6:
        raise ValueError(f"head_orientation: expected a unit quaternion (x, y, z, w), got norm {norm:.6g}")
    return a / norm


def pinocchio_state(model, head_twist, theta, theta_dot, head_position=None, head_orientation=None):
    """Pinocchio's (q, v) of an eelsim state on :func:`to_pinocchio`'s model.

    Parameters
    ----------
    model : EelModel  the robot (n modules).
    head_twist : (6,)  ^0V_0 = [v_0; ω_0], expressed in Σ_0.
    theta, theta_dot : (n, 3)  Θ_k, Θ̇_k (columns θ, φ, ψ).
    head_position : (3,) or None  p of O_0 in the world frame (default 0).
    head_orientation : (4,) quaternion (x, y, z, w) Σ_w ← Σ_0, or (3, 3) rotation R_w0, or None (identity).

    Returns
    -------
    q : (7 + 3n,)  [p (3), quaternion x, y, z, w (4), Θ flattened row by row].
    v : (6 + 3n,)  [v_0; ω_0] in Σ_0 (Pinocchio's local free-flyer velocity), Θ̇ flattened.
    """
    check_model(model)
    n = model.n_modules
    twist = _array("head_twist", head_twist, (6,))
    th = _array("theta", theta, (n, 3))
    thd = _array("theta_dot", theta_dot, (n, 3))
    p = np.zeros(3) if head_position is None else _array("head_position", head_position, (3,))
    q = np.concatenate([p, _head_quaternion(head_orientation), th.ravel()])
    return q, np.concatenate([twist, thd.ravel()])


def classical_head_acceleration(a_spatial, head_twist):
    """eelsim's head acceleration [v̇_0; ω̇_0] from Pinocchio's free-flyer acceleration.

    ``a_spatial`` (6,) is Pinocchio's spatial acceleration of the head [a_lin; ω̇] in Σ_0 (the first
    6 entries of its ``a``); the classical acceleration of O_0 is v̇ = a_lin + ω × v. (6,) → (6,).
    """
    a = _array("a_spatial", a_spatial, (6,))
    tw = _array("head_twist", head_twist, (6,))
    out = a.copy()
    out[:3] += np.cross(tw[3:], tw[:3])
    return out
