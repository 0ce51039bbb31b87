"""The forward dynamics (articulated bodies) against the inverse dynamics, Pinocchio's ``aba`` and
finite differences (docs/model.md §15, checks 9a–9d).

* forward ∘ inverse = identity for random 3-D states, every fluid model, with and without legs,
  rotor inertia and friction: ≤ 1e-10 relative (measured ≤ 7e-11 on Θ̈, ≤ 1e-12 on the head);
* in vacuum Θ̈ and the head acceleration equal Pinocchio's ``aba`` on the exported model to
  ≤ 1e-10 relative (measured ≈3e-14);
* the rotor reflection's Jacobian H (q̇ = H Θ̇) and velocity bias q̈⁰ by central differences.
"""

from __future__ import annotations

import os

import brute_force as bf
import numpy as np
import pytest

import eelsim
from eelsim.errors import SingularityError
from eelsim.mechanism import legs
from eelsim.mechanism.actuation import joint_actuation

FLUIDS = ("morison", "kirchhoff", "lighthill", None)
MOTORS = dict(rotor_inertia=(2e-3, 1e-3, 3e-3), viscous_friction=(0.02, 0.01, 0.03), coulomb_friction=0.01)


def rel(a, b):
    """max |a − b| / max |b| (0 when both vanish: the fluid wrenches in vacuum)."""
    err, scale = float(np.max(np.abs(np.asarray(a) - b))), float(np.max(np.abs(b)))
    return err if scale == 0 else err / scale


def _model(fluid, legged, motors=False):
    m = eelsim.paper_model(fluid=fluid, leg_length=0.08 if legged else None)
    if motors:
        m = m.replace(modules=eelsim.module_geometries(m.n_modules, **MOTORS))
    return m


CASES = [(f, legged, motors) for f in FLUIDS for legged, motors in ((False, False), (True, False), (True, True))]


@pytest.mark.parametrize("fluid, legged, motors", CASES)
def test_forward_inverts_inverse(fluid, legged, motors, rng):
    model = _model(fluid, legged, motors)
    n, worst = model.n_modules, [0.0, 0.0, 0.0]
    for _ in range(4):
        nu, th, thd, thdd = bf.random_state(rng, n, amp=0.4 if not legged else 0.3)
        inv = eelsim.inverse_dynamics(model, nu, th, thd, thdd, backend="reference")
        fwd = eelsim.forward_dynamics(model, nu, th, thd, tau=inv.generalized_forces)
        worst[0] = max(worst[0], rel(fwd.theta_ddot, thdd), rel(fwd.head_acceleration, inv.head_acceleration))
        worst[1] = max(worst[1], rel(fwd.wrenches, inv.wrenches), rel(fwd.fluid_wrenches, inv.fluid_wrenches))
        assert np.allclose(fwd.generalized_forces, inv.generalized_forces, rtol=0, atol=1e-10 * np.abs(
            inv.generalized_forces).max())
        if legged:
            fm = eelsim.forward_dynamics(model, nu, th, thd, motor_torques=inv.motor_torques)
            worst[2] = max(worst[2], rel(fm.theta_ddot, thdd), rel(fm.head_acceleration, inv.head_acceleration),
                           rel(fm.motor_accelerations, inv.motor_accelerations))
            np.testing.assert_array_equal(fm.motor_torques, inv.motor_torques)
    bf.report(f"forward∘inverse {fluid} legs={legged} motors={motors}: Θ̈/head, wrenches, via Γ", max(worst))
    assert worst[0] < 1e-10 and worst[1] < 1e-10 and worst[2] < 1e-10


def test_matches_pinocchio_aba(vacuum_model, rng):
    pin = pytest.importorskip("pinocchio") if not os.environ.get("EELSIM_REQUIRE_PEERS") else __import__("pinocchio")
    from eelsim.export import classical_head_acceleration, pinocchio_state, to_pinocchio

    pm = to_pinocchio(vacuum_model)
    data, n, worst = pm.createData(), vacuum_model.n_modules, 0.0
    for _ in range(5):
        nu, th, thd, _ = bf.random_state(rng, n)
        tau = 0.1 * rng.standard_normal((n, 3))
        q, v = pinocchio_state(vacuum_model, nu, th, thd)[:2]
        a = pin.aba(pm, data, q, v, np.concatenate([np.zeros(6), tau.ravel()]))  # zero head wrench
        fwd = eelsim.forward_dynamics(vacuum_model, nu, th, thd, tau=tau)
        worst = max(worst, rel(fwd.theta_ddot.ravel(), a[6:]),
                    rel(fwd.head_acceleration, classical_head_acceleration(a[:6], nu)))
    bf.report("forward dynamics vs Pinocchio aba (vacuum)", worst)
    assert worst < 1e-10


