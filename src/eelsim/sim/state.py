"""The head state y = [p_0 (3), q_0 (4, xyzw), v (3), ω (3)] and its rate (docs/model.md §14).

    ṗ_0 = R_0 v,   q̇_0 = ½ q_0 ⊗ [ω; 0],   v̇ = ^0v̇_0 − ω × v,   ω̇ = ^0ω̇_0,

with [^0v̇_0; ^0ω̇_0] the classical head acceleration of eq. (26). The slices are named once here;
the compiled loop reads the same integer offsets.
"""

from __future__ import annotations

import numpy as np

from ..core.rotations import quat_rate, quat_to_matrix
from ..core.spatial import cross
from ..errors import SimulationDivergedError

__all__ = ["POSITION", "ORIENTATION", "VELOCITY", "ANGULAR_VELOCITY", "TWIST", "STATE_SIZE", "I_POSITION",
           "I_ORIENTATION", "I_VELOCITY", "I_ANGULAR_VELOCITY", "MAX_SPEED", "MAX_JOINT_RATE", "rest_state",
           "state_rate", "check_state", "state_names"]

# offsets of the state's parts (the compiled loop uses these integers)
I_POSITION, I_ORIENTATION, I_VELOCITY, I_ANGULAR_VELOCITY, STATE_SIZE = 0, 3, 7, 10, 13
POSITION = slice(I_POSITION, I_ORIENTATION)  # p_0, world position of O_0
ORIENTATION = slice(I_ORIENTATION, I_VELOCITY)  # q_0, Σ_w ← Σ_0, scalar-last
VELOCITY = slice(I_VELOCITY, I_ANGULAR_VELOCITY)  # v, in Σ_0
ANGULAR_VELOCITY = slice(I_ANGULAR_VELOCITY, STATE_SIZE)  # ω, in Σ_0
TWIST = slice(I_VELOCITY, STATE_SIZE)  # ν = ^0V_0 = [v; ω]

MAX_SPEED = 1e3  # a head speed above this [m/s] or spin above this [rad/s] is taken as divergence
MAX_JOINT_RATE = 1e3  # a joint rate above this [rad/s] is taken as divergence (torque-driven swims)


def state_names() -> list[str]:
    """The physical name of each of the 13 state entries (for error messages)."""
    return ["head_position"] * 3 + ["head_orientation"] * 4 + ["head_velocity"] * 3 + ["head_angular_velocity"] * 3


def rest_state() -> np.ndarray:
    """At rest at the origin, Σ_0 = Σ_w (docs/model.md §14)."""
    y = np.zeros(STATE_SIZE)
    y[I_ORIENTATION + 3] = 1.0
    return y


def state_rate(y: np.ndarray, head_acceleration: np.ndarray) -> np.ndarray:
    """ẏ (13,) from the state and the classical head acceleration (6,) of eq. (26)."""
    v, w = y[VELOCITY], y[ANGULAR_VELOCITY]
    dy = np.empty(STATE_SIZE)
    dy[POSITION] = quat_to_matrix(y[ORIENTATION]) @ v
    dy[ORIENTATION] = quat_rate(y[ORIENTATION], w)
    dy[VELOCITY] = head_acceleration[:3] - cross(w, v)  # classical → derivative of the Σ_0 components
    dy[ANGULAR_VELOCITY] = head_acceleration[3:]
    return dy


def check_state(t: float, y: np.ndarray) -> None:
    """Raise SimulationDivergedError (time and quantity named) if y is not finite or the head
    moves faster than :data:`MAX_SPEED`."""
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        name = state_names()[bad]
        raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s: {name} is not finite",
                                      time=t, quantity=name, value=float(y[bad]))
    sp, spin = float(np.linalg.norm(y[VELOCITY])), float(np.linalg.norm(y[ANGULAR_VELOCITY]))
    if sp > MAX_SPEED or spin > MAX_SPEED:
        q, val = ("head_velocity", sp) if sp > MAX_SPEED else ("head_angular_velocity", spin)
        raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s: |{q}| = {val:.3g} exceeds {MAX_SPEED:g}",
                                      time=t, quantity=q, value=val)
