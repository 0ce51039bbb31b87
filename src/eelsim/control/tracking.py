"""Tracking controllers of a motion law: joint PD and computed torque; the turn offset (docs/control.md §2).

Both track Θ_ref(t) of any motion law (the paper's :class:`~eelsim.TravellingWave`, a
:class:`TurnBias`, a :class:`~eelsim.SampledGait`, …) plus the turn offset δ a steering controller
asks for (added to every module's yaw ψ). With ``output="motor"`` the joint torque is mapped to the
motors (PD: Γ = H^{−T} τ, the statics of the legs; computed torque: the inverse dynamics' Γ, rotors
and friction included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.validation import real_array, real_number
from ..dynamics.passes import inverse_dynamics
from ..mechanism.actuation import joint_actuation
from ..robot.gait import AXES, JointMotion, quintic_ramp, sample_angles
from ..robot.manoeuvres import OFFSET_BOUNDS, ramp_series
from ..robot.primitives import Offset, Sum
from .base import OUTPUTS, Controller, gains
from .primitives import Tracking

__all__ = ["PD", "ComputedTorque", "TurnBias", "offset_reference", "Gains", "pd_law", "to_output", "MotorCommand"]

_YAW = AXES["yaw"]


def _law(name, gait):
    if not callable(getattr(gait, "evaluate", None)):
        raise TypeError(f"{name}.gait: expected a motion law with evaluate(t, model) (e.g. TravellingWave), "
                        f"got {type(gait).__name__}")
    return gait


def _output(name, output):
    if output not in OUTPUTS:
        raise ValueError(f"{name}.output: expected one of {list(OUTPUTS)}, got {output!r}")
    return output


class _Tuned:
    """``kp`` and ``kd`` as properties over one :class:`Gains` (so both backends read the same values)."""

    @property
    def kp(self):
        return self.gains.kp

    @kp.setter
    def kp(self, value):
        self.gains = Gains(type(self).__name__, value, self.gains.kd)

    @property
    def kd(self):
        return self.gains.kd

    @kd.setter
    def kd(self, value):
        self.gains = Gains(type(self).__name__, self.gains.kp, value)


class Gains:
    """K_p, K_d of a controller, validated once and broadcast to (n, 3) per model size."""

    def __init__(self, owner: str, kp, kd):
        self.owner, self.kp, self.kd = owner, kp, kd
        for name, v in (("kp", kp), ("kd", kd)):
            gains(f"{owner}.{name}", v, len(v) if np.ndim(v) == 2 else 1)
        self._by_n: dict = {}

    def __call__(self, n: int):
        g = self._by_n.get(n)
        if g is None:
            g = self._by_n[n] = (gains(f"{self.owner}.kp", self.kp, n), gains(f"{self.owner}.kd", self.kd, n))
        return g


def pd_law(kp, kd, ref: JointMotion, state) -> np.ndarray:
    """K_p (Θ_ref − Θ) + K_d (Θ̇_ref − Θ̇), (n, 3)."""
    return kp * (ref.theta - state.theta) + kd * (ref.theta_dot - state.theta_dot)


class MotorCommand(np.ndarray):
    """Motor torques Γ (n, 3) a built-in controller computed from a τ_Θ, which they carry as ``joint``: the
    legs' statics Γ = H^{−T} τ_Θ, or a computed torque's inverse dynamics. Where the motors have no rotor
    inertia or friction and apply Γ unchanged, Hᵀ Γ is τ_Θ, and the simulation applies τ_Θ itself, without
    the round trip's rounding (docs/control.md §6)."""

    joint: np.ndarray | None

    def __new__(cls, gamma, joint):
        obj = np.asarray(gamma, dtype=float).view(cls)
        obj.joint = np.array(joint, dtype=float)
        return obj

    def __array_finalize__(self, obj):
        self.joint = None  # an array computed from this one (a slice, a product) holds no τ_Θ


