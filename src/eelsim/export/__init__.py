"""The robot's rigid part as a Pinocchio model, MuJoCo MJCF or URDF (an edge: the core never imports it).

All three exports describe the same chain: a free head (body 0), then per module k three revolute
joints about x, y, z at O_k, so that ^{k−1}R_k = Rx(θ_k) Ry(φ_k) Rz(ψ_k) (eq. 1), the first placed at
^{k−1}P_k = [d_k, 0, 0] in Σ_{k−1}. Each body carries its exact mass M_k, centre of mass MS_k / M_k
and inertia about the centre of mass (from I_k about O_k, eq. 18), all in Σ_k. None has gravity
(neutral buoyancy) nor the paper's fluid model: the legs and the Morison strips (eq. 29–40) stay in
eelsim. Their mass matrix is :func:`eelsim.mass_matrix` of the model in vacuum (docs/model.md §19).

Convention boundaries, crossed only here:

- Pinocchio's free-flyer velocity is [v; ω] in the head frame, like eelsim's ^0V_0, but its
  accelerations are spatial: the classical v̇ = a_lin + ω × v (:func:`classical_head_acceleration`).
  Its configuration quaternion is scalar-last (x, y, z, w), like eelsim's.
- MuJoCo's free-joint position is [p; quaternion (w, x, y, z)], scalar-FIRST, and its velocity is
  [v in the world frame; ω in the body frame]. MJCF writes quaternions scalar-first too.
- URDF has no free joint: its root link is the head (frame Σ_0 at O_0); Pinocchio adds the free
  flyer (``buildModelFromUrdf(path, JointModelFreeFlyer())``, velocity [v_0; ω_0] in Σ_0), MuJoCo
  welds the root to the world (a fixed base).

Modules: :mod:`.common` (mass properties), :mod:`.pinocchio`, :mod:`.mjcf`, :mod:`.urdf`.

References: paper eq. (1), (2), (18); docs/model.md §3, §10, §15 check 5, §19.
"""

from __future__ import annotations

from .common import body_inertias
from .mjcf import INTEGRATORS, WATER_VISCOSITY, to_mjcf, write_mjcf
from .mjcf import _inertial as _inertial  # the MJCF <inertial> element (a test builds one)
from .pinocchio import classical_head_acceleration, pinocchio_state, to_pinocchio
from .urdf import joint_limits, to_urdf, write_urdf

__all__ = ["body_inertias", "to_pinocchio", "pinocchio_state", "classical_head_acceleration", "to_mjcf",
           "write_mjcf", "to_urdf", "write_urdf", "joint_limits", "INTEGRATORS", "WATER_VISCOSITY"]
