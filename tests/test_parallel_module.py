"""Tests of the parallel module: IGM (43)-(45), inverse Jacobian (50)-(52), torques (docs/model.md §8, §9).

The checks are identities (finite differences of the IGM, virtual power, scale invariance,
mirror symmetry of the opposition mounting), not stored numbers. Seeded RNG throughout.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from eelsim.core.rotations import omega_rpy_parent as _omega_parent
from eelsim.core.rotations import omega_rpy_parent_dot as _omega_parent_dot
from eelsim.errors import SingularityError, WorkspaceError
from eelsim.mechanism import (
    ModuleGeometry,
    MotorMotion,
    geometry_arrays,
    inverse_jacobian,
    module_geometries,
    module_jacobian,
    motor_accelerations,
    motor_angles,
    motor_motion,
    motor_rates,
    motor_torques,
    workspace_margin,
)
from eelsim.mechanism.friction import COULOMB_VELOCITY
from eelsim.mechanism.legs import _igm_closed_form

L0 = 0.06
R0 = L0 / np.sqrt(2.0)
E = np.array([1.0, -1.0])
S = np.array([1.0, -1.0, -1.0])


# independent re-implementations used as references
def rot(theta):
    """^{k-1}R_k from scipy's intrinsic "XYZ" (eq. 1)."""
    return Rotation.from_euler("XYZ", np.atleast_2d(theta)).as_matrix()


def crank_points(geo, q12):
    """B_i of docs/model.md §9.1 for one geometry, q12 (m, 2) -> (m, 2, 3)."""
    A = np.array([geo.pivot1, geo.pivot2])
    s, c = np.sin(q12), np.cos(q12)
    return A + geo.crank_length * np.stack([-E * s, c, np.zeros_like(s)], -1)


def platform_points(geo, theta):
    return np.einsum("kij,lj->kli", rot(theta), np.array([geo.platform_point1, geo.platform_point2]))


def omega_child(theta):
    """^kΩ of eq. (12)."""
    _, ph, ps = np.asarray(theta).T
    W = np.zeros((len(ph), 3, 3))
    W[:, 0, 0], W[:, 0, 1] = np.cos(ph) * np.cos(ps), np.sin(ps)
    W[:, 1, 0], W[:, 1, 1] = -np.cos(ph) * np.sin(ps), np.cos(ps)
    W[:, 2, 0], W[:, 2, 2] = np.sin(ph), 1.0
    return W


def alphas(theta, L=L0):
    """Corrected α_i1, α_i2, α_i3 of (44) (docs/model.md §9.2), each (m, 2)."""
    P = platform_points(ModuleGeometry(rod_length=L), theta) / L
    Px, Py, Pz, r2 = P[..., 0], P[..., 1], P[..., 2], np.sqrt(2.0)
    return (r2 * (r2 + Py + E * Pz + r2 * Px), 2 * r2 * E * (1 + Px), r2 * (r2 - Py + E * Pz + r2 * Px))


def trajectory(rng, n, amp=0.12):
    """Smooth random 3-D Θ(t) (3 harmonics per angle) and its exact derivatives."""
    A = rng.uniform(-amp, amp, (3, n, 3))
    W = rng.uniform(0.5, 3.0, (3, n, 3))
    P = rng.uniform(0.0, 2 * np.pi, (3, n, 3))
    return (lambda t: (A * np.sin(W * t + P)).sum(0),
            lambda t: (A * W * np.cos(W * t + P)).sum(0),
            lambda t: -(A * W**2 * np.sin(W * t + P)).sum(0))


def d1(f, t, h):
    """Central first derivative with one Richardson step: error O(h^4)."""
    D = lambda h: (f(t + h) - f(t - h)) / (2 * h)  # noqa: E731
    return (4 * D(h) - D(2 * h)) / 3


def d2(f, t, h):
    """Central second derivative with one Richardson step: error O(h^4)."""
    D = lambda h: (f(t + h) - 2 * f(t) + f(t - h)) / h**2  # noqa: E731
    return (4 * D(h) - D(2 * h)) / 3


