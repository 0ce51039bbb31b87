"""Compiled RK4 swim: travelling-wave gait, three passes, head-state rates and recording in one loop.

The loop is :func:`eelsim.simulate`'s ``method="rk4"`` (docs/model.md §14) step for step: the same
state y (:mod:`eelsim.sim.state`), the same stages at the same times, the same quaternion
renormalisation, samples at t0 + i·dt taken at the first RK4 stage, and the same divergence test.
The gait is evaluated inside the loop for every built-in motion law (its table,
:mod:`eelsim.fast.pack.laws`, evaluated by :func:`eelsim.fast.kernels.laws.law_eval`); any other motion
law runs through :func:`eelsim.fast.entry` 's Python RK4 loop around the compiled :func:`stage`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from ...sim.state import I_ANGULAR_VELOCITY, I_ORIENTATION, I_VELOCITY, MAX_SPEED, STATE_SIZE
from ..kernels.fluid import fluid_full
from ..kernels.laws import law_eval, new_law
from ..kernels.motors import MotorIn, MotorOut, motor_terms
from ..kernels.passes import Motion, joint_stage, joint_terms, new_work, passes, velocity_stage, work_views
from ..kernels.rotations import quat_matrix
from ..pack.model import H_D, H_LEGS, H_N
from ..runtime.cache import INLINE, JIT, KERNEL, ZERO
from ..runtime.memory import carve
from .rk4 import Steps, rk4_loop

__all__ = ["Records", "allocate", "run", "run_batch", "complete_records", "tail_speeds", "stage", "record",
           "check_state", "head_rates", "state_rates", "world_poses", "Motion", "SwimWork", "Steps",
           "Swim"]

Records = namedtuple("Records", ["time", "state", "head_acceleration", "theta", "theta_dot", "theta_ddot", "wrenches",
                                 "fluid_wrenches", "body_twists", "body_positions", "body_rotations", "motor_angles",
                                 "motor_rates", "motor_accelerations", "motor_torques", "motor_status"])
"""The sampled series of a run, by name (leading member axis in a batch); ``motor_status`` holds the
motor kernel's code of each sample (0 = fine)."""
SwimWork = namedtuple("SwimWork", [
    "wk",  # the passes' work (kernels.passes.Work)
    "m",  # the stage's Motion
    "R0",  # (3, 3) scratch
    "tj"])  # (1,) the time w.m and the joint terms in w.wk belong to (NaN: none yet)
"""The work arrays of a prescribed swim."""
Swim = namedtuple("Swim", ["buf", "hdr", "law"])
"""What every stage of one compiled prescribed swim reads: the packed model and the motion law's table
(kernels.laws.Law)."""
_V, _W, _Q = I_VELOCITY, I_ANGULAR_VELOCITY, I_ORIENTATION


@njit(**KERNEL)
def state_rates(y, acc, R0, dy):
    """ẏ = [R_0 v, ½ q ⊗ [ω; 0], v̇ − ω × v, ω̇] from the classical head acceleration acc[0] (sim.state.state_rate)."""
    v0, v1, v2, w0, w1, w2 = y[_V], y[_V + 1], y[_V + 2], y[_W], y[_W + 1], y[_W + 2]
    x, yy, z, s = y[I_ORIENTATION], y[I_ORIENTATION + 1], y[I_ORIENTATION + 2], y[I_ORIENTATION + 3]
    quat_matrix(x, yy, z, s, R0)
    for i in range(3):
        dy[i] = R0[i, 0] * v0 + R0[i, 1] * v1 + R0[i, 2] * v2
    o = I_ORIENTATION
    dy[o] = 0.5 * (s * w0 + yy * w2 - z * w1)
    dy[o + 1] = 0.5 * (s * w1 + z * w0 - x * w2)
    dy[o + 2] = 0.5 * (s * w2 + x * w1 - yy * w0)
    dy[o + 3] = 0.5 * (-x * w0 - yy * w1 - z * w2)
    dy[_V] = acc[0, 0] - (w1 * v2 - w2 * v1)
    dy[_V + 1] = acc[0, 1] - (w2 * v0 - w0 * v2)
    dy[_V + 2] = acc[0, 2] - (w0 * v1 - w1 * v0)
    dy[_W], dy[_W + 1], dy[_W + 2] = acc[0, 3], acc[0, 4], acc[0, 5]


