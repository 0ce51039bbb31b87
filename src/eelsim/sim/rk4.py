"""The one fixed-step RK4 of eelsim's Python loops (docs/model.md §14).

The prescribed reference (:mod:`.reference`), the torque-driven reference (:mod:`.torque`) and the
fast path's loop for a motion law it cannot compile (:func:`eelsim.fast.entry.run_rk4`) all step
through :func:`rk4`; they differ only in what a stage computes. The compiled loops take the same
steps at the same times.
"""

from __future__ import annotations

import numpy as np

from .state import ORIENTATION

__all__ = ["rk4"]


def rk4(plan, y, first, stage, check, tick=None, out=None) -> list:
    """Classical RK4 over a :class:`~eelsim.sim.options.RunPlan` from the state ``y``.

    Step i runs at t_i = t0 + (start_step + i)·dt; stage 4 is at t_{i+1} itself, so it equals the next
    step's first stage (the compiled loops reuse it). The quaternion ``y[3:7]`` is renormalised after
    each step, keeping it on the unit sphere.

    first(t, y, record) -> (k1, sample)   stage 1, with what a recorded step keeps when ``record``
    stage(t, y) -> k                     stages 2–4
    check(t, y)                          raises if the state has diverged (before stage 1)
    tick(seconds), optional              after each step

    Returns [(t, y, sample)] at the plan's recorded steps (y copied), appended to ``out`` when given: a
    step's sample is appended once its four stages succeeded, so when a step raises, ``out`` holds the
    samples of the steps before it (what a failed swim's ``err.result`` is made of), as the compiled
    loops keep them.
    """
    t0, dt, s0 = plan.t0, plan.dt, plan.start_step
    rec = set(plan.records.tolist())
    out = [] if out is None else out
    for i in range(plan.nsteps + 1):
        t = t0 + (s0 + i) * dt
        check(t, y)
        record = i in rec
        k1, sample = first(t, y, record)
        if i == plan.nsteps:
            if record:
                out.append((t, y.copy(), sample))
            break
        k2 = stage(t + dt / 2, y + dt / 2 * k1)
        k3 = stage(t + dt / 2, y + dt / 2 * k2)
        k4 = stage(t0 + (s0 + i + 1) * dt, y + dt * k3)
        if record:
            out.append((t, y.copy(), sample))
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[ORIENTATION] /= np.linalg.norm(y[ORIENTATION])  # stay on the unit sphere
        if tick is not None:
            tick(dt)
    return out
