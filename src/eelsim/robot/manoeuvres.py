"""3-D manoeuvres: joint offsets (turn, dive, roll), an asymmetric wave and timed sequences (docs/model.md §20).

Each law has ``evaluate(t, model) -> JointMotion`` with analytic Θ̇, Θ̈ and a vectorised
``angles(times, model)``, and composes with the travelling wave by :class:`~eelsim.GaitSum`:

- :class:`JointOffset`: a constant offset δ on one angle (ψ: turn, φ: dive or climb, θ: roll) of
  chosen or all modules, ramped in from rest by the quintic f(t) of eq. (41) and optionally ramped
  out again; ``GaitSum((TravellingWave(), JointOffset("yaw", 0.1)))`` swims in a circle.
- :class:`AsymmetricWave`: the travelling wave with unequal half-strokes, Q = f A e^{αs}(sin a + κ sin² a).
- :class:`GaitSequence`: laws one after another, each taking over from the previous one by a quintic
  (C²) blend, e.g. ``GaitSequence([(0, swim), (10, turn), (20, dive)], blend=1.0)``.

A pitch or roll *wave* is :class:`~eelsim.TravellingWave` with ``axis="pitch"`` or ``"roll"``.
Signs (measured by simulation, tests/test_manoeuvres.py): a positive yaw offset turns the robot
clockwise seen from +z_w (as :class:`eelsim.control.TurnBias`, which adds the same offset to
every module, bit for bit), a positive pitch offset makes it dive (towards −z_w).

Every law here compiles: its ``primitive()`` record (:mod:`eelsim.robot.primitives`) is packed into
the compiled loops' table of primitives (docs/control.md §6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import limits as lim
from ..core.validation import real_number
from .gait import (
    AXES,
    JointMotion,
    _check_time,
    check_axis,
    check_envelope,
    quintic_ramp,
    sample_angles,
    set_wave_fields,
)
from .primitives import Blend, Offset, Wave

__all__ = ["JointOffset", "AsymmetricWave", "GaitSequence", "ramp_series", "OFFSET_BOUNDS", "check_offset_modules"]

# JointOffset field → (low, high, unit, reason)
OFFSET_BOUNDS = {
    "offset": (-lim.MAX_ANGLE, lim.MAX_ANGLE, "rad", lim.REASONS["joint_angle"]),
    "start": (0.0, lim.MAX_TIME, "s", lim.REASONS["time"]),
    "ramp_time": (0.0, lim.MAX_TIME, "s", lim.REASONS["time"]),
}


def ramp_series(t, t_f):
    """f, ḟ, f̈ of :func:`~eelsim.robot.gait.quintic_ramp` at an array of times (f = 0 before 0, 1 after t_f)."""
    t = np.asarray(t, dtype=float)
    if t_f <= 0:
        one = (t >= 0).astype(float)
        return one, np.zeros_like(t), np.zeros_like(t)
    u = np.clip(t / t_f, 0.0, 1.0)
    return (u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2 / t_f,
            60 * u * (1 - 3 * u + 2 * u**2) / t_f**2)


def check_offset_modules(modules, n: int) -> None:
    """Refuse a JointOffset whose ``modules`` (sorted, 1-based; None: all) name one past the model's n."""
    if modules is not None and modules[-1] > n:
        raise ValueError(f"JointOffset.modules: module {modules[-1]} does not exist, the model has {n} "
                         f"modules (k = 1..{n})")


