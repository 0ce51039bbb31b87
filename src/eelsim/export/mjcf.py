"""The rigid robot as MuJoCo MJCF text.

MuJoCo's free-joint position is [p; quaternion (w, x, y, z)], scalar-FIRST, and its velocity is
[v in the world frame; ω in the body frame]. MJCF writes quaternions scalar-first too.

References: paper eq. (1), (18); docs/model.md §3, §10.
"""

from __future__ import annotations

import math

import numpy as np

from .common import body_inertias, check_model, write_export
from .common import fmt as _f
from .common import fmt_vec as _vec

MUJOCO_MINVAL = 1e-15  # mjMINVAL of mujoco/mjmodel.h: the least mass and inertia of a moving body

__all__ = ["to_mjcf", "write_mjcf", "INTEGRATORS", "WATER_VISCOSITY"]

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


def to_mjcf(model, *, fluid: bool = False, timestep: float = 1e-3, integrator: str = "RK4",
            position_gain: float | None = None) -> str:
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
    position_gain : float or None  if given, a position servo of this stiffness [N·m/rad] on every hinge.

    Raises
    ------
    TypeError  ``model`` is not an :class:`eelsim.EelModel`.
    ValueError  a bad ``timestep``, ``integrator`` or ``position_gain``.
    """
    check_model(model)
    if isinstance(timestep, bool) or not isinstance(timestep, (int, float)) or not 0 < timestep < math.inf:
        raise ValueError(f"timestep: expected a finite number of seconds > 0, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}")
    if position_gain is not None and not (isinstance(position_gain, (int, float)) and 0 < position_gain < math.inf):
        raise ValueError(f"position_gain: expected a finite number > 0 or None, got {position_gain!r}")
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

    out = [f'<mujoco model="eelsim">\n  <compiler angle="radian" inertiafromgeom="false"/>\n  <option {opt}/>\n'
           '  <worldbody>\n    <body name="b0">\n      <freejoint name="head"/>\n', body(0, " " * 6)]
    s = " " * 6
    for k in range(1, model.n_modules + 1):
        out.append(f'{s}<body name="b{k}" pos="{_f(model.joint_offsets[k - 1])} 0 0">\n')
        s += "  "
        out += [f'{s}<joint name="m{k}_{name}" type="hinge" axis="{axis}"/>\n'
                for name, axis in (("roll", "1 0 0"), ("pitch", "0 1 0"), ("yaw", "0 0 1"))]
        out.append(body(k, s))
    for _ in range(model.n_modules):
        s = s[:-2]
        out.append(f"{s}</body>\n")
    out.append("    </body>\n  </worldbody>\n")
    if position_gain is not None:
        out.append("  <actuator>\n")
        out += [f'    <position joint="m{k}_{name}" kp="{_f(position_gain)}"/>\n'
                for k in range(1, model.n_modules + 1) for name in ("roll", "pitch", "yaw")]
        out.append("  </actuator>\n")
    out.append("</mujoco>\n")
    return "".join(out)


def write_mjcf(model, path, *, replace: bool = True, **options):
    """Write :func:`to_mjcf` ``(model, **options)`` to ``path`` (:func:`.common.write_export`: atomically,
    replacing an existing file only with ``replace``); returns the path."""
    return write_export(path, to_mjcf(model, **options), replace)
