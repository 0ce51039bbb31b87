"""What each motor must do: torques and power of the parallel modules along swims, and the workspace
check of a gait (issue 3; docs/model.md §8, §9, §15.7, §15.9, §15.10; eelsim.robot.gait_check).

Identities, not stored numbers: virtual power per module, the power balance of the whole robot
with rotor inertia and friction, opposition mounting, the planar torque relations, scale
invariances, and the refusal of gaits that leave the workspace. Seeded RNG throughout. The
measured errors are printed with ``pytest -s`` (lines "MEASURED ...").
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import eelsim
from eelsim import mechanism as pm
from eelsim.analysis.energy import cumulative_integral
from eelsim.errors import SingularityError, WorkspaceError
from eelsim.mechanism import legs
from eelsim.mechanism.friction import friction_torques
from eelsim.robot.gait import GaitSum, TravellingWave
from eelsim.robot.gait_check import GaitWorkspaceReport, check_gait, require_inside

N_MOD = 12
S = np.array([1.0, -1.0, -1.0])  # Rx(π): the opposition mirror
# a 3-D gait: the paper's yaw wave plus a smaller pitch wave, short ramps (inside the workspace: margin 1.74)
GAIT_3D = GaitSum((TravellingWave(ramp_time=0.5),
                   TravellingWave(amplitude=0.05, axis="pitch", period=2.0, ramp_time=0.5)))
GAIT_3D_ROLL = GaitSum(GAIT_3D.laws + (TravellingWave(amplitude=0.03, axis="roll", period=1.5, ramp_time=0.5),))


def report(name, value):
    print(f"\nMEASURED {name}: {value:.3g}")


def relative_rotation(theta):
    """^{k−1}R_k from scipy's intrinsic "XYZ" (eq. 1), (..., 3) → (..., 3, 3)."""
    th = np.asarray(theta)
    return Rotation.from_euler("XYZ", th.reshape(-1, 3)).as_matrix().reshape(th.shape + (3,))


def relative_angular_velocity(body_twists, theta):
    """^kw_k = ω_k − ^kR_{k−1} ω_{k−1} from the body twists (an independent route to w), (..., n, 3)."""
    om = body_twists[..., 3:]
    return om[..., 1:, :] - np.einsum("...ji,...j->...i", relative_rotation(theta), om[..., :-1, :])


def random_states(rng, count, amp=0.25):
    for _ in range(count):
        yield (0.5 * rng.standard_normal(6), rng.uniform(-amp, amp, (N_MOD, 3)),
               rng.standard_normal((N_MOD, 3)), rng.standard_normal((N_MOD, 3)))


# --- virtual power per module ------------------------------------------------------------------

@pytest.mark.parametrize("opposed", [False, True], ids=["normal", "alternate-opposition"])
def test_virtual_power_per_module_at_random_states(rng, opposed):
    # frictionless, no rotor inertia: Γ_k·q̇_k = ^kn_k·^kw_k, 1e-10 of |n_k||w_k| (fluid on, 3-D states)
    model = eelsim.paper_model().replace(modules=pm.module_geometries(N_MOD, alternate_opposition=opposed))
    worst = 0.0
    for nu, th, thd, thdd in random_states(rng, 20):
        r = eelsim.inverse_dynamics(model, nu, th, thd, thdd)
        w = relative_angular_velocity(r.body_twists, th)
        motor = np.sum(r.motor_torques * r.motor_rates, axis=1)
        joint = np.sum(r.joint_moments * w, axis=1)
        scale = np.linalg.norm(r.joint_moments, axis=1) * np.linalg.norm(w, axis=1)
        worst = max(worst, np.max(np.abs(motor - joint) / scale))
    report(f"virtual power per module ({'opposed' if opposed else 'normal'}), rel.", worst)
    assert worst < 1e-10


# --- power balance of the whole robot over a swim (docs/model.md §15.7) -----------------------------

IA, FV, FS = (2e-3, 2e-3, 1e-3), (0.01, 0.02, 0.005), (0.02, 0.01, 0.03)