def test_rotor_reflection_by_finite_differences(rng):
    model = _model(None, True, True)
    n, h = model.n_modules, 1e-6
    th = rng.uniform(-0.25, 0.25, (n, 3))
    thd = rng.standard_normal((n, 3))
    act = joint_actuation(model.modules, th, thd)
    # q̇ = H Θ̇ = d/dt q(Θ + t Θ̇) by central differences
    qd_fd = (legs.motor_angles(model.modules, th + h * thd) - legs.motor_angles(model.modules, th - h * thd)) / (2 * h)
    assert rel(np.einsum("kij,kj->ki", act.H, thd), qd_fd) < 1e-8
    # q̈⁰ = d²/dt² q along Θ(t) = Θ + t Θ̇ (Θ̈ = 0)
    q0 = legs.motor_angles(model.modules, th)
    qdd_fd = (legs.motor_angles(model.modules, th + h * 1e2 * thd) - 2 * q0
              + legs.motor_angles(model.modules, th - h * 1e2 * thd)) / (h * 1e2) ** 2
    assert rel(act.q_ddot_bias, qdd_fd) < 1e-5
    # M_r = Hᵀ I_a H is symmetric positive semi-definite
    assert np.allclose(act.rotor_inertia, np.swapaxes(act.rotor_inertia, 1, 2), rtol=0, atol=1e-18)
    assert np.linalg.eigvalsh(act.rotor_inertia).min() > -1e-15


@pytest.mark.parametrize("opposed", [False, True])
def test_compiled_leg_jacobian_equals_the_reference(opposed, rng):
    """The fast path's H = J⁻¹ ^{k−1}Ω (one pass of the legs) against the reference actuation, opposed
    modules (mirrored, rows 1 ↔ 2) included."""
    from eelsim.fast.forward_entry import compiled_actuation

    model = _model(None, True, True)
    model = model.replace(modules=eelsim.module_geometries(model.n_modules, alternate_opposition=opposed, **MOTORS))
    n = model.n_modules
    th, thd = rng.uniform(-0.25, 0.25, (n, 3)), rng.standard_normal((n, 3))
    fast, ref = compiled_actuation(model, th, thd), joint_actuation(model.modules, th, thd)
    for name in ("H", "q_ddot_bias", "rotor_inertia"):
        assert rel(getattr(fast, name), getattr(ref, name)) < 1e-12, name


@pytest.mark.parametrize("n", [2, 5, 12, 20])
def test_the_legs_lanes_agree_with_the_one_module_kernel(n, rng):
    """motors.legs_rate_map (16 modules at a time in SIMD lanes, the last block padded; one by one under 6)
    against the one-module motor kernel and the reference actuation: H and q̇ = H Θ̇ to 1e-12 of their scale
    (the pose is read off ^kR_{k−1} rather than rebuilt from Θ: a reviewer measured up to 2.3e-13 over 41
    seeds), the same first failure code (pitch, reach, in that order) on poses some modules cannot take."""
    from eelsim.fast.kernels import motors
    from eelsim.fast.kernels.passes import joint_terms
    from eelsim.fast.pack.model import packed

    model = eelsim.paper_model(n).replace(modules=eelsim.module_geometries(n, alternate_opposition=True))
    pk = packed(model)
    lanes, codes, worst = np.empty(motors.LANE_SCRATCH), set(), 0.0
    for trial in range(60):
        th, thd = rng.uniform(-0.3, 0.3, (n, 3)), rng.standard_normal((n, 3))
        if trial % 3 == 1:  # a module out of reach, or one at the RPY singularity (both: pitch first)
            th[rng.integers(n)] = rng.uniform(-1.5, 1.5, 3)
        if trial % 5 == 2:
            th[rng.integers(n), 1] = np.pi / 2 - 1e-4
        R, w, wd, trig = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
        joint_terms(th, thd, np.zeros((n, 3)), R, w, wd, trig)
        H, qd = np.full((n, 3, 3), np.nan), np.full((n, 3), np.nan)
        code = motors.legs_rate_map(pk.buf, pk.hdr, (R, trig), thd, H, qd, True, lanes)
        H1, out = np.empty((n, 3, 3)), [np.empty((n, 3)) for _ in range(5)]
        x = motors.MotorIn(th, thd, np.zeros((n, 3)), out[0])
        code1 = motors.motor_terms_jacobian(pk.buf, pk.hdr, x, motors.MotorOut(*out[1:]), H1, False)
        assert code == code1 == motors.legs_rate_map(pk.buf, pk.hdr, (R, trig), thd, H1, qd, False, lanes)
        codes.add(code)
        if code == motors.OK:
            ref = joint_actuation(model.modules, th, thd)
            worst = max(worst, rel(H, H1), rel(qd, out[2]), rel(H, ref.H), rel(qd, np.einsum("nij,nj->ni", ref.H, thd)))
    assert worst < 1e-12 and codes == {motors.OK, motors.PITCH_SINGULAR, motors.OUT_OF_WORKSPACE}
    bf.report(f"legs' lanes vs the reference actuation (H, q̇), n = {n}", worst)


