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

from ..core.validation import real_number

__all__ = ["JointMotion", "MotionLaw", "TravellingWave", "FunctionGait", "SampledGait", "GaitSum", "quintic_ramp",
           "sample_angles", "AXES"]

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


def _finite(name, value, *, positive=False, nonneg=False):
    low = 0.0 if (positive or nonneg) else None
    return real_number(f"gait.{name}", value, low=low, strict=positive)


def _check_time(t, where):
    """Reject a non-finite or non-numeric instant before it turns every angle into NaN."""
    try:
        ok = math.isfinite(t)
    except TypeError:
        raise TypeError(f"{where}: t must be a real number, got {t!r}") from None
    if not ok:
        raise ValueError(f"{where}: t must be a finite time [s], got {t!r}")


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
        _finite("amplitude", self.amplitude)
        _finite("alpha", self.alpha)
        _finite("wavelength", self.wavelength, positive=True)
        _finite("period", self.period, positive=True)
        _finite("ramp_time", self.ramp_time, nonneg=True)
        _finite("phase", self.phase)
        if self.axis not in AXES:
            raise ValueError(f"gait.axis: expected one of {list(AXES)}, got {self.axis!r}")

    def wave(self, s: np.ndarray, t: float):
        """Q(s, t) and its first two time derivatives, ramp included."""
        f, fd, fdd = quintic_ramp(t, self.ramp_time)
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
        q = f * self.amplitude * np.exp(self.alpha * X) * np.sin(
            2 * np.pi * (X / self.wavelength - t / self.period) + self.phase)
        out = np.zeros((t.shape[0], model.n_modules, 3))
        out[:, :, AXES[self.axis]] = q[:, 1:] - q[:, :-1]
        return out


@dataclass(frozen=True)
class GaitSum:
    """Superposition of motion laws (angles, rates and accelerations add)."""

    laws: tuple

    def __post_init__(self):
        laws = tuple(self.laws) if isinstance(self.laws, (tuple, list)) else None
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

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "FunctionGait.evaluate")
        return _as_motion(model.n_modules, self.fn(t), "FunctionGait")


class SampledGait:
    """Joint angles sampled at times ``t`` (N,), ``theta`` (N, n, 3), interpolated by a quintic
    B-spline (C⁴), so Θ̇ and Θ̈ are smooth and analytic. Outside [t_0, t_{N−1}] the end angles are
    held with zero rates; samples that should start at rest must be given so (e.g. repeated values)."""

    def __init__(self, t, theta, *, degree: int = 5):
        from scipy.interpolate import make_interp_spline

        t = np.asarray(t, dtype=float)
        th = np.asarray(theta, dtype=float)
        if t.ndim != 1 or t.size < degree + 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ValueError(f"SampledGait: t must be strictly increasing, finite, with ≥ {degree + 1} samples")
        if th.shape[:1] != t.shape or th.ndim != 3 or th.shape[2] != 3 or not np.all(np.isfinite(th)):
            raise ValueError(f"SampledGait: theta must be finite with shape ({t.size}, n, 3), got {th.shape}")
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.n = th.shape[1]
        self._spl = make_interp_spline(t, th, k=degree)
        self._d1, self._d2 = self._spl.derivative(1), self._spl.derivative(2)

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "SampledGait.evaluate")
        if model.n_modules != self.n:
            raise ValueError(f"SampledGait: samples are for {self.n} modules, the model has {model.n_modules}")
        tc = min(max(t, self.t0), self.t1)
        inside = self.t0 <= t <= self.t1
        z = np.zeros((self.n, 3))
        return JointMotion(self._spl(tc), self._d1(tc) if inside else z, self._d2(tc) if inside else z)
