"""Kinematics of section III: eq. (1), (12), (13), the rate of Ω, and the recursion (2)–(8).

docs/model.md §15 checks 1 and 2.
"""

from __future__ import annotations

import brute_force as bf
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from eelsim.core import rotations as K
from eelsim.dynamics import kinematics as KIN

# bounded angles: pitch away from the singularity φ = ±π/2 of Ω (det Ω = cos φ)
angles = arrays(np.float64, 3, elements=st.floats(-1.2, 1.2, allow_nan=False))
rates = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0, allow_nan=False))


def central(f, h):
    """4th-order central first derivative of f(τ) at τ = 0."""
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


def central2(f, h):
    """4th-order central second derivative of f(τ) at τ = 0."""
    return (-f(2 * h) + 16 * f(h) - 30 * f(0.0) + 16 * f(-h) - f(-2 * h)) / (12 * h * h)


def test_rotation_is_scipy_intrinsic_xyz(rng):
    # eq. (1): ^{k-1}R_k = Rx(θ) Ry(φ) Rz(ψ) = scipy "XYZ" (intrinsic); tolerance 1e-14
    th = rng.uniform(-np.pi, np.pi, (200, 3))
    ref = Rotation.from_euler("XYZ", th).as_matrix()
    bf.report("check 1 eq. (1) vs scipy XYZ, max abs", np.max(np.abs(K.module_rotation(th) - ref)))
    assert np.max(np.abs(K.module_rotation(th) - ref)) < 1e-14
    mine = np.array([bf.rot(0, a) @ bf.rot(1, b) @ bf.rot(2, c) for a, b, c in th])
    assert np.max(np.abs(mine - ref)) < 1e-14
    # the lowercase (extrinsic) sequence is a different rotation: make sure the test can fail
    assert np.max(np.abs(Rotation.from_euler("xyz", th).as_matrix() - ref)) > 0.1


@settings(max_examples=60, deadline=None)
@given(theta=angles, theta_dot=rates)
def test_omega_rpy_matches_rotation_rates(theta, theta_dot):
    # eq. (12), (13): ^kΩ Θ̇ = vee(Rᵀ Ṙ), ^{k-1}Ω Θ̇ = vee(Ṙ Rᵀ), by central differences; tolerance 1e-8
    R = K.module_rotation(theta)
    Rdot = central(lambda t: K.module_rotation(theta + t * theta_dot), 1e-3)
    assert np.allclose(K.omega_rpy_child(theta) @ theta_dot, bf.vee(R.T @ Rdot), rtol=0, atol=1e-8)
    assert np.allclose(K.omega_rpy_parent(theta) @ theta_dot, bf.vee(Rdot @ R.T), rtol=0, atol=1e-8)
    # both skew: Rᵀ Ṙ is antisymmetric to FD accuracy (a check on the check)
    assert np.max(np.abs(R.T @ Rdot + Rdot.T @ R)) < 1e-8
    # ^kΩ = ^kR_{k−1} ^{k−1}Ω (docs/model.md §4)
    assert np.allclose(K.omega_rpy_child(theta), R.T @ K.omega_rpy_parent(theta), atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(theta=angles, theta_dot=rates)
def test_omega_rpy_dot_matches_finite_differences(theta, theta_dot):
    # d/dt ^kΩ(Θ(t)) and d/dt ^{k-1}Ω(Θ(t)) along Θ̇, by central differences; tolerance 1e-8
    for om, omd in ((K.omega_rpy_child, K.omega_rpy_child_dot), (K.omega_rpy_parent, K.omega_rpy_parent_dot)):
        fd = central(lambda t, om=om: om(theta + t * theta_dot), 1e-3)
        assert np.max(np.abs(omd(theta, theta_dot) - fd)) < 1e-8


def test_relative_acceleration_eq7(rng):
    # d/dt(^k w_k) = ^kΩ̇ Θ̇ + ^kΩ Θ̈ (7) along Θ(t) = Θ0 + tΘ̇ + t²/2 Θ̈, by differences; tolerance 1e-8.
    # Also the max error of Ω Θ̇ against vee(RᵀṘ) and of Ω̇ against FD over the same samples.
    worst = [0.0, 0.0]
    for _ in range(20):
        th, thd, thdd = rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=3)

        def w(t, th=th, thd=thd, thdd=thdd):
            return K.omega_rpy_child(th + t * thd + 0.5 * t * t * thdd) @ (thd + t * thdd)

        wd = K.omega_rpy_child_dot(th, thd) @ thd + K.omega_rpy_child(th) @ thdd
        assert np.max(np.abs(wd - central(w, 1e-3))) < 1e-8
        R = K.module_rotation(th)
        Rd = central(lambda t, th=th, thd=thd: K.module_rotation(th + t * thd), 1e-3)
        worst[0] = max(worst[0], np.max(np.abs(K.omega_rpy_child(th) @ thd - bf.vee(R.T @ Rd))),
                       np.max(np.abs(K.omega_rpy_parent(th) @ thd - bf.vee(Rd @ R.T))))
        for om, omd in ((K.omega_rpy_child, K.omega_rpy_child_dot), (K.omega_rpy_parent, K.omega_rpy_parent_dot)):
            fd = central(lambda t, om=om, th=th, thd=thd: om(th + t * thd), 1e-3)
            worst[1] = max(worst[1], np.max(np.abs(omd(th, thd) - fd)))
    bf.report("check 1 Omega Theta_dot vs R^T Rdot / Rdot R^T, max abs", worst[0])
    bf.report("check 1 Omega_dot vs FD, max abs", worst[1])


