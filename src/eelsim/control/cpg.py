"""A central pattern generator: a chain of coupled phase oscillators with amplitude dynamics
(Ijspeert, Crespi, Ryczko & Cabelguen, Science 2007; docs/control.md §3), tracked by a joint PD.

Oscillator i (module i) has a phase φ_i and an amplitude r_i:

    φ̇_i = 2π f + Σ_j w_ij r_j sin(φ_j − φ_i − Δφ_ij),      r̈_i = a (a/4 (R_i − r_i) − ṙ_i),

coupled to its neighbours j = i ± 1 with weight w and phase bias Δφ_{i,i−1} = +lag_i,
Δφ_{i,i+1} = −lag_i, so that at lock φ_{i+1} = φ_i − lag_i: lag > 0 makes the wave travel from the head
to the tail. The setpoint of the driven axis (yaw by default) is θ_i = r_i cos φ_i + δ, δ the turn
offset; its rate θ̇_i = ṙ_i cos φ_i − r_i sin φ_i φ̇_i feeds the PD's damping term.

Drive inputs (:class:`CPGDrive`, changeable between runs, e.g. by a reinforcement-learning agent):
frequency f [Hz], amplitudes R_i [rad], phase lags [rad] and the turn offset δ [rad].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.validation import real_array, real_number
from ..robot.gait import AXES, JointMotion, TravellingWave
from .base import Controller
from .primitives import Oscillators
from .tracking import Gains, _output, _Tuned, pd_law, to_output

__all__ = ["CPG", "CPGDrive"]


@dataclass(frozen=True)
class CPGDrive:
    """The CPG's drive inputs: frequency [Hz]; amplitude (n,) or scalar [rad]; phase_lag (n−1,) or
    scalar [rad] between module i and i+1; offset δ [rad] added to every setpoint."""

    frequency: float = 1.0 / 3.0
    amplitude: object = 0.1
    phase_lag: object = 0.5
    offset: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "frequency", real_number("CPG.frequency", self.frequency, low=0.0, high=100.0,
                                                          unit="Hz"))
        object.__setattr__(self, "offset", real_number("CPG.offset", self.offset, low=-1.0, high=1.0, unit="rad"))
        a = real_array("CPG.amplitude", self.amplitude, "a number or one amplitude per module [rad]")
        if a.ndim > 1 or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0):
            raise ValueError(f"CPG.amplitude: expected finite amplitudes within ±1 rad (one per module or one), "
                             f"got {self.amplitude!r}")
        lag = real_array("CPG.phase_lag", self.phase_lag, "a number or one lag per neighbouring pair [rad]")
        if lag.ndim > 1 or not np.all(np.isfinite(lag)) or np.any(np.abs(lag) > 2 * np.pi):
            raise ValueError(f"CPG.phase_lag: expected finite lags within ±2π rad, got {self.phase_lag!r}")
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "phase_lag", lag)

    def amplitudes(self, n: int) -> np.ndarray:
        return _per(self.amplitude, n, "CPG.amplitude")

    def lags(self, n: int) -> np.ndarray:
        return _per(self.phase_lag, max(n - 1, 0), "CPG.phase_lag")


def _per(a, size, name):
    if a.ndim == 0:
        return np.full(size, float(a))
    if a.shape != (size,):
        raise ValueError(f"{name}: expected one value or {size} values, got {a.shape[0]}")
    return a


class CPG(_Tuned, Controller):
    """Coupled phase oscillators producing the setpoints, tracked by a joint PD (see the module docstring).

    Parameters
    ----------
    drive : CPGDrive (frequency, amplitude, phase_lag, offset).
    coupling : w [rad/s per rad of amplitude] (default 10): the pull towards the phase lags.
    convergence : a [1/s] of the amplitude dynamics (default 4: a double pole at −a/2, so r reaches 91 % of
                  R at 2 s and 98 % at 2.9 s from rest).
    kp, kd : the PD gains (as :class:`eelsim.control.PD`).
    axis : "yaw" (default), "pitch" or "roll": the axis the setpoints drive.
    output : "joint" or "motor" (as PD).

    phase : φ_1 at the start [rad] (default 0); :meth:`from_gait` starts it on the gait's own phase.

    The internal state is [φ (n), r (n), ṙ (n)]; it starts phase-locked (φ_i = phase − Σ lags) at
    r = ṙ = 0, so the swim starts from rest and the amplitude grows by the amplitude dynamics.
    """

    def __init__(self, drive: CPGDrive | None = None, *, coupling: float = 10.0, convergence: float = 4.0,
                 kp=20.0, kd=0.5, axis: str = "yaw", output: str = "joint", phase: float = 0.0):
        self.drive = CPGDrive() if drive is None else drive
        if not isinstance(self.drive, CPGDrive):
            raise TypeError(f"CPG.drive: expected a CPGDrive, got {type(drive).__name__}")
        self.coupling = real_number("CPG.coupling", coupling, low=0.0, high=1e4, unit="rad/s")
        self.convergence = real_number("CPG.convergence", convergence, low=0.0, strict=True, high=1e3, unit="1/s")
        if axis not in AXES:
            raise ValueError(f"CPG.axis: expected one of {list(AXES)}, got {axis!r}")
        self.axis, self.output = axis, _output("CPG", output)
        self.phase = real_number("CPG.phase", phase, low=-2 * np.pi, high=2 * np.pi, unit="rad")
        self.gains = Gains("CPG", kp, kd)

    @classmethod
    def from_gait(cls, gait: TravellingWave, model, **options) -> CPG:
        """The CPG whose locked, converged output is ``gait``'s steady wave on ``model`` (its ramp
        aside): each module's angle Q(X_{k+1}) − Q(X_k) is one sinusoid of amplitude |c_k| and phase
        arg c_k, c_k = A (e^{(α + 2πi/λ) X_{k+1}} − e^{(α + 2πi/λ) X_k}) e^{i·phase}. The oscillators
        start on the gait's phase (``phase`` = π/2 − arg c_1), so once the amplitudes have grown the
        setpoints are the gait's angles at the same times."""
        if not isinstance(gait, TravellingWave):
            raise TypeError(f"CPG.from_gait: expected a TravellingWave, got {type(gait).__name__}")
        X = np.asarray(model.joint_positions, dtype=float)
        z = gait.amplitude * np.exp((gait.alpha + 2j * np.pi / gait.wavelength) * X + 1j * gait.phase)
        c = z[1:] - z[:-1]
        lags = np.angle(c[1:] / c[:-1])
        # Θ_k = |c_k| sin(arg c_k − ωt) = |c_k| cos(ωt + π/2 − arg c_k): oscillator 1 starts at π/2 − arg c_1
        options.setdefault("phase", float(np.angle(1j * np.conj(c[0]))))
        return cls(CPGDrive(1.0 / gait.period, np.abs(c), lags, 0.0), axis=gait.axis, **options)

    def state_size(self, model) -> int:
        return 3 * model.n_modules

    def initial_controller_state(self, model, t0, head_state=None):
        n = model.n_modules
        lags = self.drive.lags(n)
        y = np.zeros(3 * n)
        y[0] = self.phase
        y[1:n] = self.phase - np.cumsum(lags)
        return y

    @staticmethod
    def _parts(c, n):
        """φ, r, ṙ (n,) of the internal state c (3n,)."""
        return c[:n], c[n:2 * n], c[2 * n:]

    def phase_rates(self, phi, r, n):
        """φ̇ (n,) of the chain."""
        lags = self.drive.lags(n)
        dphi = np.full(n, 2 * np.pi * self.drive.frequency)
        w = self.coupling
        # from the head-side neighbour j = i−1: Δφ_{i,i−1} = +lag; from the tail side j = i+1: −lag
        dphi[1:] += w * r[:-1] * np.sin(phi[:-1] - phi[1:] - lags)
        dphi[:-1] += w * r[1:] * np.sin(phi[1:] - phi[:-1] + lags)
        return dphi

    def controller_rate(self, t, state):
        n = state.model.n_modules
        phi, r, rd = self._parts(state.controller, n)
        a = self.convergence
        R = self.drive.amplitudes(n)
        return np.concatenate([self.phase_rates(phi, r, n), rd, a * (a / 4 * (R - r) - rd)])

    def reference(self, t, state, model):
        n = model.n_modules
        phi, r, rd = self._parts(self.initial_controller_state(model, t) if state is None else state.controller, n)
        dphi = self.phase_rates(phi, r, n)
        out = [np.zeros((n, 3)) for _ in range(3)]
        ax = AXES[self.axis]
        offset = self.drive.offset + (0.0 if state is None else state.turn_offset)
        out[0][:, ax] = r * np.cos(phi) + offset
        out[1][:, ax] = rd * np.cos(phi) - r * np.sin(phi) * dphi
        return JointMotion(*out)  # Θ̈_ref is not used by the PD (left zero)

    def torques(self, t, state):
        kp, kd = self.gains(state.model.n_modules)
        return to_output(self.output, pd_law(kp, kd, self.reference(t, state, state.model), state), state, t)

    def primitive(self) -> Oscillators:
        """The compiled loop's record of this controller (:mod:`eelsim.control.primitives`)."""
        return Oscillators(self.drive, self.coupling, self.convergence, AXES[self.axis], self.gains, self.output)

    def __repr__(self):
        d = self.drive
        return f"CPG(frequency={d.frequency:g} Hz, offset={d.offset:g}, output={self.output!r})"