@dataclass(frozen=True)
class JointOffset:
    """δ(t) = offset · (f(t − start) − f(t − stop)) added to angle ``axis`` of the chosen modules.

    f is the quintic ramp over ``ramp_time`` (eq. 41's f(t), docs/model.md §13): the offset ramps in
    from rest at ``start`` and, when ``stop`` is given, back out from ``stop``; δ is C² in time.

    Parameters
    ----------
    axis : "yaw" (ψ: turn), "pitch" (φ: dive or climb) or "roll" (θ).
    offset : δ [rad], within ±2π (the workspace check refuses what the legs cannot reach); on yaw,
             > 0 turns clockwise seen from +z_w; on pitch, > 0 dives.
    modules : module numbers k (1-based) to offset; None (default): all.
    start [s] ≥ 0; ramp_time [s] ≥ 0 (0: a step, an impulsive start); stop [s] ≥ start + ramp_time or None.
    """

    axis: str = "yaw"
    offset: float = 0.0
    modules: tuple | None = None
    start: float = 0.0
    ramp_time: float = 4.0
    stop: float | None = None

    def __post_init__(self):
        check_axis("JointOffset", self.axis)
        for name, (low, high, unit, why) in OFFSET_BOUNDS.items():
            object.__setattr__(self, name, real_number(f"JointOffset.{name}", getattr(self, name), low=low, high=high,
                                                       unit=unit, why=why))
        if self.stop is not None:
            stop = real_number("JointOffset.stop", self.stop, low=self.start + self.ramp_time, high=lim.MAX_TIME,
                               unit="s", why="the offset ramps out only after it has ramped in (stop ≥ start + "
                               "ramp_time)")
            object.__setattr__(self, "stop", stop)
        if self.modules is not None:
            mods = self.modules if isinstance(self.modules, (tuple, list, np.ndarray)) else None
            if mods is None or len(mods) == 0 or not all(isinstance(k, (int, np.integer)) and not isinstance(k, bool)
                                                        and k >= 1 for k in mods):
                raise ValueError(f"JointOffset.modules: expected None (all) or a non-empty sequence of module "
                                 f"numbers k ≥ 1, got {self.modules!r}")
            object.__setattr__(self, "modules", tuple(sorted({int(k) for k in mods})))

    def _rows(self, n):
        check_offset_modules(self.modules, n)
        return slice(None) if self.modules is None else np.array(self.modules) - 1

    def _delta(self, t):
        """δ, δ̇, δ̈ at the times t (array)."""
        d = ramp_series(np.asarray(t, dtype=float) - self.start, self.ramp_time)
        if self.stop is not None:
            d = tuple(a - b for a, b in zip(d, ramp_series(np.asarray(t, dtype=float) - self.stop, self.ramp_time),
                                            strict=True))
        return tuple(self.offset * a for a in d)

    def _delta_at(self, t: float):
        """δ, δ̇, δ̈ at one time, in scalars (evaluated at every RK4 stage: no arrays)."""
        def ramp(x):  # quintic_ramp, with f = 0 before the ramp starts (also when ramp_time = 0)
            return quintic_ramp(x, self.ramp_time) if x >= 0 else (0.0, 0.0, 0.0)
        d = ramp(t - self.start)
        if self.stop is not None:
            d = tuple(a - b for a, b in zip(d, ramp(t - self.stop), strict=True))
        return tuple(self.offset * a for a in d)

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "JointOffset.evaluate")
        n = model.n_modules
        rows, ax = self._rows(n), AXES[self.axis]
        out = [np.zeros((n, 3)) for _ in range(3)]
        for arr, v in zip(out, self._delta_at(t), strict=True):
            arr[rows, ax] = v
        return JointMotion(*out)

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3) (see :meth:`eelsim.TravellingWave.angles`)."""
        t = np.asarray(times, dtype=float)
        out = np.zeros((t.size, model.n_modules, 3))
        out[:, self._rows(model.n_modules), AXES[self.axis]] = self._delta(t)[0][:, None]
        return out

    def primitive(self) -> Offset:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Offset(AXES[self.axis], self.offset, self.modules, self.start, self.ramp_time, self.stop)


@dataclass(frozen=True)
class AsymmetricWave:
    """The travelling wave of eq. (41)–(42) with unequal half-strokes:

    Q(s, t) = f(t) A e^{αs} (sin a + κ sin² a),  a = 2π(s/λ − t/T) + phase,

    peaking at A(1 + κ) e^{αs} on one side and −A(1 − κ) e^{αs} on the other; Θ_k = Q(X_{k+1}) − Q(X_k)
    on ``axis``. κ = 0 is :class:`~eelsim.TravellingWave`. Since sin² a = (1 − cos 2a)/2, it is that
    wave plus one of amplitude κA/2 at λ/2, T/2, plus the ramped static bend κA/2 f(t) e^{αs}: on the
    yaw axis, a turn. Fields as :class:`~eelsim.TravellingWave`, plus ``asymmetry`` κ ∈ [−1, 1].
    """

    amplitude: float = 0.2
    alpha: float = 0.8
    wavelength: float = 1.5
    period: float = 3.0
    ramp_time: float = 4.0
    axis: str = "yaw"
    phase: float = 0.0
    asymmetry: float = 0.0

    def __post_init__(self):
        set_wave_fields(self, "AsymmetricWave")
        object.__setattr__(self, "asymmetry", real_number("AsymmetricWave.asymmetry", self.asymmetry, low=-1.0,
                                                          high=1.0, why="beyond ±1 both half-strokes bend one way"))

    def _q(self, s, t):
        """Q, Q̇, Q̈ at abscissae s (1, m) and times t (N, 1): each (N, m)."""
        f, fd, fdd = ramp_series(t, self.ramp_time)
        check_envelope(self.amplitude * (1 + abs(self.asymmetry)), self.alpha, s[0], "gait")
        E = self.amplitude * np.exp(self.alpha * s)
        a = 2 * np.pi * (s / self.wavelength - t / self.period) + self.phase
        om, k = 2 * np.pi / self.period, self.asymmetry
        S, C = np.sin(a), np.cos(a)
        g = S + k * S**2
        gd = -om * (C + 2 * k * S * C)  # da/dt = −ω
        gdd = -om**2 * (S - 2 * k * (C**2 - S**2))
        return E * f * g, E * (fd * g + f * gd), E * (fdd * g + 2 * fd * gd + f * gdd)

    def _motion(self, times, model):
        X = model.joint_positions[None, :]
        t = np.asarray(times, dtype=float).reshape(-1, 1)
        out = []
        for q in self._q(X, t):
            arr = np.zeros((t.shape[0], model.n_modules, 3))
            arr[:, :, AXES[self.axis]] = q[:, 1:] - q[:, :-1]  # (42)
            out.append(arr)
        return out

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "AsymmetricWave.evaluate")
        return JointMotion(*(a[0] for a in self._motion([t], model)))

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3)."""
        return self._motion(times, model)[0]

    def primitive(self) -> Wave:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Wave(self.amplitude, self.alpha, self.wavelength, self.period, self.ramp_time, AXES[self.axis],
                    self.phase, self.asymmetry)


