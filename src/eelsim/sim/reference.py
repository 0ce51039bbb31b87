"""The reference integration of the head's motion under a prescribed gait (docs/model.md §14).

The twist ν feeds back, and with gravity the head's attitude q_0 too (docs/model.md §21; the still
fluid does not see the position): each RK4 stage evaluates the gait, runs the reference inverse
dynamics for the head acceleration and turns it into the state rate
(:func:`eelsim.sim.state.state_rate`). The compiled loop of :mod:`eelsim.fast` takes the same steps
at the same times.
"""

from __future__ import annotations

import numpy as np

from ..core.rotations import quat_to_matrix
from ..dynamics.kinematics import body_poses
from ..dynamics.passes import inverse_dynamics
from ..errors import SimulationDivergedError
from ..robot.gait_check import pre_check, require_inside
from .options import check_model_and_gait, is_controller, plan_run, prescribed_only
from .progress import progress_callback
from .resources import sample_bytes
from .results import SimulationResult
from .rk4 import rk4
from .state import ORIENTATION, POSITION, TWIST, check_state, state_rate
from .torque import simulate_torque

__all__ = ["simulate", "head_state_derivative", "prepare", "workspace_pre_check"]


def head_state_derivative(model, gait, t, y, *, motors=True):
    """ẏ (13,) of the state y at time t; also returns the inverse-dynamics result and the joint motion.

    ``motors=False`` skips the leg quantities (not needed in the unrecorded RK4 stages).
    """
    m = gait.evaluate(t, model)
    res = inverse_dynamics(model, y[TWIST], m.theta, m.theta_dot, m.theta_ddot, time=t, check=False, motors=motors,
                           head_orientation=y[ORIENTATION])
    return state_rate(y, res.head_acceleration), res, m


def workspace_pre_check(model, gait, plan, check_workspace: bool, search=None):
    """Refuse a gait that leaves a module's workspace on the run's time span (both backends run this;
    ``search``: the fast path's compiled margin search, see :func:`eelsim.robot.gait_check.check_gait`)."""
    if check_workspace and model.modules:
        require_inside(pre_check(model, gait, plan.nsteps * plan.dt, t0=plan.t0 + plan.start_step * plan.dt,
                                 search=search))


def prepare(model, gait, duration, dt, method, record_every, initial_state, t0, rtol, atol, start_step,
            check_workspace, search=None):
    """Validate a run (:func:`eelsim.sim.options.plan_run`) and run the workspace pre-check."""
    check_model_and_gait(model, gait)
    plan = plan_run(duration, dt, method=method, record_every=record_every, initial_state_=initial_state, t0=t0,
                    rtol=rtol, atol=atol, start_step=start_step,
                    sample_bytes=sample_bytes(model.n_modules, bool(model.modules)))
    workspace_pre_check(model, gait, plan, check_workspace, search)
    return plan


def simulate(model, driver, duration: float = 20.0, dt: float = 5e-3, *, method: str = "rk4",
             record_every: int = 1, initial_state=None, t0: float = 0.0, rtol: float = 1e-9,
             atol: float = 1e-12, progress=False, check_workspace: bool = True,
             start_step: int = 0, actuators=None, initial_theta=None, initial_theta_dot=None) -> SimulationResult:
    """:func:`eelsim.simulate` on the reference path (parameters, results and errors are the same)."""
    if is_controller(driver):
        if method != "rk4":
            raise ValueError(f"method: a torque-driven swim integrates with 'rk4' only, got {method!r}")
        return simulate_torque(model, driver, duration, dt, record_every=record_every, initial_state=initial_state,
                               t0=t0, progress=progress, start_step=start_step, actuators=actuators,
                               initial_theta=initial_theta, initial_theta_dot=initial_theta_dot)
    prescribed_only(actuators, initial_theta, initial_theta_dot)
    gait = driver
    plan = prepare(model, gait, duration, dt, method, record_every, initial_state, t0, rtol, atol, start_step,
                   check_workspace)
    bar, tick = progress_callback(progress, plan.nsteps * plan.dt)
    try:
        if method == "rk4":
            records = _rk4(model, gait, plan, tick)
        else:
            records = _scipy(model, gait, plan, method, rtol, atol, tick)
    finally:
        if bar is not None:
            bar.close()
    result = _assemble(model, records)
    result.info.update(method=method, dt=plan.dt, backend="reference", record_every=plan.record_every,
                       model_fingerprint=model.fingerprint)
    return result


def _rk4(model, gait, plan, tick):
    """RK4 (:func:`eelsim.sim.rk4.rk4`) of the prescribed swim; a recorded step keeps the inverse
    dynamics of its first stage and the joint motion."""

    def first(t, y, record):
        k1, res, m = head_state_derivative(model, gait, t, y)
        return k1, (res, m)

    def stage(t, y):
        return head_state_derivative(model, gait, t, y, motors=False)[0]

    return rk4(plan, plan.y0.copy(), first, stage, check_state, tick)


def _scipy(model, gait, plan, method, rtol, atol, tick):
    from scipy.integrate import solve_ivp

    last = [plan.t0 + plan.start_step * plan.dt]

    def rhs(t, y):
        check_state(t, y)
        if tick is not None and t > last[0]:
            tick(t - last[0])
            last[0] = t
        return head_state_derivative(model, gait, t, y, motors=False)[0]

    t_eval = plan.t0 + plan.dt * (plan.start_step + plan.records)
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), plan.y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if sol.status < 0:
        raise SimulationDivergedError(f"simulation failed at t = {last[0]:.6g} s: {sol.message}", time=last[0],
                                      quantity="integrator")
    out = []
    for t, y in zip(sol.t, sol.y.T, strict=True):
        y = y.copy()
        y[ORIENTATION] /= np.linalg.norm(y[ORIENTATION])
        _, res, m = head_state_derivative(model, gait, t, y)
        out.append((t, y, (res, m)))
    return out


def _assemble(model, records) -> SimulationResult:
    t = np.array([r[0] for r in records])
    Y = np.array([r[1] for r in records])
    res = [r[2][0] for r in records]
    mot = [r[2][1] for r in records]
    theta = np.array([m.theta for m in mot])
    Rw, pw = body_poses(model.joint_offsets, theta, quat_to_matrix(Y[:, ORIENTATION]), Y[:, POSITION])

    def stack(name):
        vals = [getattr(r, name) for r in res]
        return None if vals[0] is None else np.array(vals)

    return SimulationResult(
        time=t, head_position=Y[:, POSITION], head_orientation=Y[:, ORIENTATION], head_twist=Y[:, TWIST],
        head_acceleration=stack("head_acceleration"), theta=theta,
        theta_dot=np.array([m.theta_dot for m in mot]), theta_ddot=np.array([m.theta_ddot for m in mot]),
        wrenches=stack("wrenches"), fluid_wrenches=stack("fluid_wrenches"), body_twists=stack("body_twists"),
        body_positions=pw, body_rotations=Rw, motor_angles=stack("motor_angles"), motor_rates=stack("motor_rates"),
        motor_accelerations=stack("motor_accelerations"), motor_torques=stack("motor_torques"))
