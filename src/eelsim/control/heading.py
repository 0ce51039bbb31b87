"""Steering: a PID on the head's mean heading that drives any controller's turn offset (docs/control.md §4).

The heading ψ (the nose's direction −x_0 in x_w–y_w) oscillates at the gait frequency; the PID acts
on its mean ψ̄, the output of two first-order low-pass stages of time constant τ_f = T/2 (T the gait
period; the oscillation is attenuated 11× at the gait frequency) — a moving average over one period
would need a delay line, which an ODE state cannot hold. With e = wrap(ψ_target − ψ̄):

    δ = −clip(K_p e + K_i ∫e dt − K_d dψ̄/dt, ±max_offset),

with the integral frozen while δ saturates (anti-windup). The target is a fixed heading, or the
bearing of a waypoint in the x_w–y_w plane. The minus sign is measured: a positive δ (every module's
yaw biased to +z) turns the robot clockwise seen from +z_w (the paper's gait with δ = +0.05 rad turns
its heading by −178° in 30 s), so a heading error e > 0 (target to the left) needs δ < 0.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.validation import real_array, real_number
from .base import Controller, nose_heading
from .primitives import Steering

__all__ = ["Heading", "wrap_angle"]


def wrap_angle(a: float) -> float:
    """a wrapped to (−π, π]."""
    return math.pi - (math.pi - a) % (2 * math.pi)


class Heading(Controller):
    """Hold a heading or reach a waypoint by steering ``inner`` (a PD, ComputedTorque or CPG) through its
    turn offset.

    Parameters
    ----------
    inner : Controller whose reference takes the turn offset (PD, ComputedTorque, CPG).
    heading : target heading [rad] of the nose in x_w–y_w, from +x_w (default π: the paper's robot starts
              swimming towards −x_w), or
    waypoint : (x, y) [m] in the x_w–y_w plane (then the target is the bearing of the waypoint).
    kp [rad/rad], ki [rad/(rad s)], kd [rad s/rad] : PID gains ≥ 0. The defaults (0.15, 0, 0) settle a
        45° step in 7 s with 2.6° overshoot (examples/torque_studies.py, table 4): the filtered heading
        still carries a residue of the gait's oscillation, which a derivative term amplifies
        (kd = 0.5 swings δ end to end every period and slows the swim from 0.25 to 0.03 m/s).
    max_offset : |δ| limit [rad] (default 0.1: keeps the default gait inside the workspace).
    period : the gait period T [s] of the yaw filter (default 3, the paper's).
    """

    def __init__(self, inner: Controller, *, heading: float | None = None, waypoint=None, kp: float = 0.15,
                 ki: float = 0.0, kd: float = 0.0, max_offset: float = 0.1, period: float = 3.0):
        if not isinstance(inner, Controller):
            raise TypeError(f"Heading.inner: expected a Controller (PD, ComputedTorque, CPG), got "
                            f"{type(inner).__name__}")
        if heading is not None and waypoint is not None:
            raise ValueError("Heading: give a heading or a waypoint, not both")
        self.inner, self.output = inner, inner.output
        self.heading = real_number("Heading.heading", math.pi if heading is None else heading, low=-10.0,
                                   high=10.0, unit="rad")
        self.waypoint = None
        if waypoint is not None:
            w = real_array("Heading.waypoint", waypoint, "a point (x, y) [m]")
            if w.shape != (2,) or not np.all(np.isfinite(w)) or np.abs(w).max() > 1e6:
                raise ValueError(f"Heading.waypoint: expected a finite point (x, y) within ±1e6 m, got {waypoint!r}")
            self.waypoint = w
        self.kp = real_number("Heading.kp", kp, low=0.0, high=1e3)
        self.ki = real_number("Heading.ki", ki, low=0.0, high=1e3)
        self.kd = real_number("Heading.kd", kd, low=0.0, high=1e3)
        self.max_offset = real_number("Heading.max_offset", max_offset, low=0.0, high=1.0, unit="rad")
        self.period = real_number("Heading.period", period, low=0.0, strict=True, high=1e4, unit="s")

    # internal state: [ψ̄₁, ψ̄₂ (the two filter stages, unwrapped), ∫e dt] + the inner's
    def state_size(self, model) -> int:
        return 3 + self.inner.state_size(model)

    def initial_controller_state(self, model, t0, head_state=None):
        # the filter starts at the initial yaw: no transient from a wrong mean
        yaw = math.pi if head_state is None else nose_heading(np.asarray(head_state)[3:7])
        return np.concatenate([[yaw, yaw, 0.0], self.inner.initial_controller_state(model, t0, head_state)])

    def target(self, state) -> float:
        if self.waypoint is None:
            return self.heading
        d = self.waypoint - state.head_position[:2]
        return math.atan2(float(d[1]), float(d[0]))

    def _pid(self, state):
        f1, f2, integral = (float(v) for v in state.controller[:3])
        tau_f = self.period / 2
        yaw = state.heading
        d1 = wrap_angle(yaw - f1) / tau_f
        d2 = (f1 - f2) / tau_f
        e = wrap_angle(self.target(state) - f2)
        raw = self.kp * e + self.ki * integral - self.kd * d2
        turn = min(max(raw, -self.max_offset), self.max_offset)
        saturated = raw != turn and (raw > 0) == (e > 0)
        return -turn, np.array([d1, d2, 0.0 if saturated else e])

    def turn_offset(self, state) -> float:
        """δ [rad] at this state."""
        return self._pid(state)[0]

    def _inner_state(self, state, delta):
        return state.inner(state.controller[3:], state.turn_offset + delta)

    def controller_rate(self, t, state):
        delta, rates = self._pid(state)
        return np.concatenate([rates, self.inner.controller_rate(t, self._inner_state(state, delta))])

    def reference(self, t, state, model):
        if state is None:
            return self.inner.reference(t, None, model)
        return self.inner.reference(t, self._inner_state(state, self._pid(state)[0]), model)

    def torques(self, t, state):
        return self.inner.torques(t, self._inner_state(state, self._pid(state)[0]))

    def primitive(self) -> Steering:
        """The compiled loop's record of this controller (:mod:`eelsim.control.primitives`)."""
        return Steering(self.kp, self.ki, self.kd, self.max_offset, self.period, self.heading, self.waypoint,
                        self.inner)

    def __repr__(self):
        goal = f"waypoint={tuple(self.waypoint)}" if self.waypoint is not None else f"heading={self.heading:g}"
        return f"Heading({self.inner!r}, {goal}, kp={self.kp:g}, ki={self.ki:g}, kd={self.kd:g})"