def general_geometry(L=0.05):
    """Longer crank, moved pivots, rods not along x at home; closes at q = 0 by construction."""
    c = 0.9 * L
    A1, A2 = np.array([-0.8 * L, 0.1 * L, -0.7 * L]), np.array([-0.9 * L, -0.05 * L, 0.6 * L])
    d1_, d2_ = np.array([1.0, 0.25, -0.1]), np.array([1.0, -0.15, 0.2])
    C1 = A1 + c * np.array([0, 1, 0]) + L * d1_ / np.linalg.norm(d1_)
    C2 = A2 + c * np.array([0, 1, 0]) + L * d2_ / np.linalg.norm(d2_)
    return ModuleGeometry(rod_length=L, crank_length=c, pivot1=A1, pivot2=A2,
                          platform_point1=C1, platform_point2=C2)


def inside(geo, theta, margin=1.05):
    return theta[workspace_margin(geo, theta) > margin]


# ---------------------------------------------------------------- inverse geometric model
def test_default_geometry_closes_at_home_and_q_is_zero():
    g = ModuleGeometry()
    B = crank_points(g, np.zeros((1, 2)))[0]
    C = np.array([g.platform_point1, g.platform_point2])
    np.testing.assert_allclose(np.linalg.norm(B - C, axis=-1), L0, rtol=1e-15)
    assert g.crank_length == pytest.approx(R0, rel=1e-15)
    assert np.all(motor_angles(g, np.zeros((4, 3))) == 0.0)  # exact for L = 0.06
    assert np.abs(motor_angles(ModuleGeometry(rod_length=0.1), np.zeros((1, 3)))).max() <= 1e-15


def test_rod_length_is_kept_for_random_poses():
    rng = np.random.default_rng(1)
    g = ModuleGeometry()
    theta = inside(g, rng.uniform(-0.35, 0.35, (4000, 3)))
    q = motor_angles(g, theta)
    err = np.abs(np.linalg.norm(crank_points(g, q[:, :2]) - platform_points(g, theta), axis=-1) / L0 - 1)
    assert err.max() <= 1e-14  # measured 6.7e-16
    assert np.all(q[:, 2] == theta[:, 0])


def test_pure_yaw_is_a_parallelogram():
    psi = np.linspace(-1.2, 1.2, 241)
    theta = np.column_stack([np.zeros_like(psi), np.zeros_like(psi), psi])
    q = motor_angles(ModuleGeometry(), theta)
    # exact up to rounding of the loop coefficients: measured 1.3e-15 (6 ulp of 1.2)
    np.testing.assert_allclose(q[:, 0], psi, rtol=0, atol=2e-15)
    np.testing.assert_allclose(q[:, 1], -psi, rtol=0, atol=2e-15)
    assert np.all(q[:, 2] == 0.0)


def test_atan2_equals_corrected_closed_form_and_printed_root():
    rng = np.random.default_rng(2)
    g = ModuleGeometry()
    theta = inside(g, rng.uniform(-0.4, 0.4, (4000, 3)))
    q = motor_angles(g, theta)
    qc = _igm_closed_form(geometry_arrays(g, len(theta)), theta)
    assert np.abs(q - qc).max() <= 1e-12  # measured 3.2e-15
    # (45) exactly as printed (with the corrected α), where α_i1 is not tiny
    a1, a2, a3 = alphas(theta)
    Q = (-a2 + E * np.sqrt(a2**2 - 4 * a1 * a3)) / (2 * a1)
    assert np.abs(2 * np.arctan(Q) - q[:, :2]).max() <= 1e-12  # measured 3.7e-15