def to_output(output: str, tau, state, t) -> np.ndarray:
    """τ_Θ as the controller's output: itself, or the motor torques Γ = H^{−T} τ_Θ of the legs' statics
    (a :class:`MotorCommand`, which keeps τ_Θ)."""
    if output == "joint":
        return tau
    act = state.actuation()
    if act is None:
        act = joint_actuation(state.model.modules, state.theta, state.theta_dot, time=t)
    return MotorCommand(act.static_motor_torques(tau), tau)


def offset_reference(ref: JointMotion, offset: float) -> JointMotion:
    """Θ_ref with δ added to every module's yaw (δ constant over the step: its rate is the steering
    controller's business, which is slow by design)."""
    if offset == 0.0:
        return ref
    th = np.array(ref.theta)
    th[:, _YAW] += offset
    return JointMotion(th, ref.theta_dot, ref.theta_ddot)


class PD(_Tuned, Controller):
    """Joint PD tracking without a model: τ_Θ = K_p (Θ_ref − Θ) + K_d (Θ̇_ref − Θ̇) + K_v Θ̇_ref.

    Parameters
    ----------
    gait : motion law tracked.
    kp [N m/rad], kd [N m s/rad] : a number, per axis (3,) or per module (n, 3), ≥ 0.
    output : "joint" (default) or "motor" (Γ = H^{−T} τ_Θ through the legs' statics).
    kv [N m s/rad] : velocity feed-forward, a number or per axis (3,), ≥ 0 (default 0): cancels a viscous
        load K_v Θ̇ on the joints (friction, the fluid's damping) without waiting for a tracking error.
    """

    def __init__(self, gait, kp=20.0, kd=0.5, *, output: str = "joint", kv=0.0):
        self.gait = _law("PD", gait)
        self.output = _output("PD", output)
        self.gains = Gains("PD", kp, kd)
        kv = real_array("PD.kv", kv, "a number or 3 per-axis values [N m s/rad]")
        if kv.shape not in ((), (3,)) or not np.all(np.isfinite(kv)) or np.any(kv < 0) or np.any(kv > 1e9):
            raise ValueError(f"PD.kv: expected a number or 3 per-axis values, finite, ≥ 0 and ≤ 1e9, got {kv!r}")
        self.kv = np.broadcast_to(kv, (3,)).copy() if np.any(kv) else None

    def reference(self, t, state, model):
        ref = self.gait.evaluate(t, model)
        return ref if state is None else offset_reference(ref, state.turn_offset)

    def torques(self, t, state):
        kp, kd = self.gains(state.model.n_modules)
        ref = self.reference(t, state, state.model)
        tau = pd_law(kp, kd, ref, state)
        if self.kv is not None:  # the velocity feed-forward
            tau = tau + self.kv * ref.theta_dot
        return to_output(self.output, tau, state, t)

    def primitive(self) -> Tracking:
        """The compiled loop's record of this controller (:mod:`eelsim.control.primitives`)."""
        return Tracking(False, self.gait, self.gains, self.output, kv=np.zeros(3) if self.kv is None else self.kv)

    def __repr__(self):
        return f"PD(kp={self.kp!r}, kd={self.kd!r}, output={self.output!r})"


