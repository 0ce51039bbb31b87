"""The rigid part of the inverse dynamics against Pinocchio (docs/model.md §15 check 5a).

The eel in vacuum is a free-flyer root (the head) followed, per module, by three revolute joints
about X, Y, Z (^{k−1}R_k = Rx Ry Rz, eq. 1), the first placed at [d_k, 0, 0] in the parent body's
frame and all three at O_k. Pinocchio's free-flyer velocity is [v; ω] in the local frame, like
ν = ^0V_0, and its accelerations are spatial: our classical v̇ = a_lin + ω × v.
"""

from __future__ import annotations

import os

import brute_force as bf
import numpy as np
import pytest

import eelsim

# skipped only where Pinocchio is absent; CI sets EELSIM_REQUIRE_PEERS=1 so a broken install fails instead
if os.environ.get("EELSIM_REQUIRE_PEERS"):
    import pinocchio as pin
else:
    pin = pytest.importorskip("pinocchio")


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


def pin_model(model):
    """Pinocchio model of the rigid robot; returns (pin.Model, ids of the joints carrying body k)."""
    pm = pin.Model()
    pm.gravity = pin.Motion.Zero()  # no gravity (docs/model.md §14)

    def inertia(k):
        M = float(model.mass[k])
        c = model.first_moment[k] / M
        I_c = model.inertia[k] - M * (c @ c * np.eye(3) - np.outer(c, c))  # about the centre of mass
        return pin.Inertia(M, c, I_c)

    parent = pm.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "head")
    pm.appendBodyToJoint(parent, inertia(0), pin.SE3.Identity())
    body_joint = [parent]
    for k in range(1, model.n_modules + 1):
        place = pin.SE3(np.eye(3), np.array([model.joint_offsets[k - 1], 0.0, 0.0]))
        jx = pm.addJoint(parent, pin.JointModelRX(), place, f"roll_{k}")
        jy = pm.addJoint(jx, pin.JointModelRY(), pin.SE3.Identity(), f"pitch_{k}")
        parent = pm.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), f"yaw_{k}")
        pm.appendBodyToJoint(parent, inertia(k), pin.SE3.Identity())
        body_joint.append(parent)
    return pm, body_joint


def pin_solve(pm, nu, theta, theta_dot, theta_ddot, quat=(0, 0, 0, 1), pos=(0, 0, 0)):
    """Head spatial acceleration, joint torques and data from crba + nle (Θ̈ prescribed)."""
    data = pm.createData()
    q = np.concatenate([pos, quat, theta.ravel()])
    v = np.concatenate([nu, theta_dot.ravel()])
    M = pin.crba(pm, data, q)
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    h = pin.nle(pm, data, q, v)
    thdd = theta_ddot.ravel()
    a_head = np.linalg.solve(M[:6, :6], -(h[:6] + M[:6, 6:] @ thdd))  # no actuator on the head
    a = np.concatenate([a_head, thdd])
    tau = pin.rnea(pm, data, q, v, a)
    return a_head, tau, data, q, v, a


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(fluid=None, leg_length=None)


@pytest.fixture(scope="module")
def pinocchio_model(model):
    return pin_model(model)


def test_head_acceleration_and_wrenches_match_pinocchio(model, pinocchio_model, rng):
    # random 3-D states: classical head acceleration, τ_Θ = ^kΩᵀ n_k (= Pinocchio's torques on the
    # three revolute axes through O_k), joint wrenches f_k (data.f after rnea: the wrench of the parent
    # on joint k's subtree, at O_k in Σ_k), body twists and classical accelerations.
    # §15 asks 1e-6 relative; we assert 1e-10.
    pm, bj = pinocchio_model
    n = model.n_modules
    worst = dict(acc=0.0, tau=0.0, f=0.0, V=0.0, Vdot=0.0)
    for _ in range(5):
        nu, th, thd, thdd = bf.random_state(rng, n)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)  # the world pose must not matter
        a_head, tau, data, q, v, a = pin_solve(pm, nu, th, thd, thdd, quat, rng.normal(size=3))
        assert np.max(np.abs(tau[:6])) < 1e-10 * np.max(np.abs(tau))  # the head is free
        classical = a_head + np.concatenate([np.cross(nu[3:], nu[:3]), np.zeros(3)])
        r = eelsim.inverse_dynamics(model, nu, th, thd, thdd)
        worst["acc"] = max(worst["acc"], rel(r.head_acceleration, classical))
        worst["tau"] = max(worst["tau"], rel(r.generalized_forces.ravel(), tau[6:]))
        f_pin = np.array([np.concatenate([data.f[j].linear, data.f[j].angular]) for j in bj[1:]])
        worst["f"] = max(worst["f"], rel(r.wrenches, f_pin))
        pin.forwardKinematics(pm, data, q, v, a)  # data.v, data.a: local twists and spatial accelerations
        V_pin = np.array([np.concatenate([data.v[j].linear, data.v[j].angular]) for j in bj])
        A_pin = np.array([np.concatenate([data.a[j].linear + np.cross(data.v[j].angular, data.v[j].linear),
                                          data.a[j].angular]) for j in bj])  # spatial → classical
        worst["V"] = max(worst["V"], rel(r.body_twists, V_pin))
        worst["Vdot"] = max(worst["Vdot"], rel(r.body_accelerations, A_pin))
    for key, val in worst.items():
        bf.report(f"check 5a {key} rel. error vs Pinocchio", val)
        assert val < 1e-10, (key, val)


def test_pinocchio_forward_dynamics_closes_the_loop(model, pinocchio_model, rng):
    # aba with our generalized forces (zero on the head) returns the head acceleration we computed
    # and the prescribed Θ̈; tolerance 1e-10 relative
    pm, _ = pinocchio_model
    nu, th, thd, thdd = bf.random_state(rng, model.n_modules)
    r = eelsim.inverse_dynamics(model, nu, th, thd, thdd)
    data = pm.createData()
    q = np.concatenate([np.zeros(3), [0, 0, 0, 1], th.ravel()])
    tau = np.concatenate([np.zeros(6), r.generalized_forces.ravel()])
    a = pin.aba(pm, data, q, np.concatenate([nu, thd.ravel()]), tau)
    spatial = r.head_acceleration - np.concatenate([np.cross(nu[3:], nu[:3]), np.zeros(3)])
    err = max(rel(a[:6], spatial), rel(a[6:], thdd.ravel()))
    bf.report("check 5a aba round trip rel. error", err)
    assert err < 1e-10


def test_mass_matrix_matches_brute_force(model, pinocchio_model, rng):
    # the free-floating mass matrix of the brute force (used by checks 4–6) equals Pinocchio's crba;
    # tolerance 1e-12 relative
    pm, _ = pinocchio_model
    th = rng.uniform(-0.4, 0.4, (model.n_modules, 3))
    data = pm.createData()
    M = pin.crba(pm, data, np.concatenate([np.zeros(3), [0, 0, 0, 1], th.ravel()]))
    M = np.triu(M) + np.triu(M, 1).T
    Mb = bf.Robot.from_model(model).mass_matrix(th)
    err = np.max(np.abs(M - Mb)) / np.max(np.abs(M))
    bf.report("brute-force mass matrix vs Pinocchio crba rel. error", err)
    assert err < 1e-12