@njit(**JIT)
def head_rates(y, acc6, dy):
    """ẏ (13,) of the head state from the classical head acceleration (6,) (sim.state.state_rate)."""
    acc = np.empty((1, 6))
    for i in range(6):
        acc[0, i] = acc6[i]
    state_rates(y, acc, np.empty((3, 3)), dy)


@njit(**KERNEL)
def stage(buf, hdr, y, w, dy, full):
    """One RK4 stage: the three passes at (y, w.m) (:data:`SwimWork`) and the state rate dy (13,)."""
    passes(buf, hdr, y[_V:_W + 3], w.m, w.wk, full, y[_Q:_Q + 4])
    state_rates(y, w.wk.body_accelerations, w.R0, dy)


@njit(**INLINE)
def _stage_at(s, ts, y, dy, w, first, full, step):
    """RK4 stage at time ts of the swim ``s`` (:data:`Swim`); the gait and the joint-only terms are kept
    when ts equals w.tj[0], the time they were last computed at (RK4 stages 2–3, and stage 4 → the next
    stage 1). The hook ``stage`` of :func:`eelsim.fast.loops.rk4.rk4_loop` (``first`` and ``step`` unused):
    returns 0."""
    buf, hdr, m, wk = s.buf, s.hdr, w.m, w.wk
    if ts != w.tj[0]:
        law_eval(s.law, ts, m.th, m.thd, m.thdd)
        joint_stage(buf, hdr, m.th, m.thd, m.thdd, wk)
        w.tj[0] = ts
    velocity_stage(buf, hdr, y[_V:_W + 3], wk, full, y[_Q:_Q + 4])  # the attitude: gravity's (§21)
    state_rates(y, wk.body_accelerations, w.R0, dy)
    return 0


@njit(**KERNEL)
def check_state(y):
    """0 if y is finite and the head speed and spin are ≤ MAX_SPEED (sim.state.check_state), else 1 or 2."""
    for i in range(STATE_SIZE):
        if not math.isfinite(y[i]):
            return 1
    sp = math.sqrt(y[_V] * y[_V] + y[_V + 1] * y[_V + 1] + y[_V + 2] * y[_V + 2])
    spin = math.sqrt(y[_W] * y[_W] + y[_W + 1] * y[_W + 1] + y[_W + 2] * y[_W + 2])
    if sp > MAX_SPEED or spin > MAX_SPEED:
        return 2
    return 0


@njit(**KERNEL)
def record(buf, hdr, r, t, y, w, level, out):
    """Store sample r of ``out`` (:data:`Records`) from the first-stage quantities in w (:data:`SwimWork`;
    passes run with ``full``).

    ``level`` 0: t, y, V̇_0; 1: also Θ, Θ̇, Θ̈, wrenches, twists and fluid wrenches; 2: also the
    world poses and the motor terms (what :func:`complete_records` adds to a level-1 sample).
    """
    th, thd, thdd, wk = w.m.th, w.m.thd, w.m.thdd, w.wk
    n = hdr[H_N]
    out.time[r] = t
    for m in range(STATE_SIZE):
        out.state[r, m] = y[m]
    V, acc, f = wk.body_twists, wk.body_accelerations, wk.wrenches
    for i in range(6):
        out.head_acceleration[r, i] = acc[0, i]
    if level < 1:
        return
    # explicit loops: slice assignment costs more than these few copies in compiled code
    for j in range(n):
        for i in range(3):
            out.theta[r, j, i] = th[j, i]
            out.theta_dot[r, j, i] = thd[j, i]
            out.theta_ddot[r, j, i] = thdd[j, i]
        for i in range(6):
            out.wrenches[r, j, i] = f[j, i]
    for k in range(n + 1):
        for i in range(6):
            out.body_twists[r, k, i] = V[k, i]
    fluid_full(buf, hdr, wk.fluid_velocity_wrenches, acc, out.fluid_wrenches[r])
    if level >= 2:
        _poses_motors(buf, hdr, r, y, w.m, (wk.R_child_parent, f), w.R0, out)


