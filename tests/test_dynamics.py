"""Inverse dynamics of section IV.B against independent solutions (docs/model.md §15 checks 5b, 6, 7),
rigid-body special cases, and input validation of the public core API."""

from __future__ import annotations

import math

import brute_force as bf
import numpy as np
import pytest

import eelsim
from eelsim import FunctionGait, SimulationDivergedError, build_model, inverse_dynamics, simulate


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


# --- check 5: head acceleration against the virtual-power brute force --------------------------

@pytest.mark.parametrize("fluid", [None, "morison"])
def test_head_acceleration_matches_brute_force(rng, fluid):
    # docs/model.md §15.5: random 3-D states, fluid off and on. The brute force solves
    # Σ Jac_kᵀ ((J_k + J^a_k) V̇_k + b_k + f'_ek) = [0; τ] on the free-floating mass matrix, with its
    # own slice-by-slice fluid (same Gauss–Legendre rule, N = 10). §15 asks 1e-6 relative; we assert
    # 1e-9 on the head acceleration, τ_Θ, the joint wrenches f_k and the fluid wrenches.
    model = eelsim.paper_model(fluid=fluid, leg_length=None)
    ref = bf.Robot.from_model(model)
    worst = dict(acc=0.0, tau=0.0, f=0.0, Vdot=0.0) | (dict(fe=0.0) if fluid else {})
    for _ in range(4):
        nu, th, thd, thdd = bf.random_state(rng, model.n_modules)
        r = inverse_dynamics(model, nu, th, thd, thdd)
        b = ref.solve(nu, th, thd, thdd)
        worst["acc"] = max(worst["acc"], rel(r.head_acceleration, b["head_acc"]))
        worst["tau"] = max(worst["tau"], rel(r.generalized_forces, b["tau"]))
        worst["f"] = max(worst["f"], rel(r.wrenches, b["f"]))
        worst["Vdot"] = max(worst["Vdot"], rel(r.body_accelerations, b["Vdot"]))
        if fluid:
            worst["fe"] = max(worst["fe"], rel(r.fluid_wrenches, b["fe"]))
    for key, val in worst.items():
        bf.report(f"check 5 ({fluid or 'vacuum'}) {key} rel. error vs brute force", val)
        assert val < 1e-9, (key, val)


def test_fluid_brute_force_is_not_trivially_zero(fluid_model, rng):
    # guard: the fluid terms are a sizeable part of the head acceleration at these states
    nu, th, thd, thdd = bf.random_state(rng, fluid_model.n_modules)
    vac = fluid_model.replace(fluid=None)
    a1 = inverse_dynamics(fluid_model, nu, th, thd, thdd).head_acceleration
    a0 = inverse_dynamics(vac, nu, th, thd, thdd).head_acceleration
    assert rel(a1, a0) > 0.1


