"""Compiled RK4 loop of a torque-driven swim under a built-in controller (docs/control.md §6).

The loop of :mod:`eelsim.sim.torque` step for step — the same state y = [head (13), Θ (3n), Θ̇ (3n), c (m)],
the same stages at the same times, the same quaternion renormalisation — for ``PD`` and ``ComputedTorque``
tracking any built-in motion law (its table, :mod:`eelsim.fast.pack.laws`), for the ``CPG`` (its oscillators
integrated with the robot), and for ``Heading`` steering any of them; joint or motor output, with the
actuators' limits and passive modules. Each stage is :func:`eelsim.fast.loops.torque_stage.stage`. Samples
(:mod:`eelsim.fast.loops.samples`) keep what :func:`eelsim.sim.torque.assemble` needs for the result. Failures
return a code, from which :func:`eelsim.fast.torque_run.raise_failure` raises the error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ...sim.state import MAX_JOINT_RATE, STATE_SIZE
from ..kernels.articulated import Articulated
from ..kernels.laws import new_law
from ..kernels.motors import LANE_SCRATCH, lean_motors
from ..kernels.passes import new_work, work_views
from ..pack.model import H_N
from ..runtime.cache import JIT, KERNEL, ZERO
from .prescribed import check_state
from .rk4 import Steps, rk4_loop
from .samples import Samples, completion_scratch, record, record_head
from .torque_stage import (
    COMPUTED_TORQUE,
    CONTROL_FIELDS,
    CPG_LAW,
    HELD_LAW,
    OPTIONS,
    PD_LAW,
    Control,
    Stage,
    TorqueWork,
    stage,
)

__all__ = ["run_torque", "run_torque_batch", "Steps", "PD_LAW", "COMPUTED_TORQUE", "CPG_LAW", "HELD_LAW", "Control",
           "CONTROL_FIELDS", "OPTIONS", "TorqueWork", "Stage"]

_S = STATE_SIZE


@njit(**KERNEL)
def _check(s, y):
    """0, or 1 (non-finite), 2 (head speed), 3 (joint rate): as sim.torque.TorqueSystem.check (hook
    ``check`` of rk4_loop)."""
    n = s.hdr[H_N]
    st = check_state(y)
    if st != 0:
        return st
    for m in range(_S, y.shape[0]):  # Θ, Θ̇ and the controller's state
        if not math.isfinite(y[m]):
            return 1
    for m in range(_S + 3 * n, _S + 6 * n):
        if abs(y[m]) > MAX_JOINT_RATE:
            return 3
    return 0


@njit(**KERNEL)
def _keep(s, plan, r, t, y, w, out):
    """Sample r (loops.samples.record; hook ``keep`` of rk4_loop), its completion deferred to the second
    thread at plan.level 1; at level 0 only t, y, V̇_0 and the tail's speed (loops.samples.record_head: a
    batch's compact result)."""
    if plan.level == 0:
        return record_head(r, t, y, w.wk, out)
    return record(s, r, t, y, w, out, w.cs, plan.level < 2)


_steps = rk4_loop(_check, stage, _keep)


@njit(**JIT)
def run_torque(buf, hdr, table, ctl, y, plan, out, fail):
    """RK4 steps plan.i_start ≤ i < plan.i_end (:data:`~eelsim.fast.loops.rk4.Steps`: times t0 + (s0 + i) dt)
    of a swim under the controller ``ctl`` (:data:`Control`) tracking the motion law ``table`` = (ops, vals)
    (eelsim.fast.pack.laws); y (13 + 6n + m,) updated in place. Sample r (at step plan.rec_step[r]) stores
    into ``out`` (loops.samples.Samples) t, y, the commanded and applied torques, Θ_ref, the forward dynamics' flat
    output (the layout of eelsim.dynamics.results.forward_layout) and the motor torques (the applied
    ones, or with a joint-output controller and legs those that deliver its τ_Θ, eelsim.fast.kernels.motors).
    At plan.level 1 a sample leaves the rest (τ_Θ, the fluid wrenches' J^a V̇, the world poses, the motor
    terms) to :func:`eelsim.fast.loops.samples.complete_samples`, which a second thread runs one chunk
    behind. Returns 0 or a failure code, with fail[0] the step."""
    n = hdr[H_N]
    size = y.shape[0]
    ab = Articulated(np.empty((n + 1, 6, 6)), np.empty((n + 1, 6)), np.empty((n, 3, 3)), np.empty((n, 3)),
                     np.empty((n, 3)), np.empty((n, 9)))
    w = TorqueWork(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                   np.empty((n, 3)), np.zeros((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                   np.empty((n, 3, 3)), np.empty((4, n, 3)), ab, np.empty((n, 3)), work_views(new_work(hdr), hdr),
                   work_views(new_work(hdr), hdr), np.empty((n, 4)), np.empty((3, 3)), np.empty(LANE_SCRATCH),
                   np.empty(ctl.ct_flat_size), completion_scratch(n))
    ks = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    st = Stage(buf, hdr, new_law(table[0], table[1]), ctl, lean_motors(buf, hdr))
    return _steps(st, y, plan, out, fail, w, ks)


@njit(**dict(JIT, parallel=True, nogil=False))
def run_torque_batch(models, laws, ctls, Y, plan, out, status, fail):
    """:func:`run_torque` for every member b of a batch, in parallel over b: models = (bufs (B, ·), hdrs
    (B, ·)), laws = (ops, vals) (B, ·) padded tables, ctls a typed list of B :data:`Control` records, Y (B,
    13 + 6n + m) the states (updated in place: a failed member's holds its failing step's), out the
    :data:`~eelsim.fast.loops.samples.Samples` with a leading member axis; ``plan`` the Steps of every member
    (its rec_ptr is each member's own); status/fail (B,) as run_torque's return and fail[0]."""
    bufs, hdrs = models
    for b in prange(Y.shape[0]):
        fl = np.zeros(1, dtype=np.int64)
        ob = Samples(out.t[b], out.y[b], out.cmd[b], out.app[b], out.ref[b], out.fwd[b], out.gam[b], out.pos[b],
                     out.rot[b])
        steps = Steps(plan.t0, plan.dt, ZERO, plan.i_start, plan.i_end, plan.nsteps, plan.rec_step,
                      np.zeros(1, dtype=np.int64), plan.level)
        status[b] = run_torque(bufs[b], hdrs[b], (laws[0][b], laws[1][b]), ctls[np.int64(b)], Y[b], steps, ob, fl)
        fail[b] = fl[0]
