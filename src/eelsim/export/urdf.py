"""The rigid robot as URDF: the head as root link, three revolute joints and two massless links per module.

URDF has one joint per link, so module k is three joints in series about x, y, z, all at O_k:
``m{k}_roll`` (parent ``b{k−1}``, placed at ^{k−1}P_k = [d_k, 0, 0]) → link ``m{k}_roll_link`` →
``m{k}_pitch`` → link ``m{k}_pitch_link`` → ``m{k}_yaw`` → link ``b{k}``. The two intermediate links
have mass 0 and zero inertia (no ``<inertial>``, which URDF reads as zero), and each joint frame
equals its parent's at zero angle, so ^{k−1}R_k = Rx(θ_k) Ry(φ_k) Rz(ψ_k) (eq. 1) and the joint
coordinates are Θ flattened. Link ``b{k}`` has body k's frame Σ_k (the root ``b0`` is Σ_0 at O_0)
and its exact mass, centre of mass and inertia about the centre of mass (eq. 18).

Sections are drawn, for display only, as circular cylinders of body k's length ℓ_k along x_k (from
O_k to O_{k+1}) and radius √(a_k b_k), the radius of the circle with the elliptic section's area
(URDF has no elliptic cylinder): no ``<collision>`` elements, and the head's nose cap is not drawn
tapered. The file has no gravity (URDF has none) and no fluid.

MuJoCo refuses massless moving bodies ("mass and inertia of moving bodies must be larger than
mjMINVAL", mjMINVAL = 1e-15), so the file carries MuJoCo's own URDF extension
``<mujoco><compiler boundmass="1e-14" boundinertia="1e-14"/></mujoco>``: MuJoCo raises the two
massless links' mass and inertia to 1e-14 on import, which moves its mass matrix by ≈2e-13 of
max|M| (tests/test_urdf.py), while the URDF itself keeps mass 0 for every other reader (Pinocchio and urdfdom ignore
the element).

References: paper eq. (1), (2), (18); docs/model.md §3, §9, §10, §19.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from .common import body_inertias, check_model, fmt, fmt_vec, per_hinge, write_export

__all__ = ["to_urdf", "write_urdf", "joint_limits", "WIDE_LIMITS", "EFFORT", "VELOCITY", "MUJOCO_BOUND"]

AXES = (("roll", "1 0 0"), ("pitch", "0 1 0"), ("yaw", "0 0 1"))
# Without leg geometry: roll and yaw over a full turn, pitch up to the RPY singularity |cos φ| = 1e-3
# (eq. 12: Ω is singular at φ = ±π/2, where the dynamics refuse the pose).
WIDE_LIMITS = (math.pi, math.acos(1e-3), math.pi)
# URDF requires an effort [N m] and a velocity [rad/s] limit per revolute joint; eelsim has none at
# the joints (the motors' limits act through the legs: eelsim.control.Actuators), so these are
# large values that no simulator should reach.
EFFORT, VELOCITY = 1e4, 1e3
MUJOCO_BOUND = 1e-14  # [kg], [kg m²]: MuJoCo's lower bound on the massless links (> mjMINVAL = 1e-15)


def joint_limits(model) -> np.ndarray:
    """Lower and upper limits of every module's three joints, (n, 3, 2) [rad] (columns θ, φ, ψ).

    With leg geometry (``model.modules``), each module's joint stops: the box
    :func:`eelsim.mechanism.workspace.stop_box` inscribed in its workspace (every pose inside reachable and
    non-singular; the paper's module ±0.089, ±0.097, ±0.8 rad). Without legs, :data:`WIDE_LIMITS` (±π,
    ±acos(1e-3), ±π).
    """
    check_model(model)
    n = model.n_modules
    if not model.modules:
        return np.broadcast_to(np.array(WIDE_LIMITS)[None, :, None] * [-1.0, 1.0], (n, 3, 2)).copy()
    from ..mechanism.workspace import stop_box

    return np.stack([stop_box(model.modules[k]) for k in range(n)])


def _inertial(m, c, inertia, s) -> str:
    i = inertia
    return (f'{s}<inertial>\n{s}  <origin xyz="{fmt_vec(c)}" rpy="0 0 0"/>\n{s}  <mass value="{fmt(m)}"/>\n'
            f'{s}  <inertia ixx="{fmt(i[0, 0])}" ixy="{fmt(i[0, 1])}" ixz="{fmt(i[0, 2])}" iyy="{fmt(i[1, 1])}" '
            f'iyz="{fmt(i[1, 2])}" izz="{fmt(i[2, 2])}"/>\n{s}</inertial>\n')


def _xml_char(c: str) -> bool:
    """Whether ``c`` is in XML 1.0's Char production."""
    o = ord(c)
    return o in (0x9, 0xA, 0xD) or 0x20 <= o <= 0xD7FF or 0xE000 <= o <= 0xFFFD or 0x10000 <= o <= 0x10FFFF


