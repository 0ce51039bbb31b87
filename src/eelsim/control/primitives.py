"""The built-in controllers as the compiled torque loop reads them (docs/control.md §6).

A built-in controller describes itself by ``primitive()``, returning one of these records;
:mod:`eelsim.fast.torque_run` packs it into the loop's controller record. A controller compiles when
its class (or a base) defines ``primitive`` and inherits that class's
:data:`CONTROLLER_METHODS` unchanged (:func:`compiled_controller`); a built-in's subclass that
overrides one runs the Python loop with one :class:`~eelsim.errors.EelsimWarning` per class, and a
user's own :class:`~eelsim.control.Controller` runs it silently.
"""

from __future__ import annotations

from typing import NamedTuple

from ..robot.primitives import fallback_warning, unchanged_methods

__all__ = ["Tracking", "Oscillators", "Steering", "Held", "CONTROLLER_METHODS", "compiled_controller"]

CONTROLLER_METHODS = ("torques", "reference", "controller_rate", "state_size", "initial_controller_state")


class Tracking(NamedTuple):
    """PD (``computed=False``) or computed torque tracking the motion law ``gait`` with gains kp, kd
    (each (n, 3) by ``gains(n)``); ``model``: the computed torque's own model (None: the simulated one);
    ``kv`` (3,): the PD's velocity feed-forward."""

    computed: bool
    gait: object
    gains: object
    output: str
    model: object = None
    kv: object = (0.0, 0.0, 0.0)


class Oscillators(NamedTuple):
    """The CPG (control.cpg): its drive, coupling w, convergence a, driven axis (0–2), PD gains and output."""

    drive: object
    coupling: float
    convergence: float
    axis: int
    gains: object
    output: str


class Held(NamedTuple):
    """Held torques (control.held.HeldTorques): the command is the degree-0 spline ``law`` (a
    robot.primitives.Samples of torques, evaluated as a motion law is), τ_Θ or Γ by ``output``."""

    law: object
    output: str


class Steering(NamedTuple):
    """The heading PID (control.heading) over the compiled controller ``inner``; ``waypoint`` None: steer to
    ``heading``."""

    kp: float
    ki: float
    kd: float
    max_offset: float
    period: float
    heading: float
    waypoint: object
    inner: object


def compiled_controller(controller):
    """The primitive record of ``controller`` when the compiled loop runs it, else None (a Heading whose
    inner controller does not compile is None too)."""
    if unchanged_methods(controller, "primitive", CONTROLLER_METHODS) is None:
        fallback_warning(controller, "primitive", CONTROLLER_METHODS, "≈25–60× the compiled loop's time")
        return None
    p = controller.primitive()
    if isinstance(p, Steering):
        inner = compiled_controller(p.inner)
        return None if inner is None or isinstance(inner, Steering) else p._replace(inner=inner)
    return p
