"""The actuators between a controller and the robot: saturation, speed limits, passive modules
(docs/control.md §5).

* Torque limit Γ_max and speed limit q̇_max per motor (or per joint, for a joint-output controller):
  the DC motor's envelope. A torque in the direction of motion is limited to
  Γ_max (1 − |q̇|/q̇_max)₊ (no drive at or above q̇_max), a braking torque to Γ_max.
* Passive modules (a passive tail): their motors are unpowered (the command is replaced by 0; the
  legs and rotor inertia stay) and a spring and damper act on Θ: τ_Θ = −K Θ − C Θ̇.
* Joint stops (by default each module's stop box when the legs are modelled, ``stops="auto"``; ``"box"``,
  explicit [lo, hi] per axis, or None for none): past a stop, by the penetration
  p > 0, a compliant unilateral spring–damper acts on the joint, τ = ∓(k p + c(p) ṗ), potential ½ k p²,
  k = I_ref (2π/τ_s)² / ρ with τ_s = :data:`STOP_PERIOD` and I_ref the inertia the axis feels at rest, with
  the fluid's added inertia, the head and the other joints free (1 / (M⁻¹)_ii of :func:`eelsim.mass_matrix`
  at Θ = 0), ρ the spectral radius of M⁻¹ diag(I_ref) (every stop engaged, the fastest mode keeps τ_s),
  c(p) = 2 √(k I_ref / ρ) min(p /
  :data:`STOP_DEPTH`, 1): critically damped once p ≥ STOP_DEPTH, and 0 at contact so the torque is
  continuous (docs/control.md §5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.validation import real_array

__all__ = ["Actuators", "Passive", "Stops", "STOP_PERIOD", "STOP_DEPTH"]

STOP_PERIOD = 0.02  # [s] τ_s: the stop's natural period on the axis's inertia
STOP_DEPTH = 0.01  # [rad] the penetration from which a stop is critically damped
STOP_CHOICES = ("auto", "box")  # Actuators.stops besides None and explicit ranges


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


@dataclass(frozen=True, eq=False)
class Stops:
    """The joint stops of a model: ``lo``, ``hi`` (n, 3) [rad], stiffness ``k`` [N m/rad] and critical damping
    ``c`` [N m s/rad] (n, 3) per axis (module docstring)."""

    lo: np.ndarray
    hi: np.ndarray
    k: np.ndarray
    c: np.ndarray

    def penetration(self, theta) -> np.ndarray:
        """p (n, 3): > 0 past the upper stop, < 0 past the lower one, 0 between."""
        theta = np.asarray(theta, dtype=float)
        return np.where(theta > self.hi, theta - self.hi, np.where(theta < self.lo, theta - self.lo, 0.0))

    def damping(self, p) -> np.ndarray:
        """The damping c min(|p|/STOP_DEPTH, 1) at the penetration p (n, 3) [N m s/rad]: 0 at contact."""
        return self.c * np.minimum(np.abs(p) / STOP_DEPTH, 1.0)

    def ranges(self) -> np.ndarray:
        """[lo, hi] per module and axis, (n, 3, 2) [rad]."""
        return np.stack([self.lo, self.hi], axis=-1)

    def torques(self, theta, theta_dot, p=None) -> np.ndarray:
        """The stops' τ_Θ (n, 3): −(k p + c min(|p|/STOP_DEPTH, 1) ṗ) past a stop (p signed, :meth:`penetration`
        of ``theta`` unless given), 0 between."""
        p = self.penetration(theta) if p is None else p
        return np.where(p != 0.0, -(self.k * p + self.damping(p) * np.asarray(theta_dot, dtype=float)), 0.0)

    def energy(self, theta) -> np.ndarray:
        """The stops' stored energy ½ k p² (n, 3) [J]."""
        p = self.penetration(theta)
        return 0.5 * self.k * p * p

    def dissipation(self, theta, theta_dot, p=None) -> float:
        """The power the stops' dampers dissipate, Σ c min(|p|/STOP_DEPTH, 1) ṗ² ≥ 0 [W] (ṗ = Θ̇ past a stop): the
        rate of the dissipated energy the swim integrates as a state (docs/control.md §5). In the compiled
        stage's order of operations (row by row, axis by axis)."""
        p = self.penetration(theta) if p is None else p
        if not np.any(p):
            return 0.0
        thd = np.asarray(theta_dot, dtype=float)
        d = np.where(p != 0.0, self.damping(p) * thd * thd, 0.0)
        total = 0.0
        for x in d.ravel():  # a sequential sum, as the compiled loop adds them
            total += float(x)
        return total


_AXES = ("roll", "pitch", "yaw")


def _check_ranges(box):
    """ValueError naming the first [lo, hi] (module, axis) of ``box`` (…, 3, 2) that is not finite with lo < hi."""
    bad = ~(np.isfinite(box).all(-1) & (box[..., 0] < box[..., 1]))
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        where = f"module {idx[0] + 1} " if len(idx) == 2 else ""
        raise ValueError(f"stops: expected finite [lo, hi] with lo < hi [rad], got {box[tuple(idx)].tolist()} for "
                         f"{where}{_AXES[idx[-1]]}")


def _nested(x):
    return tuple(_nested(v) for v in x) if isinstance(x, list) else x


_RESOLVED: dict = {}  # (model fingerprint, stops) → Stops: a swim per env step must not redo the mass matrix


