"""The check of Lighthill's tail term after a swim: the tail must move headwards through the fluid.

The tail term (:func:`eelsim.fluid.strip.tail_wrench`, docs/fluid_models.md §4) sheds the kinetic
energy of the tail's cross-flow into the wake at the rate −u K_T, u = V_T·x_n the tail tip's speed
along the tail (x_n points tailwards; the robot swims head first, towards −x_n, so u < 0). For
u > 0 (a tail moving tailwards: a headward wave, backing up) the formula takes energy back from the
wake, outside Lighthill's theory. The swim is not stopped (the inverse dynamics never raises for
it); :func:`check_tail_speed` warns once per swim.

Since (ω_n × ℓ_n e1)·e1 = 0, u is the axial speed of the tail body: ``body_twists[:, -1, 0]``.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import EelsimWarning

__all__ = ["TAIL_SPEED_TOLERANCE", "has_tail_term", "tail_backflow", "check_tail_speed"]

TAIL_SPEED_TOLERANCE = 1e-6
"""u counts as tailwards above TAIL_SPEED_TOLERANCE · max(1 m/s, max |u| of the swim): u is exactly 0
at rest and its round-off is ~1e-16 m/s, while the energy fed back is proportional to u, so a tail
speed ≤ 1e-6 of the swimming speed scale is immaterial (the default gait's maximum is 0.0, at t = 0)."""


def has_tail_term(model) -> bool:
    """Whether ``model``'s fluid has Lighthill's tail term (its terms' ``tail`` attribute)."""
    return bool(getattr(model.fluid_terms, "tail", False))


def tail_backflow(time, tail_u):
    """(u_max [m/s], t [s]) of the largest tailward tail speed when it exceeds the tolerance, else None.

    NaN samples (a failed batch member) are ignored.
    """
    u = np.asarray(tail_u, dtype=float)
    ok = np.isfinite(u)
    if not ok.any():
        return None
    u, t = u[ok], np.asarray(time, dtype=float)[ok]
    i = int(np.argmax(u))
    if u[i] <= TAIL_SPEED_TOLERANCE * max(1.0, float(np.max(np.abs(u)))):
        return None
    return float(u[i]), float(t[i])


def check_tail_speed(model, time, tail_u, *, who: str = "the swim", stacklevel: int = 3) -> bool:
    """After a swim of ``model``: one :class:`~eelsim.errors.EelsimWarning` if its fluid has
    Lighthill's tail term and the tail speed u (``tail_u``, (N,) at ``time``) exceeds the tolerance.

    Returns True when it warned. ``who`` names the swim in the message.
    """
    if not has_tail_term(model):
        return False
    found = tail_backflow(time, tail_u)
    if found is None:
        return False
    u, t = found
    warnings.warn(f"{who}: the tail moves tailwards through the fluid (max u = V_T·x_n = {u:.3g} m/s at "
                  f"t = {t:.6g} s): Lighthill's tail term assumes u < 0 and then feeds energy back from the "
                  f"wake into the robot (docs/fluid_models.md §4)", EelsimWarning, stacklevel=stacklevel)
    return True