def test_geometric_jacobian_matches_complex_step_of_poses(rng):
    # the brute-force Jacobian (used by every dynamics check) against complex-step derivatives of the
    # homogeneous-matrix poses; tolerance 1e-13
    d = rng.uniform(0.05, 0.3, 5)
    th = rng.uniform(-0.8, 0.8, (5, 3))
    assert np.max(np.abs(bf.jacobians(d, th) - bf.jacobians_complex_step(d, th))) < 1e-13
    Rw, pw = bf.world_poses(d, th)
    Rk, pk = KIN.body_poses(d, th)
    assert np.max(np.abs(Rw - Rk)) < 1e-14 and np.max(np.abs(pw - pk)) < 1e-14


class _Motion:
    """An arbitrary smooth 3-D head motion and 3-D joint motion, with analytic Θ̇, Θ̈."""

    def __init__(self, rng, n):
        self.A = rng.uniform(-0.4, 0.4, (n, 3))
        self.w = rng.uniform(0.5, 3.0, (n, 3))
        self.ph = rng.uniform(0, 2 * np.pi, (n, 3))
        self.c = rng.normal(size=(3, 4))  # head position polynomial coefficients
        self.e = rng.uniform(-1, 1, (3, 3))  # head angles a_i sin(b_i t + c_i)

    def theta(self, t, order=0):
        x = self.w * t + self.ph
        return [self.A * np.sin(x), self.A * self.w * np.cos(x), -self.A * self.w**2 * np.sin(x)][order]

    def head(self, t):
        p = self.c @ np.array([t, t**2, t**3, np.sin(t)])
        a = self.e[:, 0] * np.sin(self.e[:, 1] * 2 * t + self.e[:, 2])
        return bf.rot(0, a[0]) @ bf.rot(1, a[1]) @ bf.rot(2, a[2]), p

    def poses(self, t, d):
        R0, p0 = self.head(t)
        return bf.world_poses(d, self.theta(t), R0, p0)