def to_urdf(model, *, name: str = "eelsim", torque_limit=None) -> str:
    """The rigid robot as URDF text (module docstring: links, joints, display cylinders).

    Joints are ``revolute`` with :func:`joint_limits`; link ``b0`` is the root, with frame Σ_0 at O_0.
    Load it with a free base in Pinocchio (``pinocchio.buildModelFromUrdf(path,
    pinocchio.JointModelFreeFlyer())``: v = [v_0; ω_0] in Σ_0, then Θ̇ flattened, so its mass matrix is
    :func:`eelsim.mass_matrix` of the model in vacuum); MuJoCo welds the root link to the world.

    Parameters
    ----------
    model : EelModel  the robot; its fluid model and legs are not exported.
    name : str  the ``<robot name>``, non-empty.
    torque_limit : None, a number or 3 per-axis values (roll, pitch, yaw) [N m]  each joint's ``effort``
        limit, the joint torque τ_Θ (default :data:`EFFORT`, a large value: eelsim has no joint limit).

    Raises
    ------
    TypeError  ``model`` is not an :class:`eelsim.EelModel`.
    ValueError  a bad ``torque_limit``; an empty ``name``, or one with a character XML cannot hold
        (U+0000–U+001F but tab and line breaks, surrogates, U+FFFE, U+FFFF: not even as ``&#…;``).
    """
    check_model(model)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    bad = [c for c in name if not _xml_char(c)]
    if bad:
        raise ValueError(f"name: {name!r} holds U+{ord(bad[0]):04X}, a character XML 1.0 cannot hold; expected "
                         "printable text")
    mass, com, inertia = body_inertias(model)
    limits = joint_limits(model)
    effort = per_hinge("torque_limit", torque_limit, "N m")
    effort = np.full(3, EFFORT) if effort is None else effort

    def link(k):
        half, r = 0.5 * float(model.lengths[k]), math.sqrt(float(model.semi_y[k]) * float(model.semi_z[k]))
        # the cylinder's axis is its frame's z: rpy (0, π/2, 0) turns it onto x_k
        return (f'  <link name="b{k}">\n{_inertial(mass[k], com[k], inertia[k], " " * 4)}'
                f'    <visual>\n      <origin xyz="{fmt(half)} 0 0" rpy="0 {fmt(math.pi / 2)} 0"/>\n'
                f'      <geometry><cylinder radius="{fmt(r)}" length="{fmt(2 * half)}"/></geometry>\n'
                f'    </visual>\n  </link>\n')

    out = ['<?xml version="1.0"?>\n',
           "<!-- eelsim: the rigid robot (no fluid, no legs, no gravity); link b{k} has frame Σ_k, "
           "^{k-1}R_k = Rx Ry Rz -->\n",
           f"<robot name={quoteattr(name)}>\n",
           f'  <mujoco><compiler boundmass="{fmt(MUJOCO_BOUND)}" boundinertia="{fmt(MUJOCO_BOUND)}"/></mujoco>\n',
           link(0)]
    for k in range(1, model.n_modules + 1):
        parent = f"b{k - 1}"
        for i, (axis_name, axis) in enumerate(AXES):
            child = f"b{k}" if axis_name == "yaw" else f"m{k}_{axis_name}_link"
            xyz = f"{fmt(model.joint_offsets[k - 1])} 0 0" if i == 0 else "0 0 0"
            lo, hi = limits[k - 1, i]
            out.append(f'  <joint name="m{k}_{axis_name}" type="revolute">\n'
                       f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
                       f'    <origin xyz="{xyz}" rpy="0 0 0"/>\n    <axis xyz="{axis}"/>\n'
                       f'    <limit lower="{fmt(lo)}" upper="{fmt(hi)}" effort="{fmt(effort[i])}" '
                       f'velocity="{fmt(VELOCITY)}"/>\n  </joint>\n')
            if axis_name != "yaw":
                out.append(f'  <link name="{child}"/>\n')  # mass 0, as URDF reads a link without <inertial>
            parent = child
        out.append(link(k))
    out.append("</robot>\n")
    return "".join(out)


def write_urdf(model, path, *, replace: bool = True, **options):
    """Write :func:`to_urdf` ``(model, **options)`` to ``path`` (:func:`.common.write_export`: atomically,
    replacing an existing file only with ``replace``); returns the path."""
    return write_export(path, to_urdf(model, **options), replace)