@pytest.fixture(scope="module")
def swim_3d():
    """2 s 3-D swim with the Morison fluid, every 2.5 ms step recorded; the motor model has rotor
    inertia and friction. The legs do not enter the dynamics, so the swim is run without them and
    everything is re-evaluated with :func:`inverse_dynamics` at the recorded states."""
    base = eelsim.paper_model(leg_length=None)
    sw = eelsim.simulate(base, GAIT_3D, 2.0, 2.5e-3)
    mods = pm.module_geometries(N_MOD, rotor_inertia=IA, viscous_friction=FV, coulomb_friction=FS)
    model = base.replace(modules=mods)
    res = [eelsim.inverse_dynamics(model, sw.head_twist[i], sw.theta[i], sw.theta_dot[i], sw.theta_ddot[i],
                                   time=sw.time[i]) for i in range(len(sw.time))]
    out = {name: np.array([getattr(r, name) for r in res])
           for name in ("head_acceleration", "body_twists", "body_accelerations", "fluid_wrenches", "joint_moments",
                        "motor_rates", "motor_accelerations", "motor_torques")}
    return model, sw, out


def _power_terms(model, d):
    V, A = d["body_twists"], d["body_accelerations"]
    Vp = A.copy()
    Vp[..., :3] -= np.cross(V[..., 3:], V[..., :3])  # classical → derivative of the Σ_k components
    J = model.rigid_inertia
    qd, qdd = d["motor_rates"], d["motor_accelerations"]
    Ia, Fv, Fs = (np.array([getattr(g, f) for g in model.modules]) for f in
                  ("rotor_inertia", "viscous_friction", "coulomb_friction"))
    return dict(
        motor=np.einsum("nkj,nkj->n", d["motor_torques"], qd),
        body=np.einsum("nka,kab,nkb->n", V, J, Vp),  # dKE/dt = Σ V_kᵀ J_k (V̇_k − [ω_k × v_k; 0])
        fluid=np.einsum("nka,nka->n", d["fluid_wrenches"], V),  # Σ (f'_ek + J^a_k V̇_k)·V_k
        rotor=np.einsum("kj,nkj,nkj->n", Ia, qdd, qd),
        friction=np.einsum("nkj,nkj->n", friction_torques(Fv, Fs, qd), qd),
        gross=np.einsum("nkj->n", np.abs(d["motor_torques"] * qd)),
        ke_body=0.5 * np.einsum("nka,kab,nkb->n", V, J, V), ke_rotor=0.5 * np.einsum("kj,nkj->n", Ia, qd**2))


def test_power_balance_at_every_sample(swim_3d):
    # Σ Γ·q̇ = dKE/dt + fluid power + Σ I_a q̈ q̇ + Σ (F_v q̇ + F_s s(q̇)) q̇, instantaneous, at all
    # 801 samples: 1e-9 of the largest gross motor power Σ|Γ·q̇| (measured ~5e-15)
    model, sw, d = swim_3d
    # the re-evaluation reproduces the recorded swim (the simulator's path may round differently)
    assert np.max(np.abs(d["head_acceleration"] - sw.head_acceleration)) < 1e-10 * np.max(np.abs(sw.head_acceleration))
    assert np.max(np.abs(d["body_twists"] - sw.body_twists)) < 1e-12 * np.max(np.abs(sw.body_twists))
    p = _power_terms(model, d)
    residual = p["motor"] - (p["body"] + p["fluid"] + p["rotor"] + p["friction"])
    scale = np.max(p["gross"])
    err = np.max(np.abs(residual)) / scale
    report("power balance per sample, / max gross motor power", err)
    # every term is exercised: rotor and friction powers are well above the tolerance
    assert min(np.max(np.abs(p["rotor"])), np.max(p["friction"])) > 1e-4 * scale
    assert err < 1e-9


def test_power_balance_integrated_over_the_swim(swim_3d):
    # ∫ΣΓ·q̇ dt = ΔKE_body + ∫ fluid power + ΔKE_rotor + ∫ friction, by the quintic-spline quadrature
    # split at the ramp end t_f = 0.5 s. This form is limited by the RK4 trajectory and the
    # quadrature, not by the model: measured 1.4e-10 of the largest work at dt = 2.5 ms (7.5e-9 at
    # 5 ms, 3.2e-11 at 1.25 ms for the body term). Tolerance 2e-9.
    model, sw, d = swim_3d
    p = _power_terms(model, d)
    t, bp = sw.time, (0.5,)
    work = cumulative_integral(t, p["motor"], bp)
    rhs = (p["ke_body"] - p["ke_body"][0] + cumulative_integral(t, p["fluid"], bp)
           + p["ke_rotor"] - p["ke_rotor"][0] + cumulative_integral(t, p["friction"], bp))
    err = np.max(np.abs(work - rhs)) / np.max(np.abs(work))
    report("integrated power balance over 2 s, / max work", err)
    assert err < 2e-9