class ComputedTorque(_Tuned, Controller):
    """Inverse-dynamics feedforward plus PD: Θ̈_cmd = Θ̈_ref + K_p (Θ_ref − Θ) + K_d (Θ̇_ref − Θ̇), and the
    torques the model needs for Θ̈_cmd at the current state (free head included).

    Parameters
    ----------
    gait : motion law tracked.
    kp [1/s²], kd [1/s] : a number, per axis (3,) or per module (n, 3), ≥ 0.
    output : "joint" (τ_Θ = the inverse dynamics' generalized forces) or "motor" (its Γ).
    model : the controller's model of the robot (default: the simulated one; give another to study
            model error).
    """

    def __init__(self, gait, kp=100.0, kd=20.0, *, output: str = "joint", model=None):
        self.gait = _law("ComputedTorque", gait)
        self.output = _output("ComputedTorque", output)
        if model is not None and not (hasattr(model, "n_modules") and hasattr(model, "inertia_total")):
            raise TypeError(f"ComputedTorque.model: expected an EelModel or None, got {type(model).__name__}")
        self.model = model
        self.gains = Gains("ComputedTorque", kp, kd)

    def reference(self, t, state, model):
        ref = self.gait.evaluate(t, model)
        return ref if state is None else offset_reference(ref, state.turn_offset)

    def torques(self, t, state):
        model = state.model if self.model is None else self.model
        n = model.n_modules
        if n != state.model.n_modules:
            raise ValueError(f"ComputedTorque.model: {n} modules, the simulated robot has {state.model.n_modules}")
        ref = self.reference(t, state, model)
        kp, kd = self.gains(n)
        acc = ref.theta_ddot + pd_law(kp, kd, ref, state)
        motors = self.output == "motor"
        if state.inverse is not None and model is state.model:
            res = state.inverse(model, state.head_twist, state.theta, state.theta_dot, acc, t, motors)
        else:
            res = inverse_dynamics(model, state.head_twist, state.theta, state.theta_dot, acc, time=t, check=False,
                                   motors=motors, head_orientation=state.head_orientation)  # gravity needs it
        if self.output == "joint":
            return np.array(res.generalized_forces)
        return MotorCommand(res.motor_torques, res.generalized_forces)

    def primitive(self) -> Tracking:
        """The compiled loop's record of this controller (:mod:`eelsim.control.primitives`)."""
        return Tracking(True, self.gait, self.gains, self.output, self.model)

    def __repr__(self):
        return f"ComputedTorque(kp={self.kp!r}, kd={self.kd!r}, output={self.output!r})"


@dataclass(frozen=True)
class TurnBias:
    """A motion law plus a yaw bias δ(t) = offset · f(t) on every module (f: the quintic ramp over
    ``ramp_time`` starting at ``start``), with analytic rates. A gait: usable prescribed or tracked.

    offset [rad] (positive turns the robot clockwise seen from +z_w; docs/control.md §2);
    start, ramp_time [s] (default: from t = 0 over 4 s, the paper's ramp).
    """

    gait: object
    offset: float = 0.0
    start: float = 0.0
    ramp_time: float = 4.0

    def __post_init__(self):
        _law("TurnBias", self.gait)
        object.__setattr__(self, "offset", real_number("TurnBias.offset", self.offset, low=-1.0, high=1.0,
                                                       unit="rad"))
        low, high, unit, why = OFFSET_BOUNDS["start"]  # TurnBias(g, δ) is GaitSum((g, JointOffset("yaw", δ)))
        object.__setattr__(self, "start", real_number("TurnBias.start", self.start, low=low, high=high, unit=unit,
                                                      why=why))
        object.__setattr__(self, "ramp_time", real_number("TurnBias.ramp_time", self.ramp_time, low=0.0,
                                                          high=1e6, unit="s"))

    def evaluate(self, t, model) -> JointMotion:
        m = self.gait.evaluate(t, model)
        f, fd, fdd = quintic_ramp(t - self.start, self.ramp_time) if t >= self.start else (0.0, 0.0, 0.0)
        out = [np.array(a) for a in m]
        for arr, v in zip(out, (f, fd, fdd), strict=True):
            arr[:, _YAW] += self.offset * v
        return JointMotion(*out)

    def angles(self, times, model) -> np.ndarray:
        """Θ at many times at once, (N, n, 3) (as :meth:`evaluate`'s Θ)."""
        t = np.asarray(times, dtype=float)
        out = np.array(sample_angles(self.gait, t, model))
        out[:, :, _YAW] += self.offset * ramp_series(t - self.start, self.ramp_time)[0][:, None]
        return out

    def primitive(self) -> Sum:
        """The compiled engine's record: the gait plus a yaw offset on every module (bit for bit the same
        sums as :meth:`evaluate`; :mod:`eelsim.robot.primitives`)."""
        return Sum((self.gait, Offset(_YAW, self.offset, None, self.start, self.ramp_time, None)))