def test_frozen_joints_move_as_one_rigid_body(vacuum_model, rng):
    # Θ constant, Θ̇ = Θ̈ = 0 in vacuum: the robot is one rigid body of inertia J_tot (about O_0, Σ_0),
    # J_tot ν̇ + ν ×* J_tot ν = 0 with ν̇ the component derivative; classical = ν̇ + [ω × v; 0].
    # Tolerance 1e-12 relative.
    n = vacuum_model.n_modules
    J = bf.rigid_inertia(vacuum_model.mass, vacuum_model.first_moment, vacuum_model.inertia)
    for _ in range(3):
        th = rng.uniform(-0.4, 0.4, (n, 3))
        nu = rng.normal(size=6)
        Rw, pw = bf.world_poses(vacuum_model.joint_offsets, th)  # head frame = world frame
        Jt = np.zeros((6, 6))
        for k in range(n + 1):
            X = np.zeros((6, 6))  # twist at O_0 (Σ_0) → same motion at O_k (Σ_k)
            X[:3, :3] = X[3:, 3:] = Rw[k].T
            X[:3, 3:] = -Rw[k].T @ bf.hat(pw[k])
            Jt += X.T @ J[k] @ X
        h = Jt @ nu
        cross_star = np.concatenate([np.cross(nu[3:], h[:3]), np.cross(nu[:3], h[:3]) + np.cross(nu[3:], h[3:])])
        expected = -np.linalg.solve(Jt, cross_star)
        expected[:3] += np.cross(nu[3:], nu[:3])
        r = inverse_dynamics(vacuum_model, nu, th, np.zeros((n, 3)), np.zeros((n, 3)))
        err = rel(r.head_acceleration, expected)
        assert err < 1e-12, err
        # and every body moves as a point of that single rigid body, from the brute-force poses: at
        # O_k (p_k, R_k in Σ_0), v_k = R_kᵀ(v + ω × p_k), ω_k = R_kᵀ ω and the classical acceleration
        # a_k = R_kᵀ(a + α × p_k + ω × (ω × p_k)), α_k = R_kᵀ α, with (a, α) = the head's
        a0, al0, v0, w0 = r.head_acceleration[:3], r.head_acceleration[3:], nu[:3], nu[3:]
        tw = np.array([np.r_[Rw[k].T @ (v0 + np.cross(w0, pw[k])), Rw[k].T @ w0] for k in range(n + 1)])
        acc = np.array([np.r_[Rw[k].T @ (a0 + np.cross(al0, pw[k]) + np.cross(w0, np.cross(w0, pw[k]))),
                              Rw[k].T @ al0] for k in range(n + 1)])
        assert rel(r.body_twists, tw) < 1e-13 and rel(r.body_accelerations, acc) < 1e-12
    bf.report("frozen joints: head acceleration rel. error vs composite rigid body", err)


@pytest.mark.parametrize("fluid", [None, "added-mass"])
def test_one_long_module_equals_two_welded_modules(rng, fluid):
    # one body of length 2d against two bodies of length d with the module between them held at
    # Θ ≡ 0: same masses, same head acceleration and same joint wrenches at the common joints.
    # In vacuum and with the (exactly integrated) added-mass fluid; tolerance 1e-12 relative.
    a, b, d = 0.065, 0.09, 0.16
    fl = None if fluid is None else eelsim.Morison(drag=False)
    long = build_model([d, 2 * d, d], a, b, nose_length=d / 2, fluid=fl)
    split = build_model([d, d, d, d], a, b, nose_length=d / 2, fluid=fl)
    assert math.isclose(long.total_mass, split.total_mass, rel_tol=1e-14)
    for _ in range(3):
        nu, th, thd, thdd = bf.random_state(rng, 2)
        weld = [np.insert(x, 1, 0.0, axis=0) for x in (th, thd, thdd)]
        r1 = inverse_dynamics(long, nu, th, thd, thdd)
        r2 = inverse_dynamics(split, nu, *weld)
        assert rel(r1.head_acceleration, r2.head_acceleration) < 1e-12
        assert rel(r1.wrenches, r2.wrenches[[0, 2]]) < 1e-12


# --- check 6: generalized forces from Lagrange's equations ------------------------------------