@njit(**INLINE)
def world_poses(buf, hdr, y, Rk, R0, pos, rot):
    """World poses of the bodies (dynamics.kinematics.body_poses) into pos (n+1, 3), rot (n+1, 3, 3):
    R_wk = R_w,k−1 ^{k−1}R_k, p_k = p_{k−1} + d_k x_{k−1}, from the head state y and Rk = ^kR_{k−1}
    (R0: (3, 3) scratch)."""
    n = hdr[H_N]
    od = hdr[H_D]
    o = I_ORIENTATION
    quat_matrix(y[o], y[o + 1], y[o + 2], y[o + 3], R0)
    for i in range(3):
        pos[0, i] = y[i]
        for j in range(3):
            rot[0, i, j] = R0[i, j]
    for k in range(1, n + 1):
        dk = buf[od + k - 1]
        for i in range(3):
            pos[k, i] = pos[k - 1, i] + rot[k - 1, i, 0] * dk
            for j in range(3):
                # Rk[k−1] holds ^kR_{k−1}, so ^{k−1}R_k[m, j] = Rk[k−1, j, m]
                rot[k, i, j] = (rot[k - 1, i, 0] * Rk[k - 1, j, 0] + rot[k - 1, i, 1] * Rk[k - 1, j, 1]
                                + rot[k - 1, i, 2] * Rk[k - 1, j, 2])


@njit(**KERNEL)
def _poses_motors(buf, hdr, r, y, m, frames, R0, out):
    """World poses and motor terms of sample r at the Motion m; frames = (^kR_{k−1} (n, 3, 3), the joint
    wrenches f (n, 6))."""
    Rk, f = frames
    world_poses(buf, hdr, y, Rk, R0, out.body_positions[r], out.body_rotations[r])
    if hdr[H_LEGS] != 0:
        out.motor_status[r] = motor_terms(buf, hdr, MotorIn(m.th, m.thd, m.thdd, f[:, 3:]),
                                          MotorOut(out.motor_angles[r], out.motor_rates[r],
                                                   out.motor_accelerations[r], out.motor_torques[r]))


@njit(**KERNEL)
def _check(s, y):
    """The state check of :func:`run` (hook ``check`` of rk4_loop)."""
    return check_state(y)


@njit(**KERNEL)
def _keep(s, plan, r, t, y, w, out):
    """Sample r of :func:`run` (hook ``keep`` of rk4_loop): :func:`record` at plan.level."""
    record(s.buf, s.hdr, r, t, y, w, plan.level, out)
    return 0


_steps = rk4_loop(_check, _stage_at, _keep)


@njit(**JIT)
def run(buf, hdr, table, y, plan, out, fail):
    """RK4 steps plan.i_start ≤ i < plan.i_end (i ≤ plan.nsteps; :data:`~eelsim.fast.loops.rk4.Steps`) of
    simulate(method="rk4") under the motion law ``table`` = (ops, vals) (eelsim.fast.pack.laws); y (13,)
    is updated in place.

    Step i is at t0 + (s0 + i)·dt and its fourth stage at the next step's own time, so the gait and the
    joint terms of that stage serve the next step's first. Samples are taken at the steps listed in
    plan.rec_step (sorted), at plan.level (see :func:`record`); plan.rec_ptr (1,) is the next sample.
    Returns 0, or 1 (non-finite state) / 2 (speed above MAX_SPEED) with fail[0] = the step.
    """
    n = hdr[H_N]
    w = SwimWork(work_views(new_work(hdr), hdr), Motion(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))),
                 np.empty((3, 3)), np.full(1, np.nan))
    ks = (np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE))
    return _steps(Swim(buf, hdr, new_law(table[0], table[1])), y, plan, out, fail, w, ks)


@njit(**JIT)
def complete_records(buf, hdr, r0, r1, out):
    """Add the world poses and motor terms to samples r0 ≤ r < r1 stored at level 1 by :func:`run`.

    ^kR_{k−1} is recomputed from the stored Θ by the same formula, so the result equals recording
    at level 2 inside the loop bit for bit. Lets a second thread record behind the loop.
    """
    n = hdr[H_N]
    Rk, w, wd = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    R0 = np.empty((3, 3))
    for r in range(r0, r1):
        joint_terms(out.theta[r], out.theta_dot[r], out.theta_ddot[r], Rk, w, wd)
        _poses_motors(buf, hdr, r, out.state[r], Motion(out.theta[r], out.theta_dot[r], out.theta_ddot[r]),
                      (Rk, out.wrenches[r]), R0, out)