def test_twists_and_classical_accelerations_match_world_kinematics(rng):
    # V_k (3) and V̇_k = ^kT_{k−1} V̇_{k−1} + γ_k (8) against 4th-order differences of the world
    # poses (own homogeneous composition), arbitrary 3-D head and joint motion. V̇ is classical:
    # [R_kᵀ p̈_k; R_kᵀ ω̇_k]. Tolerance: relative 1e-8, tighter than the 1e-5 of docs/model.md §15.2.
    n = 6
    d = rng.uniform(0.1, 0.25, n)
    mot = _Motion(rng, n)
    for t in (0.3, 1.7):
        R, p = mot.poses(t, d)
        h = 1e-3

        def rot(s, t=t):
            return mot.poses(t + s, d)[0]

        def pos(s, t=t):
            return mot.poses(t + s, d)[1]

        Rd, pd, Rdd, pdd = central(rot, h), central(pos, h), central2(rot, h), central2(pos, h)
        V = np.array([np.concatenate([R[k].T @ pd[k], bf.vee(R[k].T @ Rd[k])]) for k in range(n + 1)])
        A = np.array([np.concatenate([R[k].T @ pdd[k], R[k].T @ bf.vee(Rdd[k] @ R[k].T)]) for k in range(n + 1)])
        kin = KIN.forward_kinematics(d, V[0], mot.theta(t), mot.theta(t, 1), mot.theta(t, 2))
        acc = [A[0]]  # an arbitrary (here: the prescribed) classical head acceleration
        for k in range(1, n + 1):
            acc.append(kin.T[k - 1] @ acc[-1] + kin.gamma[k - 1])
        acc = np.array(acc)
        err_v = np.max(np.abs(kin.twist - V)) / np.max(np.abs(V))
        err_a = np.max(np.abs(acc - A)) / np.max(np.abs(A))
        bf.report(f"check 2 twist rel. error (t={t})", err_v)
        bf.report(f"check 2 classical acceleration rel. error (t={t})", err_a)
        assert err_v < 1e-8 and err_a < 1e-8, (err_v, err_a)  # §15 asks 1e-5; measured ~1e-10
        # the relative angular velocity w_k = ω_k − ^kR_{k−1} ω_{k−1} (11)
        w = np.array([V[k, 3:] - (R[k].T @ R[k - 1]) @ V[k - 1, 3:] for k in range(1, n + 1)])
        assert np.max(np.abs(kin.rel_omega - w)) / np.max(np.abs(w)) < 1e-5


def test_screw_transform_maps_wrenches(rng):
    # ^kT_{k−1}ᵀ maps a wrench at O_k (Σ_k) to the same wrench at O_{k−1} (Σ_{k−1}) (docs/model.md §5):
    # the power V_kᵀ f_k equals V_{k−1}ᵀ (Tᵀ f_k) for the rigid motion; tolerance 1e-14
    d = rng.uniform(0.1, 0.3, 3)
    th = rng.uniform(-0.5, 0.5, (3, 3))
    kin = KIN.forward_kinematics(d, rng.normal(size=6), th, np.zeros((3, 3)), np.zeros((3, 3)))
    Rw, pw = bf.world_poses(d, th)
    for k in range(1, 4):
        f = rng.normal(size=6)
        g = kin.T[k - 1].T @ f
        # same force; moment about O_{k−1} = moment about O_k + (O_k − O_{k−1}) × force
        Rrel = Rw[k - 1].T @ Rw[k]
        assert np.allclose(g[:3], Rrel @ f[:3], atol=1e-14)
        assert np.allclose(g[3:], Rrel @ f[3:] + np.cross([d[k - 1], 0, 0], Rrel @ f[:3]), atol=1e-14)


@pytest.mark.parametrize("phi", [np.pi / 2, -np.pi / 2])
def test_omega_singular_at_pitch_quarter_turn(phi):
    # det Ω = cos φ: both Ω matrices are singular at φ = ±π/2 (docs/model.md §4)
    th = np.array([0.3, phi, -0.2])
    assert abs(np.linalg.det(K.omega_rpy_child(th))) < 1e-15
    assert abs(np.linalg.det(K.omega_rpy_parent(th))) < 1e-15
    th[1] = 0.4
    assert np.isclose(np.linalg.det(K.omega_rpy_child(th)), np.cos(0.4), atol=1e-15)


def test_rotate_module_is_the_module_rotation_applied(rng):
    # eq. (1) applied one axis at a time equals the matrix of eq. (1) (the workspace search uses the former)
    th = rng.uniform(-3, 3, (50, 4, 3))
    v = rng.normal(size=(50, 4, 3))
    np.testing.assert_allclose(K.rotate_module(th, v), np.einsum("...ij,...j->...i", K.module_rotation(th), v),
                               rtol=0, atol=1e-15)
