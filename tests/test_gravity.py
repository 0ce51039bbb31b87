"""Gravity and buoyancy (docs/model.md §21): the checks of that section.

(a) at g = 0 the gravity code does not run, so results are today's bit for bit; a neutrally buoyant
    robot with coincident centres under g > 0 swims as at g = 0 (≤ 1e-12 m);
(b) a robot denser than water, at rest, accelerates as the 6×6 composite (body + added) solve predicts;
(c) a ballasted robot released with a roll angle oscillates about upright with the metacentric period;
(d) the README's 3-D gait keeps its roll bounded with ballast;
(e) forward ∘ inverse with gravity; both backends agree; uniform gravity in vacuum is a free fall.
"""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim import GaitSum, TravellingWave, config
from eelsim.control import PD, ComputedTorque
from eelsim.core.spatial import screw_transform
from eelsim.dynamics import passes
from eelsim.dynamics.gravity import gravity_in_head
from eelsim.errors import ConfigError
from eelsim.robot.bodies import Ballast

G = 9.81
GAIT_3D = GaitSum((TravellingWave(period=3.0), TravellingWave(period=3.0, axis="pitch", amplitude=0.05)))
STILL = TravellingWave(amplitude=0.0)  # Θ = 0 at all times
BALLAST = dict(gravity=G, ballast_mass=0.3, ballast_offset=(0.0, -0.05))  # 0.3 kg per body, 5 cm below the axis


def _quat_x(angle):
    return np.array([np.sin(angle / 2), 0.0, 0.0, np.cos(angle / 2)])


def _roll(q):
    """Head roll: the angle of y_0 about x_w, atan2(R_21, R_22) of the head rotation."""
    x, y, z, w = np.asarray(q).T
    return np.arctan2(2 * (y * z + x * w), 1 - 2 * (x * x + y * y))


def _random_state(n, seed, scale=0.1):
    rng = np.random.default_rng(seed)
    th, thd, thdd = (scale * rng.normal(size=(n, 3)) for _ in range(3))
    q = rng.normal(size=4)
    return 0.2 * rng.normal(size=6), th, thd, thdd, q / np.linalg.norm(q)


# --- (a) g = 0 and the neutral robot -------------------------------------------------------------

def test_zero_gravity_runs_no_gravity_code(monkeypatch):
    # the reference path: the gravity wrenches are never formed at g = 0 (so every result is today's)
    def boom(*args):
        raise AssertionError("gravity code ran at g = 0")

    monkeypatch.setattr(passes, "gravity_wrenches", boom)
    m = eelsim.paper_model()
    assert m.gravity == 0.0
    nu, th, thd, thdd, q = _random_state(m.n_modules, 1)
    eelsim.inverse_dynamics(m, nu, th, thd, thdd, head_orientation=q, backend="reference")
    eelsim.forward_dynamics(m, nu, th, thd, np.zeros_like(th), head_orientation=q, backend="reference")
    eelsim.simulate(m, GAIT_3D, 0.05, 5e-3, backend="reference")
    # the fast path: its header flag is off, which skips the gravity kernel (kernels.twists_biases)
    from eelsim.fast.pack.model import H_GRAVITY, packed
    assert packed(m).hdr[H_GRAVITY] == 0 and packed(eelsim.paper_model(gravity=G)).hdr[H_GRAVITY] == 1


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_zero_gravity_ignores_the_attitude_bit_for_bit(backend):
    m = eelsim.paper_model()
    nu, th, thd, thdd, q = _random_state(m.n_modules, 2)
    a = eelsim.inverse_dynamics(m, nu, th, thd, thdd, backend=backend)
    b = eelsim.inverse_dynamics(m, nu, th, thd, thdd, head_orientation=q, backend=backend)
    assert np.array_equal(a.wrenches, b.wrenches) and np.array_equal(a.head_acceleration, b.head_acceleration)
    ha = eelsim.head_acceleration(m, nu, th, thd, thdd, head_orientation=q, backend=backend)
    assert np.array_equal(ha, a.head_acceleration)
    f0 = eelsim.forward_dynamics(m, nu, th, thd, a.generalized_forces, backend=backend)
    f1 = eelsim.forward_dynamics(m, nu, th, thd, a.generalized_forces, head_orientation=q, backend=backend)
    assert np.array_equal(f0.theta_ddot, f1.theta_ddot)