def test_printed_alpha_breaks_the_rod_length():
    """(44) as printed has α_i1 and α_i3 swapped: α_i1 = 0 at home and ‖B_iC_i‖ ≠ L elsewhere."""
    rng = np.random.default_rng(3)
    g = ModuleGeometry()
    theta = inside(g, rng.uniform(-0.3, 0.3, (2000, 3)))
    a1, a2, a3 = alphas(theta)
    p1, p3 = a3, a1  # printed
    assert alphas(np.zeros((1, 3)))[2] == pytest.approx(0.0, abs=1e-15)  # printed α_i1 at home
    Q = (-a2 + E * np.sqrt(np.maximum(a2**2 - 4 * p1 * p3, 0))) / (2 * p1)
    err = np.abs(np.linalg.norm(crank_points(g, 2 * np.arctan(Q)) - platform_points(g, theta), axis=-1) - L0)
    assert err.max() > 0.01  # measured 5.3 cm with L = 6 cm


@settings(deadline=None, max_examples=200, database=None)
@given(st.lists(st.floats(-0.25, 0.25), min_size=3, max_size=3))
def test_rod_length_property(angles):
    g = ModuleGeometry()
    theta = np.array([angles])
    q = motor_angles(g, theta)
    err = np.abs(np.linalg.norm(crank_points(g, q[:, :2]) - platform_points(g, theta), axis=-1) / L0 - 1)
    assert err.max() <= 1e-14


# ---------------------------------------------------------------- rate matrices
def test_omega_parent_and_its_derivative_by_finite_differences():
    rng = np.random.default_rng(4)
    Th, Thd, _ = trajectory(rng, 20, amp=0.4)
    t, h = 0.7, 1e-3
    # ^{k-1}Ω Θ̇ = vee(Ṙ R^T)
    Wh = np.einsum("kij,klj->kil", d1(rot_t := (lambda t: rot(Th(t))), t, h), rot_t(t))
    w_fd = np.stack([Wh[:, 2, 1], Wh[:, 0, 2], Wh[:, 1, 0]], -1)
    w = np.einsum("kij,kj->ki", _omega_parent(Th(t)), Thd(t))
    assert np.abs(w_fd - w).max() <= 1e-9 * np.abs(w).max()  # measured 1.3e-11
    Od_fd = d1(lambda t: _omega_parent(Th(t)), t, h)
    Od = _omega_parent_dot(Th(t), Thd(t))
    assert np.abs(Od_fd - Od).max() <= 1e-9 * np.abs(Od).max()  # measured 8.9e-12


# ---------------------------------------------------------------- inverse kinematic model
@pytest.mark.parametrize("geo", [ModuleGeometry(), ModuleGeometry(opposed=True), general_geometry()],
                         ids=["default", "opposed", "general"])
def test_rates_and_accelerations_match_finite_differences(geo):
    rng = np.random.default_rng(5)
    Th0, Thd0, Thdd0 = trajectory(rng, 40, amp=0.3)
    times = np.linspace(0.0, 6.0, 25)
    # keep the modules whose whole trajectory stays inside the workspace
    path = np.stack([Th0(t) for t in np.linspace(-0.1, 6.1, 621)])  # (621, 40, 3)
    keep = workspace_margin(geo, path.reshape(-1, 3)).reshape(621, 40).min(0) > 1.002
    assert keep.sum() >= 20
    Th, Thd, Thdd = (lambda t, f=f: f(t)[keep] for f in (Th0, Thd0, Thdd0))
    worst_v = worst_a = 0.0
    for t in times:
        mm = motor_motion(geo, Th(t), Thd(t), Thdd(t), time=t)
        ok = np.ones(len(mm.q), bool)
        if geo.rod_length == L0:  # stated mask: discriminant ≥ 0.05 α_i2² (default proportions)
            a1, a2, a3 = alphas(Th(t) * (S if geo.opposed else 1.0))
            ok = np.all(a2**2 - 4 * a1 * a3 >= 0.05 * a2**2, -1)
        qd_fd = d1(lambda s: motor_angles(geo, Th(s)), t, 1e-3)
        qdd_fd = d2(lambda s: motor_angles(geo, Th(s)), t, 1e-3)
        scale_v = np.abs(mm.q_dot).max(1, keepdims=True)
        scale_a = np.abs(mm.q_ddot).max(1, keepdims=True)
        worst_v = max(worst_v, (np.abs(qd_fd - mm.q_dot) / scale_v)[ok].max())
        worst_a = max(worst_a, (np.abs(qdd_fd - mm.q_ddot) / scale_a)[ok].max())
        np.testing.assert_array_equal(mm.q_dot[:, 2], Thd(t)[:, 0])
        np.testing.assert_array_equal(mm.q_ddot[:, 2], Thdd(t)[:, 0])
    assert worst_v <= 1e-6  # measured ≤ 5.5e-10 (Richardson-extrapolated central differences)
    assert worst_a <= 1e-6  # measured ≤ 2.0e-8