def test_generalized_forces_match_lagrange(fluid_model, rng):
    # τ_Θ = d/dt ∂T/∂Θ̇ − ∂T/∂Θ − Q_fluid,Θ, Q_fluid,Θ = −Σ (∂V_k/∂Θ̇)ᵀ f_ek (docs/model.md §15.6), with T the
    # rigid kinetic energy only. ∂T/∂Θ by complex step; ∂T/∂Θ̇ = Σ Jac_{k,Θ}ᵀ J_k V_k (T is quadratic),
    # differentiated in time by complex step along (Θ̇, ν̇, Θ̈), ν̇ the component derivative of the head
    # twist from the core's head acceleration. Tolerance 1e-9 relative.
    n = fluid_model.n_modules
    robot = bf.Robot.from_model(fluid_model, fluid=False)
    for _ in range(3):
        nu, th, thd, thdd = bf.random_state(rng, n)
        r = inverse_dynamics(fluid_model, nu, th, thd, thdd)
        nu_dot = r.head_acceleration - np.concatenate([np.cross(nu[3:], nu[:3]), np.zeros(3)])
        x = np.concatenate([nu, thd.ravel()])
        xdot = np.concatenate([nu_dot, thdd.ravel()])

        def p_theta(theta, xx):
            Jac = bf.jacobians(robot.d, theta)
            V = np.einsum("kai,i->ka", Jac, xx)
            return np.einsum("kai,kab,kb->i", Jac, robot.J, V)[6:]

        dpdt = p_theta(th + 1j * bf.CS * thd, x + 1j * bf.CS * xdot).imag / bf.CS
        dTdth = np.array([robot.kinetic_energy(th + 1j * bf.CS * e.reshape(n, 3), x).imag / bf.CS
                          for e in np.eye(3 * n)])
        Jac = bf.jacobians(robot.d, th)
        Q = -np.einsum("kai,ka->i", Jac, r.fluid_wrenches)[6:]
        tau = (dpdt - dTdth - Q).reshape(n, 3)
        err = rel(r.generalized_forces, tau)
        assert err < 1e-9, err
    bf.report("check 6 tau_Theta rel. error vs Lagrange", err)


# --- check 7: power balance -------------------------------------------------------------------

def _power_terms(model, r):
    V, A = r.body_twists, r.body_accelerations
    J = model.rigid_inertia
    comp = A.copy()
    comp[:, :3] -= np.cross(V[:, 3:], V[:, :3])  # classical → derivative of the Σ_k components
    dKE = float(np.einsum("ka,kab,kb->", V, J, comp))
    fluid = float(np.einsum("ka,ka->", r.fluid_wrenches, V))  # (f'_ek + J^a_k V̇_k)·V_k
    return dKE, fluid


def test_power_balance_generalized_forces(fluid_model, rng):
    # Σ τ_Θ·Θ̇ = dKE/dt + Σ (f'_ek + J^a_k V̇_k)·V_k, dKE/dt = Σ V_kᵀ J_k (V̇_k − [ω_k × v_k; 0])
    # (docs/model.md §15.7, without legs). Tolerance 1e-10 relative to the largest term.
    for _ in range(5):
        nu, th, thd, thdd = bf.random_state(rng, fluid_model.n_modules)
        r = inverse_dynamics(fluid_model, nu, th, thd, thdd)
        dKE, fl = _power_terms(fluid_model, r)
        lhs = float(np.sum(r.generalized_forces * thd))
        err = abs(lhs - dKE - fl) / max(abs(lhs), abs(dKE), abs(fl))
        assert err < 1e-10, err
    bf.report("check 7 sum tau.Theta_dot power balance rel. error", err)


def test_power_balance_motor_torques(legged_model, rng):
    # Σ_k Γ_k·q̇_k = dKE/dt + Σ f_ek·V_k with frictionless massless motors, and per module
    # Γ_k·q̇_k = n_k·w_k (docs/model.md §8, §15.7). Tolerance 1e-10 relative.
    worst = [0.0, 0.0]
    for _ in range(5):
        nu, th, thd, thdd = bf.random_state(rng, legged_model.n_modules, amp=0.25)
        r = inverse_dynamics(legged_model, nu, th, thd, thdd)
        assert r.motor_torques is not None  # the fixture has legs: missing torques are a failure
        dKE, fl = _power_terms(legged_model, r)
        per_motor = np.sum(r.motor_torques * r.motor_rates, axis=1)
        per_joint = np.sum(r.joint_moments * r.kinematics.rel_omega, axis=1)
        worst[0] = max(worst[0], abs(per_motor.sum() - dKE - fl) / max(abs(dKE), abs(fl)))
        worst[1] = max(worst[1], rel(per_motor, per_joint))
    bf.report("check 7 sum Gamma.q_dot power balance rel. error", worst[0])
    bf.report("check 7 per module Gamma.q_dot vs n.w rel. error", worst[1])
    assert worst[0] < 1e-10 and worst[1] < 1e-10, worst


# --- input validation of the public core API ---------------------------------------------------