def test_neutral_robot_has_exactly_no_net_weight():
    m = eelsim.paper_model(gravity=G)
    # (ρ_b − ρ_f) V with ρ_b = ρ_f: exactly zero, so g > 0 adds exact zeros to the biases
    assert np.all(m.net_mass == 0.0) and np.all(m.net_first_moment == 0.0)
    assert m.fingerprint != eelsim.paper_model().fingerprint
    assert eelsim.paper_model(gravity=0.0).fingerprint == eelsim.paper_model().fingerprint


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_neutral_robot_with_gravity_swims_as_without(backend):
    # the 3-D gait turns the head, so the attitude feeds the (zero) gravity wrenches; 1.5 s
    duration = 1.5 if backend == "reference" else 3.0
    a = eelsim.simulate(eelsim.paper_model(), GAIT_3D, duration, 5e-3, backend=backend)
    b = eelsim.simulate(eelsim.paper_model(gravity=G), GAIT_3D, duration, 5e-3, backend=backend)
    assert np.max(np.abs(a.head_position - b.head_position)) <= 1e-12  # m, the decision's bound
    assert np.max(np.abs(a.head_orientation - b.head_orientation)) <= 1e-12


def test_neutral_torque_driven_swim_with_gravity_is_unchanged():
    ctl = PD(GAIT_3D)
    a = eelsim.simulate(eelsim.paper_model(), ctl, 1.0, 2e-3)
    b = eelsim.simulate(eelsim.paper_model(gravity=G), ctl, 1.0, 2e-3)
    assert np.max(np.abs(a.head_position - b.head_position)) <= 1e-12  # m
    assert np.max(np.abs(a.theta - b.theta)) <= 1e-12  # rad


# --- (b) sinking -----------------------------------------------------------------------------------

def _composite_at_rest(m, q):
    """V̇_0 of the straight robot at rest from the 6×6 composite solve: J^c_0 = Σ ^kT_0ᵀ J^tot_k ^kT_0 and the
    net gravity–buoyancy wrench Σ ^kT_0ᵀ F_gk at O_0 (body k at x = X_k on x_0, Σ_k parallel to Σ_0)."""
    X = np.r_[0.0, m.joint_positions[:-1]]
    g = gravity_in_head(m.gravity, q)
    J, F = np.zeros((6, 6)), np.zeros(6)
    for k in range(m.n_bodies):
        T = screw_transform(np.eye(3), np.array([X[k], 0.0, 0.0]))  # ^kT_0
        J += T.T @ m.inertia_total[k] @ T
        F += T.T @ np.r_[m.net_mass[k] * g, np.cross(m.net_first_moment[k], g)]
    return np.linalg.solve(J, F)


def test_uniformly_dense_robot_at_rest_heaves_as_the_analytic_value():
    # excess weight and added mass along z are both ∝ the section area π a b r(s)², nose cap included, so the
    # straight robot at rest heaves without pitching: v̇_z = −Δm g / (M + A_33)
    m = eelsim.paper_model(gravity=G, body_density=1100.0)  # 10 % denser than water
    z = np.zeros((m.n_modules, 3))
    A33 = float(m.fluid_terms.added_inertia[:, 2, 2].sum())
    heave = -float(m.net_mass.sum()) * G / (m.total_mass + A33)
    for backend in ("reference", "fast"):
        acc = eelsim.head_acceleration(m, np.zeros(6), z, z, z, backend=backend)
        assert abs(acc[2] - heave) <= 1e-12 and np.max(np.abs(np.delete(acc, 2))) <= 1e-12  # m/s², rad/s²
    assert -0.1 / 1.1 * G < heave < 0  # slower than (ρ_b − ρ_f)/ρ_b g: the water's added mass


HEAVY_HEAD = np.r_[1300.0, np.full(12, 1000.0)]  # a heavy head on a neutral body: heave and pitch couple