@dataclass(frozen=True)
class GaitSequence:
    """Motion laws one after another: ``steps`` = [(t_0 = 0, law_0), (t_1, law_1), …], t_i increasing.

    Law 0 holds until t_1; over [t_i, t_i + blend] law i takes over from law i−1 by the quintic
    weight g = f(t − t_i) (eq. 41's ramp, over ``blend``):
    Θ = (1 − g) Θ_{i−1} + g Θ_i, Θ̇ = … + ġ (Θ_i − Θ_{i−1}), Θ̈ = … + 2ġ (Θ̇_i − Θ̇_{i−1}) + g̈ (Θ_i − Θ_{i−1}),
    C² since ġ = g̈ = 0 at both ends. Every law is evaluated at the absolute time t (its own ramps
    and phases count from t = 0). ``blend`` [s] > 0 and ≤ every gap t_{i+1} − t_i (blends never overlap).
    """

    steps: tuple
    blend: float = 1.0

    def __post_init__(self):
        if not isinstance(self.steps, (tuple, list)) or not self.steps:
            raise ValueError(f"GaitSequence.steps: expected a non-empty sequence of (start, law) pairs, "
                             f"got {self.steps!r}")
        steps = []
        for i, step in enumerate(self.steps):
            if not isinstance(step, (tuple, list)) or len(step) != 2:
                raise ValueError(f"GaitSequence.steps[{i}]: expected a (start [s], motion law) pair, got {step!r}")
            start = real_number(f"GaitSequence.steps[{i}].start", step[0], low=0.0, high=lim.MAX_TIME, unit="s",
                                why=lim.REASONS["time"])
            if not callable(getattr(step[1], "evaluate", None)):
                raise TypeError(f"GaitSequence.steps[{i}]: expected a motion law with evaluate(t, model), got "
                                f"{type(step[1]).__name__}")
            steps.append((start, step[1]))
        if steps[0][0] != 0.0:
            raise ValueError(f"GaitSequence.steps[0].start: expected 0 (the first law holds from the start of the "
                             f"run), got {steps[0][0]!r}")
        blend = real_number("GaitSequence.blend", self.blend, low=0.0, strict=True, high=lim.MAX_TIME, unit="s",
                            why="a blend of 0 s would jump Θ (an impulse)")
        for i in range(1, len(steps)):
            gap = steps[i][0] - steps[i - 1][0]
            if gap < blend:
                raise ValueError(f"GaitSequence.steps[{i}].start: expected ≥ steps[{i - 1}].start + blend = "
                                 f"{steps[i - 1][0] + blend:g} s (blends must not overlap), got {steps[i][0]!r}")
        object.__setattr__(self, "steps", tuple(steps))
        object.__setattr__(self, "blend", blend)

    def _active(self, t: float) -> int:
        """Index i of the last law started at t (t ≥ t_i)."""
        return max(i for i, (s, _) in enumerate(self.steps) if i == 0 or t >= s)

    def evaluate(self, t: float, model) -> JointMotion:
        _check_time(t, "GaitSequence.evaluate")
        i = self._active(t)
        cur = self.steps[i][1].evaluate(t, model)
        if i == 0 or t >= self.steps[i][0] + self.blend:
            return JointMotion(*(np.array(a) for a in cur))
        g, gd, gdd = quintic_ramp(t - self.steps[i][0], self.blend)
        prev = self.steps[i - 1][1].evaluate(t, model)
        d0, d1 = cur.theta - prev.theta, cur.theta_dot - prev.theta_dot
        return JointMotion(prev.theta + g * d0,
                           prev.theta_dot + g * d1 + gd * d0,
                           prev.theta_ddot + g * (cur.theta_ddot - prev.theta_ddot) + 2 * gd * d1 + gdd * d0)

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3)."""
        t = np.asarray(times, dtype=float)
        out = np.zeros((t.size, model.n_modules, 3))
        idx = np.array([self._active(float(x)) for x in t], dtype=int)
        for i, (start, law) in enumerate(self.steps):
            sel = idx == i
            if not sel.any():
                continue
            cur = sample_angles(law, t[sel], model)
            blending = (t[sel] < start + self.blend) if i > 0 else np.zeros(sel.sum(), bool)
            if blending.any():
                g = ramp_series(t[sel][blending] - start, self.blend)[0][:, None, None]
                prev = sample_angles(self.steps[i - 1][1], t[sel][blending], model)
                cur[blending] = prev + g * (cur[blending] - prev)
            out[sel] = cur
        return out

    def primitive(self) -> Blend:
        """The compiled engine's record of this law (:mod:`eelsim.robot.primitives`)."""
        return Blend(tuple(s for s, _ in self.steps), self.blend, tuple(law for _, law in self.steps))
