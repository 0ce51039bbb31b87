"""Held torques: a piecewise-constant command, compiled (docs/control.md §2).

:class:`HeldTorques` applies values[i] (n, 3) from t0 + i·period to t0 + (i + 1)·period (the first before t0,
the last after the end): a zero-order hold, as a digital controller or an RL agent acting every control
period gives. It is the compiled loop's primitive for a sequence of commands (:class:`~eelsim.control.primitives.Held`):
the values travel as a degree-0 spline (:class:`eelsim.robot.primitives.Samples`), so a swim under random or
learned torques runs in the compiled loop, without the Python loop's ≈1 s per simulated second.
"""

from __future__ import annotations

from ..robot.hold import ZeroOrderHold
from .base import OUTPUTS, Controller
from .primitives import Held

__all__ = ["HeldTorques"]


class HeldTorques(Controller):
    """Torques held for ``period`` [s] each: ``values`` (K, n, 3) [N m] (τ_Θ with ``output="joint"``, the motors'
    Γ with ``"motor"``), value i on [t0 + i·period, t0 + (i + 1)·period); before t0 the first, after the end
    the last (a :class:`eelsim.robot.hold.ZeroOrderHold`). No reference (no tracking error), no internal state."""

    def __init__(self, values, period: float, *, t0: float = 0.0, output: str = "joint"):
        if output not in OUTPUTS:
            raise ValueError(f"output: expected one of {list(OUTPUTS)}, got {output!r}")
        self.hold = ZeroOrderHold(values, period, t0, what="values", unit="N m")
        self.values, self.period, self.t0, self.breaks = self.hold.values, self.hold.period, self.hold.t0, \
            self.hold.breaks
        self.output = output

    def index(self, t: float) -> int:
        """The value held at time t (:meth:`eelsim.robot.hold.ZeroOrderHold.index`)."""
        return self.hold.index(t)

    def state_size(self, model) -> int:
        """0 (no internal state); refuses values for another robot before the swim (either loop)."""
        if self.values.shape[1] != model.n_modules:
            raise ValueError(f"HeldTorques.values: {self.values.shape[1]} modules, the robot has {model.n_modules}")
        return 0

    def torques(self, t, state):  # the robot's size was checked by state_size, before the swim
        return self.hold.value(t)

    def primitive(self) -> Held:
        """The compiled loop's record: the values as a degree-0 spline over the breaks (held outside them)."""
        return Held(self.hold.samples(), self.output)

    def __repr__(self):
        K, n = self.values.shape[:2]
        return f"HeldTorques({K} × ({n}, 3) values, period={self.period!r}, t0={self.t0!r}, output={self.output!r})"
