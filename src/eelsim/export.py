"""The robot's rigid part as a Pinocchio model or a MuJoCo MJCF file (an edge: the core never imports it).

Both exports describe the same chain: a free head (body 0), then per module k three revolute
joints about x, y, z at O_k, so that ^{k−1}R_k = Rx(θ_k) Ry(φ_k) Rz(ψ_k) (eq. 1), the first placed at
^{k−1}P_k = [d_k, 0, 0] in Σ_{k−1}. Each body carries its exact mass M_k, centre of mass MS_k / M_k
and inertia about the centre of mass (from I_k about O_k, eq. 18), all in Σ_k. Neither export has
gravity (neutral buoyancy) nor the paper's fluid model: the legs and the Morison strips (eq. 29–40)
stay in eelsim.

Convention boundaries, crossed only here:

- Pinocchio's free-flyer velocity is [v; ω] in the head frame, like eelsim's ^0V_0, but its
  accelerations are spatial: the classical v̇ = a_lin + ω × v (:func:`classical_head_acceleration`).
  Its configuration quaternion is scalar-last (x, y, z, w), like eelsim's.
- MuJoCo's free-joint position is [p; quaternion (w, x, y, z)], scalar-FIRST, and its velocity is
  [v in the world frame; ω in the body frame]. MJCF writes quaternions scalar-first too.

References: paper eq. (1), (2), (18); docs/model.md §3, §10, §15 check 5.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["body_inertias", "to_pinocchio", "pinocchio_state", "classical_head_acceleration", "to_mjcf",
           "write_mjcf"]

INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
WATER_VISCOSITY = 0.0009  # [Pa·s] water near 25 °C, for MuJoCo's fluid model only


def _check_model(model):
    from .robot.model import EelModel  # a core import is fine from an edge

    if not isinstance(model, EelModel):
        raise TypeError(f"model: expected an eelsim.EelModel (e.g. eelsim.paper_model()), got {type(model).__name__}")


def body_inertias(model):
    """Mass, centre of mass and inertia about the centre of mass of every body.

    Returns
    -------
    mass : (n+1,)  M_k [kg].
    com : (n+1, 3)  MS_k / M_k, expressed in Σ_k [m].
    inertia : (n+1, 3, 3)  I_k − M_k (|c|² 1 − c cᵀ), about the centre of mass, axes of Σ_k [kg·m²].
    """
    _check_model(model)
    m = np.asarray(model.mass, dtype=float)
    c = model.first_moment / m[:, None]
    cc = np.einsum("ki,ki->k", c, c)[:, None, None] * np.eye(3) - np.einsum("ki,kj->kij", c, c)
    return m, c, model.inertia - m[:, None, None] * cc  # parallel-axis theorem


# --- Pinocchio ------------------------------------------------------------------------------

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


def _array(name, value, shape):
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a.tolist()}")
    return a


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
    _check_model(model)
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


# --- MuJoCo ---------------------------------------------------------------------------------

def _f(x) -> str:
    return repr(float(x))  # shortest text that reads back as the same float64


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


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
    _check_model(model)
    if isinstance(timestep, bool) or not isinstance(timestep, (int, float)) or not 0 < timestep < math.inf:
        raise ValueError(f"timestep: expected a finite number of seconds > 0, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}")
    if position_gain is not None and not (isinstance(position_gain, (int, float)) and 0 < position_gain < math.inf):
        raise ValueError(f"position_gain: expected a finite number > 0 or None, got {position_gain!r}")
    mass, com, inertia = body_inertias(model)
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


def write_mjcf(model, path, **options):
    """Write :func:`to_mjcf` ``(model, **options)`` to ``path`` atomically; returns the path.

    The text goes to a temporary file in the same directory, then ``os.replace`` renames it, so a
    reader never sees a half-written file (the directory is created if missing).
    """
    from .io.atomic import write_bytes

    return write_bytes(path, to_mjcf(model, **options).encode())