# --- opposition mounting -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def swims_opposition():
    normal = eelsim.paper_model()
    opposed = normal.replace(modules=pm.module_geometries(N_MOD, alternate_opposition=True))
    return [(m, eelsim.simulate(m, GAIT_3D_ROLL, 1.0, 0.01)) for m in (normal, opposed)]


def test_opposition_gives_the_same_head_motion(swims_opposition):
    # the motor geometry does not enter the dynamics: the head trajectory agrees to 1e-12 (measured 0)
    (_, a), (_, b) = swims_opposition
    for name in ("head_position", "head_orientation", "head_twist", "head_acceleration", "wrenches"):
        x, y = getattr(a, name), getattr(b, name)
        err = np.max(np.abs(x - y)) / np.max(np.abs(x))
        report(f"opposition {name}, rel.", err)
        assert err <= 1e-12, name


def test_opposition_motor_angles_and_virtual_power(swims_opposition):
    # opposed modules (k even): q_opp(Θ) = [q2, q1, θ] of the pose (θ, −φ, −ψ) for the normal
    # geometry, to 1e-13 rad; the others are unchanged; Γ·q̇ = n·w still holds per module (1e-10)
    (_, a), (mo, b) = swims_opposition
    opp = np.array([g.opposed for g in mo.modules])
    assert opp.tolist() == [k % 2 == 1 for k in range(N_MOD)]
    home = pm.ModuleGeometry()
    pred = np.array([pm.motor_angles(home, th * S) for th in b.theta])[..., [1, 0, 2]]
    err = np.max(np.abs(b.motor_angles[:, opp] - pred[:, opp]))
    report("opposition motor angles vs [q2, q1, θ](θ, −φ, −ψ) [rad]", err)
    assert err < 1e-13
    assert np.max(np.abs(b.motor_angles[:, ~opp] - a.motor_angles[:, ~opp])) < 1e-13
    assert np.max(np.abs(b.motor_angles[:, opp] - a.motor_angles[:, opp])) > 1e-2  # really remounted
    w = relative_angular_velocity(b.body_twists, b.theta)
    joint = np.einsum("nka,nka->nk", b.wrenches[..., 3:], w)
    err = np.max(np.abs(b.motor_power.sum(-1) - joint)) / np.max(np.abs(joint))
    report("opposition virtual power on the swim, rel.", err)
    assert err < 1e-10


# --- planar gait (docs/model.md §15.10) -------------------------------------------------------------

def test_planar_gait_torque_relations():
    # TravellingWave: Γ_k,3 = 0 and Γ_k,1 = −Γ_k,2 = (^kn_k)_z / 2, to 1e-12 of max|Γ|, on a recorded
    # swim with the legs (normal and opposed mountings give the same torques for planar poses)
    base = eelsim.paper_model()
    for mods in (base.modules, pm.module_geometries(N_MOD, alternate_opposition=True)):
        r = eelsim.simulate(base.replace(modules=mods), TravellingWave(), 2.0, 0.01)
        G, nz = r.motor_torques, r.wrenches[..., 5]
        scale = np.max(np.abs(G))
        errs = (np.max(np.abs(G[..., 2])), np.max(np.abs(G[..., 0] + G[..., 1])), np.max(np.abs(G[..., 0] - nz / 2)))
        report("planar Γ_3, Γ_1 + Γ_2, Γ_1 − n_z/2, / max|Γ|", max(errs) / scale)
        assert scale > 0.1 and max(errs) <= 1e-12 * scale