def test_general_jacobian_equals_printed_50_and_corrected_52():
    rng = np.random.default_rng(6)
    g = ModuleGeometry()
    theta = inside(g, rng.uniform(-0.4, 0.4, (500, 3)))
    q = motor_angles(g, theta)
    J = inverse_jacobian(g, theta, q)
    P = platform_points(g, theta)
    Sq, Cq = np.sin(q[:, :2]), np.cos(q[:, :2])
    N = np.sqrt(2) + E * Sq
    D = Cq * (L0 + P[..., 0]) + E * Sq * P[..., 1]
    v = np.stack([E * N / D, -E * Cq / D, 1 / D], -1)
    rows = np.cross(v, P)  # v^T P̂ = (v × P)^T
    th, ph = theta[:, 0], theta[:, 1]
    row3 = np.stack([np.ones_like(th), np.sin(th) * np.tan(ph), -np.cos(th) * np.tan(ph)], -1)
    J_printed = np.concatenate([rows, row3[:, None]], 1)
    assert np.abs(J - J_printed).max() <= 1e-12 * np.abs(J).max()  # measured 5.3e-16 relative
    # u_i·B_i' = e_i r D_i (docs/model.md §9.3)
    B = crank_points(g, q[:, :2])
    B1 = R0 * np.stack([-E * Cq, -Sq, np.zeros_like(Sq)], -1)
    np.testing.assert_allclose(np.sum((B - P) * B1, -1), E * R0 * D, rtol=1e-12)


def test_printed_51_52_sign_fails_finite_differences():
    """Row 3 with the printed +Cθ tanφ does not give q̇_3 = θ̇; the corrected −Cθ tanφ does."""
    rng = np.random.default_rng(7)
    theta, theta_dot = rng.uniform(-0.3, 0.3, (50, 3)), rng.normal(size=(50, 3))
    th, ph = theta[:, 0], theta[:, 1]
    w = np.einsum("kij,kj->ki", _omega_parent(theta), theta_dot)
    good = w[:, 0] + np.sin(th) * np.tan(ph) * w[:, 1] - np.cos(th) * np.tan(ph) * w[:, 2]
    bad = w[:, 0] + np.sin(th) * np.tan(ph) * w[:, 1] + np.cos(th) * np.tan(ph) * w[:, 2]
    np.testing.assert_allclose(good, theta_dot[:, 0], rtol=0, atol=1e-14)
    assert np.abs(bad - theta_dot[:, 0]).max() > 0.1


# ---------------------------------------------------------------- torques
@pytest.mark.parametrize("geo", [ModuleGeometry(), ModuleGeometry(opposed=True), general_geometry()],
                         ids=["default", "opposed", "general"])
