"""The compiled fast path (eelsim.fast) against the reference implementation.

Every comparison uses the relative max-norm error max|fast − ref| / max|ref| of a whole array and
a tolerance of 1e-12 (measured: ≤ 1e-13 for single evaluations, ≤ 1e-14 over the swims). No
timing is asserted here; benchmarks/ measures speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import eelsim
import eelsim.fast as fast  # numba is a core dependency: never skip
from eelsim import GaitSum, Morison, TravellingWave, build_model, paper_model, simulate
from eelsim import mechanism as pm
from eelsim.errors import SimulationDivergedError, WorkspaceError
from eelsim.fluid import FluidModel, FluidTerms

RTOL = 1e-12
SEED = 20240611


def rel(a, b):
    """max|a − b| / max|b| (exact equality required when b is all zeros)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = np.max(np.abs(b)) if b.size else 0.0
    err = np.max(np.abs(a - b)) if b.size else 0.0
    return err / scale if scale > 0 else err


def random_state(rng, n):
    """A random 3-D state inside every module's workspace (|θ|, |φ|, |ψ| ≤ 0.3 rad)."""
    nu = rng.normal(size=6) * np.array([0.5, 0.3, 0.3, 0.5, 0.5, 1.0])
    return nu, rng.uniform(-0.3, 0.3, (n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 3


def models():
    """Paper robots (legs, Morison or vacuum) and an irregular robot (flat nose, varying sections)."""
    out = [(f"paper n={n} {fl}", paper_model(n, fluid=fl)) for n in (1, 3, 12) for fl in ("morison", None)]
    rng = np.random.default_rng(SEED)
    L = rng.uniform(0.08, 0.2, 6)
    geo = pm.module_geometries(5, rod_length=0.05, alternate_opposition=True, rotor_inertia=1e-3,
                               viscous_friction=0.02, coulomb_friction=0.01)
    irregular = build_model(L, rng.uniform(0.04, 0.07, 6), rng.uniform(0.06, 0.1, 6), nose_length=0.0,
                            fluid=Morison(points=7), modules=geo)
    out.append(("irregular, opposed legs, friction", irregular))
    out.append(("no drag", paper_model(4, drag=False)))
    for fl in ("kirchhoff", "lighthill"):  # the energy-consistent strip models (issue 5)
        out += [(f"paper n=12 {fl}", paper_model(12, fluid=fl)),
                (f"n=3 {fl} no drag", paper_model(3, fluid=fl, drag=False))]
    return out


@pytest.mark.parametrize("name,model", models(), ids=[m[0] for m in models()])
def test_inverse_dynamics_matches_reference(name, model):
    rng = np.random.default_rng(SEED)
    worst = 0.0
    for _ in range(5):
        args = random_state(rng, model.n_modules)
        ref = eelsim.inverse_dynamics(model, *args)
        res = fast.inverse_dynamics(model, *args)
        head = fast.head_acceleration(model, *args)
        worst = max(worst, rel(head, ref.head_acceleration))
        for field in ("head_acceleration", "wrenches", "body_twists", "body_accelerations", "fluid_wrenches",
                      "fluid_velocity_wrenches", "joint_moments", "generalized_forces", "motor_angles", "motor_rates",
                      "motor_accelerations", "motor_torques"):
            a, b = getattr(res, field), getattr(ref, field)
            if b is None:
                assert a is None, field
                continue
            worst = max(worst, rel(a, b))
            assert rel(a, b) <= RTOL, (field, rel(a, b))
        for field in ("R_child_parent", "T", "offsets", "gamma", "rel_omega", "rel_omega_dot"):
            assert rel(getattr(res.kinematics, field), getattr(ref.kinematics, field)) <= RTOL, field
    assert worst <= RTOL


def test_head_acceleration_inputs():
    model = paper_model(3)
    rng = np.random.default_rng(SEED)
    nu, th, thd, thdd = random_state(rng, 3)
    ref = eelsim.inverse_dynamics(model, nu, th, thd, thdd).head_acceleration
    # lists, Fortran order and an output buffer give the same numbers
    out = np.empty(6)
    got = fast.head_acceleration(model, nu.tolist(), np.asfortranarray(th), thd.tolist(), thdd, out=out)
    assert got is out and rel(got, ref) <= RTOL
    with pytest.raises(ValueError, match=r"theta: expected shape \(3, 3\)"):
        fast.head_acceleration(model, nu, th[:2], thd, thdd)
    with pytest.raises(ValueError, match="head_twist: expected finite values"):
        fast.head_acceleration(model, np.full(6, np.nan), th, thd, thdd)
    with pytest.raises(ValueError, match="out: expected"):
        fast.head_acceleration(model, nu, th, thd, thdd, out=np.empty(5))


FIELDS = ("time", "head_position", "head_orientation", "head_twist", "head_acceleration", "theta", "theta_dot",
          "theta_ddot", "wrenches", "fluid_wrenches", "body_twists", "body_positions", "body_rotations",
          "motor_angles", "motor_rates", "motor_accelerations", "motor_torques")


def assert_same_result(a, b, tol=RTOL):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if y is None:
            assert x is None, f
            continue
        assert rel(x, y) <= tol, (f, rel(x, y))


def test_swim_matches_reference():
    """The paper's 2 s swim (the start-up ramp), every recorded field, and the record semantics."""
    model = paper_model()
    ref = simulate(model, TravellingWave(), 2.0, 5e-3, backend="reference")
    res = simulate(model, TravellingWave(), 2.0, 5e-3)
    assert res.info["backend"] == "fast" and ref.info["backend"] == "reference"
    assert_same_result(res, ref)
    # sample i at t0 + i·dt; the last step is always recorded
    sparse = simulate(model, TravellingWave(), 2.0, 5e-3, record_every=7)
    assert np.array_equal(sparse.time, res.time[np.r_[np.arange(0, 401, 7), 400]])
    assert np.array_equal(sparse.head_position, res.head_position[np.r_[np.arange(0, 401, 7), 400]])


@pytest.mark.parametrize("name", ["kirchhoff", "lighthill"])
def test_energy_consistent_fluid_swims_match_reference(name):
    """The Kirchhoff and Lighthill velocity terms in the compiled loop, over a 1 s 3-D swim."""
    model = paper_model(6, fluid=name)
    gait = GaitSum((TravellingWave(ramp_time=0.5), TravellingWave(axis="pitch", amplitude=0.05, ramp_time=0.5)))
    ref = simulate(model, gait, 1.0, 1e-2, backend="reference")
    res = simulate(model, gait, 1.0, 1e-2)
    assert res.info["backend"] == "fast"
    assert_same_result(res, ref)


def test_3d_swim_matches_reference():
    """A yaw + pitch wave in vacuum on opposed modules, continued from a moving 3-D state."""
    model = paper_model(6, fluid=None).replace(modules=pm.module_geometries(6, alternate_opposition=True))
    gait = GaitSum((TravellingWave(), TravellingWave(axis="pitch", amplitude=0.05, period=2.0, phase=0.3)))
    y0 = np.r_[0.1, -0.2, 0.05, np.array([0.1, 0.2, -0.1, 0.9]) / np.linalg.norm([0.1, 0.2, -0.1, 0.9]),
               0.05, 0.02, -0.03, 0.1, -0.2, 0.3]
    kw = dict(duration=1.0, dt=1e-2, initial_state=y0, t0=3.0)
    assert_same_result(simulate(model, gait, **kw), simulate(model, gait, backend="reference", **kw))


def test_python_gait_matches_reference():
    """A gait the loop cannot compile runs a Python RK4 loop around the compiled stage."""
    model = paper_model(4)
    wave = TravellingWave(amplitude=0.15)
    gait = eelsim.FunctionGait(lambda t: tuple(wave.evaluate(t, model)))
    res = simulate(model, gait, 0.5, 1e-2)
    assert res.info["gait"] == "python"
    assert_same_result(res, simulate(model, gait, 0.5, 1e-2, backend="reference"))
    assert_same_result(res, simulate(model, wave, 0.5, 1e-2))


def test_pipelined_recording_equals_inline(monkeypatch):
    """Samples completed by the second thread equal those recorded inside the loop, bit for bit."""
    from eelsim.fast.runtime import threads

    model = paper_model(5)
    a = simulate(model, TravellingWave(), 1.0, 2e-3)
    monkeypatch.setattr(threads, "PIPELINE_MIN_RECORDS", 10**9)
    b = simulate(model, TravellingWave(), 1.0, 2e-3)
    assert_same_result(a, b, tol=0.0)


def test_batch_equals_single_runs():
    model = paper_model(5)
    gaits = [TravellingWave(amplitude=a, period=p) for a, p in [(0.2, 3.0), (0.1, 2.0), (-0.15, 1.5)]]
    singles = [simulate(model, g, 0.6, 5e-3) for g in gaits]
    batch = fast.simulate_batch(model, gaits, 0.6, 5e-3)
    assert len(batch) == 3 and not batch.failed.any()
    for b, s in enumerate(singles):
        assert np.array_equal(batch.time, s.time)
        assert np.array_equal(batch.head_position[b], s.head_position)
        assert np.array_equal(batch.head_twist[b], s.head_twist)
        assert np.array_equal(batch.head_acceleration[b], s.head_acceleration)
    assert np.array_equal(batch.final_states[1], singles[1].final_state)
    # one thread gives the same numbers; full results equal simulate's
    one = fast.simulate_batch(model, gaits, 0.6, 5e-3, threads=1)
    assert np.array_equal(one.head_position, batch.head_position)
    full = fast.simulate_batch(model, gaits, 0.6, 5e-3, full=True)
    assert np.array_equal(full.head_position, batch.head_position)
    for r, s in zip(full.results, singles, strict=True):
        assert_same_result(r, s, tol=0.0)


def test_batch_of_models():
    lengths = [0.14, 0.16, 0.18]
    ms = [paper_model(4, length=L) for L in lengths]
    batch = fast.simulate_batch(ms, TravellingWave(), 0.4, 1e-2, record_every=5)
    for b, m in enumerate(ms):
        s = simulate(m, TravellingWave(), 0.4, 1e-2, record_every=5)
        assert np.array_equal(batch.head_position[b], s.head_position)
    with pytest.raises(ValueError, match=r"models\[1\]: expected 4 modules"):
        fast.simulate_batch([ms[0], paper_model(5)], TravellingWave(), 0.1, 1e-2)
    with pytest.raises(ValueError, match=r"gaits\[0\]: simulate_batch compiles"):
        fast.simulate_batch(ms[0], [eelsim.FunctionGait(lambda t: None)], 0.1, 1e-2)
    with pytest.raises(ValueError, match="the sequences must have one length"):
        fast.simulate_batch(ms, [TravellingWave()] * 2, 0.1, 1e-2)
    with pytest.raises(ValueError, match=r"^initial_states: expected \(13,\) or \(B, 13\) states .*got 'abc'"):
        fast.simulate_batch(ms[0], TravellingWave(), 0.1, 1e-2, initial_states="abc")
    with pytest.raises(ValueError, match=r"^initial_states: expected shape \(13,\) or \(1, 13\), got \(12,\)"):
        fast.simulate_batch(ms[0], TravellingWave(), 0.1, 1e-2, initial_states=np.zeros(12))


def test_batch_divergence():
    model = paper_model(3)
    y0 = np.zeros((2, 13))
    y0[:, 6] = 1.0
    y0[1, 7] = 2e3  # above the divergence threshold from the start
    batch = fast.simulate_batch(model, TravellingWave(), 0.1, 1e-2, initial_states=y0, errors="nan")
    assert batch.failed.tolist() == [False, True]
    assert np.isnan(batch.head_position[1]).all() and np.isfinite(batch.head_position[0]).all()
    with pytest.raises(SimulationDivergedError, match="member 1: simulation diverged at t = 0 s"):
        fast.simulate_batch(model, TravellingWave(), 0.1, 1e-2, initial_states=y0)


def test_backend_selection():
    model = paper_model(2)
    assert simulate(model, TravellingWave(), 0.05, 1e-2, backend="reference").info["backend"] == "reference"
    assert simulate(model, TravellingWave(), 0.05, 1e-2, method="RK45").info["backend"] == "reference"
    with pytest.raises(ValueError, match="backend: 'fast' cannot run this: method='RK45'"):
        simulate(model, TravellingWave(), 0.05, 1e-2, method="RK45", backend="fast")
    with pytest.raises(ValueError, match="backend: expected one of"):
        simulate(model, TravellingWave(), 0.05, 1e-2, backend="numba")
    for name in ("morison", "kirchhoff", "lighthill"):  # every built-in strip model runs compiled
        assert simulate(paper_model(2, fluid=name), TravellingWave(), 0.05, 1e-2).info["backend"] == "fast"


class LinearDrag(FluidTerms):
    """A user's fluid: f'_e = c V on every body, no added mass (no compiled form)."""

    def __init__(self, n, c):
        super().__init__(n)
        self.c = c

    def velocity_wrench(self, V):
        return self.c * V


@dataclasses.dataclass(frozen=True)
class LinearDragFluid(FluidModel, name="linear-drag-test"):
    c: float = 20.0
    density: float = 1000.0

    def bind(self, bodies):
        return LinearDrag(bodies.count, self.c)


def test_a_custom_fluid_model_swims_on_the_reference_path_with_one_warning():
    m = paper_model(3, fluid=LinearDragFluid())
    assert fast.unsupported_reason(m) is not None
    with pytest.warns(eelsim.EelsimWarning, match="reference path.*LinearDragFluid") as rec:
        r = simulate(m, TravellingWave(), 0.2, 1e-2)
        simulate(m, TravellingWave(), 0.2, 1e-2)  # one warning per model, not per call
        ha = eelsim.head_acceleration(m, np.zeros(6), *TravellingWave().evaluate(5.0, m))
    assert len(rec) == 1 and r.info["backend"] == "reference"
    # its terms really act: the drag slows the head against the same swim in vacuum
    vac = simulate(paper_model(3, fluid=None), TravellingWave(), 0.2, 1e-2)
    assert not np.allclose(r.head_twist, vac.head_twist)
    ref = eelsim.inverse_dynamics(m, np.zeros(6), *TravellingWave().evaluate(5.0, m), backend="reference")
    np.testing.assert_array_equal(ha, ref.head_acceleration)
    np.testing.assert_allclose(ref.fluid_velocity_wrenches, 20.0 * ref.body_twists, rtol=0, atol=0)
    for call in (lambda: simulate(m, TravellingWave(), 0.05, 1e-2, backend="fast"),
                 lambda: eelsim.inverse_dynamics(m, np.zeros(6), *TravellingWave().evaluate(1.0, m), backend="fast")):
        with pytest.raises(ValueError, match="backend: 'fast' cannot run this: the fluid model LinearDragFluid"):
            call()


def test_errors_match_reference():
    model = paper_model(3)
    y0 = np.r_[np.zeros(6), 1.0, 2e3, 0, 0, 0, 0, 0]
    msgs = []
    for backend in ("fast", "reference"):
        with pytest.raises(SimulationDivergedError) as exc:
            simulate(model, TravellingWave(), 0.1, 1e-2, initial_state=y0, backend=backend)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]
    # a gait that leaves the workspace: same error class and module (the instant may differ by a
    # step: the fast path checks the legs at the recorded samples, the reference at every stage)
    big = TravellingWave(axis="roll", amplitude=1.0, ramp_time=1.0)
    errs = []
    for backend in ("fast", "reference"):
        with pytest.raises(WorkspaceError) as exc:
            simulate(model, big, 1.0, 1e-2, backend=backend)
        errs.append(exc.value)
    assert errs[0].module == errs[1].module and abs(errs[0].time - errs[1].time) <= 1e-2


def test_progress_and_constants():
    from eelsim.fast.kernels import motors
    from eelsim.fast.loops import prescribed as loop
    from eelsim.sim.state import MAX_SPEED as _MAX_SPEED

    assert loop.MAX_SPEED == _MAX_SPEED and motors._TOL == pm.SINGULAR_TOL
    ticks = []
    simulate(paper_model(2), TravellingWave(), 0.5, 1e-2, progress=ticks.append)
    assert len(ticks) > 1 and abs(sum(ticks) - 0.5) < 1e-12


def test_compiled_workspace_search_equals_the_reference():
    # the pre-check of the fast backend (fast.workspace) against mechanism.workspace, margins to 1e-9 and
    # the same verdicts, on gaits inside and outside, planar and 3-D, opposed modules included
    from eelsim.fast.kernels.workspace import search
    from eelsim.fast.pack.model import packed
    from eelsim.robot.gait_check import check_gait

    model = paper_model(6).replace(modules=pm.module_geometries(6, alternate_opposition=True))
    srch = search(packed(model))
    gaits = [TravellingWave(), TravellingWave(amplitude=1.0), TravellingWave(amplitude=0.8, axis="pitch"),
             GaitSum((TravellingWave(), TravellingWave(axis="roll", amplitude=0.3, wavelength=0.7)))]
    worst = 0.0
    for gait in gaits:
        for kw in ({}, {"s_max": 1.05, "samples": 11}):
            a = check_gait(model, gait, 5.0, 0.02, **kw)
            b = check_gait(model, gait, 5.0, 0.02, search=srch, **kw)
            assert a.ok == b.ok and np.array_equal(a.inside, b.inside)
            assert (a.first is None) == (b.first is None)
            if a.first is not None:
                assert (a.first.module, a.first.leg, a.first.reason, a.first.time) == \
                       (b.first.module, b.first.leg, b.first.reason, b.first.time)
            worst = max(worst, np.abs(a.margin - b.margin).max())
    assert worst < 1e-9


def test_compiled_formulas_equal_their_reference(rng):
    # each compiled copy of a formula against the one readable copy (core.rotations, dynamics.kinematics,
    # robot.gait): eq. (1), Ω of (13) and its rate, quaternions, the joint terms, the travelling wave
    from numba import njit

    from eelsim.core import rotations as rot
    from eelsim.dynamics.kinematics import joint_terms as ref_joint_terms
    from eelsim.fast.kernels import passes as kernels
    from eelsim.fast.kernels import rotations
    from eelsim.fast.kernels.laws import law_eval, new_law
    from eelsim.fast.pack.laws import pack_law

    @njit
    def rpy(t):
        return rotations.rpy_matrix(np.cos(t[0]), np.sin(t[0]), np.cos(t[1]), np.sin(t[1]), np.cos(t[2]),
                                    np.sin(t[2]))

    @njit
    def omegas(t, td, x):
        ct, st, cp, sp = np.cos(t[0]), np.sin(t[0]), np.cos(t[1]), np.sin(t[1])
        c, v = (ct, st, cp, sp), (x[0], x[1], x[2])
        return rotations.omega_parent_times(c, v), rotations.omega_parent_dot_times(c, td[0], td[1], v)

    @njit
    def quat(q):
        R = np.empty((3, 3))
        rotations.quat_matrix(q[0], q[1], q[2], q[3], R)
        return R

    @njit
    def child(t, td, x, R):
        # ^kΩ (12) from the angles and read off ^kR_{k−1}; Ω x, Ωᵀ x, Ω̇ x, Ω⁻¹ (row-major)
        cp, sp, cs, ss = np.cos(t[1]), np.sin(t[1]), np.cos(t[2]), np.sin(t[2])
        o, v = rotations.omega_child(cp, sp, cs, ss), (x[0], x[1], x[2])
        od = rotations.omega_child_dot(cp, sp, cs, ss, td[1], td[2])
        of = rotations.omega_child_of(R, 0, cp)
        return (rotations.omega_child_times(o, v), rotations.omega_child_t_times(o, v),
                rotations.omega_child_times(od, (v[0], v[1], 0.0)),  # Ω̇ has no third column
                rotations.omega_child_inverse(of, cp), rotations.omega_child_t_times(of, v))

    for _ in range(20):
        t, td, x = rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(np.array(rpy(t)).reshape(3, 3), rot.module_rotation(t), rtol=0, atol=1e-15)
        w, wd = omegas(t, td, x)
        np.testing.assert_allclose(w, rot.omega_rpy_parent(t) @ x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(wd, rot.omega_rpy_parent_dot(t, td) @ x, rtol=0, atol=1e-14)
        W, Wd = rot.omega_rpy_child(t), rot.omega_rpy_child_dot(t, td)
        Rk = rot.module_rotation(t).T[None]  # ^kR_{k−1}
        cw, cwt, cwd, cinv, cwt_r = child(t, td, x, Rk)
        np.testing.assert_allclose(cw, W @ x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(cwt, W.T @ x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(cwd, Wd @ x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.array(cinv).reshape(3, 3), np.linalg.inv(W), rtol=0,
                                   atol=1e-14 / abs(np.cos(t[1])) ** 2)
        np.testing.assert_allclose(cwt_r, W.T @ x, rtol=0, atol=1e-14 / abs(np.cos(t[1])))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(quat(q), rot.quat_to_matrix(q), rtol=0, atol=1e-15)
    th, thd, thdd = rng.uniform(-1, 1, (3, 7, 3))
    R, w, wd = np.empty((7, 3, 3)), np.empty((7, 3)), np.empty((7, 3))
    kernels.joint_terms(th, thd, thdd, R, w, wd)
    for mine, ref in zip((R, w, wd), ref_joint_terms(th, thd, thdd), strict=True):
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-14)
    model = paper_model(7)
    gait = GaitSum((TravellingWave(phase=0.4), TravellingWave(axis="pitch", amplitude=0.05, period=2.0)))
    law = new_law(*pack_law(gait, model))
    out = [np.empty((7, 3)) for _ in range(3)]
    for t in (0.0, 1.3, 4.0, 37.7):
        law_eval(law, t, *out)
        for mine, ref in zip(out, gait.evaluate(t, model), strict=True):
            np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-13)


def test_the_small_angle_cosine_and_sine_are_libms_to_the_bit():
    """rotations.cos_sin returns (1, x) without a call for |x| < 2⁻²⁷: exactly math.cos and math.sin there
    (the rounding noise a motor-output swim would leave off its plane), and the calls above."""
    from numba import njit

    from eelsim.fast.kernels import rotations

    cs = njit(lambda x: rotations.cos_sin(x))
    edge = 2.0**-27
    xs = [0.0, -0.0, 5e-324, 1e-300, 4e-20, -7e-17, 1e-9, edge, np.nextafter(edge, 0), np.nextafter(edge, 1), 1e-8,
          2.0**-26, 0.3, -2.5, np.pi / 2]
    for x in xs + [-x for x in xs]:
        c, s = cs(x)
        assert (c, s) == (math.cos(x), math.sin(x)) and math.copysign(1, s) == math.copysign(1, x), x


def test_a_pickled_model_packs_afresh():
    """The packed arrays live beside the model, not in it: a pickle carries none (they have the layout of
    the eelsim that made them, and one from another version would be read with this one's offsets), and
    they go when the model goes."""
    import gc
    import pickle

    from eelsim.fast.pack.model import PACKED

    model = paper_model(3)
    a = simulate(model, TravellingWave(), 0.1, 5e-3)
    assert model in PACKED and "cache" not in vars(model)
    copy = pickle.loads(pickle.dumps(model))
    assert copy not in PACKED
    gc.collect()  # models other tests left in reference cycles go now, not during the count below
    before = len(PACKED)
    gone = paper_model(2)
    simulate(gone, TravellingWave(), 0.02, 5e-3)
    assert len(PACKED) == before + 1
    del gone
    gc.collect()
    assert len(PACKED) == before
    b = simulate(copy, TravellingWave(), 0.1, 5e-3)
    assert b.info["backend"] == "fast" and np.array_equal(a.head_position, b.head_position)


def test_batch_refuses_a_gait_that_leaves_the_workspace():
    # the check simulate runs, once per distinct gait: never finite numbers for a refused member
    model = paper_model(12)
    gaits = [TravellingWave(), TravellingWave(amplitude=1.0, axis="pitch")]
    with pytest.raises(WorkspaceError, match="member 1: module 10, leg 1"):
        fast.simulate_batch(model, gaits, 2.0, 1e-2)
    res = fast.simulate_batch(model, gaits, 2.0, 1e-2, errors="nan")
    assert res.failed.tolist() == [False, True] and np.isnan(res.head_position[1]).all()
    assert res.reasons[0] is None and res.reasons[1].startswith("WorkspaceError: module 10, leg 1")
    assert np.isfinite(res.head_position[0]).all()
    unchecked = fast.simulate_batch(model, gaits, 2.0, 1e-2, errors="nan", check_workspace=False)
    assert not unchecked.failed.any()  # skipped on request, as simulate(check_workspace=False)


def test_output_memory_is_reused_only_when_every_array_of_a_run_is_gone():
    import gc

    from eelsim.fast.loops import prescribed as loop
    from eelsim.fast.runtime import memory

    memory.release()
    model = paper_model(3)
    a = simulate(model, TravellingWave(), 0.5, 1e-2)
    keep = a.body_rotations[::2]  # a view of one field outlives its result
    ref = keep.copy()
    del a
    gc.collect()
    b = simulate(model, TravellingWave(amplitude=0.1), 0.5, 1e-2)
    assert not loop.allocate.reused and not np.shares_memory(keep, b.body_rotations)
    np.testing.assert_array_equal(keep, ref)  # untouched by the second run
    del keep, b
    gc.collect()
    c = simulate(model, TravellingWave(), 0.5, 1e-2)
    assert loop.allocate.reused
    assert_same_result(c, simulate(model, TravellingWave(), 0.5, 1e-2, backend="reference"))
    memory.release()


def test_buffer_pool_survives_a_finaliser_inside_its_own_bookkeeping():
    # a result freed by the cyclic collector while the pool sorts its buffers must not deadlock
    import subprocess
    import sys

    code = "\n".join([
        "import gc, numpy as np", "from eelsim.fast.runtime import memory",
        "class Cyc:", "    def __init__(s, a): s.a = a; s.me = s",
        "for threshold in range(1, 13):",  # the collector then runs at some allocation inside the pool
        "    a, _ = memory.carve([((10,), np.float64)]); b, _ = memory.carve([((10,), np.float64)])",
        "    gc.disable(); gc.collect(); Cyc(a[0]); del a; gc.set_threshold(threshold); gc.enable()",
        "    del b; c, reused = memory.carve([((10,), np.float64)]); del c",
        "print('ok')"])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "ok", out.stderr


def test_a_small_run_does_not_pin_a_large_buffer():
    import gc

    from eelsim.fast.runtime import memory

    memory.release()
    big, _ = memory.carve([((1 << 20,), np.float64)])
    del big
    gc.collect()
    small, reused = memory.carve([((10,), np.float64)])
    assert not reused and small[0].base.base.obj.nbytes < 1 << 20
    memory.release()


def test_review_fixes_of_the_fast_entries():
    # vacuum: the head's linear velocity never reaches the result, yet a NaN in it is refused
    vac = paper_model(4, fluid=None)
    z = np.zeros((4, 3))
    nu = np.array([np.nan, 0, 0, 0, 0, 0.1])
    for backend in ("auto", "reference"):
        with pytest.raises(ValueError, match="head_twist: expected finite values"):
            eelsim.head_acceleration(vac, nu, z, z, z, backend=backend)
    # out= is written only on success, and both backends validate it alike
    out = np.full(6, 7.0)
    with pytest.raises(ValueError, match="theta"):
        eelsim.head_acceleration(vac, np.zeros(6), z + np.nan, z, z, out=out)
    assert (out == 7.0).all()
    for backend in ("auto", "reference"):
        with pytest.raises(ValueError, match="out: expected a writable C-contiguous float64"):
            eelsim.head_acceleration(vac, np.zeros(6), z, z, z, out=np.zeros(6, np.float32), backend=backend)
    # numpy booleans mean what Python booleans mean
    legged = paper_model(4)
    w = z + 0.1  # moving joints: non-zero motor torques
    r = eelsim.inverse_dynamics(legged, np.zeros(6), z, w, w, motors=np.True_, check=np.True_)
    plain = eelsim.inverse_dynamics(legged, np.zeros(6), z, w, w, motors=True, check=True)
    assert np.abs(plain.motor_torques).max() > 1e-3 and np.array_equal(r.motor_torques, plain.motor_torques)
    with pytest.raises(ValueError, match="theta"):
        eelsim.inverse_dynamics(legged, np.zeros(6), z + np.nan, z, z, check=np.True_)
    # the compact batch's times do not depend on which member failed
    y0 = np.zeros((2, 13))
    y0[:, 6] = 1.0
    y0[0, 7] = 2e3  # member 0 diverges at once
    res = fast.simulate_batch(paper_model(3), TravellingWave(), 0.1, 1e-2, initial_states=y0, errors="nan", t0=5.0)
    np.testing.assert_allclose(res.time, 5.0 + 1e-2 * np.arange(11), rtol=0, atol=1e-12)


def test_a_changed_strip_model_runs_on_the_reference_path():
    from eelsim.fluid.strip import MorisonTerms

    class Stiffer(MorisonTerms):  # a user's variation of the paper's reactive term
        def reactive_wrench(self, V):
            return 2.0 * super().reactive_wrench(V)

    @dataclasses.dataclass(frozen=True)
    class StifferFluid(Morison):
        terms_class = Stiffer

    m = paper_model(3, fluid=StifferFluid())
    assert fast.unsupported_reason(m) is not None
    state = random_state(np.random.default_rng(3), 3)
    with pytest.warns(eelsim.EelsimWarning, match="reference path"):
        auto = eelsim.head_acceleration(m, *state)
    np.testing.assert_array_equal(auto, eelsim.head_acceleration(m, *state, backend="reference"))
    assert rel(auto, eelsim.head_acceleration(paper_model(3), *state)) > 1e-6  # not the plain Morison


def test_a_registered_custom_model_by_name_is_refused_in_one_line():
    with pytest.raises(ValueError, match="not a strip model.*pass an instance"):
        paper_model(3, fluid="linear-drag-test")


def test_one_public_gait_check_and_one_batch_result_type():
    import eelsim
    from eelsim.robot.gait_check import pre_check

    model = paper_model(6)
    for gait in (TravellingWave(), TravellingWave(amplitude=1.0, axis="pitch")):
        quick = eelsim.check_gait(model, gait, 4.0, quick=True)
        ref = pre_check(model, gait, 4.0)
        assert quick.ok == ref.ok and (quick.first is None) == (ref.first is None)
        assert eelsim.check_gait(model, gait, 4.0).ok == quick.ok  # the full report agrees on the verdict
    with pytest.raises(TypeError, match=r"^check_gait: quick=True takes no \['s_max'\]"):
        eelsim.check_gait(model, TravellingWave(), 1.0, quick=True, s_max=2.0)
    full = eelsim.simulate_batch(model, [TravellingWave(), TravellingWave(amplitude=0.1)], 0.1, 5e-3, full=True)
    compact = eelsim.simulate_batch(model, [TravellingWave(), TravellingWave(amplitude=0.1)], 0.1, 5e-3)
    assert type(full) is type(compact) is eelsim.BatchResult and len(full.results) == 2 and compact.results == ()
    np.testing.assert_array_equal(full.head_position, compact.head_position)