def test_pure_yaw_torque_formula_for_any_moment(rng):
    # why §15.10 holds: at a pure-yaw pose ^{k−1}J_k has rows (0, 0, 1), (cosψ/2, cosψ/2, 0), (½, −½, 0),
    # so Γ = (½(n'_y cosψ + n_z), ½(n'_y cosψ − n_z), n'_x) with n' = ^{k−1}n_k = Rz(ψ) ^kn_k. The
    # planar relations follow because n_x = n_y = 0 in a planar swim. Checked for random moments, 1e-13.
    psi = rng.uniform(-1.4, 1.4, N_MOD)
    theta = np.stack([0 * psi, 0 * psi, psi], -1)
    nk = rng.standard_normal((N_MOD, 3))
    geo = pm.ModuleGeometry()
    q = pm.motor_angles(geo, theta)
    G = pm.motor_torques(geo, theta, q, np.zeros_like(q), np.zeros_like(q), nk)
    n1 = np.einsum("kij,kj->ki", relative_rotation(theta), nk)
    c = np.cos(psi)
    expect = np.stack([0.5 * (n1[:, 1] * c + n1[:, 2]), 0.5 * (n1[:, 1] * c - n1[:, 2]), n1[:, 0]], -1)
    assert np.max(np.abs(G - expect)) < 1e-13 * np.max(np.abs(nk)) / np.min(c)


# --- invariances (docs/model.md §8, §15.9) --------------------------------------------------------

def test_torques_do_not_depend_on_leg_length_and_scale_with_density():
    # over a 1 s 3-D swim: L = 0.03 vs 0.09 m → the same torques (1e-12 of max|Γ|);
    # ρ = 1 vs 1000 → the same head motion (1e-12) and torques × 1000 (rtol 1e-12 of max|Γ|)
    runs = {(rho, L): eelsim.simulate(eelsim.paper_model(density=rho, leg_length=L), GAIT_3D, 1.0, 0.01)
            for rho, L in ((1000.0, 0.03), (1000.0, 0.09), (1.0, 0.09))}
    ref = runs[(1000.0, 0.09)]
    scale = np.max(np.abs(ref.motor_torques))
    err_L = np.max(np.abs(runs[(1000.0, 0.03)].motor_torques - ref.motor_torques)) / scale
    err_rho = np.max(np.abs(1000.0 * runs[(1.0, 0.09)].motor_torques - ref.motor_torques)) / scale
    err_head = np.max(np.abs(runs[(1.0, 0.09)].head_position - ref.head_position)) / np.max(np.abs(ref.head_position))
    report("torques L = 0.03 vs 0.09, / max|Γ|", err_L)
    report("torques rho x1000, / max|Γ|", err_rho)
    assert scale > 0.1
    assert err_L < 1e-12 and err_rho < 1e-12 and err_head < 1e-12


# --- gaits that leave the workspace -------------------------------------------------------------

MODEL = eelsim.paper_model()


@pytest.mark.parametrize("check_workspace", [True, False], ids=["pre-check", "in-loop"])
def test_pitch_wave_too_large_is_refused_by_simulate_and_predicted(check_workspace):
    # TravellingWave(amplitude=1.0, axis="pitch") leaves the workspace (a leg cannot reach): simulate
    # raises WorkspaceError naming module 10, leg 1 and the time (1.645 s on the reference backend,
    # which also checks the RK4 stages; 1.65 s on the fast one, which checks the steps). Started at
    # t0 = 1.5 s to keep the test short: the poses depend on t only, the step grid is the same as from 0.
    # With check_workspace (the default) simulate refuses it before integrating, from check_gait.
    gait = TravellingWave(amplitude=1.0, axis="pitch")
    with pytest.raises(WorkspaceError) as info:
        eelsim.simulate(MODEL, gait, 0.5, 0.01, t0=1.5, check_workspace=check_workspace)
    e = info.value
    assert (e.module, e.leg) == (10, 1) and 1.64 < e.time < 1.66  # 1.645 s in the loop; the pre-check's samples
    assert "module 10" in str(e) and "leg 1" in str(e) and f"t = {e.time:.6g} s" in str(e)
    rep = check_gait(MODEL, gait, 4.0)
    first = rep.first
    assert not rep.ok and (first.module, first.leg, first.reason) == (10, 1, "workspace")
    assert abs(first.time - e.time) < 0.01  # within the sampling step
    with pytest.raises(WorkspaceError) as info2:
        require_inside(rep)
    e2 = info2.value
    assert (e2.module, e2.leg, e2.time, e2.pose) == (10, 1, first.time, first.pose)
    assert "module 10, leg 1" in str(e2) and f"t = {first.time:.6g} s" in str(e2)


