"""Prescribed joint motion laws Θ_k(t) with analytic derivatives (paper section VI).

A motion law is any object with ``evaluate(t, model) -> JointMotion``; :class:`TravellingWave`
is the paper's gait (41)–(42), :class:`FunctionGait` wraps user functions, :class:`SampledGait`
interpolates sampled angles with a quintic spline, and :class:`GaitSum` superposes laws (e.g. a
yaw wave plus a pitch wave for 3-D manoeuvres).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from ..core import limits as lim
from ..core.validation import integer, real_array, real_number
from .primitives import Samples, Sum, Wave

__all__ = ["JointMotion", "MotionLaw", "TravellingWave", "FunctionGait", "SampledGait", "GaitSum", "quintic_ramp",
           "sample_angles", "AXES", "WAVE_BOUNDS", "check_envelope", "check_axis", "set_wave_fields",
           "check_sample_modules"]

AXES = {"roll": 0, "pitch": 1, "yaw": 2}  # column of Θ_k driven by a wave


class JointMotion(NamedTuple):
    """Θ, Θ̇, Θ̈ of every module at one instant, each (n, 3) (columns θ, φ, ψ; row k−1 = module k)."""

    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray


class MotionLaw(Protocol):
    def evaluate(self, t: float, model) -> JointMotion: ...


def quintic_ramp(t: float, t_f: float) -> tuple[float, float, float]:
    """f, ḟ, f̈ of the fifth-order ramp: f(0)=0, f(t_f)=1, ḟ=f̈=0 at both ends; f = 1 after t_f."""
    if t_f <= 0 or t >= t_f:
        return 1.0, 0.0, 0.0
    if t <= 0:
        return 0.0, 0.0, 0.0
    u = t / t_f
    f = u**3 * (10 - 15 * u + 6 * u**2)
    fd = 30 * u**2 * (1 - u) ** 2 / t_f
    fdd = 60 * u * (1 - 3 * u + 2 * u**2) / t_f**2
    return f, fd, fdd


# TravellingWave field → (low, strict, high, unit, reason) of its plausibility bounds (eelsim.core.limits)
WAVE_BOUNDS = {
    "amplitude": (-lim.MAX_ANGLE, False, lim.MAX_ANGLE, "rad", lim.REASONS["angle"]),
    "alpha": (-lim.MAX_ALPHA, False, lim.MAX_ALPHA, "1/m", lim.REASONS["alpha"]),
    "wavelength": (0.0, True, lim.MAX_WAVELENGTH, "m", lim.REASONS["wavelength"]),
    "period": (lim.MIN_PERIOD, False, lim.MAX_TIME, "s", lim.REASONS["period"]),
    "ramp_time": (0.0, False, lim.MAX_TIME, "s", lim.REASONS["time"]),
    "phase": (-lim.MAX_PHASE, False, lim.MAX_PHASE, "rad", lim.REASONS["phase"]),
}


def _finite(name, value):
    """A TravellingWave field as a float within :data:`WAVE_BOUNDS` (ValueError/TypeError naming it)."""
    low, strict, high, unit, why = WAVE_BOUNDS[name]
    return real_number(f"gait.{name}", value, low=low, strict=strict, high=high, unit=unit, why=why)


def check_axis(where: str, axis) -> int:
    """The column of Θ_k that ``axis`` names: TypeError for a non-string, ValueError for another name."""
    if not isinstance(axis, str):
        raise TypeError(f"{where}.axis: expected one of {list(AXES)}, got {axis!r}")
    if axis not in AXES:
        raise ValueError(f"{where}.axis: expected one of {list(AXES)}, got {axis!r}")
    return AXES[axis]


def set_wave_fields(wave, where: str = "gait") -> None:
    """Store a frozen wave's :data:`WAVE_BOUNDS` fields as checked plain floats (numpy scalars, ints and
    bools are not kept) and check its axis (errors naming ``where``)."""
    for name in WAVE_BOUNDS:
        object.__setattr__(wave, name, _finite(name, getattr(wave, name)))
    check_axis(where, wave.axis)


def check_envelope(amplitude, alpha, X, where="gait"):
    """Refuse a wave whose envelope |A| e^{αs} exceeds :data:`eelsim.core.limits.MAX_ANGLE` on the
    abscissae ``X`` (increasing, ≥ 0) of a model: it would overflow or swing joints by many turns."""
    s = float(X[-1]) if len(X) else 0.0
    env = lim.envelope_exceeded(amplitude, alpha, s)
    if env is not None:
        raise ValueError(f"{where}.alpha: the wave envelope |A| e^(α s) reaches {env:.4g} rad at the tail of this "
                         f"model (s = {s:.4g} m, A = {amplitude:g} rad, α = {alpha:g} 1/m), expected ≤ 2π rad "
                         f"({lim.REASONS['angle']}); lower alpha or amplitude")


def _check_time(t, where):
    """Reject a non-finite or non-numeric instant before it turns every angle into NaN."""
    try:
        ok = math.isfinite(t)
    except TypeError:
        raise TypeError(f"{where}: t must be a real number, got {t!r}") from None
    if not ok:
        raise ValueError(f"{where}: t must be a finite time [s], got {t!r}")


def _short(a) -> str:
    """An array for an error message: its extreme values and shape, never the whole array."""
    bad = a[~np.isfinite(a)]
    return (f"{float(bad.flat[0])!r} in an array of shape {a.shape}" if bad.size else
            f"values in [{a.min():.4g}, {a.max():.4g}], shape {a.shape}")


@dataclass(frozen=True)
class TravellingWave:
    """The travelling wave of eq. (41)–(42), docs/model.md §13.

    Q(s, t) = f(t) A e^{αs} sin(2π(s/λ − t/T) + phase) and, on the chosen ``axis``,
    Θ_k(t) = Q(X_{k+1}, t) − Q(X_k, t) with X_k the abscissa of O_k along the backbone.

    Parameters
    ----------
    amplitude : A [rad] (0.2); alpha : α [1/m] (0.8); wavelength : λ [m] (1.5);
    period : T [s] (3); ramp_time : t_f [s] of the quintic ramp f(t) (4; 0 = no ramp);
    axis : "yaw" (ψ, the paper's planar gait), "pitch" (φ) or "roll" (θ); phase : [rad].

    Notes
    -----
    ``ramp_time = 0`` is allowed but is an *impulsive start*: f = 1 from t = 0, so Θ(0) and Θ̇(0)
    are those of the steady wave (Θ̇(0) ≠ 0), while :func:`eelsim.simulate` starts the head at rest
    with no impulse (the velocity jump an instantaneous start would cause is not modelled). The first
    instants are then not physical; use t_f > 0 (the default 4 s) for a start from rest.
    """

    amplitude: float = 0.2
    alpha: float = 0.8
    wavelength: float = 1.5
    period: float = 3.0
    ramp_time: float = 4.0
    axis: str = "yaw"
    phase: float = 0.0

    def __post_init__(self):
        set_wave_fields(self)

    def wave(self, s: np.ndarray, t: float):
        """Q(s, t) and its first two time derivatives, ramp included."""
        f, fd, fdd = quintic_ramp(t, self.ramp_time)
        check_envelope(self.amplitude, self.alpha, s)
        amp = self.amplitude * np.exp(self.alpha * s)
        arg = 2 * np.pi * (s / self.wavelength - t / self.period) + self.phase
        om = 2 * np.pi / self.period
        S, C = np.sin(arg), np.cos(arg)
        # d/dt sin(arg) = −ω cos(arg), d²/dt² = −ω² sin(arg)
        q = f * amp * S
        qd = amp * (fd * S - f * om * C)
        qdd = amp * (fdd * S - 2 * fd * om * C - f * om**2 * S)
        return q, qd, qdd

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "TravellingWave.evaluate")
        X = np.concatenate([[0.0], model.joint_positions])  # X_0 = 0 unused; X_k for k = 1..n+1
        q, qd, qdd = self.wave(X[1:], t)
        n = model.n_modules
        out = [np.zeros((n, 3)) for _ in range(3)]
        ax = AXES[self.axis]
        for arr, val in zip(out, (q, qd, qdd), strict=True):
            arr[:, ax] = val[1:] - val[:-1]  # (42): ψ_k = Q(X_{k+1}) − Q(X_k)
        return JointMotion(*out)

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3): equal to ``evaluate(t, model).theta`` for each t.

        Used by the workspace check, which needs the angles only (a loop over ``evaluate`` would
        cost more than a fast swim).
        """
        t = np.asarray(times, dtype=float)[:, None]
        if self.ramp_time > 0:
            u = np.clip(t / self.ramp_time, 0.0, 1.0)
            f = u**3 * (10 - 15 * u + 6 * u**2)
        else:
            f = np.ones_like(t)
        X = model.joint_positions[None, :]
        check_envelope(self.amplitude, self.alpha, X[0])
        q = f * self.amplitude * np.exp(self.alpha * X) * np.sin(
            2 * np.pi * (X / self.wavelength - t / self.period) + self.phase)
        out = np.zeros((t.shape[0], model.n_modules, 3))
        out[:, :, AXES[self.axis]] = q[:, 1:] - q[:, :-1]
        return out

    def primitive(self) -> Wave:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Wave(self.amplitude, self.alpha, self.wavelength, self.period, self.ramp_time, AXES[self.axis],
                    self.phase)


@dataclass(frozen=True)
class GaitSum:
    """Superposition of motion laws (angles, rates and accelerations add)."""

    laws: tuple

    def __post_init__(self):
        if not isinstance(self.laws, (tuple, list)):
            raise TypeError(f"GaitSum.laws: expected a non-empty sequence of motion laws, got {self.laws!r}")
        laws = tuple(self.laws)
        if not laws:
            raise ValueError(f"GaitSum.laws: expected a non-empty sequence of motion laws, got {self.laws!r}")
        for i, law in enumerate(laws):
            if not callable(getattr(law, "evaluate", None)):
                raise TypeError(f"GaitSum.laws[{i}]: expected a motion law with evaluate(t, model), "
                                f"got {type(law).__name__}")
        object.__setattr__(self, "laws", laws)

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "GaitSum.evaluate")
        parts = [law.evaluate(t, model) for law in self.laws]
        return JointMotion(*(sum(p[i] for p in parts) for i in range(3)))

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3) (see :meth:`TravellingWave.angles`)."""
        return sum(sample_angles(law, times, model) for law in self.laws)

    def primitive(self) -> Sum:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Sum(self.laws)


def sample_angles(law, times, model) -> np.ndarray:
    """Θ of any motion law at the given times, (N, n, 3): vectorised where the law offers ``angles``."""
    if callable(getattr(law, "angles", None)):
        return law.angles(times, model)
    return np.array([law.evaluate(float(t), model).theta for t in times])


def _as_motion(n, values, where):
    values = tuple(values)
    if len(values) != 3:
        raise ValueError(f"{where}: expected (theta, theta_dot, theta_ddot), got {len(values)} values")
    out = []
    for name, v in zip(("theta", "theta_dot", "theta_ddot"), values, strict=True):
        a = np.asarray(v, dtype=float)
        if a.shape != (n, 3):
            raise ValueError(f"{where}: {name} must have shape ({n}, 3), got {a.shape}")
        out.append(a)
    return JointMotion(*out)


@dataclass(frozen=True)
class FunctionGait:
    """Any 3-D law given by a function ``fn(t) -> (theta, theta_dot, theta_ddot)``, each (n, 3)."""

    fn: Callable

    def __post_init__(self):
        if not callable(self.fn):
            raise TypeError(f"FunctionGait.fn: expected a function t -> (theta, theta_dot, theta_ddot), "
                            f"got {self.fn!r}")

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "FunctionGait.evaluate")
        return _as_motion(model.n_modules, self.fn(t), "FunctionGait")


class SampledGait:
    """Joint angles sampled at times ``t`` (N,), ``theta`` (N, n, 3), interpolated by a quintic
    spline (C⁴; scipy's interpolating B-spline, evaluated as polynomials on its pieces by Horner's rule),
    so Θ̇ and Θ̈ are smooth and analytic. Outside [t_0, t_{N−1}] the end angles are
    held with zero rates; samples that should start at rest must be given so (e.g. repeated values).

    ``degree`` ≥ 2 (Θ̈ is the spline's second derivative; continuous from 3), at most len(t) − 1;
    every angle within ±2π rad (:data:`eelsim.core.limits.MAX_ANGLE`)."""

    def __init__(self, t, theta, *, degree: int = 5):
        from scipy.interpolate import make_interp_spline

        degree = integer("SampledGait.degree", degree, low=2)  # Θ̈ is the 2nd derivative
        t = real_array("SampledGait.t", t, "a 1-D array of sample times [s]")
        th = real_array("SampledGait.theta", theta, "an array of joint angles of shape (N, n, 3) [rad]")
        if t.ndim != 1 or t.size < degree + 1:
            raise ValueError(f"SampledGait.t: expected a 1-D array of ≥ degree + 1 = {degree + 1} sample times, "
                             f"got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"SampledGait.t: expected strictly increasing finite times [s], got {_short(t)}")
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise ValueError(f"SampledGait.t: expected strictly increasing finite times [s], got t[{i}] = "
                             f"{float(t[i])!r} after t[{i - 1}] = {float(t[i - 1])!r}")
        if th.ndim != 3 or th.shape[0] != t.size or th.shape[1] < 1 or th.shape[2] != 3:
            raise ValueError(f"SampledGait.theta: expected shape ({t.size}, n, 3) with n ≥ 1 (one row per sample "
                             f"time), got {th.shape}")
        if not np.all(np.isfinite(th)) or np.abs(th).max() > lim.MAX_ANGLE:
            raise ValueError(f"SampledGait.theta: expected finite angles within ±2π rad "
                             f"({lim.REASONS['joint_angle']}), got {_short(th)}")
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.n = th.shape[1]
        with np.errstate(all="ignore"):  # samples too close for their angles overflow Θ̈: refused below
            spl = make_interp_spline(t, th, k=degree)
            self.breaks, self.coefficients = _pieces(spl, self.n)
        if not np.all(np.isfinite(self.coefficients)):
            raise ValueError("SampledGait.t: the samples are too close in time for their angles (the spline's "
                             f"Θ̇ or Θ̈ overflows); got time steps down to {np.diff(t).min():.3g} s")

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "SampledGait.evaluate")
        check_sample_modules(self.n, model.n_modules)
        inside = self.t0 <= t <= self.t1
        p, d1, d2 = self._horner(np.array(float(t)))
        z = np.zeros((self.n, 3))
        return JointMotion(p, d1 if inside else z, 2 * d2 if inside else z)

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3): equal to ``evaluate(t, model).theta`` for each t."""
        check_sample_modules(self.n, model.n_modules)
        return self._horner(np.asarray(times, dtype=float), rates=False)[0]

    def _horner(self, t, rates=True):
        """p, p′, p″/2 (each t.shape + (n, 3); the rates only with ``rates``) of the piece holding each time
        t (clamped to [t0, t1])."""
        tc = np.clip(t, self.t0, self.t1)
        i = np.minimum(np.searchsorted(self.breaks, tc, side="right") - 1, len(self.breaks) - 2)
        x, c = (tc - self.breaks[i])[..., None, None], np.moveaxis(self.coefficients[i], -3, 0)
        p, d1, d2 = c[0], np.zeros_like(c[0]), np.zeros_like(c[0])
        for d in range(1, len(c)):  # Horner for p, p′ and p″/2
            if rates:
                d2 = d2 * x + d1
                d1 = d1 * x + p
            p = p * x + c[d]
        return p, d1, d2

    def primitive(self) -> Samples:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Samples(self.breaks, self.coefficients, self.t0, self.t1)


def check_sample_modules(n_samples: int, n_model: int) -> None:
    """Refuse a SampledGait on a model of another number of modules."""
    if n_samples != n_model:
        raise ValueError(f"SampledGait: samples are for {n_samples} modules, the model has {n_model}")


def _pieces(spl, n):
    """(breaks (P + 1,), coefficients (P, k + 1, n, 3)) of a spline as polynomials on its pieces: on piece i,
    Θ(t) = Σ_d c[i, d] (t − breaks[i])^{k−d}, c[i, d] the (k − d)-th derivative at breaks[i] over (k − d)!
    (scipy's PPoly layout; evaluated by Horner here and in the compiled loop alike)."""
    k = spl.k
    breaks = np.unique(spl.t[k:len(spl.t) - k])
    m = len(breaks) - 1
    coef = np.stack([spl(breaks[:-1], nu=k - d).reshape(m, n, 3) / math.factorial(k - d) for d in range(k + 1)],
                    axis=1)
    return breaks, coef
