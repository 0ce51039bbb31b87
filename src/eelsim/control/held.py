"""Held torques: a piecewise-constant command, compiled (docs/control.md §2).

:class:`HeldTorques` applies values[i] (n, 3) from t0 + i·period to t0 + (i + 1)·period (the first before t0,
the last after the end): a zero-order hold, as a digital controller or an RL agent acting every control
period gives. It is the compiled loop's primitive for a sequence of commands (:class:`~eelsim.control.primitives.Held`):
the values travel as a degree-0 spline (:class:`eelsim.robot.primitives.Samples`), so a swim under random or
learned torques runs in the compiled loop, without the Python loop's ≈1 s per simulated second.
"""

from __future__ import annotations

import numpy as np

from ..core.validation import real_array, real_number
from ..robot.primitives import Samples
from .base import OUTPUTS, Controller
from .primitives import Held

__all__ = ["HeldTorques"]


class HeldTorques(Controller):
    """Torques held for ``period`` [s] each: ``values`` (K, n, 3) [N m] (τ_Θ with ``output="joint"``, the motors'
    Γ with ``"motor"``), value i on [t0 + i·period, t0 + (i + 1)·period); before t0 the first, after the end
    the last. No reference (no tracking error), no internal state."""

    def __init__(self, values, period: float, *, t0: float = 0.0, output: str = "joint"):
        v = real_array("values", values, "torques (K, n, 3) [N m]")
        if v.ndim != 3 or v.shape[0] < 1 or v.shape[1] < 1 or v.shape[2] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"values: expected finite torques of shape (K, n, 3) with K, n ≥ 1 [N m], got shape "
                             f"{v.shape}" + ("" if v.ndim != 3 or v.shape[2] != 3 else " with non-finite entries"))
        if output not in OUTPUTS:
            raise ValueError(f"output: expected one of {list(OUTPUTS)}, got {output!r}")
        self.period = real_number("period", period, low=0.0, strict=True, high=1e6, unit="s")
        self.t0 = real_number("t0", t0, low=-1e6, high=1e6, unit="s")
        self.values = np.array(v, dtype=float)
        self.values.flags.writeable = False
        self.output = output
        # the pieces' starts, as the compiled loop's search reads them (the last break ≤ t)
        self.breaks = self.t0 + self.period * np.arange(len(v) + 1, dtype=float)
        self.breaks.flags.writeable = False

    def index(self, t: float) -> int:
        """The value held at time t: the last piece whose start is ≤ t, clamped to [0, K − 1]."""
        tc = min(max(float(t), self.breaks[0]), self.breaks[-1])
        return int(min(max(np.searchsorted(self.breaks, tc, side="right") - 1, 0), len(self.values) - 1))

    def torques(self, t, state):
        if self.values.shape[1] != state.theta.shape[0]:
            raise ValueError(f"HeldTorques.values: {self.values.shape[1]} modules, the robot has "
                             f"{state.theta.shape[0]}")
        return self.values[self.index(t)]

    def primitive(self) -> Held:
        """The compiled loop's record: the values as a degree-0 spline over the breaks (held outside them)."""
        K, n = self.values.shape[:2]
        return Held(Samples(self.breaks, self.values.reshape(K, 1, n, 3), float(self.breaks[0]),
                            float(self.breaks[-1])), self.output)

    def __repr__(self):
        K, n = self.values.shape[:2]
        return f"HeldTorques({K} × ({n}, 3) values, period={self.period!r}, t0={self.t0!r}, output={self.output!r})"