def test_pure_yaw_never_leaves_the_workspace():
    # for pure yaw the loop equation's discriminant is 4 r² L² cos²ψ ≥ 0, so the feasibility measure
    # ½√disc/(L c) is |cos ψ|: every ψ is reachable, and ψ = ±π/2 is a leg singularity the path touches
    psi = np.linspace(-3.0, 3.0, 601)
    theta = np.stack([0 * psi, 0 * psi, psi], -1)[:, None]
    m = legs.feasibility(pm.geometry_arrays(pm.ModuleGeometry(), 1), theta)[:, 0]
    assert np.max(np.abs(m - np.abs(np.cos(psi)))) < 1e-11  # (rounding of disc near the touch)


def test_yaw_wave_too_large_crosses_a_singularity_between_steps():
    # TravellingWave(amplitude=1.0) drives |ψ_k| past π/2. A pointwise check (the simulator's) only sees
    # the singularity when a step lands in the window |cos ψ| < 1e-3, 2 mrad wide: modules 11 and 12 go
    # through ψ = −π/2 at t ≈ 2.09 s and 2.14 s between steps, unnoticed, and their motor angles then
    # continue on the other assembly mode (q̇_1 jumps). check_gait's path margin catches them.
    gait = TravellingWave(amplitude=1.0)
    r = eelsim.simulate(MODEL, gait, 0.3, 0.01, t0=2.0, check_workspace=False)  # does not raise
    rep = check_gait(MODEL, gait, 4.0)
    first = rep.first
    assert (first.module, first.leg, first.reason) == (11, 1, "singularity") and abs(first.time - 2.09) < 1e-9
    assert rep.first_exit[11].time == pytest.approx(2.14)
    assert rep.inside[:, 10:][rep.time <= 2.3].all()  # the poses themselves are all reachable
    i = int(np.argmin(np.abs(r.time - 2.09)))
    slip = r.motor_angles[:, 10, 0] - r.theta[:, 10, 2]  # parallelogram: q_1 = ψ on the home assembly mode
    assert np.max(np.abs(slip[:i])) < 1e-12 and np.min(np.abs(slip[i:])) > 1e-2
    jump = abs(r.motor_rates[i, 10, 0] - r.motor_rates[i - 1, 10, 0])
    report("yaw A = 1: jump of q̇_1 of module 11 across the unnoticed singularity [rad/s]", jump)
    assert jump > 1.0
    with pytest.raises(SingularityError, match="module 11, leg 1"):
        require_inside(rep)
    # without the pre-check the simulator refuses it only later, as a SingularityError on leg 1
    with pytest.raises(SingularityError) as info:
        eelsim.simulate(MODEL, gait, 2.5, 0.01, t0=2.0, check_workspace=False)
    e = info.value
    assert e.leg == 1 and abs(np.cos(e.pose[2])) < pm.SINGULAR_TOL and rep.first_exit[e.module - 1] is not None
    # with it (the default), simulate refuses the crossing itself, before integrating: module 11 within
    # one sample of the 10 ms check's 2.09 s (the pre-check samples finer here: the poses move fast)
    with pytest.raises(SingularityError) as info:
        eelsim.simulate(MODEL, gait, 0.3, 0.01, t0=2.0)
    e = info.value
    assert (e.module, e.leg) == (11, 1) and 2.08 <= e.time <= 2.09 + 1e-9


@pytest.mark.parametrize("gait", [TravellingWave(), TravellingWave(amplitude=1.0, axis="pitch")],
                         ids=["paper", "pitch"])
def test_max_amplitude_scale(gait):
    # Θ is linear in A: the gait at amplitude A·s has margins m/s, so A·S·0.999 passes and A·S·1.001 fails
    import dataclasses

    rep = check_gait(MODEL, gait, 20.0)
    S_ = rep.max_amplitude_scale
    report(f"max amplitude scale ({gait.axis}, A = {gait.amplitude})", S_)
    for factor, ok in ((0.999, True), (1.001, False)):
        scaled = check_gait(MODEL, dataclasses.replace(gait, amplitude=gait.amplitude * S_ * factor), 20.0)
        assert scaled.ok is ok, factor
        big = (rep.margin < 0.9 * rep.s_max) & (scaled.margin < 0.9 * rep.s_max)  # away from the cap
        assert np.allclose(scaled.margin[big] * S_ * factor, rep.margin[big], rtol=1e-9, atol=0)
    if gait.amplitude == 0.2:
        # the paper's gait is inside with margin; module 12 limits it (pure yaw: S = acos(1e-3)/max|ψ_12|)
        assert rep.ok and S_ > 1 and int(np.argmin(rep.min_margin)) == 11
        assert np.all(np.diff(rep.min_margin) < 0)
        report("paper gait min margins per module (first, last)", rep.min_margin[0])
        report("paper gait min margin module 12", rep.min_margin[-1])
        psi12 = np.max(np.abs([gait.evaluate(t, MODEL).theta[11, 2] for t in rep.time]))
        assert abs(S_ - np.arccos(pm.SINGULAR_TOL) / psi12) < 1e-9 * S_
    else:
        assert not rep.ok and S_ < 1