def test_virtual_power_and_jacobian_forms(geo):
    rng = np.random.default_rng(8)
    theta = inside(geo, rng.uniform(-0.35, 0.35, (400, 3)))
    n = len(theta)
    theta_dot, nk = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    q = motor_angles(geo, theta)
    qd = motor_rates(geo, theta, theta_dot, q)
    gamma = motor_torques(geo, theta, q, qd, rng.normal(size=(n, 3)), nk)
    wk = np.einsum("kij,kj->ki", omega_child(theta), theta_dot)  # ^kw_k, eq. (12)
    p_motor, p_joint = np.sum(gamma * qd, 1), np.sum(nk * wk, 1)
    scale = np.linalg.norm(gamma, axis=1) * np.linalg.norm(qd, axis=1)
    assert np.max(np.abs(p_motor - p_joint) / scale) <= 1e-10  # measured 4.9e-16
    # ^kJ_k maps q̇ to ^kw_k; Γ = (^{k-1}J_k)^T ^{k-1}n_k
    kJ = module_jacobian(geo, theta, q)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", kJ, qd), wk, rtol=0, atol=1e-12 * np.abs(wk).max())
    J_parent = np.linalg.inv(inverse_jacobian(geo, theta, q))
    g2 = np.einsum("kji,kj->ki", J_parent, np.einsum("kij,kj->ki", rot(theta), nk))
    np.testing.assert_allclose(gamma, g2, rtol=0, atol=1e-10 * np.abs(gamma).max())


def test_rotor_inertia_and_friction_terms():
    rng = np.random.default_rng(9)
    kw = dict(rotor_inertia=(1e-5, 2e-5, 3e-5), viscous_friction=(0.01, 0.02, 0.03), coulomb_friction=0.05)
    g0, g = ModuleGeometry(), ModuleGeometry(**kw)
    theta = rng.uniform(-0.2, 0.2, (6, 3))
    q = motor_angles(g, theta)
    qd, qdd, nk = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    qd[0] = 0.0  # s(0) = 0
    qd[1, 0] = 1e-3  # inside the regularisation: s = tanh(0.1), not 1
    extra = motor_torques(g, theta, q, qd, qdd, nk) - motor_torques(g0, theta, q, qd, qdd, nk)
    expect = (np.array(kw["rotor_inertia"]) * qdd + np.array(kw["viscous_friction"]) * qd
              + 0.05 * np.tanh(qd / COULOMB_VELOCITY))
    np.testing.assert_allclose(extra, expect, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(extra[0], expect[0], atol=1e-15)


@pytest.mark.parametrize("factor", [1e-2, 7.3])
@pytest.mark.parametrize("base", [ModuleGeometry(), general_geometry()], ids=["default", "general"])
def test_independent_of_scale(base, factor):
    rng = np.random.default_rng(10)
    sc = lambda v: np.array(v) * factor  # noqa: E731
    g = dataclasses.replace(base, rod_length=base.rod_length * factor, crank_length=base.crank_length * factor,
                            pivot1=sc(base.pivot1), pivot2=sc(base.pivot2),
                            platform_point1=sc(base.platform_point1), platform_point2=sc(base.platform_point2))
    theta = inside(base, rng.uniform(-0.3, 0.3, (200, 3)))
    n = len(theta)
    td, tdd, nk = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    m0, m1 = motor_motion(base, theta, td, tdd), motor_motion(g, theta, td, tdd)
    for a, b in [(m0.q, m1.q), (m0.q_dot, m1.q_dot), (m0.q_ddot, m1.q_ddot)]:
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())
    G0 = motor_torques(base, theta, m0.q, m0.q_dot, m0.q_ddot, nk)
    G1 = motor_torques(g, theta, m1.q, m1.q_dot, m1.q_ddot, nk)
    assert np.abs(G0 - G1).max() <= 1e-12 * np.abs(G0).max()  # measured ≤ 1.0e-15


