"""The controller interface and the state a controller sees (docs/control.md §1).

A controller maps time and state to torques. Subclass :class:`Controller` and implement
:meth:`~Controller.torques`; declare ``output = "joint"`` (τ_Θ, the generalized forces on Θ,
applied directly) or ``"motor"`` (the motors' Γ, applied through the legs with rotor inertia and
friction). A controller with internal dynamics (oscillators, integrators) declares their size with
:meth:`~Controller.state_size` and their rates with :meth:`~Controller.controller_rate`: they are
integrated with the robot (RK4 stages included), recorded, checkpointed and resumed bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.validation import real_array

__all__ = ["Controller", "ControlState", "OUTPUTS", "gains", "nose_heading", "check_output"]

OUTPUTS = ("joint", "motor")


@dataclass(frozen=True, eq=False)
class ControlState:
    """What a controller sees at time t (arrays are read-only views; do not keep them).

    head_position (3,), head_orientation (4,) quaternion Σ_w ← Σ_0 (x, y, z, w), head_twist (6,)
    [v; ω] in Σ_0, theta and theta_dot (n, 3), controller (m,) its own internal state, and
    turn_offset [rad], the yaw bias δ a steering controller (:class:`eelsim.control.Heading`) asks
    for (0 otherwise); :meth:`actuation` the legs' motor rates and Jacobians; ``inverse`` the
    backend's inverse dynamics ``(model, ν, Θ, Θ̇, Θ̈, time, motors) -> InverseDynamicsResult`` (None:
    the reference's).
    """

    model: object
    head_position: np.ndarray
    head_orientation: np.ndarray
    head_twist: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    controller: np.ndarray
    turn_offset: float = 0.0
    legs: object = None
    inverse: object = None

    def actuation(self):
        """The legs at this state (:class:`eelsim.mechanism.actuation.JointActuation`: q, q̇, H, …),
        computed once per state by the simulator's backend; None without leg geometry."""
        return None if self.legs is None else self.legs()

    @property
    def heading(self) -> float:
        """The swimming direction [rad]: the nose's direction −x_0 in the x_w–y_w plane, from +x_w."""
        return nose_heading(self.head_orientation)

    def inner(self, controller, turn_offset: float) -> ControlState:
        """The state an inner controller sees: its own slice of the internal state and a turn offset."""
        return replace(self, controller=controller, turn_offset=turn_offset)


def nose_heading(q) -> float:
    """The direction [rad, in (−π, π]] of the nose −x_0 projected on x_w–y_w, from +x_w, for the head's
    scalar-last quaternion (x, y, z, w) (x_0 runs from the nose to the tail, so the robot swims along −x_0)."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(-2.0 * (x * y + w * z) + 0.0, -(1.0 - 2.0 * (y * y + z * z)))  # + 0.0: −0 → +0, so π not −π


class Controller:
    """Base class of the torque-driven simulation's drivers.

    Attributes
    ----------
    output : "joint" | "motor"   what :meth:`torques` returns: τ_Θ (n, 3) or Γ (n, 3).

    A controller that tracks a motion law returns it from :meth:`reference` (the tracking error and
    the default initial Θ, Θ̇ use it). PD, ComputedTorque, CPG and Heading (and their subclasses that
    override none of these methods) run in a compiled loop, through their ``primitive()`` records
    (:mod:`eelsim.control.primitives`); other controllers run a Python RK4 loop around the compiled
    dynamics (≈25–60× a prescribed step; docs/control.md §6).
    """

    output: str = "joint"

    def state_size(self, model) -> int:
        """Size m of the internal state (0: none)."""
        return 0

    def initial_controller_state(self, model, t0: float, head_state=None) -> np.ndarray:
        """The internal state at t0, (m,); ``head_state`` (13,) the head's initial state when known."""
        return np.zeros(self.state_size(model))

    def controller_rate(self, t: float, state: ControlState) -> np.ndarray:
        """d/dt of the internal state, (m,)."""
        return np.zeros(len(state.controller))

    def reference(self, t: float, state: ControlState | None, model):
        """The motion law's Θ, Θ̇, Θ̈ at t (a JointMotion) that the controller tracks, or None.
        ``state`` is None when asked for the initial Θ, Θ̇ (then the internal state is its initial one)."""
        return None

    def torques(self, t: float, state: ControlState) -> np.ndarray:
        """τ_Θ or Γ (n, 3) at time t."""
        raise NotImplementedError(f"{type(self).__name__}.torques")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(output={self.output!r})"


def gains(name: str, value, n: int) -> np.ndarray:
    """A gain as an (n, 3) array from a scalar, a per-axis (3,) or a per-module (n, 3) value, ≥ 0, finite."""
    a = real_array(name, value, "a gain: a number, 3 per-axis values or one row of 3 per module")
    if a.ndim == 0 or a.shape == (3,) or a.shape == (n, 3):
        a = np.broadcast_to(a, (n, 3)).copy()
    else:
        raise ValueError(f"{name}: expected a number, 3 per-axis values or shape ({n}, 3), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > 1e9):
        raise ValueError(f"{name}: expected finite gains ≥ 0 and ≤ 1e9, got {a.min():.6g} … {a.max():.6g}")
    return a


def check_output(controller, t: float, value, n: int, field: str = "torques") -> np.ndarray:
    """``value`` as a finite (n, 3) float array of its own (a copy: a controller may rewrite one buffer in
    place at every call, and the samples must keep what it returned then), or a one-line ValueError naming
    the controller, the time and the field."""
    who = type(controller).__name__
    if np.iscomplexobj(value):
        raise ValueError(f"{who}.{field} at t = {t:.6g} s: expected real torques, got complex values")
    if not isinstance(value, (np.ndarray, list, tuple)) or isinstance(value, str):
        raise ValueError(f"{who}.{field} at t = {t:.6g} s: expected an array of shape ({n}, 3), "
                         f"got {type(value).__name__}")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{who}.{field} at t = {t:.6g} s: expected numbers of shape ({n}, 3), "
                         f"got non-numeric values") from None
    if a.shape != (n, 3):
        raise ValueError(f"{who}.{field} at t = {t:.6g} s: expected shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        i, j = (int(x) for x in np.argwhere(~np.isfinite(a))[0])
        raise ValueError(f"{who}.{field} at t = {t:.6g} s: entry [{i}, {j}] (module {i + 1}) is {float(a[i, j])!r}, "
                         f"expected finite values")
    return a