# --- the check itself ----------------------------------------------------------------------------

def test_check_gait_margins_equal_parallel_module_workspace_margin():
    # the vectorised search equals workspace_margin pose by pose (3-D gait, opposed modules), to
    # 1e-12, away from the cap s_max (the reference misses a touch in its last grid interval)
    model = MODEL.replace(modules=pm.module_geometries(N_MOD, alternate_opposition=True))
    rep = check_gait(model, GAIT_3D_ROLL, 6.0, 0.05)
    worst = 0.0
    for i in range(0, len(rep.time), 7):
        ref = pm.workspace_margin(model.modules, GAIT_3D_ROLL.evaluate(rep.time[i], model).theta)
        keep = ref < 0.99 * rep.s_max
        worst = max(worst, np.max(np.abs(ref[keep] - rep.margin[i][keep]), initial=0.0))
    report("check_gait margin vs workspace_margin", worst)
    assert worst < 1e-12
    assert np.allclose(rep.min_margin, rep.margin.min(0)) and rep.max_amplitude_scale == rep.margin.min()


def test_feasibility_measure_agrees_with_the_leg_models(rng):
    # the measure the workspace search uses, against the inverse geometric model at random poses
    # (mixed in and out): ≥ tol exactly where motor_motion and motor_torques succeed, and there it
    # is min(|u_i·B_i'|/(L c), |cos φ|) with u_i·B_i' rebuilt here from the solved motor angles
    geos = pm.module_geometries(N_MOD, alternate_opposition=True)
    th = rng.uniform(-1.5, 1.5, (400, N_MOD, 3))
    m = legs.feasibility(pm.geometry_arrays(geos, N_MOD), th)
    assert 0.2 < np.mean(m < pm.SINGULAR_TOL) < 0.9
    g0 = pm.ModuleGeometry()  # not opposed: rebuild the crank points from the geometry's own fields
    worst, agree = 0.0, 0
    for pose, mk in zip(th.reshape(-1, 3), m.reshape(-1), strict=True):
        if abs(mk - pm.SINGULAR_TOL) < 1e-9:
            continue
        one = pose[None]
        try:
            q = pm.motor_angles(g0, one)[0]
            ok = True
        except (WorkspaceError, SingularityError):
            ok = False
        mine = legs.feasibility(pm.geometry_arrays(g0, 1), one)[0]
        agree += ok == (mine >= pm.SINGULAR_TOL)
        if ok:
            R = Rotation.from_euler("XYZ", pose).as_matrix()
            c, L = g0.crank_length, g0.rod_length
            vals = [abs(np.cos(pose[1]))]
            legs_ = ((g0.pivot1, g0.platform_point1, 1.0, q[0]), (g0.pivot2, g0.platform_point2, -1.0, q[1]))
            for A, C, e, qi in legs_:
                B = np.array(A) + c * np.array([-e * np.sin(qi), np.cos(qi), 0.0])
                dB = c * np.array([-e * np.cos(qi), -np.sin(qi), 0.0])
                vals.append(abs((B - R @ np.array(C)) @ dB) / (L * c))
            worst = max(worst, abs(min(vals) - mine))
    report("feasibility measure vs |u·B'|/(L c) from the IGM", worst)
    assert agree >= 0.99 * m.size // N_MOD and worst < 1e-12
    # and for the opposed modules, the measure refuses exactly the poses the leg models refuse
    for pose in th[:60]:
        try:
            mm = pm.motor_motion(geos, pose, 0 * pose, 0 * pose)
            pm.motor_torques(geos, pose, mm.q, mm.q_dot, mm.q_ddot, 0 * pose)
            assert (legs.feasibility(pm.geometry_arrays(geos, N_MOD), pose) >= pm.SINGULAR_TOL).all()
        except (WorkspaceError, SingularityError) as e:
            assert legs.feasibility(pm.geometry_arrays(geos, N_MOD), pose)[e.module - 1] < pm.SINGULAR_TOL + 1e-9