@njit(**dict(JIT, parallel=True, nogil=False))
def run_batch(models, laws, Y, plan, out, status, fail):
    """:func:`run` for every member b of a batch, in parallel over b: models = (bufs (B, ·), hdrs (B, ·)),
    laws = (ops, vals) (B, ·) padded tables, ``plan`` the :data:`Steps` of every member (its i_start,
    i_end and rec_ptr are each member's own: the whole run); status/fail (B,) as run's."""
    bufs, hdrs = models
    for b in prange(Y.shape[0]):
        fl = np.zeros(1, dtype=np.int64)
        ob = Records(out.time[b], out.state[b], out.head_acceleration[b], out.theta[b], out.theta_dot[b],
                     out.theta_ddot[b], out.wrenches[b], out.fluid_wrenches[b], out.body_twists[b],
                     out.body_positions[b], out.body_rotations[b], out.motor_angles[b], out.motor_rates[b],
                     out.motor_accelerations[b], out.motor_torques[b], out.motor_status[b])
        steps = Steps(plan.t0, plan.dt, ZERO, ZERO, plan.nsteps + 1, plan.nsteps, plan.rec_step,
                      np.zeros(1, dtype=np.int64), plan.level)
        status[b] = run(bufs[b], hdrs[b], (laws[0][b], laws[1][b]), Y[b], steps, ob, fl)
        fail[b] = fl[0]


@njit(**JIT)
def tail_speeds(ops, vals, d, times, head_twist, u):
    """u[r] = V_n·x_n, the tail body's axial speed, at times[r] from the head twists (N, 6) and a packed
    gait (:mod:`eelsim.fast.pack.laws`); d (n,) = d_k. For the check of Lighthill's tail term
    (:mod:`eelsim.fast.tail`)."""
    n = d.shape[0]
    law = new_law(ops, vals)
    th, thd, thdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    R, wr, wdr = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    for r in range(times.shape[0]):
        law_eval(law, times[r], th, thd, thdd)
        joint_terms(th, thd, thdd, R, wr, wdr)
        vx, vy, vz = head_twist[r, 0], head_twist[r, 1], head_twist[r, 2]
        ox, oy, oz = head_twist[r, 3], head_twist[r, 4], head_twist[r, 5]
        for j in range(n):  # V_k = ^kT_{k−1} V_{k−1} + [0; w_k]: v_k = R (v + ω × d_k e1), ω_k = R ω + w_k
            ax, ay, az = vx, vy + oz * d[j], vz - oy * d[j]
            vx = R[j, 0, 0] * ax + R[j, 0, 1] * ay + R[j, 0, 2] * az
            vy = R[j, 1, 0] * ax + R[j, 1, 1] * ay + R[j, 1, 2] * az
            vz = R[j, 2, 0] * ax + R[j, 2, 1] * ay + R[j, 2, 2] * az
            ox, oy, oz = (R[j, 0, 0] * ox + R[j, 0, 1] * oy + R[j, 0, 2] * oz + wr[j, 0],
                          R[j, 1, 0] * ox + R[j, 1, 1] * oy + R[j, 1, 2] * oz + wr[j, 1],
                          R[j, 2, 0] * ox + R[j, 2, 1] * oy + R[j, 2, 2] * oz + wr[j, 2])
        u[r] = vx


def allocate(n: int, n_records: int, full: bool, legs: bool, batch: tuple = ()) -> Records:
    """Output arrays of :func:`run` (views of one reused buffer, :mod:`eelsim.fast.runtime.memory`); with
    ``batch`` = (B,) each gets a leading member axis. ``allocate.reused`` says whether the last call
    reused a buffer."""
    N, nb = n_records, n + 1
    m = full and legs

    def spec(*shape, on=True, dtype=np.float64):
        return batch + ((N,) + shape if on else (0,) * (1 + len(shape))), dtype

    specs = [spec(), spec(STATE_SIZE), spec(6), spec(n, 3, on=full), spec(n, 3, on=full), spec(n, 3, on=full),
             spec(n, 6, on=full), spec(nb, 6, on=full), spec(nb, 6, on=full), spec(nb, 3, on=full),
             spec(nb, 3, 3, on=full), spec(n, 3, on=m), spec(n, 3, on=m), spec(n, 3, on=m), spec(n, 3, on=m),
             spec(on=m, dtype=np.int64)]
    arrays, allocate.reused = carve(specs)
    arrays[-1][...] = 0  # motor status: 0 = fine
    return Records(*arrays)
