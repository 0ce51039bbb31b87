"""Invariants of whole swims (docs/model.md §15 checks 4, 9, 10): momentum conservation in vacuum,
fourth-order convergence of RK4, independence of ρ and mirror symmetry."""

from __future__ import annotations

import brute_force as bf
import numpy as np
import pytest

import eelsim
from eelsim import GaitSum, TravellingWave, simulate

PLANAR = TravellingWave()
SPATIAL = GaitSum((TravellingWave(), TravellingWave(axis="pitch", amplitude=0.1, period=2.0, phase=0.7),
                   TravellingWave(axis="roll", amplitude=0.05, period=2.5, wavelength=1.0)))  # ramped: start at rest


# --- check 4: vacuum, momentum and centre of mass ------------------------------------------------

@pytest.fixture(scope="module", params=["planar", "spatial"])
def vacuum_swim(request, vacuum_model):
    # 5 s at dt = 2.5 ms with RK4 (docs/model.md §15.4), from rest
    gait = PLANAR if request.param == "planar" else SPATIAL
    return request.param, simulate(vacuum_model, gait, duration=5.0, dt=2.5e-3, record_every=10)


def test_vacuum_momentum_and_centre_of_mass_are_conserved(vacuum_model, vacuum_swim):
    # |p| ≤ 1e-9 M ℓ/T, |h_O| ≤ 1e-9 M ℓ²/T (about the fixed world origin), CoM drift ≤ 1e-9 ℓ,
    # computed in Σ_w from the recorded body twists, poses and rigid inertias (docs/model.md §15.4)
    name, res = vacuum_swim
    p_err, h_err, drift = bf.vacuum_errors(vacuum_model, res, PLANAR.period)
    bf.report(f"check 4 ({name}) |p| / (M l/T)", p_err)
    bf.report(f"check 4 ({name}) |h| / (M l^2/T)", h_err)
    bf.report(f"check 4 ({name}) CoM drift / l", drift)
    assert p_err < 1e-9 and h_err < 1e-9 and drift < 1e-9
    # the swim is not trivial: the head moves and turns
    assert np.ptp(res.head_position[:, 1]) > 1e-2 and np.max(np.abs(res.head_twist[:, 5])) > 1e-2
    if name == "spatial":
        assert np.ptp(res.head_position[:, 2]) > 1e-3


def test_head_twist_is_the_momentum_map(vacuum_model, vacuum_swim):
    # ν = −M_νν⁻¹ M_νΘ Θ̇ of the brute-force free-floating mass matrix at recorded samples: zero total
    # momentum in the head frame. Tolerance 1e-8 of the peak |ν| (RK4 error ~1e-10).
    name, res = vacuum_swim
    robot = bf.Robot.from_model(vacuum_model)
    scale = np.max(np.abs(res.head_twist))
    worst = 0.0
    for i in range(0, len(res.time), 25):
        Mm = robot.mass_matrix(res.theta[i])
        nu = -np.linalg.solve(Mm[:6, :6], Mm[:6, 6:] @ res.theta_dot[i].ravel())
        worst = max(worst, np.max(np.abs(nu - res.head_twist[i])) / scale)
    bf.report(f"check 4 ({name}) head twist vs momentum map, / max|nu|", worst)
    assert worst < 1e-8


def test_rk4_is_fourth_order():
    # head position after 2 s of the 3-D gait in water at dt = 20, 10, 5 ms: the successive differences
    # shrink by 2⁴; observed order in [3.6, 4.4]
    model = eelsim.paper_model(leg_length=None)
    p = [simulate(model, SPATIAL, 2.0, dt, record_every=10**6).head_position[-1] for dt in (0.02, 0.01, 0.005)]
    e1, e2 = np.linalg.norm(p[0] - p[1]), np.linalg.norm(p[1] - p[2])
    order = np.log2(e1 / e2)
    bf.report("check 4 RK4 observed order", order)
    bf.report("check 4 RK4 |p(10 ms) - p(5 ms)| [m]", e2)
    assert 3.6 <= order <= 4.4


# --- check 9: independence of ρ --------------------------------------------------------------------

@pytest.fixture(scope="module")
def swims_rho():
    out = {}
    for rho in (1.0, 1000.0):
        out[rho] = simulate(eelsim.paper_model(density=rho, leg_length=None), SPATIAL, 2.0, 0.01)
    return out