@pytest.mark.parametrize("arg, bad", [("head_twist", np.zeros(5)), ("theta", np.zeros((11, 3))),
                                      ("theta_dot", np.zeros((12, 2))), ("theta_ddot", np.zeros(36))])
def test_inverse_dynamics_rejects_bad_shapes(vacuum_model, arg, bad):
    kw = dict(head_twist=np.zeros(6), theta=np.zeros((12, 3)), theta_dot=np.zeros((12, 3)),
              theta_ddot=np.zeros((12, 3)))
    kw[arg] = bad
    with pytest.raises(ValueError, match=rf"{arg}: expected shape"):
        inverse_dynamics(vacuum_model, **kw)


@pytest.mark.parametrize("arg", ["head_twist", "theta", "theta_dot", "theta_ddot"])
def test_inverse_dynamics_rejects_nan(vacuum_model, arg):
    kw = dict(head_twist=np.zeros(6), theta=np.zeros((12, 3)), theta_dot=np.zeros((12, 3)),
              theta_ddot=np.zeros((12, 3)))
    kw[arg] = kw[arg].copy()
    kw[arg].flat[1] = np.nan
    with pytest.raises(ValueError, match=rf"{arg}: expected finite"):
        inverse_dynamics(vacuum_model, **kw)


@pytest.mark.parametrize("lengths, match", [([0.16, 0.0, 0.16], r"lengths\[1\].*> 0"),
                                            ([0.16, -0.1], r"lengths\[1\].*> 0"),
                                            ([0.16], "lengths: expected"),
                                            ([0.16, np.nan], "lengths: expected finite")])
def test_build_model_rejects_bad_lengths(lengths, match):
    with pytest.raises(ValueError, match=match):
        build_model(lengths, 0.065, 0.09)


def test_build_model_rejects_bad_density():
    with pytest.raises(ValueError, match=r"^density: expected a value > 0"):  # a scalar: no index
        build_model([0.16, 0.16], 0.065, 0.09, density=-1.0)
    with pytest.raises(ValueError, match="density.*differs from the fluid density"):
        build_model([0.16, 0.16], 0.065, 0.09, density=900.0, fluid=eelsim.Morison(density=1000.0))
    with pytest.raises(ValueError, match="nose_length"):
        build_model([0.16, 0.16], 0.065, 0.09, nose_length=0.2)
    with pytest.raises(ValueError, match="fluid.density"):
        eelsim.Morison(density=0.0)


@pytest.mark.parametrize("kw, match", [(dict(dt=0.0), "dt: expected"), (dict(dt=-1e-3), "dt: expected"),
                                       (dict(duration=float("nan")), "duration: expected"),
                                       (dict(duration=0.1, dt=0.03), "whole number of steps"),
                                       (dict(method="euler"), "method: expected")])
def test_simulate_rejects_bad_arguments(vacuum_model, kw, match):
    args = dict(duration=0.1, dt=0.01)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        simulate(vacuum_model, eelsim.TravellingWave(), **args)


def test_diverging_simulation_names_time_and_quantity(vacuum_model):
    # an absurd joint acceleration throws the head beyond 1e3 m/s within a step
    z = np.zeros((12, 3))
    gait = FunctionGait(lambda t: (z, z, np.full((12, 3), 1e7)))
    with pytest.raises(SimulationDivergedError, match=r"diverged at t = .*head_(angular_)?velocity") as err:
        simulate(vacuum_model, gait, duration=0.1, dt=0.01)
    assert err.value.time > 0 and err.value.quantity in ("head_velocity", "head_angular_velocity")
    # a non-finite joint motion is reported as a non-finite state
    gait = FunctionGait(lambda t: (z, z, np.full((12, 3), np.nan if t > 0.015 else 0.0)))
    with pytest.raises(SimulationDivergedError, match="is not finite") as err:
        simulate(vacuum_model, gait, duration=0.1, dt=0.01)
    assert math.isclose(err.value.time, 0.02) and err.value.quantity.startswith("head_")
