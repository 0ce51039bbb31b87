"""Validation of a run's options, shared by both backends and the batch API: one set of rules."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.validation import integer, real_number
from ..errors import ResourceError
from .resources import MAX_STEPS, available_memory, gigabytes
from .state import ORIENTATION, STATE_SIZE, rest_state

__all__ = ["INTEGRATORS", "RunPlan", "plan_run", "initial_state", "check_model", "check_model_and_gait",
           "is_controller", "prescribed_only", "sample_count", "default_record_every", "check_memory"]

INTEGRATORS = ("rk4", "RK45", "DOP853", "Radau", "LSODA")


@dataclass(frozen=True)
class RunPlan:
    """A validated run: ``nsteps`` steps of ``dt`` from t0 + start_step·dt; samples at the steps
    ``records`` (0-based from the start, the last step always included); initial state ``y0``."""

    y0: np.ndarray
    t0: float
    dt: float
    nsteps: int
    start_step: int
    record_every: int
    records: np.ndarray


def initial_state(value) -> np.ndarray:
    """A validated initial state (13,), default at rest; a normalised quaternion is left untouched."""
    if value is None:
        return rest_state()
    y0 = np.array(value, dtype=float)
    if y0.shape != (STATE_SIZE,) or not np.all(np.isfinite(y0)):
        raise ValueError("initial_state: expected 13 finite values [p(3), q(4) xyzw, v(3), ω(3)], "
                         f"got shape {y0.shape}")
    nq = np.linalg.norm(y0[ORIENTATION])
    if abs(nq - 1) > 1e-6:
        raise ValueError(f"initial_state: the quaternion y[3:7] must have unit norm, got {nq}")
    if abs(nq - 1) > 1e-12:  # leave a normalised state untouched: continued runs stay bit-identical
        y0[ORIENTATION] /= nq
    return y0


def check_model(model):
    """TypeError unless ``model`` is an EelModel (duck-typed on what both backends read)."""
    if not all(hasattr(model, name) for name in ("joint_offsets", "inertia_total", "joint_positions")):
        raise TypeError(f"model: expected an EelModel (eelsim.paper_model / build_model), got {type(model).__name__}")


def check_model_and_gait(model, gait):
    check_model(model)
    if not callable(getattr(gait, "evaluate", None)):
        raise TypeError(f"gait: expected a motion law with evaluate(t, model) (e.g. TravellingWave), "
                        f"got {type(gait).__name__}")


def is_controller(driver) -> bool:
    """Whether ``driver`` makes a torque-driven swim (an :class:`eelsim.control.Controller`) rather than
    a prescribed one (a motion law)."""
    from ..control.base import Controller

    return isinstance(driver, Controller)


def prescribed_only(actuators, initial_theta, initial_theta_dot) -> None:
    """ValueError for the torque-driven options given with a prescribed gait."""
    for name, value in (("actuators", actuators), ("initial_theta", initial_theta),
                        ("initial_theta_dot", initial_theta_dot)):
        if value is not None:
            raise ValueError(f"{name}: only for a torque-driven swim (a Controller as driver); a prescribed gait "
                             "fixes Θ(t)")


def sample_count(nsteps: int, record_every: int) -> int:
    """Samples recorded by a run of ``nsteps`` steps keeping every ``record_every``-th (and the last)."""
    return nsteps // record_every + 1 + (1 if nsteps % record_every else 0)


def default_record_every(dt: float, max_rate: float = 200.0) -> int:
    """The command line's record rate: every step for dt ≥ 1/max_rate (5 ms), else at most
    ``max_rate`` samples per second (dt = 1 ms: every 5th step)."""
    return max(1, int(math.ceil(1.0 / (max_rate * dt) - 1e-9)))


SMALL_RUN = 16 << 20  # [bytes] a run that records at most this much is not checked (it reads /proc on each call)


def check_memory(samples: int, bytes_per_sample: int, *, copies: int = 1, key: str = "record_every",
                 hint: str = "") -> None:
    """ResourceError when ``samples`` × ``bytes_per_sample`` × ``copies`` exceeds what this process can
    still allocate (:func:`eelsim.sim.resources.available_memory`)."""
    need = samples * bytes_per_sample * copies
    if need <= SMALL_RUN:
        return
    avail = available_memory()
    if avail is not None and need > avail:
        raise ResourceError(f"{key}: the run would record {samples} samples of {bytes_per_sample} bytes"
                            f"{f' × {copies}' if copies > 1 else ''} = {gigabytes(need)}, more than the "
                            f"{gigabytes(avail)} this process can allocate; "
                            + (hint or "record fewer samples (record_every), shorten the run (duration) or run "
                               "it in chunks (eelsim.runs.run_in_chunks)"), key=key, needed=need, available=avail)


def plan_run(duration, dt, *, method="rk4", record_every=1, initial_state_=None, t0=0.0, rtol=1e-9, atol=1e-12,
             start_step=0, sample_bytes: int = 0, records: bool = True) -> RunPlan:
    """Check every option of :func:`eelsim.simulate` (names and allowed values in the errors).

    The number of steps is capped at :data:`eelsim.sim.resources.MAX_STEPS`; with ``sample_bytes``
    (one recorded sample's size) a run whose samples would not fit in memory is refused too;
    ``records=False`` validates without building the record index (``plan.records`` is then empty).
    """
    duration = real_number("duration", duration, low=0.0, strict=True, unit="s")
    dt = real_number("dt", dt, low=0.0, strict=True, unit="s")
    t0 = real_number("t0", t0, unit="s")
    real_number("rtol", rtol, low=0.0, strict=True)
    real_number("atol", atol, low=0.0, strict=True)
    if dt > duration:
        raise ValueError(f"dt: the time step {dt} s is longer than the duration {duration} s")
    if method not in INTEGRATORS:
        raise ValueError(f"method: expected one of {list(INTEGRATORS)}, got {method!r}")
    record_every = integer("record_every", record_every, low=1)
    start_step = integer("start_step", start_step, low=0)
    ratio = duration / dt
    if not ratio <= MAX_STEPS + 0.5:  # also catches an overflow to inf
        raise ResourceError(f"duration: {duration:g} s at dt = {dt:g} s is {ratio:.3g} steps, more than the cap of "
                            f"{MAX_STEPS:.0e} steps (eelsim.sim.resources.MAX_STEPS)", key="duration",
                            needed=ratio, available=MAX_STEPS)
    nsteps = int(round(ratio))
    if abs(nsteps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"dt: duration {duration} s is not a whole number of steps of {dt} s")
    t_end = t0 + (start_step + nsteps) * dt
    tick = float(np.spacing(max(abs(t0), abs(t_end))))
    if tick > 1e-6 * dt:  # the clock t0 + k dt would round by more than a millionth of a step
        raise ValueError(f"t0: at t = {t_end:.6g} s consecutive times are {tick:.3g} s apart in double precision, "
                         f"too coarse for steps of dt = {dt:g} s; expected |t0| and the end time within "
                         f"{1e-6 * dt / np.finfo(float).eps:.3g} s (10⁶ steps per rounding unit)")
    if sample_bytes:
        check_memory(sample_count(nsteps, record_every), int(sample_bytes) + 8)  # + the int64 record index
    if not records:
        return RunPlan(initial_state(initial_state_), t0, dt, nsteps, start_step, record_every, np.zeros(0, np.int64))
    records = np.arange(0, nsteps + 1, record_every, dtype=np.int64)
    if records[-1] != nsteps:  # the last step is always recorded
        records = np.append(records, np.int64(nsteps))
    return RunPlan(initial_state(initial_state_), t0, dt, nsteps, start_step, record_every, records)
