"""The one compiled RK4 skeleton, twin of :func:`eelsim.sim.rk4.rk4` (docs/model.md §14).

The prescribed loop (:mod:`.prescribed`) and the torque-driven loop (:mod:`.torque`) are this skeleton
around their own stage; they differ only in what a stage computes, what a sample keeps and what the
state check looks at. :func:`rk4_loop` builds the steps for one such triple: a closure over its hooks,
because numba caches a function that calls compiled functions it sees as globals, not one that
receives them as arguments. The closure itself is not cached (its cache key would hash the hooks'
dispatchers, which differ in every process): each loop's cached entry point (``run``,
``run_torque``) holds its steps.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from ...sim.state import ORIENTATION
from ..runtime.cache import INLINE, KERNEL

__all__ = ["Steps", "rk4_loop", "rk4_update", "step_time"]

Steps = namedtuple("Steps", [
    "t0", "dt", "s0",  # step i at t0 + (s0 + i) dt (step_time)
    "i_start", "i_end", "nsteps",  # the steps i_start ≤ i < i_end of a run whose last step is nsteps
    "rec_step", "rec_ptr",  # (N,) int64 the steps recorded (sorted); (1,) the next sample
    "level"])  # what a sample holds: 0 t, y, V̇_0; 1 what the loop stores, the rest left to the second
#             thread; 2 all of it (each loop's keep says what that is)
"""The steps of one call of a compiled loop."""

_Q = ORIENTATION.start


@njit(cache=True, nogil=True, error_model="numpy")
def step_time(t0, k, dt):
    """t0 + k dt rounded as CPython computes it, round(round(k dt) + t0). LLVM contracts a product and a
    sum into one fused multiply-add here even without fast-math flags (t0 = 0.5, k = 7, dt = 0.1: 1.2
    against CPython's 1.2000000000000002), and a step-like law then switches one step apart from the
    Python loop: the product goes through ``+ 0.0`` first (exact, and not folded away without the
    no-signed-zeros flag), so the sum has no product left to fuse with."""
    p = k * dt + 0.0
    return t0 + p


@njit(**INLINE)
def rk4_update(y, k1, k2, k3, k4, h6):
    """y += h6 (k1 + 2 k2 + 2 k3 + k4), then the quaternion back on the unit sphere."""
    for m in range(y.shape[0]):
        y[m] = y[m] + h6 * (((k1[m] + 2 * k2[m]) + 2 * k3[m]) + k4[m])
    nq = math.sqrt(y[_Q] * y[_Q] + y[_Q + 1] * y[_Q + 1] + y[_Q + 2] * y[_Q + 2] + y[_Q + 3] * y[_Q + 3])
    for m in range(_Q, _Q + 4):
        y[m] = y[m] / nq


@njit(**INLINE)
def _half(y, h, k, yt):
    """yt = y + h k."""
    for m in range(y.shape[0]):
        yt[m] = y[m] + h * k[m]


def rk4_loop(check, stage, keep):
    """The compiled steps ``steps(s, y, plan, out, fail, w, ks)`` of a loop made of:

    check(s, y) -> code                       0, or why the state has diverged (before stage 1)
    stage(s, t, y, k, w, first, full, step) -> code  the state's rate k at (t, y); ``first``: stage 1 of a
                                              step, ``full``: a sample is kept from it at plan.level ≥ 1,
                                              ``step``: the global step s0 + i (the counter a seeded
                                              sensor's noise is drawn by: one value for the four stages
                                              of a step, the same in one run, in chunks or resumed)
    keep(s, plan, r, t, y, w, out) -> code    sample r from stage 1's work ``w``

    ``s`` what every stage reads, ``plan`` the :data:`Steps`, ``w`` the work arrays, ks = (k1, k2, k3, k4, yt).
    As :func:`eelsim.sim.rk4.rk4`: stage 4 is at t_{i+1} itself, the quaternion is renormalised after each
    step, and the step ``plan.nsteps`` is only evaluated (and kept). Returns 0, the check's code, or 20 + a
    stage's or keep's code, with fail[0] = the step whose state ``y`` holds.

    The four stages share one call site, so a loop may inline its stage (numba copies an inlined
    function into each call site): a stage's records then are not passed as arguments four times a
    step (the computed-torque step went from 1.21 to 0.94 × 05b9fa5's, benchmarks/against.py)."""

    @njit(**dict(KERNEL, cache=False))
    def steps(s, y, plan, out, fail, w, ks):
        t0, dt, s0, rec_step, rec_ptr = plan.t0, plan.dt, plan.s0, plan.rec_step, plan.rec_ptr
        k1, k2, k3, k4, yt = ks
        k = (k1, k2, k3, k4)
        h2, h6 = dt / 2, dt / 6
        for i in range(plan.i_start, plan.i_end):
            t = step_time(t0, s0 + i, dt)
            st = check(s, y)
            if st != 0:
                fail[0] = i
                return st
            r = rec_ptr[0]
            rec = r < rec_step.shape[0] and rec_step[r] == i
            for q in range(4 if i < plan.nsteps else 1):  # stages 1–4 at t, t + h/2, t + h/2, t_{i+1}
                if q == 0:
                    tq, yq = t, y
                elif q == 3:
                    _half(y, dt, k[2], yt)
                    tq, yq = step_time(t0, s0 + i + 1, dt), yt
                else:
                    _half(y, h2, k[q - 1], yt)
                    tq, yq = t + dt / 2, yt
                st = stage(s, tq, yq, k[q], w, q == 0, q == 0 and rec and plan.level >= 1, s0 + i)
                if st == 0 and q == 0 and rec:
                    st = keep(s, plan, r, t, y, w, out)
                    rec_ptr[0] = r + 1
                if st != 0:
                    fail[0] = i
                    return 20 + st
            if i == plan.nsteps:
                break
            rk4_update(y, k1, k2, k3, k4, h6)
        return 0

    return steps
