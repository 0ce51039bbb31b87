"""The compiled RK4 skeleton (eelsim.fast.loops.rk4.rk4_loop) with hooks of its own: the stage times, the
global step counter each stage receives (the seeded-noise counter the sensors will use), the first-stage and
full-sample flags, sparse samples, the failure codes of a stage, a sample and the state check, and the same
calls whether a run is one call or chunks."""

from collections import namedtuple

import numpy as np
from numba import njit

from eelsim.fast.loops.rk4 import Steps, rk4_loop
from eelsim.fast.runtime.cache import KERNEL

HOOK = dict(KERNEL, cache=False)
Log = namedtuple("Log", ["t", "step", "first", "full", "n", "fail_at"])  # fail_at: stage, keep, check


@njit(**HOOK)
def _check(s, y):
    """Fails (code 4) at its (s[1] + 1)-th call."""
    s[0] += 1
    return 4 if s[0] == s[1] + 1 else 0


@njit(**HOOK)
def _stage(s, t, y, k, w, first, full, step):
    """ẏ = −y but for the head's attitude, at rest (the skeleton renormalises it), and a log of the call."""
    c = w.n[0]
    w.t[c], w.step[c], w.first[c], w.full[c] = t, step, first, full
    w.n[0] = c + 1
    for m in range(y.shape[0]):
        k[m] = 0.0 if 3 <= m < 7 else -y[m]
    return 7 if step == w.fail_at[0] else 0


@njit(**HOOK)
def _keep(s, plan, r, t, y, w, out):
    out[r, 0], out[r, 1] = t, y[0]
    return 9 if r == w.fail_at[1] else 0


_steps = rk4_loop(_check, _stage, _keep)


def _run(chunks, t0=0.5, dt=0.1, s0=3, nsteps=4, fail_at=(-1, -1, -1), rec=None, level=2):
    log = Log(np.zeros(64), np.zeros(64, dtype=np.int64), np.zeros(64, dtype=np.bool_), np.zeros(64, dtype=np.bool_),
              np.zeros(1, dtype=np.int64), np.array(fail_at[:2]))
    y = np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0] + [0.0] * 6)  # a head state: p, q (xyzw), ν
    out, fail = np.zeros((nsteps + 1, 2)), np.zeros(1, dtype=np.int64)
    rec, ptr = np.arange(nsteps + 1) if rec is None else np.array(rec), np.zeros(1, dtype=np.int64)
    ks = tuple(np.zeros(13) for _ in range(5))
    checks = np.array([0, fail_at[2]])
    for a, b in chunks:
        code = _steps(checks, y, Steps(t0, dt, s0, a, b, nsteps, rec, ptr, level), out, fail, log, ks)
        if code:
            return code, int(fail[0]), log
    return 0, y, log, out


def test_stages_times_and_the_step_counter():
    code, y, log, out = _run([(0, 5)])
    assert code == 0
    k = int(log.n[0])
    assert k == 4 * 4 + 1  # four stages per step, the last step only evaluated (and kept)
    steps = [3 + i for i in range(4) for _ in range(4)] + [7]
    assert log.step[:k].tolist() == steps
    assert log.first[:k].tolist() == [q == 0 for _ in range(4) for q in range(4)] + [True]
    assert log.full[:k].tolist() == log.first[:k].tolist()  # every step recorded, level 2
    ti = [0.5 + (3 + i) * 0.1 for i in range(5)]  # t0 + (s0 + i) dt, as CPython rounds it
    t = [x for i in range(4) for x in (ti[i], ti[i] + 0.1 / 2, ti[i] + 0.1 / 2, ti[i + 1])] + [ti[4]]
    assert np.array_equal(log.t[:k], t)  # stage 4 at t_{i+1} itself, as eelsim.sim.rk4.rk4
    # RK4 of ẏ = −y: y_{i+1} = y_i (1 − h + h²/2 − h³/6 + h⁴/24), samples at every step
    g = 1 - 0.1 + 0.1 ** 2 / 2 - 0.1 ** 3 / 6 + 0.1 ** 4 / 24
    assert np.allclose(out[:, 1], g ** np.arange(5), rtol=1e-15, atol=0)
    assert np.array_equal(out[:, 0], ti)


def test_chunks_make_the_same_calls():
    one = _run([(0, 5)])
    split = _run([(0, 2), (2, 3), (3, 5)])
    assert np.array_equal(one[1], split[1]) and np.array_equal(one[3], split[3])
    k = int(one[2].n[0])
    for name in ("t", "step", "first", "full"):
        assert np.array_equal(getattr(one[2], name)[:k], getattr(split[2], name)[:k]), name


def test_sparse_samples_and_levels():
    code, y, log, out = _run([(0, 5)], rec=[1, 4], level=1)
    k = int(log.n[0])
    assert log.full[:k].tolist() == [i in (1, 4) and q == 0 for i in range(4) for q in range(4)] + [True]
    assert out[:2, 0].tolist() == [0.5 + 4 * 0.1, 0.5 + 7 * 0.1]  # samples of steps 1 and 4, in order
    code, y, log, out = _run([(0, 5)], rec=[1, 4], level=0)  # level 0: no sample asks for the full stage
    assert not log.full[:int(log.n[0])].any() and out[1, 0] == 0.5 + 7 * 0.1


def test_failures_name_their_step_and_code():
    code, step, log = _run([(0, 5)], fail_at=(5, -1, -1))  # a stage at the global step 5: the run's step 2
    assert (code, step) == (27, 2)
    assert log.step[:int(log.n[0])].tolist() == [3] * 4 + [4] * 4 + [5]  # stops at the failing stage
    code, step, log = _run([(0, 5)], fail_at=(-1, 1, -1))  # sample 1 (step 1) fails to keep: 20 + its code
    assert (code, step) == (29, 1) and int(log.n[0]) == 4 + 1  # stage 1 of step 1, then nothing
    code, step, log = _run([(0, 5)], fail_at=(-1, -1, 2))  # the state check's third call: its own code
    assert (code, step) == (4, 2) and int(log.n[0]) == 8


def test_step_times_round_as_cpython():
    """t0 + k dt as CPython rounds it, though LLVM would fuse it into one multiply-add (1.2 for
    0.5 + 7 · 0.1, CPython 1.2000000000000002): the compiled loops' sample times equal the Python loop's."""
    from eelsim.fast.loops.rk4 import step_time

    assert step_time(0.5, 7, 0.1) == 0.5 + 7 * 0.1 == 1.2000000000000002
    ks = [*range(0, 4000, 37), 7, 70]
    for t0, dt in ((0.5, 0.1), (3.7, 1e-3), (-2.25, 5e-3), (1e3, 7e-4)):
        assert [step_time(t0, k, dt) for k in ks] == [t0 + k * dt for k in ks]


def test_sample_times_equal_the_reference_loop():
    import eelsim
    from eelsim.control import PD

    m = eelsim.paper_model(3)
    for driver, dt in ((eelsim.TravellingWave(), 0.1), (PD(eelsim.TravellingWave()), 0.01)):
        a = eelsim.simulate(m, driver, 1.0, dt, t0=0.5, backend="fast")
        b = eelsim.simulate(m, driver, 1.0, dt, t0=0.5, backend="reference")
        assert np.array_equal(a.time, b.time)
    assert a.time[70] == b.time[70] == 0.5 + 70 * 0.01 == 1.2000000000000002  # 1.2 once fused
