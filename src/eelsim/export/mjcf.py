"""The rigid robot as MuJoCo MJCF text.

MuJoCo's free-joint position is [p; quaternion (w, x, y, z)], scalar-FIRST, and its velocity is
[v in the world frame; ω in the body frame]. MJCF writes quaternions scalar-first too.

References: paper eq. (1), (18); docs/model.md §3, §10.
"""

from __future__ import annotations

import math

import numpy as np

from .common import body_inertias, check_model, per_hinge, write_export
from .common import fmt as _f
from .common import fmt_vec as _vec

MUJOCO_MINVAL = 1e-15  # mjMINVAL of mujoco/mjmodel.h: the least mass and inertia of a moving body

__all__ = ["to_mjcf", "write_mjcf", "INTEGRATORS", "WATER_VISCOSITY", "ACTUATORS"]

INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
WATER_VISCOSITY = 0.0009  # [Pa·s] water near 25 °C, for MuJoCo's fluid model only


def _inertial(m, c, inertia) -> str:
    # diaginertia keeps the exact values; fullinertia makes MuJoCo diagonalise (and rotate the frame)
    off = inertia[np.triu_indices(3, 1)]
    if np.any(off != 0.0):
        spec = f'fullinertia="{_vec(np.diag(inertia))} {_vec(off)}"'
    else:
        spec = f'diaginertia="{_vec(np.diag(inertia))}"'
    return f'<inertial pos="{_vec(c)}" mass="{_f(m)}" {spec}/>'


ACTUATORS = ("torque", "position")


