"""The actuators between a controller and the robot: saturation, speed limits, passive modules
(docs/control.md §5).

* Torque limit Γ_max and speed limit q̇_max per motor (or per joint, for a joint-output controller):
  the DC motor's envelope. A torque in the direction of motion is limited to
  Γ_max (1 − |q̇|/q̇_max)₊ (no drive at or above q̇_max), a braking torque to Γ_max.
* Passive modules (a passive tail): their motors are unpowered (the command is replaced by 0; the
  legs and rotor inertia stay) and a spring and damper act on Θ: τ_Θ = −K Θ − C Θ̇.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.validation import real_array

__all__ = ["Actuators", "Passive"]


def _per_axis(name, value, unit, *, positive=False):
    a = real_array(name, value, f"a number or 3 per-axis values [{unit}]")
    if a.ndim > 1 or (a.ndim == 1 and a.shape != (3,)):
        raise ValueError(f"{name}: expected a number or 3 per-axis values [{unit}], got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or (positive and np.any(a == 0)) or np.any(a > 1e9):
        low = "> 0" if positive else "≥ 0"
        raise ValueError(f"{name}: expected finite values {low} and ≤ 1e9 [{unit}], got {value!r}")
    return np.broadcast_to(a, (3,)).copy()


@dataclass(frozen=True)
class Passive:
    """Passive modules: ``modules`` (1-based module numbers), ``stiffness`` K [N m/rad] and
    ``damping`` C [N m s/rad] (a number or 3 per-axis values) of the spring and damper on Θ."""

    modules: tuple
    stiffness: object = 0.0
    damping: object = 0.0

    def __post_init__(self):
        try:
            mods = tuple(int(m) for m in self.modules)
        except (TypeError, ValueError):
            raise ValueError(f"passive.modules: expected a list of module numbers (1 … n), got {self.modules!r}") \
                from None
        if not mods or any(isinstance(m, bool) or int(m) != m for m in self.modules) or min(mods) < 1 \
                or len(set(mods)) != len(mods):
            raise ValueError(f"passive.modules: expected distinct module numbers ≥ 1, got {self.modules!r}")
        object.__setattr__(self, "modules", mods)
        object.__setattr__(self, "stiffness", _per_axis("passive.stiffness", self.stiffness, "N m/rad"))
        object.__setattr__(self, "damping", _per_axis("passive.damping", self.damping, "N m s/rad"))

    def mask(self, n: int) -> np.ndarray:
        if max(self.modules) > n:
            raise ValueError(f"passive.modules: module {max(self.modules)} does not exist (the robot has {n})")
        m = np.zeros(n, dtype=bool)
        m[np.array(self.modules) - 1] = True
        return m

    def torques(self, theta, theta_dot, n: int) -> np.ndarray:
        """τ_Θ = −K Θ − C Θ̇ on the passive modules, 0 elsewhere, (n, 3)."""
        tau = -(self.stiffness * theta + self.damping * theta_dot)
        return np.where(self.mask(n)[:, None], tau, 0.0)


@dataclass(frozen=True)
class Actuators:
    """Limits and passive modules. ``torque_limit`` [N m] and ``speed_limit`` [rad/s]: None (none), a
    number or 3 per-axis values (per motor label with a motor-output controller, per joint axis with a
    joint-output one); ``passive``: a :class:`Passive` or None."""

    torque_limit: object = None
    speed_limit: object = None
    passive: Passive | None = None

    def __post_init__(self):
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit",
                               _per_axis("limits.torque", self.torque_limit, "N m", positive=True))
        if self.speed_limit is not None:
            object.__setattr__(self, "speed_limit",
                               _per_axis("limits.speed", self.speed_limit, "rad/s", positive=True))
        if self.passive is not None and not isinstance(self.passive, Passive):
            raise TypeError(f"passive: expected an eelsim.control.Passive, got {type(self.passive).__name__}")

    @property
    def limited(self) -> bool:
        return self.torque_limit is not None or self.speed_limit is not None

    def apply(self, command, speed) -> np.ndarray:
        """The applied torques (n, 3) from the commanded ones and the actuator speeds (q̇ or Θ̇)."""
        out = np.array(command, dtype=float)
        if self.passive is not None:
            out[self.passive.mask(len(out))] = 0.0
        if not self.limited:
            return out
        lim = np.full(3, np.inf) if self.torque_limit is None else self.torque_limit
        hi = np.broadcast_to(lim, out.shape)
        if self.speed_limit is None:
            return np.clip(out, -hi, hi)
        # the DC envelope: driving torque (Γ q̇ > 0) falls linearly to 0 at the speed limit
        drive = np.clip(1.0 - np.abs(speed) / self.speed_limit, 0.0, 1.0)
        finite = np.isfinite(hi)
        with np.errstate(invalid="ignore"):  # inf × 0 where unlimited and at the speed limit: chosen below
            cut = np.where(finite, hi * drive, np.where(drive > 0, np.inf, 0.0))
        top = np.where(speed > 0, cut, hi)
        bottom = np.where(speed < 0, cut, hi)
        return np.clip(out, -bottom, top)

    def passive_torques(self, theta, theta_dot):
        """The passive springs' τ_Θ (n, 3), or None without passive modules."""
        if self.passive is None:
            return None
        return self.passive.torques(theta, theta_dot, len(theta))