def test_check_gait_report_and_speed():
    # the paper's gait over 20 s: ok, margins > 1, a readable summary; no wall-clock assertion
    t0 = time.perf_counter()
    rep = check_gait(MODEL, TravellingWave(), 20.0)
    report("check_gait 20 s at dt = 0.01 [s wall]", time.perf_counter() - t0)
    assert isinstance(rep, GaitWorkspaceReport) and rep.ok and rep.first is None
    assert rep.margin.shape == rep.inside.shape == (2001, N_MOD) and rep.inside.all()
    assert rep.first_exit == (None,) * N_MOD and require_inside(rep) is None
    text = rep.summary()
    assert "inside" in text and "module 12" in text and len(text.splitlines()) <= 4
    bad = check_gait(MODEL, TravellingWave(amplitude=1.0, axis="pitch"), 4.0).summary()
    assert "LEAVES" in bad and "module 10, leg 1" in bad


def test_check_gait_bad_inputs():
    with pytest.raises(ValueError, match="model.modules"):
        check_gait(eelsim.paper_model(leg_length=None), TravellingWave(), 1.0)
    with pytest.raises(ValueError, match="dt"):
        check_gait(MODEL, TravellingWave(), 1.0, dt=0.0)
    with pytest.raises(ValueError, match="dt"):
        check_gait(MODEL, TravellingWave(), 1.0, dt=2.0)
    with pytest.raises(ValueError, match="s_max"):
        check_gait(MODEL, TravellingWave(), 1.0, s_max=0.5)
    with pytest.raises(ValueError, match=r"^samples: expected an integer ≥ 3, got 2\.5"):
        check_gait(MODEL, TravellingWave(), 1.0, samples=2.5)
    with pytest.raises(ValueError, match=r"^iterations: expected an integer ≥ 1, got 'many'"):
        check_gait(MODEL, TravellingWave(), 1.0, iterations="many")
    with pytest.raises(TypeError, match="gait"):
        check_gait(MODEL, object(), 1.0)
    rep = check_gait(MODEL, TravellingWave(), 1.05, dt=0.1)  # the last sample is at the end
    assert rep.time[-1] == pytest.approx(1.05) and np.all(np.diff(rep.time) > 0)


def test_chunked_search_gives_the_same_margins(monkeypatch):
    # the search is split into chunks of rays for memory; the split does not change a bit
    import eelsim.mechanism.workspace as ws

    full = check_gait(MODEL, GAIT_3D, 2.0, 0.02)
    monkeypatch.setattr(ws, "_RAYS", 97)
    monkeypatch.setattr(ws, "_CHUNK", 1000)
    parts = check_gait(MODEL, GAIT_3D, 2.0, 0.02)
    assert np.array_equal(full.margin, parts.margin) and np.array_equal(full.inside, parts.inside)


def test_vectorised_gait_angles_equal_evaluate():
    # the workspace check samples Θ with gait.angles (vectorised); it must be the same law
    from eelsim.robot.gait import sample_angles

    times = np.linspace(-0.5, 9.0, 951)
    laws = [TravellingWave(), TravellingWave(ramp_time=0.0, axis="pitch", phase=0.3, amplitude=0.1), GAIT_3D,
            eelsim.FunctionGait(lambda t: tuple(TravellingWave(amplitude=0.1).evaluate(t, MODEL)))]
    for law in laws:
        loop = np.array([law.evaluate(float(t), MODEL).theta for t in times])
        assert np.max(np.abs(sample_angles(law, times, MODEL) - loop)) <= 4e-16


@pytest.mark.parametrize("gait", [TravellingWave(amplitude=1.0), TravellingWave(amplitude=1.0, axis="pitch")],
                         ids=["yaw", "pitch"])
def test_cheap_pre_check_finds_the_same_first_exit(gait):
    # simulate's pre-check stops the margin search at 1.05 (it only compares margins with 1)
    full, cheap = check_gait(MODEL, gait, 4.0), check_gait(MODEL, gait, 4.0, s_max=1.05, samples=11)
    assert cheap.ok == full.ok is False
    a, b = full.first, cheap.first
    assert (a.module, a.leg, a.reason, a.time) == (b.module, b.leg, b.reason, b.time)
    assert check_gait(MODEL, TravellingWave(), 20.0, s_max=1.05, samples=11).ok