def test_zero_torque_in_vacuum_keeps_the_head_still_from_rest(vacuum_model):
    # nothing moves, nothing accelerates (no gravity): a null check of every bias term
    n = vacuum_model.n_modules
    fwd = eelsim.forward_dynamics(vacuum_model, np.zeros(6), 0.2 * np.ones((n, 3)), np.zeros((n, 3)))
    assert np.max(np.abs(fwd.theta_ddot)) == 0.0 and np.max(np.abs(fwd.head_acceleration)) == 0.0


def test_bad_input_is_refused(legged_model, vacuum_model):
    n = legged_model.n_modules
    z = np.zeros((n, 3))
    with pytest.raises(ValueError, match="not both"):
        eelsim.forward_dynamics(legged_model, np.zeros(6), z, z, tau=z, motor_torques=z)
    with pytest.raises(ValueError, match="motor_torques: this model has no leg geometry"):
        eelsim.forward_dynamics(vacuum_model, np.zeros(6), z, z, motor_torques=z)
    with pytest.raises(ValueError, match=r"tau: expected shape \(12, 3\)"):
        eelsim.forward_dynamics(legged_model, np.zeros(6), z, z, tau=np.zeros(3))
    with pytest.raises(ValueError, match="theta_dot"):
        eelsim.forward_dynamics(legged_model, np.zeros(6), z, np.full((n, 3), np.nan))
    th = z.copy()
    th[4, 1] = np.pi / 2
    with pytest.raises(SingularityError, match="module 5: RPY singularity") as info:
        eelsim.forward_dynamics(vacuum_model, np.zeros(6), th, z, time=1.5)
    assert info.value.module == 5 and info.value.time == 1.5
    with pytest.raises(ValueError, match="backend"):
        eelsim.forward_dynamics(vacuum_model, np.zeros(6), z, z, backend="gpu")


@pytest.mark.parametrize("fluid", FLUIDS)
def test_fast_path_matches_the_reference(fluid, rng):
    model = _model(fluid, True, True)
    n, worst = model.n_modules, 0.0
    for _ in range(3):
        nu, th, thd, _ = bf.random_state(rng, n, amp=0.3)
        tau = 0.1 * rng.standard_normal((n, 3))
        for kw in (dict(tau=tau), dict(motor_torques=tau)):
            fast = eelsim.forward_dynamics(model, nu, th, thd, **kw, backend="fast")
            ref = eelsim.forward_dynamics(model, nu, th, thd, **kw, backend="reference")
            for name in ("theta_ddot", "head_acceleration", "wrenches", "body_accelerations", "body_twists",
                         "fluid_wrenches", "generalized_forces") + (("motor_accelerations",) if "motor_torques" in kw
                                                                     else ()):
                worst = max(worst, rel(getattr(fast, name), getattr(ref, name)))
    bf.report(f"fast vs reference forward dynamics ({fluid})", worst)
    assert worst < 1e-12


def test_fast_path_raises_the_reference_errors(legged_model):
    n = legged_model.n_modules
    z = np.zeros((n, 3))
    th = z.copy()
    th[2, 1] = np.pi / 2
    with pytest.raises(SingularityError, match="module 3: RPY singularity"):
        eelsim.forward_dynamics(legged_model, np.zeros(6), th, z, tau=z, backend="fast")
    th = z.copy()
    th[6] = (0.0, 1.2, 1.2)
    with pytest.raises(eelsim.WorkspaceError, match="module 7"):
        eelsim.forward_dynamics(legged_model, np.zeros(6), th, z, motor_torques=z, backend="fast")
