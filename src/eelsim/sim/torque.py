"""Torque-driven swimming, the reference integrator (docs/control.md §6).

The state is y = [p_0 (3), q_0 (4), ν (6), Θ (3n), Θ̇ (3n), c (m), E_d (d)]: the head state of
:mod:`eelsim.sim.state`, the joints, the controller's internal state and, with joint stops (d = 1), the
energy their dampers have dissipated. Each RK4 stage asks the controller for its torques, passes them
through the actuators (limits, passive modules, stops) and runs the forward dynamics
(:func:`eelsim.dynamics.forward.articulated_body`) for V̇_0 and Θ̈:

    ẏ = [state_rate(head, V̇_0), Θ̇, Θ̈, ċ, Σ c(p) ṗ²].

Steps are at t0 + (start_step + i)·dt as for a prescribed swim, so a run continued from
``result.final_state`` (which is the whole y here) is bit-identical to one long run.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..control.actuators import Actuators, stops_of
from ..control.base import ControlState, check_output
from ..core.rotations import quat_to_matrix
from ..dynamics.forward import articulated_body
from ..dynamics.kinematics import body_poses
from ..dynamics.passes import inverse_dynamics, motor_terms
from ..errors import SimulationDivergedError
from ..mechanism.actuation import joint_actuation
from ..mechanism.geometry import geometry_arrays
from .options import check_model, plan_run
from .progress import progress_callback
from .resources import sample_bytes
from .results import SimulationResult
from .rk4 import rk4
from .state import MAX_JOINT_RATE, ORIENTATION, POSITION, STATE_SIZE, TWIST, check_state, state_rate

__all__ = ["TorqueSystem", "simulate_torque", "assemble", "run_info", "keep_partial", "MAX_JOINT_RATE"]


def reference_actuation(model, theta, theta_dot, time):
    return joint_actuation(model.modules, theta, theta_dot, time=time)


def reference_inverse(model, head_twist, theta, theta_dot, theta_ddot, time, motors, head_orientation=None):
    return inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, time=time, check=False, motors=motors,
                            head_orientation=head_orientation)


def reference_motors(model, theta, theta_dot, theta_ddot, moments, time):
    return motor_terms(model, theta, theta_dot, theta_ddot, moments, time)


def reference_forward(model, head_twist, theta, theta_dot, tau, motor_torques, time, actuation, head_orientation=None):
    return articulated_body(model, head_twist, theta, theta_dot, tau, motor_torques, time=time, actuation=actuation,
                            head_orientation=head_orientation)


@dataclass(frozen=True, eq=False)
class TorqueSystem:
    """A model, a controller and its actuators: the right-hand side of the torque-driven swim.

    ``forward(model, ν, Θ, Θ̇, τ, Γ, t, actuation, q_0)``, ``actuation(model, Θ, Θ̇, t)``,
    ``inverse(model, ν, Θ, Θ̇, Θ̈, t, motors, q_0)`` (q_0 the head quaternion, for gravity: docs/model.md
    §21), ``motors(model, Θ, Θ̇, Θ̈, n, t)`` (q, q̇, q̈, Γ) and
    ``rate(head, V̇_0)`` are the backend's forward dynamics, legs, inverse dynamics, motor terms and
    head-state rate (the reference's by default; :mod:`eelsim.fast` passes its compiled ones);
    ``loop(system, plan, y, tick)``, when given, runs the whole RK4 loop (compiled, for the built-in
    controllers it supports) and returns the SimulationResult (:func:`assemble`), or None to fall back
    to the Python loop.
    """

    model: object
    controller: object
    actuators: Actuators
    n: int
    m: int
    forward: object = reference_forward
    actuation: object = reference_actuation
    inverse: object = reference_inverse
    motors: object = reference_motors
    rate: object = state_rate
    backend: str = "reference"
    loop: object = None

    @classmethod
    def build(cls, model, controller, actuators=None, *, forward=reference_forward, actuation=reference_actuation,
              inverse=reference_inverse, motors=reference_motors, rate=state_rate, backend="reference", loop=None):
        check_model(model)
        if actuators is None:
            actuators = Actuators()
        if not isinstance(actuators, Actuators):
            raise TypeError(f"actuators: expected an eelsim.control.Actuators, got {type(actuators).__name__}")
        if getattr(controller, "output", None) not in ("joint", "motor"):
            raise ValueError(f"{type(controller).__name__}.output: expected 'joint' or 'motor', got "
                             f"{getattr(controller, 'output', None)!r}")
        if controller.output == "motor" and not model.modules:
            raise ValueError(f"{type(controller).__name__}: output 'motor' needs the legs' geometry "
                             "(robot.leg_length); use output='joint'")
        if actuators.passive is not None:
            actuators.passive.mask(model.n_modules)  # refuses a module that does not exist
        m = int(controller.state_size(model))
        system = cls(model, controller, actuators, model.n_modules, m, forward, actuation, inverse, motors, rate,
                     backend, loop)
        system.stops  # noqa: B018 — refuses stops that do not fit the model before any step (and keeps them)
        return system

    @cached_property
    def lean(self) -> bool:
        """No motor has rotor inertia or friction (then Γ⁰ = 0, M_r = 0 and τ_Θ = Hᵀ Γ)."""
        if not self.model.modules:
            return True
        g = geometry_arrays(self.model.modules, self.n)
        return not (np.any(g.Ia) or np.any(g.Fv) or np.any(g.Fs))

    @cached_property
    def stops(self):
        """The joint stops (control.actuators.Stops), or None."""
        return stops_of(self.model, self.actuators.stops)

    def joint_extra(self, theta, theta_dot, p=None):
        """τ_Θ acting on the joints besides the actuators: the passive springs and the stops (p: their
        penetration at ``theta``, computed unless given), or None."""
        passive = self.actuators.passive_torques(theta, theta_dot)
        if p is None and self.stops is not None:
            p = self.stops.penetration(theta)
        if p is None or not np.any(p):  # off the stops: as without them
            return passive
        stop = self.stops.torques(theta, theta_dot, p)
        return stop if passive is None else passive + stop

    @property
    def d(self) -> int:
        """1 with joint stops (y ends with the energy their dampers dissipated), else 0."""
        return 0 if self.stops is None else 1

    @property
    def size(self) -> int:
        return STATE_SIZE + 6 * self.n + self.m + self.d

    def split(self, y):
        """Read-only views (head, Θ, Θ̇, controller) of y: a controller cannot write the integrator's state."""
        n, s, c = self.n, STATE_SIZE, STATE_SIZE + 6 * self.n
        parts = y[:s], y[s:s + 3 * n].reshape(n, 3), y[s + 3 * n:c].reshape(n, 3), y[c:c + self.m]
        for p in parts:
            p.flags.writeable = False
        return parts

    def evaluate(self, t, y, record=False, legs_check=False):
        """ẏ at (t, y); with ``record`` also the sample's quantities (a dict). ``legs_check``: evaluate the
        legs even for a joint-output controller (raises WorkspaceError when a leg cannot reach Θ)."""
        ctrl, act, model = self.controller, self.actuators, self.model
        head, th, thd, c = self.split(y)
        cache = []

        def legs():  # once per state, shared by the controller, the limits and the dynamics
            if not cache:
                cache.append(self.actuation(model, th, thd, t))
            return cache[0]

        inverse, quat = self.inverse, head[ORIENTATION]
        if model.gravity != 0.0:  # the controller's inverse dynamics sees the head's attitude too

            def inverse(m, nu, theta, theta_dot, theta_ddot, time, motors):
                return self.inverse(m, nu, theta, theta_dot, theta_ddot, time, motors, quat)

        st = ControlState(model, head[POSITION], head[ORIENTATION], head[TWIST], th, thd, c,
                          legs=legs if model.modules else None, inverse=inverse)
        raw = ctrl.torques(t, st)
        cmd = check_output(ctrl, t, raw, self.n)
        motor = ctrl.output == "motor"
        lg = legs() if (motor or legs_check) and model.modules else None
        applied = act.apply(cmd, lg.q_dot if motor else thd)
        p = None if self.stops is None else self.stops.penetration(th)  # once per stage: forces and dissipation
        passive = self.joint_extra(th, thd, p)  # the springs and the stops
        if motor:
            tau, gamma = self._delivered(t, raw, cmd, applied, passive)
            fwd = self.forward(model, head[TWIST], th, thd, tau, gamma, t, lg, quat)
            fwd.motor_torques = applied
        else:
            fwd = self.forward(model, head[TWIST], th, thd, applied if passive is None else applied + passive, None, t,
                               None, quat)
        dc = np.zeros(0)
        if self.m:
            dc = np.asarray(ctrl.controller_rate(t, st), dtype=float)
            if dc.shape != (self.m,) or not np.all(np.isfinite(dc)):
                raise ValueError(f"{type(ctrl).__name__}.controller_rate at t = {t:.6g} s: expected {self.m} finite "
                                 f"values, got shape {dc.shape}" + ("" if dc.shape != (self.m,) else " with non-finite"
                                                                     " entries"))
        parts = [self.rate(head, fwd.head_acceleration), thd.ravel(), fwd.theta_ddot.ravel(), dc]
        if self.d:  # the stops' dampers' power, integrated: the energy they dissipated (analysis.energy)
            parts.append([self.stops.dissipation(th, thd, p)])
        dy = np.concatenate(parts)
        if not record:
            return dy, None
        ref = ctrl.reference(t, st, model)  # Θ_ref copied, as the torques are (control.base.check_output)
        rec = dict(fwd=fwd, commanded=cmd, applied=applied, reference=None if ref is None else np.array(ref.theta,
                                                                                                       dtype=float))
        return dy, rec

    def _delivered(self, t, raw, cmd, applied, passive):
        """(τ_Θ, Γ) for the forward dynamics of a motor-output stage: the modules whose motors apply a built-in
        controller's command unchanged take the τ_Θ it was computed from (control.tracking.MotorCommand: Hᵀ Γ
        exactly, without the round trip's rounding, when no motor has rotor inertia or friction), the others
        Hᵀ Γ; as the compiled loop does (docs/control.md §6)."""
        held = getattr(raw, "joint", None)
        if held is None or not self.lean:
            return passive, applied
        held = check_output(self.controller, t, held, self.n, "torques(...).joint")
        keep = np.all(applied == cmd, axis=1)
        if self.actuators.passive is not None:
            keep &= ~self.actuators.passive.mask(self.n)
        tau = np.zeros((self.n, 3)) if passive is None else np.array(passive, dtype=float)
        tau[keep] += held[keep]
        return tau, np.where(keep[:, None], 0.0, applied)

    def check(self, t, y):
        """SimulationDivergedError if the head or the joints blow up (time and quantity named)."""
        head, th, thd, c = self.split(y)
        check_state(t, head)
        dissipated = y[self.size - self.d:]
        for name, a in (("theta", th), ("theta_dot", thd), ("controller_state", c), ("stop_dissipation", dissipated)):
            if not np.all(np.isfinite(a)):
                raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s: {name} is not finite",
                                              time=t, quantity=name)
        rate = float(np.max(np.abs(thd))) if self.n else 0.0
        if rate > MAX_JOINT_RATE:
            j = int(np.argmax(np.abs(thd).max(axis=1)))
            raise SimulationDivergedError(f"simulation diverged at t = {t:.6g} s: |theta_dot| of module {j + 1} = "
                                          f"{rate:.3g} rad/s exceeds {MAX_JOINT_RATE:g}", time=t,
                                          quantity="theta_dot", value=rate)

    def initial(self, t0, initial_state=None, initial_theta=None, initial_theta_dot=None) -> np.ndarray:
        """The full y at t0: the head's (13,) or the whole state from ``initial_state``; Θ, Θ̇ from the
        arguments, else the controller's reference at t0, else zero; the controller's initial state."""
        from .options import initial_state as head_state

        n = self.n
        y = np.asarray(initial_state, dtype=float) if initial_state is not None else None
        if y is not None and y.shape == (self.size,) and self.size != STATE_SIZE:
            if initial_theta is not None or initial_theta_dot is not None:
                raise ValueError("initial_theta, initial_theta_dot: not with a full initial_state (it holds Θ, Θ̇)")
            out = y.copy()
            out[:STATE_SIZE] = head_state(y[:STATE_SIZE])
            if not np.all(np.isfinite(out)):
                raise ValueError("initial_state: expected finite values")
            return out
        if y is not None and y.shape != (STATE_SIZE,):
            raise ValueError(f"initial_state: expected the head state (13 values) or the whole torque-driven state "
                             f"({self.size} = 13 + 6n + {self.m} + {self.d}: head, Θ, Θ̇, controller, the stops' "
                             f"dissipated energy), got shape {y.shape}")
        head = head_state(initial_state)
        ref = self.controller.reference(t0, None, self.model)
        th = _joint("initial_theta", initial_theta, n, None if ref is None else ref.theta)
        thd = _joint("initial_theta_dot", initial_theta_dot, n, None if ref is None else ref.theta_dot)
        c = np.asarray(self.controller.initial_controller_state(self.model, t0, head), dtype=float)
        if c.shape != (self.m,) or not np.all(np.isfinite(c)):
            raise ValueError(f"{type(self.controller).__name__}.initial_controller_state: expected {self.m} finite "
                             f"values, got shape {c.shape}")
        return np.concatenate([head, th.ravel(), thd.ravel(), c, np.zeros(self.d)])