# ---------------------------------------------------------------- opposition mounting
def test_opposition_prediction_and_physical_closure():
    rng = np.random.default_rng(11)
    g, go = ModuleGeometry(), ModuleGeometry(opposed=True)
    theta = inside(g, rng.uniform(-0.35, 0.35, (500, 3)))
    q_n = motor_angles(g, theta * S)
    q_o = motor_angles(go, theta)
    np.testing.assert_array_equal(q_o, np.column_stack([q_n[:, 1], q_n[:, 0], theta[:, 0]]))
    # the turned mechanism closes in the robot frames: motor j drives mechanism leg 3 - j
    Bm = crank_points(go, q_o[:, [1, 0]]) * S  # mechanism legs 1, 2 -> robot frame Σ_{k-1}
    Cm = np.einsum("kij,lj->kli", rot(theta), np.array([go.platform_point1, go.platform_point2]) * S)
    err = np.abs(np.linalg.norm(Bm - Cm, axis=-1) / L0 - 1)
    assert err.max() <= 1e-14
    assert Bm[0, 1, 2] < 0 < Bm[0, 0, 2]  # motor 1 is on the z_{k-1} < 0 side
    # torque of the mirrored problem: Γ_opp(Θ, n) = P Γ(SΘ, S n)
    nk = rng.normal(size=theta.shape)
    qz = np.zeros_like(theta)
    G_o = motor_torques(go, theta, q_o, qz, qz, nk)
    G_n = motor_torques(g, theta * S, q_n, qz, qz, nk * S)
    np.testing.assert_allclose(G_o, G_n[:, [1, 0, 2]], rtol=0, atol=1e-12 * np.abs(G_o).max())


def test_module_geometries_alternate_opposition():
    geos = module_geometries(5, rod_length=[0.05, 0.06, 0.07, 0.08, 0.09], alternate_opposition=True)
    assert [g.opposed for g in geos] == [False, True, False, True, False]
    assert geos[3].rod_length == 0.08 and geos[3].crank_length == pytest.approx(0.08 / np.sqrt(2))
    theta = np.tile([[0.1, -0.2, 0.15]], (5, 1))
    q = motor_angles(geos, theta)
    np.testing.assert_allclose(q[1], q[3], rtol=0, atol=1e-15)  # independent of L
    assert abs(q[0, 0] - q[1, 0]) > 0.01


# ---------------------------------------------------------------- workspace and errors
def test_single_axis_workspace_limits():
    g = ModuleGeometry()
    s = workspace_margin(g, np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]]))
    np.testing.assert_allclose(s[:2], np.pi / 4, atol=1e-3)  # measured 3.5e-7 below π/4
    np.testing.assert_allclose(s[2:], 0.8341, atol=1e-3)  # measured 0.834079
    # pure yaw only touches the singular set at ψ = π/2 (disc stays ≥ 0): still caught
    assert workspace_margin(g, np.array([[0, 0, 1.0]]))[0] == pytest.approx(np.pi / 2 - 1e-3, abs=1e-6)


