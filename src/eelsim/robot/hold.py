"""Zero-order holds: values held for a period each (docs/control.md §2).

:class:`ZeroOrderHold` is the table both held commands share: value i (n, 3) on [t0 + i·period,
t0 + (i + 1)·period), the first before t0 and the last after the end; the compiled loops evaluate it as a
degree-0 spline (:class:`eelsim.robot.primitives.Samples`), picking, as :meth:`ZeroOrderHold.index` does,
the last piece whose start is ≤ t. :class:`HeldPoses` is the motion law of held joint set-points (zero
rates), for a PD to track (the RL env's ``"pd"`` mode); held torques are
:class:`eelsim.control.HeldTorques`.
"""

from __future__ import annotations

import numpy as np

from ..core.validation import real_array, real_number
from .gait import JointMotion
from .primitives import Samples

__all__ = ["ZeroOrderHold", "HeldPoses", "SWITCH_EARLY"]

SWITCH_EARLY = 1e-9  # of a period: how much before t0 + i·period the hold switches to value i


class ZeroOrderHold:
    """``values`` (K, n, 3) held for ``period`` [s] each from ``t0`` [s]; ``what`` names the values in errors.
    Value i holds from t0 + (i − :data:`SWITCH_EARLY`)·period: with a step of the RK4 loop ending on a switch
    (the period a whole number of steps), that step's last stage takes the new value, in both loops, however
    its time rounds."""

    def __init__(self, values, period: float, t0: float = 0.0, what: str = "values", unit: str = ""):
        v = real_array(what, values, f"(K, n, 3) [{unit}]")
        if v.ndim != 3 or v.shape[0] < 1 or v.shape[1] < 1 or v.shape[2] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"{what}: expected finite values of shape (K, n, 3) with K, n ≥ 1 [{unit}], got shape "
                             f"{v.shape}" + ("" if v.ndim != 3 or v.shape[2] != 3 else " with non-finite entries"))
        self.period = real_number("period", period, low=0.0, strict=True, high=1e6, unit="s")
        self.t0 = real_number("t0", t0, low=-1e6, high=1e6, unit="s")
        self.values = np.array(v, dtype=float)
        self.values.flags.writeable = False
        # the pieces' starts, then the end, each SWITCH_EARLY × period early: a step ending at a switch takes the new
        # value at its last stage whatever the rounding of t0 + i·period against the steps' times
        self.breaks = self.t0 + self.period * (np.arange(len(v) + 1, dtype=float) - SWITCH_EARLY)
        self.breaks.flags.writeable = False

    def index(self, t: float) -> int:
        """The value held at time t: the last piece whose start is ≤ t, clamped to [0, K − 1]."""
        tc = min(max(float(t), self.breaks[0]), self.breaks[-1])
        return int(min(max(np.searchsorted(self.breaks, tc, side="right") - 1, 0), len(self.values) - 1))

    def value(self, t: float) -> np.ndarray:
        return self.values[self.index(t)]

    def samples(self) -> Samples:
        """The compiled loops' record: the values as a degree-0 spline over the breaks (held outside them)."""
        K, n = self.values.shape[:2]
        return Samples(self.breaks, self.values.reshape(K, 1, n, 3), float(self.breaks[0]), float(self.breaks[-1]))


class HeldPoses:
    """A motion law of held joint set-points: Θ = ``poses`` (K, n, 3) [rad], one per ``period`` [s] from ``t0``
    (a :class:`ZeroOrderHold`), Θ̇ = Θ̈ = 0. Tracked by a PD, it is a step command per period; prescribed, it
    would be a sequence of jumps (the prescribed swim needs a smooth law)."""

    def __init__(self, poses, period: float, *, t0: float = 0.0):
        self.hold = ZeroOrderHold(poses, period, t0, what="poses", unit="rad")

    def evaluate(self, t: float, model) -> JointMotion:
        th = self.hold.value(t)
        if th.shape[0] != model.n_modules:
            raise ValueError(f"HeldPoses.poses: {th.shape[0]} modules, the model has {model.n_modules}")
        z = np.zeros_like(th)
        return JointMotion(th.copy(), z, z.copy())

    def primitive(self) -> Samples:
        return self.hold.samples()

    def __repr__(self):
        K, n = self.hold.values.shape[:2]
        return f"HeldPoses({K} × ({n}, 3) poses, period={self.hold.period!r}, t0={self.hold.t0!r})"