def test_trajectory_does_not_depend_on_density(swims_rho):
    # ρ = 1 and ρ = 1000: same trajectory to 1e-12 of the distance swum, wrenches × 1000 (rtol 1e-12)
    a, b = swims_rho[1.0], swims_rho[1000.0]
    dist = np.max(np.linalg.norm(b.head_position - b.head_position[0], axis=1))
    err = np.max(np.abs(a.head_position - b.head_position)) / dist
    err_q = np.max(np.abs(a.head_orientation - b.head_orientation))
    err_f = np.max(np.abs(1000.0 * a.wrenches - b.wrenches)) / np.max(np.abs(b.wrenches))
    bf.report("check 9 trajectory rho=1 vs 1000, / distance", err)
    bf.report("check 9 wrenches x1000, rel.", err_f)
    assert dist > 1e-3 and err < 1e-12 and err_q < 1e-12 and err_f < 1e-12


def test_motor_torques_scale_with_density_and_not_with_leg_length(rng):
    # Γ ∝ ρ exactly, and the torques do not depend on L_k (docs/model.md §8, §15.9); rtol 1e-12
    nu, th, thd, thdd = bf.random_state(rng, 12, amp=0.25)
    res = {(rho, L): eelsim.inverse_dynamics(eelsim.paper_model(density=rho, leg_length=L), nu, th, thd, thdd)
           for rho, L in ((1.0, 0.06), (1000.0, 0.06), (1000.0, 0.03))}
    g = {key: r.motor_torques for key, r in res.items()}
    assert all(v is not None for v in g.values())  # paper_model has legs: missing torques are a failure
    ref = g[(1000.0, 0.06)]
    assert np.max(np.abs(1000 * g[(1.0, 0.06)] - ref)) < 1e-12 * np.max(np.abs(ref))
    assert np.max(np.abs(g[(1000.0, 0.03)] - ref)) < 1e-12 * np.max(np.abs(ref))


# --- check 10: mirror symmetry and planarity -------------------------------------------------------

@pytest.fixture(scope="module")
def swims_mirror():
    model = eelsim.paper_model(leg_length=None)
    return [simulate(model, TravellingWave(amplitude=A), 3.0, 0.01) for A in (0.2, -0.2)]


# mirror y → −y: positions/forces (x, −y, z), axial vectors (−x, y, −z)
_MIRROR = np.array([1, -1, 1, -1, 1, -1])


def test_mirror_symmetry(swims_mirror):
    # A → −A flips y, yaw and the y force / x, z moment components; tolerance 1e-12 of each scale
    a, b = swims_mirror
    P = np.array([1, -1, 1])
    assert np.max(np.abs(a.head_position * P - b.head_position)) < 1e-12 * np.max(np.abs(a.head_position))
    assert np.max(np.abs(a.head_orientation * [-1, 1, -1, 1] - b.head_orientation)) < 1e-12  # yaw → −yaw
    assert np.max(np.abs(a.head_twist * _MIRROR - b.head_twist)) < 1e-12 * np.max(np.abs(a.head_twist))
    assert np.max(np.abs(a.theta + b.theta)) < 1e-15
    for name in ("wrenches", "fluid_wrenches", "body_twists"):
        x, y = getattr(a, name), getattr(b, name)
        err = np.max(np.abs(x * _MIRROR - y)) / np.max(np.abs(x))
        bf.report(f"check 10 mirror {name}, rel.", err)
        assert err < 1e-12, name


def test_planar_gait_stays_planar(swims_mirror):
    # z, roll and pitch exactly 0 (≤ 1e-15 absolute), and so are f_z, n_x, n_y
    for r in swims_mirror:
        assert np.max(np.abs(r.head_position[:, 2])) <= 1e-15
        assert np.max(np.abs(r.head_orientation[:, :2])) <= 1e-15
        assert np.max(np.abs(r.body_twists[..., [2, 3, 4]])) <= 1e-15
        assert np.max(np.abs(r.wrenches[..., [2, 3, 4]])) <= 1e-15
        assert np.max(np.abs(r.body_positions[..., 2])) <= 1e-15


def test_planar_motor_torques(swims_mirror, legged_model):
    # planar gait: Γ_k,3 = 0 and Γ_k,1 = −Γ_k,2 = (^k n_k)_z / 2 (docs/model.md §15.10), at recorded states
    r = swims_mirror[0]
    for i in range(0, len(r.time), 50):
        res = eelsim.inverse_dynamics(legged_model, r.head_twist[i], r.theta[i], r.theta_dot[i], r.theta_ddot[i])
        assert res.motor_torques is not None  # the fixture has legs: missing torques are a failure
        G, nz = res.motor_torques, res.joint_moments[:, 2]
        scale = max(np.max(np.abs(nz)), 1e-300)
        assert np.max(np.abs(G[:, 2])) <= 1e-12 * scale
        assert np.max(np.abs(G[:, 0] + G[:, 1])) <= 1e-12 * scale
        assert np.max(np.abs(G[:, 0] - nz / 2)) <= 1e-12 * scale
