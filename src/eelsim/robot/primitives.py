"""The closed set of motion-law primitives the compiled engine evaluates (docs/control.md §6).

A built-in motion law describes itself by its ``primitive()`` method, returning one of the records
below; the compiled loops pack the tree of primitives into one table (:mod:`eelsim.fast.pack.laws`)
that one kernel evaluates (:mod:`eelsim.fast.kernels.laws`), so no law or combination of laws
compiles code of its own.

- :class:`Wave`: the travelling wave (41)–(42), with the asymmetry κ of
  :class:`~eelsim.AsymmetricWave` (None: the plain wave's formula);
- :class:`Offset`: a ramped offset on one angle of chosen modules (:class:`~eelsim.JointOffset`,
  :class:`~eelsim.control.TurnBias`);
- :class:`Samples`: a spline through sampled angles (:class:`~eelsim.SampledGait`);
- :class:`Sum`: laws added (:class:`~eelsim.GaitSum`); :class:`Blend`: laws one after another with
  quintic blends (:class:`~eelsim.GaitSequence`). Their members are motion laws, asked in turn.

Which laws compile: an object whose class (or a base class) defines ``primitive`` and does not
override that class's ``evaluate`` or ``angles`` (:func:`compiled_primitive`). A law that overrides
them computes something else and runs the Python loop; a built-in's subclass doing so gets one
:class:`~eelsim.errors.EelsimWarning` per class.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

from ..errors import EelsimWarning

__all__ = ["Wave", "Offset", "Samples", "Sum", "Blend", "compiled_primitive", "unchanged_methods",
           "fallback_warning"]


class Wave(NamedTuple):
    """Q = f(t) A e^{αs} (sin a + κ sin² a), a = 2π(s/λ − t/T) + phase, on ``axis`` (0 roll, 1 pitch, 2 yaw)."""

    amplitude: float
    alpha: float
    wavelength: float
    period: float
    ramp_time: float
    axis: int
    phase: float
    asymmetry: float | None = None


class Offset(NamedTuple):
    """δ (f(t − start) − f(t − stop)) on ``axis`` of ``modules`` (1-based; None: all), f ramped over ``ramp_time``."""

    axis: int
    offset: float
    modules: tuple | None
    start: float
    ramp_time: float
    stop: float | None


class Samples(NamedTuple):
    """Angles (n, 3) by a spline of time: on piece i, Σ_d coefficients[i, d] (t − breaks[i])^{k−d}
    (coefficients (P, k + 1, n, 3)); held outside [t0, t1], with zero rates."""

    breaks: object
    coefficients: object
    t0: float
    t1: float


class Sum(NamedTuple):
    """The sum of motion laws, in order."""

    laws: tuple


class Blend(NamedTuple):
    """Law i from ``starts[i]`` on, taking over from law i − 1 by a quintic weight over ``blend`` seconds."""

    starts: tuple
    blend: float
    laws: tuple


_LAW_METHODS = ("evaluate", "angles")
_WARNED: set = set()


def _owner(cls, hook: str) -> type | None:
    """The class in ``cls``'s MRO that defines ``hook`` (None if none does)."""
    return next((c for c in cls.__mro__ if hook in vars(c)), None)


def _changed(cls, owner, methods) -> list:
    """The names of ``methods`` that ``cls`` does not inherit unchanged from ``owner``."""
    return [m for m in methods if getattr(cls, m, None) is not getattr(owner, m, None)]


def unchanged_methods(obj, hook: str, methods) -> type | None:
    """The class in type(obj)'s MRO that defines ``hook``, if ``obj``'s class inherits that class's
    ``methods`` unchanged; else None (the object computes something the hook does not describe)."""
    owner = _owner(type(obj), hook)
    return None if owner is None or _changed(type(obj), owner, methods) else owner


def fallback_warning(obj, hook: str, methods, cost: str) -> None:
    """One EelsimWarning per class when a subclass of an eelsim built-in that has ``hook`` overrides one
    of ``methods`` (it then runs the Python loop, at ``cost``); nothing for a user's own classes."""
    cls = type(obj)
    owner = _owner(cls, hook)
    if owner is None or not owner.__module__.startswith("eelsim.") or cls in _WARNED:
        return
    _WARNED.add(cls)
    changed = _changed(cls, owner, methods)
    warnings.warn(f"{cls.__name__} overrides {owner.__name__}.{', '.join(changed)}: the compiled loop cannot "
                  f"evaluate it, so this swim runs the Python loop ({cost})", EelsimWarning, stacklevel=4)


def compiled_primitive(law):
    """The primitive record of ``law`` when the engine can compile it, else None (with the one-per-class
    warning for a built-in's subclass that overrides ``evaluate`` or ``angles``)."""
    if unchanged_methods(law, "primitive", _LAW_METHODS) is None:
        fallback_warning(law, "primitive", _LAW_METHODS, "≈20–60× the compiled loop's time")
        return None
    return law.primitive()