def test_margin_on_boundary_and_half_way():
    rng = np.random.default_rng(12)
    g = (ModuleGeometry(), ModuleGeometry(opposed=True), general_geometry())
    d = rng.normal(size=(3, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    boundary = workspace_margin(g, d)[:, None] * d
    np.testing.assert_allclose(workspace_margin(g, boundary), 1.0, atol=1e-9)
    np.testing.assert_allclose(workspace_margin(g, boundary / 2), 2.0, atol=1e-9)


def test_workspace_error_names_module_leg_pose_and_time():
    theta = np.array([[0.1, 0.0, 0.0], [0.9, 0.05, 0.0], [1.0, 0.0, 0.0]])
    with pytest.raises(WorkspaceError) as info:
        motor_angles(ModuleGeometry(), theta, time=1.25)
    err = info.value
    assert isinstance(err, ValueError)
    assert (err.module, err.time) == (2, 1.25) and err.leg in (1, 2)
    assert err.pose == pytest.approx((0.9, 0.05, 0.0))
    msg = str(err)
    for part in ("module 2", f"leg {err.leg}", "0.9", "t = 1.25", "1 more"):
        assert part in msg
    with pytest.raises(WorkspaceError) as info:
        motor_angles(ModuleGeometry(), theta[1:2])
    assert " t = " not in str(info.value)


def test_singularities():
    g = ModuleGeometry()
    with pytest.raises(SingularityError, match="module 1, leg 3") as info:
        motor_angles(g, np.array([[0.0, np.pi / 2, 0.0]]))
    assert info.value.leg == 3
    with pytest.raises(SingularityError, match="cos"):
        inverse_jacobian(g, np.array([[0.0, np.pi / 2 - 1e-4, 0.0]]), np.zeros((1, 3)))
    # a leg near the boundary (|D_i| < 1e-3 L) is singular, not merely reachable
    with pytest.raises(SingularityError, match="leg singularity"):
        motor_angles(g, np.array([[0.1, 0.0, 0.0], [np.pi / 4 - 1e-8, 0.0, 0.0]]))
    # pure yaw at ψ = π/2: reachable, but D_i = 0
    psi = np.pi / 2 - 1e-5
    q = np.array([[psi, -psi, 0.0]])
    with pytest.raises(SingularityError):
        inverse_jacobian(g, np.array([[0.0, 0.0, psi]]), q)


def test_general_geometry_basics():
    g = general_geometry()
    assert np.abs(motor_angles(g, np.zeros((1, 3)))).max() <= 1e-15
    rng = np.random.default_rng(13)
    theta = inside(g, rng.uniform(-0.3, 0.3, (1000, 3)))
    assert len(theta) > 500
    q = motor_angles(g, theta)
    err = np.abs(np.linalg.norm(crank_points(g, q[:, :2]) - platform_points(g, theta), axis=-1) / g.rod_length - 1)
    assert err.max() <= 1e-14
    # the default-proportion closed form does not apply to it
    assert np.nanmax(np.abs(_igm_closed_form(geometry_arrays(g, len(theta)), theta) - q)) > 1e-3


@pytest.mark.parametrize(
    "kwargs, field",
    [(dict(rod_length=-0.06), "rod_length"), (dict(rod_length=np.inf), "rod_length"),
     (dict(crank_length=0.0), "crank_length"), (dict(pivot1=(0.0, 1.0)), "pivot1"),
     (dict(platform_point2=(0.0, np.nan, 0.0)), "platform_point2"),
     (dict(coulomb_friction=(0.1, -0.1, 0.0)), "coulomb_friction"),
     (dict(rotor_inertia=(1.0, 2.0)), "rotor_inertia"),
     (dict(platform_point1=(0.0, 0.05, -0.03)), "does not close"),
     (dict(pivot1=(-0.06, 0.0, 0.0), platform_point1=(-0.06, 0.0424264068711929 + 0.06, 0.0)), "singular at home")],
)
def test_bad_geometry_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ModuleGeometry(**kwargs)


def test_bad_inputs():
    g = ModuleGeometry()
    with pytest.raises(TypeError, match="opposed"):
        ModuleGeometry(opposed="yes")
    with pytest.raises(ValueError, match=r"expected shape \(n, 3\).*got \(3,\)"):
        motor_angles(g, np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        motor_angles(g, np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ValueError, match="expected 1 or 2 ModuleGeometry"):
        motor_angles([g, g, g], np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"q_dot: expected shape \(2, 3\)"):
        motor_accelerations(g, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 3)))


def test_motor_motion_is_the_time_derivative_of_the_motor_angles():
    # q̇ and q̈ against central differences of q along Θ(t) = Θ + Θ̇ t + ½ Θ̈ t², h = 1e-4 s (truncation
    # ≈ h² |d³q/dt³| ≈ 1e-8, rounding ≈ 1e-16 / h² = 1e-8 for q̈)
    g = ModuleGeometry()
    rng = np.random.default_rng(3)
    th, thd, thdd = rng.uniform(-0.2, 0.2, (3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    mm = motor_motion(g, th, thd, thdd)
    assert isinstance(mm, MotorMotion)

    def q(t):
        return motor_angles(g, th + thd * t + 0.5 * thdd * t**2)

    h = 1e-4
    np.testing.assert_array_equal(mm.q, q(0.0))
    np.testing.assert_allclose(mm.q_dot, (q(h) - q(-h)) / (2 * h), rtol=0, atol=1e-7)
    np.testing.assert_allclose(mm.q_ddot, (q(h) - 2 * q(0.0) + q(-h)) / h**2, rtol=0, atol=1e-5)
