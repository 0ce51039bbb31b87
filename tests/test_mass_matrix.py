"""eelsim.mass_matrix (docs/model.md §19): against Pinocchio's crba in vacuum, against the body + fluid
kinetic energy of the kinematics' twists and of energy_budget, against the inverse and forward dynamics
of every fluid model, symmetry and definiteness, and its argument errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import eelsim
from eelsim import export
from eelsim.dynamics.kinematics import forward_kinematics

N = 5  # modules: 3-D coupling through every joint, fast
FLUIDS = (None, "morison", "kirchhoff", "lighthill")


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module", params=FLUIDS, ids=lambda f: f or "vacuum")
def model(request):
    return eelsim.paper_model(N, fluid=request.param, leg_length=None)


def random_state(rng, n, scale=0.6):
    """Head twist ν (6,), Θ and Θ̇ (n, 3): every module off its home pose in all three angles."""
    return rng.normal(size=6), scale * rng.uniform(-1, 1, (n, 3)), rng.normal(size=(n, 3))


def test_vacuum_mass_matrix_equals_pinocchio_crba(rng):
    # Pinocchio's free flyer has v = [v_0; ω_0] in Σ_0 and RX, RY, RZ per module (export.py's docstring):
    # its generalized velocity is u itself, so no change of coordinates; measured 1.4e-16 relative to max|M|
    pin = pytest.importorskip("pinocchio")
    model = eelsim.paper_model(N, fluid=None, leg_length=None)
    pm = export.to_pinocchio(model)
    data = pm.createData()
    worst = 0.0
    for _ in range(10):
        nu, th, thd = random_state(rng, N, scale=1.2)
        q, _ = export.pinocchio_state(model, nu, th, thd, head_position=rng.normal(size=3),
                                      head_orientation=Rotation.random(random_state=rng).as_quat())
        Mp = pin.crba(pm, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        worst = max(worst, rel(eelsim.mass_matrix(model, th), Mp))
    print(f"\nMEASURED mass_matrix vs Pinocchio crba (vacuum): {worst:.3g}")
    assert worst <= 1e-10


def test_half_u_M_u_is_the_body_and_fluid_kinetic_energy(model, rng):
    # ½ uᵀ M u = Σ_k ½ V_kᵀ (J_k + J^a_k) V_k with V_k from forward_kinematics (eq. 3); measured 4e-16
    worst = 0.0
    Ja = 0.0 if model.fluid_terms is None else model.fluid_terms.added_inertia
    for _ in range(10):
        nu, th, thd = random_state(rng, N)
        u = np.concatenate([nu, thd.ravel()])
        V = forward_kinematics(model.joint_offsets, nu, th, thd, np.zeros_like(th)).twist
        ke = 0.5 * np.einsum("ka,kab,kb->", V, model.rigid_inertia + Ja, V)
        worst = max(worst, abs(0.5 * u @ eelsim.mass_matrix(model, th) @ u - ke) / ke)
    print(f"\nMEASURED ½uᵀMu vs body + fluid kinetic energy ({model.fluid and model.fluid.name}): {worst:.3g}")
    assert worst <= 1e-12
    if model.fluid is not None:  # the fluid's share is not negligible: the check sees J^a
        rigid = 0.5 * u @ eelsim.mass_matrix(model.replace(fluid=None), th) @ u
        assert abs(rigid - ke) / ke > 0.05


def test_half_u_M_u_equals_energy_budget_along_a_3d_swim():
    # the kinetic energy of eelsim.energy_budget at every sample of a short 3-D swim; measured 3e-16
    model = eelsim.paper_model(N, fluid="kirchhoff", leg_length=None)
    gait = eelsim.GaitSum((eelsim.TravellingWave(amplitude=0.3, ramp_time=0.1),
                           eelsim.TravellingWave(amplitude=0.2, axis="pitch", period=1.7, ramp_time=0.1)))
    swim = eelsim.simulate(model, gait, 0.3, 0.01, backend="reference", check_workspace=False)
    ke = eelsim.energy_budget(model, swim).kinetic
    u = np.concatenate([swim.head_twist, swim.theta_dot.reshape(len(swim.time), -1)], axis=1)
    ke_m = np.array([0.5 * x @ eelsim.mass_matrix(model, th) @ x for x, th in zip(u, swim.theta, strict=True)])
    err = float(np.max(np.abs(ke_m - ke)[1:] / ke[1:]))  # sample 0 is at rest (0 = 0)
    print(f"\nMEASURED ½uᵀMu vs energy_budget kinetic, 3-D kirchhoff swim: {err:.3g}")
    assert ke[-1] > 0 and abs(ke_m[0]) == ke[0] == 0.0 and err <= 1e-12


def test_M_times_acceleration_is_the_inverse_dynamics_at_rest(model, rng):
    # At zero velocity every fluid's velocity wrench f'_e vanishes (drag ∝ |V|V, β_am, Kirchhoff's and
    # Lighthill's terms quadratic in V), so the equations of motion are M [V̇_0; Θ̈] = [0; τ_Θ] exactly
    # for every model (the head is free). The residual, relative to max|M| · max|[V̇_0; Θ̈]| (the size of
    # the summed terms), measured 1.5e-16 over the four models
    worst = 0.0
    for _ in range(10):
        _, th, thdd = random_state(rng, N)
        res = eelsim.inverse_dynamics(model, np.zeros(6), th, np.zeros((N, 3)), thdd, backend="reference")
        x = np.concatenate([res.head_acceleration, thdd.ravel()])
        M = eelsim.mass_matrix(model, th)
        r = M @ x - np.concatenate([np.zeros(6), res.generalized_forces.ravel()])
        worst = max(worst, float(np.max(np.abs(r)) / (np.max(np.abs(M)) * np.max(np.abs(x)))))
    assert worst <= 1e-14


def test_M_inverse_is_the_forward_dynamics_response_to_torque(model, rng):
    # At any velocity the bias h(ν, Θ, Θ̇) does not depend on τ: ü(τ) − ü(0) = M⁻¹ [0; τ] exactly for
    # every model (the ABA of docs/model.md §18). Both sides are solves with cond(M) ≈ 2e4, so rounding
    # allows ≈ cond · ε ≈ 5e-12 relative; measured 2.5e-13
    worst = 0.0
    for _ in range(5):
        nu, th, thd = random_state(rng, N)
        tau = rng.normal(size=(N, 3))
        a1, a0 = (eelsim.forward_dynamics(model, nu, th, thd, t, backend="reference") for t in (tau, None))
        du = np.concatenate([a1.head_acceleration - a0.head_acceleration, (a1.theta_ddot - a0.theta_ddot).ravel()])
        M = eelsim.mass_matrix(model, th)
        worst = max(worst, rel(du, np.linalg.solve(M, np.concatenate([np.zeros(6), tau.ravel()]))))
    assert worst <= 5e-12


def test_symmetric_positive_definite_and_singular_only_at_cos_phi_zero(model, rng):
    for _ in range(5):
        _, th, _ = random_state(rng, N, scale=1.4)
        M = eelsim.mass_matrix(model, th)
        assert M.shape == (6 + 3 * N, 6 + 3 * N)
        np.testing.assert_array_equal(M, M.T)  # exactly: the lower triangle mirrors the upper one
        assert np.linalg.eigvalsh(M).min() > 1e-8 * np.abs(M).max()  # measured ≥ 5e-6 relative
    th = np.zeros((N, 3))
    th[2, 1] = np.pi / 2  # module 3 at the RPY singularity: ^3Ω (eq. 12) has rank 2, so has M's column block
    M = eelsim.mass_matrix(model, th)
    assert abs(np.linalg.eigvalsh(M).min()) <= 1e-15 * np.abs(M).max()  # measured 6e-18


def test_fluid_adds_its_added_inertia_at_home():
    # at Θ = 0 every body is on x_0: the head block is Σ_k T_kᵀ J^tot_k T_k, so M_fluid − M_vacuum is the
    # fluid's Σ_k T_kᵀ J^a_k T_k; checked on the head block of a one-module robot by hand. Measured 0.
    wet, dry = (eelsim.paper_model(1, fluid=f, leg_length=None) for f in ("morison", None))
    d = wet.joint_offsets[0]
    T = np.eye(6)
    T[:3, 3:] = -np.array([[0, 0, 0], [0, 0, -d], [0, d, 0]])  # −P̂, P = [d, 0, 0] (eq. 2 with R = 1)
    Ja = wet.fluid_terms.added_inertia
    expect = Ja[0] + T.T @ Ja[1] @ T
    diff = eelsim.mass_matrix(wet, np.zeros((1, 3))) - eelsim.mass_matrix(dry, np.zeros((1, 3)))
    assert np.abs(diff[:6, :6] - expect).max() <= 1e-14 * np.abs(expect).max()
    assert np.abs(diff[6:, 6:] - Ja[1][3:, 3:]).max() <= 1e-14 * np.abs(expect).max()  # Ω = 1 at home


@pytest.mark.parametrize("model_arg, theta, exc, match", [
    ("paper", np.zeros((N, 3)), TypeError, "model: expected an EelModel"),
    (None, np.zeros((N - 1, 3)), ValueError, r"theta: expected shape \(5, 3\), got \(4, 3\)"),
    (None, np.zeros(3 * N), ValueError, r"theta: expected shape \(5, 3\), got \(15,\)"),
    (None, np.full((N, 3), np.nan), ValueError, "theta: expected finite values"),
    (None, [["a"] * 3] * N, ValueError, "theta: expected an array of real numbers"),
    (None, np.zeros((N, 3)) * 1j, TypeError, "theta: expected real numbers, got complex"),
])
def test_bad_arguments_are_named(model_arg, theta, exc, match):
    model = eelsim.paper_model(N, fluid=None, leg_length=None) if model_arg is None else model_arg
    with pytest.raises(exc, match=match):
        eelsim.mass_matrix(model, theta)