def to_mjcf(model, *, fluid: bool = False, timestep: float = 1e-3, integrator: str = "RK4",
            actuators: str | None = None, torque_limit=None, position_gain: float | None = None) -> str:
    """The rigid robot as MuJoCo MJCF text.

    Bodies ``b0`` (the head, with a free joint) … ``b{n}``; module k has hinges ``m{k}_roll``,
    ``m{k}_pitch``, ``m{k}_yaw`` about x, y, z at O_k (MuJoCo composes a body's joints in order, so
    the rotation is Rx Ry Rz as eq. 1) and sits at [d_k, 0, 0] in its parent's frame. Each body's
    ``<inertial>`` gives its exact mass, centre of mass and inertia about it (``inertiafromgeom`` is
    false); its ellipsoid geom of semi-axes (ℓ_k/2, a_k, b_k) is for display (and MuJoCo's fluid
    model) only: no contacts, no mass. Gravity is zero. qpos = [p; quaternion (w, x, y, z) scalar-first;
    Θ flattened]; qvel = [v_0 in the WORLD frame; ω_0 in Σ_0; Θ̇ flattened] — not eelsim's ^0V_0,
    whose linear part is in Σ_0.

    Parameters
    ----------
    model : EelModel  the robot; its fluid model and legs are not exported.
    fluid : bool  add MuJoCo's own ellipsoid fluid model (``fluidshape="ellipsoid"``, medium density
        the model's fluid density, viscosity 0.0009 Pa·s). It is a different model from the paper's
        Morison strips (eq. 29–40) and from eelsim's other fluid models: swims do not agree.
    timestep : float  MuJoCo's time step [s], > 0.
    integrator : str  one of "Euler", "RK4", "implicit", "implicitfast".
    actuators : None, "torque" or "position"  one actuator per hinge, named as the hinge: "torque", a
        ``<motor>`` (gear 1: ctrl is the joint torque τ_Θ [N m]) whose ``ctrlrange`` is ±``torque_limit``
        (unlimited without one), and, with leg geometry, every hinge ``limited`` to the module's joint
        stops (:func:`eelsim.export.joint_limits`: the box inscribed in the legs' workspace); "position",
        a ``<position>`` servo of stiffness ``position_gain``. None: no actuator, or position servos when
        ``position_gain`` is given (as before ``actuators`` existed).
        The motors' own limits (Γ through the legs, eelsim.control.Actuators with motor output) cannot be
        represented: MuJoCo has no legs.
    torque_limit : None, a number or 3 per-axis values [N m]  the joint torque limit of the torque motors.
    position_gain : float or None  the position servos' stiffness [N·m/rad].

    Raises
    ------
    TypeError  ``model`` is not an :class:`eelsim.EelModel`.
    ValueError  a bad ``timestep``, ``integrator``, ``actuators``, ``torque_limit`` or ``position_gain``.
    """
    check_model(model)
    if isinstance(timestep, bool) or not isinstance(timestep, (int, float)) or not 0 < timestep < math.inf:
        raise ValueError(f"timestep: expected a finite number of seconds > 0, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}")
    if position_gain is not None and (isinstance(position_gain, bool) or not isinstance(position_gain, (int, float))
                                      or not 0 < position_gain < math.inf):
        raise ValueError(f"position_gain: expected a finite number > 0 or None, got {position_gain!r}")
    if actuators is None and position_gain is not None:
        actuators = "position"
    if actuators is not None and actuators not in ACTUATORS:
        raise ValueError(f"actuators: expected one of {list(ACTUATORS)} or None, got {actuators!r}")
    if actuators == "position" and position_gain is None:
        raise ValueError("position_gain: the position servos (actuators=\"position\") need a stiffness [N·m/rad]")
    if torque_limit is not None and actuators != "torque":
        raise ValueError(f"torque_limit: only for actuators=\"torque\", got actuators={actuators!r}")
    if position_gain is not None and actuators != "position":
        raise ValueError(f"position_gain: only for actuators=\"position\", got actuators={actuators!r}")
    limit = per_hinge("torque_limit", torque_limit, "N m")
    mass, com, inertia = body_inertias(model)
    for k in range(len(mass)):  # MuJoCo's compiler refuses a moving body lighter than mjMINVAL
        least = float(np.min(np.linalg.eigvalsh(inertia[k])))
        if not min(float(mass[k]), least) >= MUJOCO_MINVAL:
            raise ValueError(f"body b{k}: mass {float(mass[k]):.3g} kg, smallest principal inertia {least:.3g} kg m²: "
                             f"MuJoCo refuses moving bodies below {MUJOCO_MINVAL:g} (mjMINVAL); scale the robot up")
    opt = f'timestep="{_f(timestep)}" integrator="{integrator}" gravity="0 0 0"'
    geom_fluid = ""
    if fluid:
        rho = getattr(model.fluid, "density", None)
        if rho is None:  # vacuum, or a fluid model without a density: the robot's (neutral buoyancy)
            rho = model.total_mass / float(np.sum(mass / model.density))
        opt += f' density="{_f(rho)}" viscosity="{_f(WATER_VISCOSITY)}"'
        geom_fluid = ' fluidshape="ellipsoid"'

    def body(k, s):
        half = 0.5 * float(model.lengths[k])
        return (f"{s}{_inertial(mass[k], com[k], inertia[k])}\n"
                f'{s}<geom type="ellipsoid" pos="{_f(half)} 0 0" '
                f'size="{_f(half)} {_f(model.semi_y[k])} {_f(model.semi_z[k])}" '
                f'contype="0" conaffinity="0" mass="0"{geom_fluid}/>\n')

    stops = None
    if actuators == "torque" and model.modules:  # the joints' stop box (what keeps the legs in their workspace)
        from .urdf import joint_limits

        stops = joint_limits(model)

    def hinge_range(k, i):
        if stops is None:
            return ""
        return f' limited="true" range="{_f(stops[k - 1, i, 0])} {_f(stops[k - 1, i, 1])}"'

    out = [f'<mujoco model="eelsim">\n  <compiler angle="radian" inertiafromgeom="false"/>\n  <option {opt}/>\n'
           '  <worldbody>\n    <body name="b0">\n      <freejoint name="head"/>\n', body(0, " " * 6)]
    s = " " * 6
    for k in range(1, model.n_modules + 1):
        out.append(f'{s}<body name="b{k}" pos="{_f(model.joint_offsets[k - 1])} 0 0">\n')
        s += "  "
        out += [f'{s}<joint name="m{k}_{name}" type="hinge" axis="{axis}"{hinge_range(k, i)}/>\n'
                for i, (name, axis) in enumerate((("roll", "1 0 0"), ("pitch", "0 1 0"), ("yaw", "0 0 1")))]
        out.append(body(k, s))
    for _ in range(model.n_modules):
        s = s[:-2]
        out.append(f"{s}</body>\n")
    out.append("    </body>\n  </worldbody>\n")
    hinges = [(k, i, name) for k in range(1, model.n_modules + 1) for i, name in enumerate(("roll", "pitch", "yaw"))]
    if actuators == "position":
        out.append("  <actuator>\n")
        out += [f'    <position name="m{k}_{name}" joint="m{k}_{name}" kp="{_f(position_gain)}"/>\n'
                for k, _, name in hinges]
        out.append("  </actuator>\n")
    elif actuators == "torque":
        def ctrl(i):
            if limit is None:
                return 'ctrllimited="false"'
            return f'ctrllimited="true" ctrlrange="{_f(-limit[i])} {_f(limit[i])}"'

        out.append("  <actuator>\n")
        out += [f'    <motor name="m{k}_{name}" joint="m{k}_{name}" gear="1" {ctrl(i)}/>\n' for k, i, name in hinges]
        out.append("  </actuator>\n")
    out.append("</mujoco>\n")
    return "".join(out)


def write_mjcf(model, path, *, replace: bool = True, **options):
    """Write :func:`to_mjcf` ``(model, **options)`` to ``path`` (:func:`.common.write_export`: atomically,
    replacing an existing file only with ``replace``); returns the path."""
    return write_export(path, to_mjcf(model, **options), replace)