def _joint(name, value, n, default):
    if value is None:
        return np.zeros((n, 3)) if default is None else np.array(default, dtype=float)
    a = np.asarray(value, dtype=float)
    if a.shape != (n, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values of shape ({n}, 3), got shape {a.shape}")
    return a.copy()


def simulate_torque(model, controller, duration=20.0, dt=5e-3, *, record_every=1, initial_state=None, t0=0.0,
                    progress=False, start_step=0, actuators=None, initial_theta=None,
                    initial_theta_dot=None, backend=None) -> SimulationResult:
    """:func:`eelsim.simulate` with a controller (RK4), on the reference path, or on the backend whose
    forward dynamics and legs ``backend`` = dict(forward=…, actuation=…, backend=name) gives."""
    system = TorqueSystem.build(model, controller, actuators, **(backend or {}))
    n, m = system.n, system.m
    extra = 8 * (5 * 3 * n + m + 2)  # joint_torques, commanded, tracking error, stops, controller state, E_d
    plan = plan_run(duration, dt, record_every=record_every, t0=t0, start_step=start_step,
                    sample_bytes=sample_bytes(n, bool(model.modules)) + extra)
    t_start = plan.t0 + plan.start_step * plan.dt
    y = system.initial(t_start, initial_state, initial_theta, initial_theta_dot)
    bar, tick = progress_callback(progress, plan.nsteps * plan.dt)
    loop = "python"
    try:
        result = None if system.loop is None else system.loop(system, plan, y, tick)
        if result is not None:
            loop = "compiled"
        else:  # a controller the compiled loop does not run
            result = _assemble(system, _rk4(system, plan, y, tick))
    except Exception as exc:
        part = getattr(exc, "result", None)
        if part is not None:  # the samples before the failing step (keep_partial); a compiled loop's says so
            part.info.update(run_info(system, plan, part.info.get("loop", loop)))
        raise
    finally:
        if bar is not None:
            bar.close()
    result.info.update(run_info(system, plan, loop))
    return result


def keep_partial(exc: BaseException, build) -> None:
    """Give the failure ``exc`` of a swim the samples recorded before its failing step: ``exc.result``, the
    SimulationResult ``build()`` makes, when there is at least one (docs/control.md §6). A failure to build it
    (it should not happen: those samples passed) leaves the error as it is."""
    if not isinstance(exc, Exception) or getattr(exc, "result", None) is not None:
        return
    try:
        part = build()
    except Exception:  # noqa: BLE001 — the swim's own error is what the user must see
        return
    if part is not None:
        exc.result = part


def run_info(system, plan, loop: str) -> dict:
    """The ``info`` of a torque-driven result: the integration, the model's fingerprint, the controller and
    which loop ran it ("compiled" or "python")."""
    c = system.controller
    return dict(method="rk4", dt=plan.dt, backend=system.backend, record_every=plan.record_every,
                model_fingerprint=system.model.fingerprint, driver="controller", controller=repr(c),
                control_output=c.output, controller_state_size=system.m, loop=loop,
                stop_ranges=stop_ranges(system.stops))


def stop_ranges(stops):
    """The joint stops' [lo, hi] per module and axis, (n, 3, 2) as nested lists (what a result's info and its
    file keep, so its energy books can be redone), or None without stops."""
    return None if stops is None else stops.ranges().tolist()


def _rk4(system, plan, y, tick):
    """RK4 (:func:`eelsim.sim.rk4.rk4`) of the torque-driven state; the legs are checked at stage 1. A failure
    carries the samples before its step (:func:`keep_partial`)."""
    out = []
    try:
        return rk4(plan, y, lambda t, y, record: system.evaluate(t, y, record=record, legs_check=True),
                   lambda t, y: system.evaluate(t, y)[0], system.check, tick, out)
    except Exception as exc:
        keep_partial(exc, lambda: _assemble(system, out) if out else None)
        raise


def _assemble(system, records) -> SimulationResult:
    model, n = system.model, system.n
    t = np.array([r[0] for r in records])
    Y = np.array([r[1] for r in records])
    th, thd = Y[:, STATE_SIZE:STATE_SIZE + 3 * n].reshape(-1, n, 3), Y[:, STATE_SIZE + 3 * n:STATE_SIZE + 6 * n]
    samples = [r[2] for r in records]
    fwd = [s["fwd"] for s in samples]
    stack = lambda name: np.array([getattr(f, name) for f in fwd])  # noqa: E731
    fields = {name: stack(name) for name in ("head_acceleration", "theta_ddot", "wrenches", "fluid_wrenches",
                                             "body_twists", "generalized_forces")}
    if model.modules:
        per = []
        for ti, a, b, f in zip(t, th, thd.reshape(-1, n, 3), fwd, strict=True):
            if f.motor_torques is not None:
                per.append((f.motor_angles, f.motor_rates, f.motor_accelerations, f.motor_torques))
            else:  # a joint-output controller: the motor torques that deliver its τ_Θ
                per.append(system.motors(model, a, b, f.theta_ddot, f.wrenches[:, 3:], ti))
        for i, name in enumerate(("motor_angles", "motor_rates", "motor_accelerations", "motor_torques")):
            fields[name] = np.array([p[i] for p in per])
    refs = [s["reference"] for s in samples]
    reference = None if refs[0] is None else np.array(refs)
    return assemble(model, t, Y, fields, np.array([s["commanded"] for s in samples]),
                    np.array([s["applied"] for s in samples]), reference, stops=system.stops)


def assemble(model, t, Y, fields, commanded, applied, reference=None, poses=None, stops=None) -> SimulationResult:
    """The SimulationResult of N samples: times t (N,), states Y (N, 13 + 6n + m + d), the forward dynamics'
    series ``fields`` (head_acceleration, theta_ddot, wrenches, fluid_wrenches, body_twists,
    generalized_forces and, with legs, the motor series), the commanded and applied torques (N, n, 3),
    the reference Θ (N, n, 3) or None, the bodies' world poses (R_wk (N, n+1, 3, 3), p_wk (N, n+1, 3))
    when the compiled loop has them (else computed here), and the joint stops (control.actuators.Stops, d = 1:
    their torques from each sample's Θ, Θ̇, as the stage computed them, and the dissipated energy y[-1])."""
    n = model.n_modules
    d = 0 if stops is None else 1
    head = Y[:, :STATE_SIZE]
    th = Y[:, STATE_SIZE:STATE_SIZE + 3 * n].reshape(-1, n, 3)
    thd = Y[:, STATE_SIZE + 3 * n:STATE_SIZE + 6 * n].reshape(-1, n, 3)
    if poses is None:
        poses = body_poses(model.joint_offsets, th, quat_to_matrix(head[:, ORIENTATION]), head[:, POSITION])
    Rw, pw = poses
    return SimulationResult(
        time=t, head_position=head[:, POSITION], head_orientation=head[:, ORIENTATION], head_twist=head[:, TWIST],
        head_acceleration=fields["head_acceleration"], theta=th, theta_dot=thd, theta_ddot=fields["theta_ddot"],
        wrenches=fields["wrenches"], fluid_wrenches=fields["fluid_wrenches"], body_twists=fields["body_twists"],
        body_positions=pw, body_rotations=Rw, motor_angles=fields.get("motor_angles"),
        motor_rates=fields.get("motor_rates"), motor_accelerations=fields.get("motor_accelerations"),
        motor_torques=fields.get("motor_torques"), joint_torques=fields["generalized_forces"],
        commanded_torques=commanded, applied_torques=applied,
        tracking_error=None if reference is None else reference - th,
        controller_state=Y[:, STATE_SIZE + 6 * n:Y.shape[1] - d],
        stop_torques=None if stops is None else stops.torques(th, thd),  # (N, n, 3): the law broadcasts
        stop_dissipation=None if stops is None else Y[:, -1])