@pytest.mark.parametrize("q", [np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.1, -0.2, 0.3, 0.9])])
def test_dense_robot_at_rest_accelerates_as_the_composite_solve(q):
    q = q / np.linalg.norm(q)
    m = eelsim.paper_model(gravity=G, body_density=HEAVY_HEAD)
    z = np.zeros((m.n_modules, 3))
    expected = _composite_at_rest(m, q)
    for backend in ("reference", "fast"):
        got = eelsim.head_acceleration(m, np.zeros(6), z, z, z, head_orientation=q, backend=backend)
        assert np.max(np.abs(got - expected)) <= 1e-12  # m/s², rad/s² (values ≈0.3)
    if q[3] == 1.0:  # the head sinks and pitches nose down (ω̇_y < 0 lifts the tail at +x_0)
        assert expected[2] < -0.1 and expected[4] < -0.1


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_dense_robot_released_at_rest_sinks(backend):
    m = eelsim.paper_model(gravity=G, body_density=HEAVY_HEAD)
    z = np.zeros((m.n_modules, 3))
    r = eelsim.simulate(m, STILL, 0.1, 5e-3, backend=backend)
    expected = _composite_at_rest(m, np.array([0.0, 0.0, 0.0, 1.0]))
    assert np.max(np.abs(r.head_acceleration[0] - expected)) <= 1e-12
    # z(t) = ½ a_z t², ω_y = ω̇_y t while the drag (∝ v²) and the turn are still small: within 1 % at 0.1 s
    assert r.head_position[-1, 2] == pytest.approx(0.5 * expected[2] * 0.1**2, rel=1e-2)
    assert r.head_twist[-1, 4] == pytest.approx(expected[4] * 0.1, rel=1e-2)
    assert np.array_equal(z, r.theta[-1])


# --- (c) roll restoring ----------------------------------------------------------------------------

def _metacentric_period(m):
    """2π √((I_xx + A_44) / (W BG)): I_xx and A_44 about the straight robot's x axis, W = M g and BG the
    centre of mass's depth below the centre of buoyancy (on the axis)."""
    Ixx = float(m.inertia[:, 0, 0].sum())
    A44 = 0.0 if m.fluid_terms is None else float(m.fluid_terms.added_inertia[:, 3, 3].sum())
    M = m.total_mass
    BG = -float(m.first_moment[:, 2].sum()) / M
    return 2 * np.pi * np.sqrt((Ixx + A44) / (M * m.gravity * BG)), BG


def _period_from_zero_crossings(t, x):
    s = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    tz = t[s] - x[s] * (t[s + 1] - t[s]) / (x[s + 1] - x[s])  # linear interpolation
    assert len(tz) >= 3
    return 2 * float(np.mean(np.diff(tz)))


@pytest.mark.parametrize("driver", ["prescribed", "pd"])
def test_ballasted_robot_rolls_back_with_the_metacentric_period(driver):  # measured: 0.1 % off
    m = eelsim.paper_model(**BALLAST)
    period, BG = _metacentric_period(m)
    assert BG > 0 and 0.5 < period < 2.0  # s: a few periods fit in 4 s
    y0 = np.zeros(13)
    y0[3:7] = _quat_x(0.1)  # 0.1 rad of roll, joints straight, at rest
    run = STILL if driver == "prescribed" else PD(STILL)  # PD holds Θ = 0
    r = eelsim.simulate(m, run, 4.0, 5e-3 if driver == "prescribed" else 2e-3, initial_state=y0)
    roll = _roll(r.head_orientation)
    measured = _period_from_zero_crossings(r.time, roll)
    assert abs(measured / period - 1) < 0.10  # the decision's 10 %
    assert np.max(np.abs(roll)) <= 0.1 + 1e-9  # about upright, never beyond the release angle (drag damps it)


# --- (d) the README's 3-D gait -------------------------------------------------------------------

def test_readme_3d_gait_keeps_its_roll_bounded_with_ballast():
    # 8 s (the report has the 20 s runs): without ballast the roll drifts away, with it it stays within a few degrees
    free = eelsim.simulate(eelsim.paper_model(gravity=G), GAIT_3D, 8.0, 5e-3, record_every=10)
    held = eelsim.simulate(eelsim.paper_model(**BALLAST), GAIT_3D, 8.0, 5e-3, record_every=10)
    roll_free, roll_held = np.abs(_roll(free.head_orientation)), np.abs(_roll(held.head_orientation))
    assert np.max(roll_held) < np.radians(10)
    assert np.max(roll_free) > 3 * np.max(roll_held)


# --- (e) consistency, both backends, free fall -----------------------------------------------------