def stops_of(model, stops) -> Stops | None:
    """The :class:`Stops` of ``Actuators.stops`` on ``model``: None; "auto", the stop boxes when the legs are
    modelled, else none; "box", each module's stop box (:func:`eelsim.mechanism.workspace.stop_box`, needs the
    legs); or explicit [lo, hi] per axis, (3, 2) for every module or (n, 3, 2). Resolved once per model and
    stops (a few ms for the paper's robot), then shared: treat it as read-only."""
    if stops is None or (isinstance(stops, str) and stops == "auto" and not model.modules):
        return None
    key = (model.fingerprint, stops if isinstance(stops, (str, tuple)) else None)
    if key[1] is not None and key in _RESOLVED:
        return _RESOLVED[key]
    out = _resolve(model, stops)
    if key[1] is not None:
        if len(_RESOLVED) > 256:
            _RESOLVED.clear()
        _RESOLVED[key] = out
    return out


def stop_boxes(model) -> np.ndarray:
    """Each module's stop box (:func:`eelsim.mechanism.workspace.stop_box`), (n, 3, 2) [rad]; the legs needed."""
    if not model.modules:
        raise ValueError("stops: \"box\" is the legs' workspace box, but the model has no legs "
                         "(robot.leg_length); give [lo, hi] per axis")
    from ..mechanism.workspace import stop_box

    return np.stack([stop_box(g) for g in model.modules])


def _resolve(model, stops) -> Stops:
    n = model.n_modules
    if isinstance(stops, str):
        if stops not in STOP_CHOICES:
            raise ValueError(f"stops: expected None, \"auto\", \"box\" or [lo, hi] per axis, got {stops!r}")
        box = stop_boxes(model)
    else:
        box = real_array("stops", stops, "[lo, hi] per axis: (3, 2) or (n, 3, 2) [rad]")
        box = np.broadcast_to(box, (n, 3, 2)) if box.shape == (3, 2) else box
        if box.shape != (n, 3, 2):
            raise ValueError(f"stops: expected [lo, hi] per axis, (3, 2) or ({n}, 3, 2) [rad], got shape "
                             f"{np.shape(stops)}")
        _check_ranges(box)
    from ..dynamics.mass_matrix import mass_matrix

    # I_ref: the inertia the axis itself feels, the head and every other joint free, 1 / (M⁻¹)_ii at rest. The
    # diagonal M_ii (the rest locked) is the whole distal chain's, up to 10⁴× more: stops tuned on it were far
    # too stiff for the body that meets them, and the 1 N m PD diverged at its first contact even at dt = 1 ms
    Minv = np.linalg.inv(mass_matrix(model, np.zeros((n, 3))))
    inertia = 1.0 / np.diag(Minv)[6:].reshape(n, 3)
    # Every joint on its stops at once: the modes couple, and the fastest one of M⁻¹ K with K = I_ref ω² is
    # √ρ × ω, ρ the spectral radius of M⁻¹ diag(I_ref) (3.0 on the paper's robot): K and C are divided by ρ so
    # that mode keeps the period τ_s, critically damped (tuned per axis alone, random torques diverged at 5 ms)
    rho = float(np.max(np.abs(np.linalg.eigvals(Minv[6:, 6:] * inertia.ravel()[None, :])))) if n else 1.0
    rho = max(rho, 1.0)
    k = inertia * (2 * np.pi / STOP_PERIOD) ** 2 / rho
    out = Stops(np.array(box[..., 0]), np.array(box[..., 1]), k, 2.0 * np.sqrt(k * inertia / rho))
    for a in (out.lo, out.hi, out.k, out.c):
        a.flags.writeable = False
    return out


@dataclass(frozen=True)
class Actuators:
    """Limits and passive modules. ``torque_limit`` [N m] and ``speed_limit`` [rad/s]: None (none), a
    number or 3 per-axis values (per motor label with a motor-output controller, per joint axis with a
    joint-output one); ``passive``: a :class:`Passive` or None; ``stops``: "auto" (the default: each module's
    stop box when the model has legs, none without), "box" (the stop boxes; the legs needed), [lo, hi] per axis,
    or None (no joint stops) (:func:`stops_of`)."""

    torque_limit: object = None
    speed_limit: object = None
    passive: Passive | None = None
    stops: object = "auto"

    def __post_init__(self):
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit",
                               _per_axis("limits.torque", self.torque_limit, "N m", positive=True))
        if self.speed_limit is not None:
            object.__setattr__(self, "speed_limit",
                               _per_axis("limits.speed", self.speed_limit, "rad/s", positive=True))
        if self.passive is not None and not isinstance(self.passive, Passive):
            raise TypeError(f"passive: expected an eelsim.control.Passive, got {type(self.passive).__name__}")
        if self.stops is not None and not isinstance(self.stops, str):  # held as nested tuples: hashable
            a = real_array("stops", self.stops, "[lo, hi] per axis: (3, 2) or (n, 3, 2) [rad]")
            if a.shape[-2:] != (3, 2) or a.ndim not in (2, 3):
                raise ValueError(f"stops: expected [lo, hi] per axis, (3, 2) or (n, 3, 2) [rad], got shape {a.shape}")
            _check_ranges(a)
            object.__setattr__(self, "stops", _nested(a.tolist()))
        elif isinstance(self.stops, str) and self.stops not in STOP_CHOICES:
            raise ValueError(f"stops: expected None, \"auto\", \"box\" or [lo, hi] per axis, got {self.stops!r}")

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