MODELS = {
    "dense": dict(gravity=G, body_density=1100.0),
    "light, ballasted": dict(gravity=G, body_density=900.0, ballast_mass=0.2, ballast_offset=(0.02, -0.04),
                             ballast_bodies=(0, 3, 7)),
    "neutral, ballasted, Kirchhoff": dict(gravity=G, fluid="kirchhoff", **{k: v for k, v in BALLAST.items()
                                                                           if k != "gravity"}),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_forward_inverts_inverse_with_gravity(name):
    m = eelsim.paper_model(**MODELS[name])
    for seed in range(3):
        nu, th, thd, thdd, q = _random_state(m.n_modules, 10 + seed)
        inv = {b: eelsim.inverse_dynamics(m, nu, th, thd, thdd, head_orientation=q, backend=b, motors=False)
               for b in ("reference", "fast")}
        for b in ("reference", "fast"):
            fwd = eelsim.forward_dynamics(m, nu, th, thd, inv[b].generalized_forces, head_orientation=q, backend=b)
            # the tolerance of tests/test_forward_dynamics.py: 1e-10 relative
            assert np.max(np.abs(fwd.theta_ddot - thdd)) <= 1e-10 * max(1.0, np.max(np.abs(thdd)))
            assert np.max(np.abs(fwd.head_acceleration - inv[b].head_acceleration)) <= 1e-10
        # the two backends to 1e-12 (relative to the wrenches' size)
        f = inv["reference"].wrenches
        assert np.max(np.abs(inv["fast"].wrenches - f)) <= 1e-12 * max(1.0, np.max(np.abs(f)))
        ha = eelsim.head_acceleration(m, nu, th, thd, thdd, head_orientation=q, backend="fast")
        assert np.max(np.abs(ha - inv["reference"].head_acceleration)) <= 1e-12


def test_backends_agree_on_a_ballasted_swim():
    m = eelsim.paper_model(**MODELS["light, ballasted"])
    a = eelsim.simulate(m, GAIT_3D, 0.5, 5e-3, backend="reference")
    b = eelsim.simulate(m, GAIT_3D, 0.5, 5e-3, backend="fast")
    assert np.max(np.abs(a.head_position - b.head_position)) <= 1e-12  # m
    assert np.max(np.abs(a.wrenches - b.wrenches)) <= 1e-12 * np.max(np.abs(a.wrenches))
    # the fast path's Python-gait loop and the batch feed the attitude back too
    law = eelsim.FunctionGait(lambda t: GAIT_3D.evaluate(t, m))
    c = eelsim.simulate(m, law, 0.5, 5e-3, backend="fast")
    assert c.info["gait"] == "python" and np.max(np.abs(a.head_position - c.head_position)) <= 1e-12
    batch = eelsim.simulate_batch([m, m], [GAIT_3D, GAIT_3D], 0.5, 5e-3, full=True)
    assert np.array_equal(batch.results[1].head_position, b.head_position)
    for ctl in (PD(GAIT_3D), ComputedTorque(GAIT_3D)):  # the computed torque's inverse dynamics sees gravity too
        a = eelsim.simulate(m, ctl, 0.3, 2e-3, backend="reference")
        b = eelsim.simulate(m, ctl, 0.3, 2e-3, backend="fast")
        assert np.max(np.abs(a.head_position - b.head_position)) <= 1e-12  # m
        assert np.max(np.abs(a.theta - b.theta)) <= 1e-12  # rad


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_uniform_gravity_in_vacuum_is_a_free_fall(backend):
    # no buoyancy in vacuum: every body falls with g, so the head accelerates by g_0 more and nothing else changes
    m0 = eelsim.paper_model(fluid=None, body_density=1200.0)
    mg = eelsim.paper_model(fluid=None, body_density=1200.0, gravity=G, ballast_mass=0.1, ballast_offset=(0, -0.03))
    m0 = m0.replace(ballast=mg.ballast, density=mg.density)
    nu, th, thd, thdd, q = _random_state(m0.n_modules, 5)
    a = eelsim.inverse_dynamics(m0, nu, th, thd, thdd, backend=backend, motors=False)
    b = eelsim.inverse_dynamics(mg, nu, th, thd, thdd, head_orientation=q, backend=backend, motors=False)
    assert np.max(np.abs(b.head_acceleration - a.head_acceleration - np.r_[gravity_in_head(G, q), 0, 0, 0])) <= 1e-12
    assert np.max(np.abs(b.wrenches - a.wrenches)) <= 1e-12 * np.max(np.abs(a.wrenches))


# --- the model and the boundary --------------------------------------------------------------------

def test_ballast_updates_the_mass_properties():
    m0, m = eelsim.paper_model(), eelsim.paper_model(**BALLAST)
    V = m.volume
    # neutral: each body's mass with its ballast is its displaced water, to rounding
    assert np.allclose(m.mass, 1000.0 * V, rtol=1e-14, atol=0)
    assert np.allclose(m0.mass, 1000.0 * V, rtol=1e-14, atol=0)
    # the ballast at (x_B, 0, −0.05): MS_z = −0.3 × 0.05 per body, and its inertia about O_k is m (|p|² 1 − p pᵀ)
    assert np.allclose(m.first_moment[:, 2], -0.015, rtol=1e-14, atol=0)
    xb = m.buoyancy_centre[:, 0]
    p = np.stack([xb, np.zeros_like(xb), np.full_like(xb, -0.05)], 1)
    body = m.density[:, None, None] / 1000.0 * m0.inertia  # the body's own inertia at its lower density
    point = 0.3 * (np.einsum("ki,ki->k", p, p)[:, None, None] * np.eye(3) - np.einsum("ki,kj->kij", p, p))
    assert np.allclose(m.inertia, body + point, rtol=1e-12, atol=1e-15)


def test_head_orientation_is_checked():
    m = eelsim.paper_model(gravity=G)
    nu, th, thd, thdd, _ = _random_state(m.n_modules, 0)
    for bad, what in [((0, 0, 1), "shape"), ((0, 0, 0, 2.0), "unit quaternion"), ((np.nan, 0, 0, 1), "finite")]:
        for backend in ("fast", "reference"):
            with pytest.raises(ValueError, match=f"head_orientation.*{what}"):
                eelsim.inverse_dynamics(m, nu, th, thd, thdd, head_orientation=bad, backend=backend)
            with pytest.raises(ValueError, match="head_orientation"):
                eelsim.head_acceleration(m, nu, th, thd, thdd, head_orientation=bad, backend=backend)
            with pytest.raises(ValueError, match="head_orientation"):
                eelsim.forward_dynamics(m, nu, th, thd, head_orientation=bad, backend=backend)
    # within 1e-6 of unit norm: normalised, the same result as the unit quaternion
    q = np.array([0.1, 0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    a = eelsim.head_acceleration(m.replace(density=np.full(13, 1100.0)), nu, th, thd, thdd, head_orientation=q)
    b = eelsim.head_acceleration(m.replace(density=np.full(13, 1100.0)), nu, th, thd, thdd,
                                 head_orientation=q * (1 + 5e-7))
    assert np.max(np.abs(a - b)) <= 1e-13


def test_bad_gravity_and_ballast_are_refused_by_name():
    with pytest.raises(ValueError, match=r"gravity: expected .*≥ 0 and ≤ 1000.*got -1"):
        eelsim.paper_model(gravity=-1)
    with pytest.raises(ValueError, match=r"ballast\[0\]\.offset: expected a point inside body 0's section"):
        eelsim.paper_model(gravity=G, ballast_mass=0.1, ballast_offset=(0.0, -0.1))
    with pytest.raises(ValueError, match="ballast_bodies"):
        eelsim.paper_model(gravity=G, ballast_mass=0.1, ballast_bodies=(13,))
    with pytest.raises(ValueError, match="weighs more than the fluid it displaces"):
        eelsim.paper_model(gravity=G, ballast_mass=5.0)
    with pytest.raises(ValueError, match=r"ballast\[0\]\.mass"):
        eelsim.build_model([0.2, 0.2], 0.05, 0.05, ballast=[Ballast(0, -1.0)])
    with pytest.raises(ValueError, match="density.*differs from the fluid density"):  # no gravity: neutral only
        eelsim.paper_model(body_density=1100.0)


def test_environment_config_section():
    cfg = {"environment": {"gravity": G, "ballast_mass": 0.3, "ballast_z": -0.05}}
    m = config.model_from_config(cfg)
    assert m.fingerprint == eelsim.paper_model(**BALLAST).fingerprint
    assert config.model_from_config({}).fingerprint == eelsim.paper_model().fingerprint
    heavy = config.model_from_config({"robot": {"density": 1100.0}, "fluid": {"density": 1000.0},
                                      "environment": {"gravity": G}})
    assert np.allclose(heavy.net_mass, 0.1 * heavy.mass / 1.1, rtol=1e-12, atol=0)
    for raw, key in [({"environment": {"gravity": 2e3}}, "environment.gravity"),
                     ({"environment": {"ballast_mass": -1.0}}, "environment.ballast_mass"),
                     ({"environment": {"ballast_mass": 50.0}}, "environment.ballast_mass"),
                     ({"environment": {"ballast_bodies": [0, 0]}}, "environment.ballast_bodies"),
                     ({"environment": {"ballast_bodies": [13]}}, r"environment.ballast_bodies\[0\]"),
                     ({"environment": {"ballast_mass": 0.1, "ballast_z": -0.2}}, "environment.ballast_y"),
                     ({"environment": {"wind": 1.0}}, "environment.wind"),
                     ({"fluid": {"density": 1100.0}}, "fluid.density")]:
        with pytest.raises(ConfigError, match=key):
            config.model_from_config(raw)


def _potential(m, theta, q):
    """U = −Σ_k g_w·(Δm_k p_k + R_wk ΔMS_k): the potential of the weight minus buoyancy, g_w = [0, 0, −g]."""
    from eelsim.core.rotations import quat_to_matrix
    from eelsim.dynamics import body_poses

    Rw, pw = body_poses(m.joint_offsets, theta, quat_to_matrix(q), np.zeros(3))
    return m.gravity * float(np.sum(m.net_mass * pw[:, 2] + np.einsum("kj,kj->k", Rw[:, 2, :], m.net_first_moment)))


def test_gravity_wrenches_are_the_gradient_of_the_potential():
    # at rest with the head held, the joints hold the weight: τ_Θ = Ωᵀ n_k from the composite biases of −F_gk
    # (steps i–ii of §7) equals ∂U/∂Θ by central differences, an independent check of F_gk, of its frames and
    # of ΔMS × g's sign
    from eelsim.core.rotations import omega_rpy_child
    from eelsim.dynamics.passes import backward_composite, forward_velocities

    m = eelsim.paper_model(**MODELS["light, ballasted"])
    _, th, _, _, q = _random_state(m.n_modules, 21, scale=0.3)
    z = np.zeros_like(th)
    kin, beta, _ = forward_velocities(m, np.zeros(6), th, z, z, q)
    tau = np.einsum("kji,kj->ki", omega_rpy_child(th), backward_composite(m, kin, beta)[1][1:, 3:])
    h = 1e-6
    grad = np.empty_like(th)
    for j in range(m.n_modules):
        for i in range(3):
            d = np.zeros_like(th)
            d[j, i] = h
            grad[j, i] = (_potential(m, th + d, q) - _potential(m, th - d, q)) / (2 * h)
    # central differences: O(h²) ≈ 1e-12 plus the rounding of U, |U| ε / h ≈ 1e-8 N m; measured 6e-9 (τ up to 6 N m)
    assert np.max(np.abs(tau - grad)) <= 1e-8 * max(1.0, np.max(np.abs(tau)))
    assert np.max(np.abs(tau)) > 1e-2  # the check has something to check (N m)


def test_energy_budget_closes_with_the_gravity_work():
    """Kirchhoff, drag off, a ballasted robot heavier than water swimming the 3-D gait: the joints' work plus
    the work of weight and buoyancy equals Δ(KE_body + KE_fluid) (the quadrature error only); without the
    gravity work the books would be off by the potential energy released."""
    model = eelsim.paper_model(6, fluid="kirchhoff", drag=False, gravity=9.81, body_density=1050.0,
                               ballast_mass=0.2, ballast_offset=(0.0, -0.04))
    gait = eelsim.GaitSum((eelsim.TravellingWave(ramp_time=1.0),
                           eelsim.TravellingWave(axis="pitch", amplitude=0.05, ramp_time=1.0)))
    swim = eelsim.simulate(model, gait, 2.0, 1e-3)
    b = eelsim.energy_budget(model, swim, gait=gait)
    scale = float(np.max(np.abs(b.joint_work)) + np.max(np.abs(b.gravity_work)))
    assert np.max(np.abs(b.power_residual)) < 1e-9 * float(np.max(np.abs(b.joint_power)))
    assert np.max(np.abs(b.work_residual)) < 1e-9 * scale  # quintic-spline quadrature at dt = 1 ms
    assert np.max(np.abs(b.gravity_work)) > 1e3 * np.max(np.abs(b.work_residual))  # the term is not negligible
