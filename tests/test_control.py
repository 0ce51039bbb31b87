"""Torque-driven swimming: the forward dynamics integrated under controllers (docs/control.md §7).

* a computed-torque swim of the paper's gait reproduces the prescribed swim (head within 1e-6 m);
* vacuum, zero torque, random initial Θ̇: momentum constant (1e-12 of its scale), centre of mass
  uniform, energy conserved with RK4's 4th order shown by halving dt;
* Kirchhoff, drag off: the joints' work equals the change of body + fluid kinetic energy (1e-9);
* resume from ``final_state`` is bit-identical; limits, passive modules and bad controllers.
"""

from __future__ import annotations

import brute_force as bf
import numpy as np
import pytest

import eelsim
from eelsim.analysis.energy import energy_budget, total_impulse
from eelsim.control import PD, Actuators, ComputedTorque, Controller, Passive
from eelsim.errors import SimulationDivergedError, SingularityError

GAIT = eelsim.TravellingWave()


class Zero(Controller):
    """No torque at all (a free chain)."""

    def torques(self, t, state):
        return np.zeros((state.model.n_modules, 3))


class Returns(Controller):
    def __init__(self, value):
        self.value = value

    def torques(self, t, state):
        return self.value if t < 0.02 else self.value


def _mass_centre(model, r):
    M = model.mass
    c = model.first_moment / M[:, None]
    pts = r.body_positions + np.einsum("nkij,kj->nki", r.body_rotations, c)
    return np.einsum("k,nki->ni", M, pts) / M.sum()


def test_computed_torque_reproduces_the_prescribed_swim():
    model = eelsim.paper_model(leg_length=None)
    pres = eelsim.simulate(model, GAIT, 20.0, 5e-3)
    ct = eelsim.simulate(model, ComputedTorque(GAIT), 20.0, 5e-3)
    err = float(np.max(np.linalg.norm(ct.head_position - pres.head_position, axis=1)))
    bf.report("computed torque vs prescribed, head position over 20 s", err)
    assert err < 1e-6
    assert np.max(np.abs(ct.tracking_error)) < 1e-7
    np.testing.assert_allclose(ct.joint_torques, ct.commanded_torques, rtol=0, atol=1e-12)


def test_vacuum_free_chain_conserves_momentum_and_energy(vacuum_model, rng):
    # RK4 on the joint and head state conserves neither exactly: the drifts must fall as dt⁴
    n = vacuum_model.n_modules
    thd0 = 0.5 * rng.standard_normal((n, 3))
    th0 = 0.2 * rng.standard_normal((n, 3))
    drift = {"momentum": [], "centre of mass": [], "energy": []}
    for dt in (4e-3, 2e-3, 1e-3):
        r = eelsim.simulate(vacuum_model, Zero(), 1.0, dt, initial_theta=th0, initial_theta_dot=thd0)
        h = total_impulse(vacuum_model, r, fluid=False)
        drift["momentum"].append(np.max(np.abs(h - h[0])) / np.max(np.abs(h)))
        c = _mass_centre(vacuum_model, r)
        v = (c[-1] - c[0]) / (r.time[-1] - r.time[0])
        drift["centre of mass"].append(np.max(np.abs(c - c[0] - np.outer(r.time - r.time[0], v))))
        ke = energy_budget(vacuum_model, r).body_kinetic
        drift["energy"].append(np.max(np.abs(ke - ke[0])) / ke[0])
    for name, e in drift.items():
        order = min(np.log2(e[0] / e[1]), np.log2(e[1] / e[2]))
        bf.report(f"free chain {name} drift at dt = 1 ms (relative; m for the centre)", e[-1])
        bf.report(f"free chain {name} drift order", order)
        assert e[-1] < 1e-9 and order > 3.5, name


def test_kirchhoff_joint_work_equals_kinetic_energy_change():
    model = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    r = eelsim.simulate(model, PD(GAIT, kp=5.0, kd=0.5), 3.0, 1e-3)
    b = energy_budget(model, r)
    de = (b.body_kinetic + b.fluid_kinetic) - (b.body_kinetic[0] + b.fluid_kinetic[0])
    err = float(np.max(np.abs(b.joint_work - de)) / np.max(np.abs(b.joint_work)))
    bf.report("Kirchhoff drag off: joint work − ΔKE (body + fluid), relative", err)
    assert err < 1e-9


def test_resume_is_bit_identical(fluid_model):
    ctrl = PD(GAIT, kp=5.0, kd=0.5)
    whole = eelsim.simulate(fluid_model, ctrl, 0.5, 5e-3)
    a = eelsim.simulate(fluid_model, ctrl, 0.25, 5e-3)
    b = eelsim.simulate(fluid_model, ctrl, 0.25, 5e-3, initial_state=a.final_state, start_step=50)
    np.testing.assert_array_equal(b.head_position[-1], whole.head_position[-1])
    np.testing.assert_array_equal(b.theta[-1], whole.theta[-1])
    assert len(a.final_state) == 13 + 6 * fluid_model.n_modules


def test_limits_and_passive_modules(legged_model):
    n = legged_model.n_modules
    act = Actuators(torque_limit=0.05, speed_limit=(2.0, 2.0, 3.0),
                    passive=Passive(modules=[11, 12], stiffness=0.5, damping=0.05))
    r = eelsim.simulate(legged_model, PD(GAIT, kp=5.0, kd=0.5, output="motor"), 0.5, 5e-3, actuators=act)
    assert r.info["control_output"] == "motor"
    assert np.all(np.abs(r.applied_torques) <= 0.05 + 1e-15)
    np.testing.assert_array_equal(r.applied_torques, r.motor_torques)
    assert np.all(r.applied_torques[:, 10:] == 0.0) and np.any(r.commanded_torques[:, 10:] != 0.0)
    assert r.joint_torques.shape == (len(r.time), n, 3)
    # with a joint-output controller the passive joints carry the spring and damper only: τ_Θ = −KΘ − CΘ̇
    p = eelsim.simulate(legged_model, PD(GAIT, kp=5.0, kd=0.5), 0.5, 5e-3,
                        actuators=Actuators(passive=Passive(modules=[11, 12], stiffness=0.5, damping=0.05)))
    spring = -(0.5 * p.theta[:, 10:] + 0.05 * p.theta_dot[:, 10:])
    np.testing.assert_allclose(p.joint_torques[:, 10:], spring, rtol=0, atol=1e-10 * np.abs(spring).max())
    assert np.abs(spring).max() > 1e-3 and np.all(p.applied_torques[:, 10:] == 0.0)
    # a driving torque is cut to zero at the speed limit
    cut = act.apply(np.full((n, 3), 0.04), np.full((n, 3), 2.5))
    assert np.all(cut[:10, :2] == 0.0) and np.allclose(cut[:10, 2], 0.05 * (1 - 2.5 / 3.0))
    assert np.all(act.apply(np.full((n, 3), -0.04), np.full((n, 3), 2.5))[:10] == -0.04)  # braking: full


@pytest.mark.parametrize("value, match", [
    (np.full((12, 3), np.nan), r"Returns.torques at t = 0 s: entry \[0, 0\] \(module 1\) is nan"),
    (np.zeros((3, 12)), r"Returns.torques at t = 0 s: expected shape \(12, 3\), got \(3, 12\)"),
    ("zero", r"Returns.torques at t = 0 s: expected an array of shape \(12, 3\), got str"),
    (None, r"Returns.torques at t = 0 s: expected an array of shape \(12, 3\), got NoneType"),
])
def test_bad_controller_output_is_named(fluid_model, value, match):
    with pytest.raises(ValueError, match=match) as info:
        eelsim.simulate(fluid_model, Returns(value), 0.1, 5e-3)
    assert "\n" not in str(info.value)


def test_a_users_motor_command_carries_its_joint_torque(legged_model):
    """A controller of one's own may return an eelsim.control.MotorCommand: Γ_cmd with the τ_Θ it holds, which
    the swim applies where the motors deliver it (a PD with motor output, rebuilt by hand, swims the built-in
    one's swim bit for bit). Its ``joint`` is checked like any output, and an array computed from a command
    (a slice, a product) carries no τ_Θ, so a scaled command is not applied as its unscaled τ_Θ."""
    from eelsim.control import MotorCommand

    class MyPD(Controller):
        output = "motor"

        def __init__(self, joint=None):
            self.joint = joint

        def torques(self, t, state):
            ref = GAIT.evaluate(t, state.model)
            tau = 20.0 * (ref.theta - state.theta) + 0.5 * (ref.theta_dot - state.theta_dot)
            gamma = state.actuation().static_motor_torques(tau)
            return MotorCommand(gamma, tau if self.joint is None else self.joint)

    mine = eelsim.simulate(legged_model, MyPD(), 0.1, 5e-3, backend="reference")
    builtin = eelsim.simulate(legged_model, PD(GAIT, output="motor"), 0.1, 5e-3, backend="reference")
    assert np.array_equal(mine.theta, builtin.theta) and not np.any(mine.theta[..., :2])
    assert not np.any(eelsim.simulate(legged_model, MyPD(), 0.1, 5e-3).theta[..., :2])  # around the compiled pieces
    with pytest.raises(ValueError, match=r"MyPD.torques\(...\).joint at t = 0 s: expected shape \(12, 3\), got \(3,\)"):
        eelsim.simulate(legged_model, MyPD(joint=np.zeros(3)), 0.05, 5e-3)
    cmd = MotorCommand(np.ones((2, 3)), np.zeros((2, 3)))
    assert cmd.joint is not None and (2 * cmd).joint is None and cmd[:1].joint is None


def test_diverging_controller_raises_with_time_and_quantity(fluid_model):
    with pytest.raises(SimulationDivergedError, match=r"simulation diverged at t = \S+ s: \|\w+\|") as info:
        eelsim.simulate(fluid_model, PD(GAIT, kp=1e5, kd=0.0), 2.0, 5e-3)
    assert info.value.quantity in ("theta_dot", "head_angular_velocity", "head_velocity")
    assert 0 < info.value.time < 2.0


def test_bad_arguments_are_refused(fluid_model, legged_model):
    with pytest.raises(ValueError, match="PD.kp: expected finite gains ≥ 0"):
        PD(GAIT, kp=-1.0)
    with pytest.raises(ValueError, match="PD.output"):
        PD(GAIT, output="hydraulic")
    with pytest.raises(TypeError, match="PD.gait"):
        PD(3.0)
    with pytest.raises(ValueError, match="output 'motor' needs the legs"):
        eelsim.simulate(fluid_model, PD(GAIT, output="motor"), 0.1, 5e-3)
    with pytest.raises(ValueError, match="passive.modules: module 13 does not exist"):
        eelsim.simulate(fluid_model, Zero(), 0.1, 5e-3, actuators=Actuators(passive=Passive([13])))
    with pytest.raises(ValueError, match="actuators: only for a torque-driven swim"):
        eelsim.simulate(fluid_model, GAIT, 0.1, 5e-3, actuators=Actuators())
    with pytest.raises(ValueError, match="method: a torque-driven swim integrates with 'rk4' only"):
        eelsim.simulate(fluid_model, Zero(), 0.1, 5e-3, method="RK45")
    with pytest.raises(ValueError, match="initial_theta: expected finite values of shape"):
        eelsim.simulate(fluid_model, Zero(), 0.1, 5e-3, initial_theta=np.zeros(3))
    with pytest.raises(ValueError, match="limits.torque"):
        Actuators(torque_limit=0.0)


def test_fast_and_reference_torque_swims_agree(legged_model):
    act = Actuators(torque_limit=0.05, speed_limit=3.0, passive=Passive(modules=[12], stiffness=0.5, damping=0.05))
    from eelsim.control import TurnBias
    from eelsim.fast.torque_run import supported

    ctrls = (PD(GAIT, kp=5.0, kd=0.5, output="motor"), ComputedTorque(GAIT, output="motor"), PD(GAIT),
             ComputedTorque(TurnBias(GAIT, 0.05, start=0.1, ramp_time=0.1)))
    assert all(supported(c) for c in ctrls)  # all four run in the compiled loop
    for ctrl in ctrls:
        fast = eelsim.simulate(legged_model, ctrl, 0.3, 5e-3, actuators=act, backend="fast")
        ref = eelsim.simulate(legged_model, ctrl, 0.3, 5e-3, actuators=act, backend="reference")
        assert fast.info["backend"] == "fast" and ref.info["backend"] == "reference"
        for name in ("head_position", "theta", "theta_ddot", "motor_torques", "motor_accelerations", "motor_angles",
                     "motor_rates", "applied_torques", "commanded_torques", "wrenches", "fluid_wrenches",
                     "tracking_error", "joint_torques", "body_positions", "body_rotations"):
            a, b = getattr(fast, name), getattr(ref, name)
            assert np.max(np.abs(a - b)) <= 1e-11 * max(np.max(np.abs(b)), 1e-3), (type(ctrl).__name__, name)



def test_fast_and_reference_swims_agree_without_limits(legged_model):
    """No actuator limit and no passive module: a computed-torque stage then takes its forward dynamics
    from its own inverse dynamics (Θ̈ = Θ̈_cmd, forward ∘ inverse = identity), and a motor-output stage of a
    model without rotor inertia or friction reads only the legs' rate map H. Both against the Python
    loop (which runs the full forward dynamics), with and without the motors' rotor inertia and friction:
    every field to 1e-11 of its scale, 1e-10 under computed torque."""
    from eelsim.control import CPG
    from eelsim.fast.torque_run import supported

    rotors = legged_model.replace(modules=eelsim.module_geometries(
        legged_model.n_modules, rotor_inertia=(2e-5, 1e-5, 3e-5), viscous_friction=(2e-3, 1e-3, 3e-3),
        coulomb_friction=1e-3))
    worst = 0.0
    for model in (legged_model, rotors):
        ctrls = (ComputedTorque(GAIT), ComputedTorque(GAIT, output="motor"), PD(GAIT, output="motor"),
                 CPG.from_gait(GAIT, model, output="motor"))
        assert all(supported(c) for c in ctrls)
        for ctrl in ctrls:
            fast = eelsim.simulate(model, ctrl, 0.3, 5e-3, backend="fast")
            ref = eelsim.simulate(model, ctrl, 0.3, 5e-3, backend="reference")
            assert fast.info["backend"] == "fast" and ref.info["backend"] == "reference"
            for name in ("head_position", "head_orientation", "theta", "theta_ddot", "head_acceleration",
                         "wrenches", "fluid_wrenches", "joint_torques", "commanded_torques", "applied_torques",
                         "motor_torques", "motor_angles", "motor_rates", "motor_accelerations", "body_positions",
                         "body_rotations"):
                a, b = getattr(fast, name), getattr(ref, name)
                err = np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-3)
                worst = max(worst, err)
                assert err <= (1e-10 if type(ctrl) is ComputedTorque else 1e-11), (repr(ctrl), name, err)
    bf.report("compiled vs Python loop, no limits (computed-torque shortcut, legs' rate map)", worst)


def test_motor_output_without_limits_is_the_joint_output_swim_to_the_bit(legged_model):
    """When the motors apply Γ_cmd = H^{−T} τ unchanged, both loops apply τ itself (Hᵀ Γ_cmd, without the
    round trip's rounding): PD and CPG with motor output swim their joint-output swims bit for bit, in the
    plane of the paper's gait (θ = φ = 0 exactly), on both backends. A biting torque limit changes the swim."""
    from eelsim.control import CPG

    for backend, T in (("fast", 0.5), ("reference", 0.3)):
        for make in (lambda out: PD(GAIT, output=out), lambda out: CPG.from_gait(GAIT, legged_model, output=out)):
            joint = eelsim.simulate(legged_model, make("joint"), T, 5e-3, backend=backend)
            motor = eelsim.simulate(legged_model, make("motor"), T, 5e-3, backend=backend)
            assert motor.info["backend"] == backend
            for name in ("head_position", "head_orientation", "theta", "theta_ddot", "joint_torques", "wrenches"):
                assert np.array_equal(getattr(motor, name), getattr(joint, name)), (backend, name)
            assert not np.any(motor.theta[..., :2]) and np.any(motor.theta[..., 2])
            np.testing.assert_array_equal(motor.applied_torques, motor.commanded_torques)
            np.testing.assert_array_equal(motor.motor_torques, motor.applied_torques)  # the Γ applied is recorded
        pd = eelsim.simulate(legged_model, PD(GAIT, output="motor"), T, 5e-3, backend=backend)
        limited = eelsim.simulate(legged_model, PD(GAIT, output="motor"), T, 5e-3,
                                  actuators=Actuators(torque_limit=0.005), backend=backend)
        assert np.any(limited.applied_torques != limited.commanded_torques)
        assert not np.array_equal(limited.theta, pd.theta)


def test_a_delivered_computed_torque_still_refuses_the_rpy_singularity(fluid_model):
    """The computed-torque stage that skips its forward dynamics (the torque delivered) still stops at
    |cos φ| < 1e-3, as the forward dynamics does, in both loops (no legs here to check the pose)."""
    th0 = np.zeros((fluid_model.n_modules, 3))
    th0[3, 1] = np.pi / 2 - 5e-4
    for backend in ("fast", "reference"):
        with pytest.raises(SingularityError):
            eelsim.simulate(fluid_model, ComputedTorque(GAIT), 0.05, 5e-3, initial_theta=th0, backend=backend)


def test_fast_and_reference_cpg_and_heading_swims_agree(legged_model):
    """The compiled loop's CPG and Heading (its PID on the filtered yaw, saturated or not, heading or waypoint)
    against the Python loop: 0.4 s at dt = 5 ms, every field to 1e-11 of its scale (measured ≤ 3e-14), 1e-10
    under computed torque (its gains, 100 s⁻², amplify rounding at the torque limit: measured 1.5e-11)."""
    from eelsim.control import CPG, CPGDrive, Heading
    from eelsim.fast.torque_run import supported

    act = Actuators(torque_limit=0.05, passive=Passive(modules=[12], stiffness=0.5, damping=0.05))
    cpg = CPG.from_gait(GAIT, legged_model)
    ctrls = (cpg, CPG(CPGDrive(0.5, 0.2, 0.4, 0.05), axis="pitch", output="motor", kp=5.0),
             Heading(PD(GAIT), heading=np.pi - 0.5, kp=1.0),  # saturates: the integral freezes
             Heading(cpg, waypoint=(-5.0, 3.0), kp=0.05, ki=0.2, kd=0.1),
             Heading(ComputedTorque(GAIT, output="motor"), heading=np.pi + 0.02, kp=0.5, period=0.5))
    assert all(supported(c) for c in ctrls)
    worst = 0.0
    for ctrl in ctrls:
        fast = eelsim.simulate(legged_model, ctrl, 0.4, 5e-3, actuators=act, backend="fast")
        ref = eelsim.simulate(legged_model, ctrl, 0.4, 5e-3, actuators=act, backend="reference")
        assert fast.info["backend"] == "fast" and ref.info["backend"] == "reference"
        assert fast.controller_state.shape == ref.controller_state.shape
        for name in ("head_position", "theta", "theta_ddot", "motor_torques", "motor_angles", "motor_rates",
                     "applied_torques", "commanded_torques", "wrenches", "tracking_error", "controller_state"):
            a, b = getattr(fast, name), getattr(ref, name)
            err = np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-3)
            worst = max(worst, err)
            assert err <= (1e-10 if "ComputedTorque" in repr(ctrl) else 1e-11), (repr(ctrl), name, err)
    bf.report("compiled vs Python loop, CPG and Heading", worst)



def test_the_torque_loops_second_thread_changes_no_bit(legged_model, monkeypatch):
    """With ≥ 256 samples the compiled torque loop leaves τ_Θ, the fluid wrenches and the joint-output
    motor terms of its samples to a second thread, one chunk behind: bit for bit the inline result."""
    import numba

    from eelsim.fast.loops import samples as torque_samples
    from eelsim.fast.runtime import threads

    if numba.get_num_threads() < 2:
        pytest.skip("one numba thread: no second thread to compare")
    calls = []
    real = torque_samples.complete_samples

    def counted(*args):
        calls.append(args[3] - args[2])
        return real(*args)

    for ctrl in (PD(GAIT), ComputedTorque(GAIT, output="motor")):
        monkeypatch.setattr(torque_samples, "complete_samples", counted)
        piped = eelsim.simulate(legged_model, ctrl, 2.6, 5e-3)  # 521 samples, two chunks
        assert sum(calls) == 521
        calls.clear()
        monkeypatch.setattr(threads, "PIPELINE_MIN_RECORDS", 10**12)
        inline = eelsim.simulate(legged_model, ctrl, 2.6, 5e-3)
        assert not calls
        monkeypatch.undo()
        for name in ("head_position", "theta", "theta_ddot", "wrenches", "fluid_wrenches", "joint_torques",
                     "motor_angles", "motor_rates", "motor_accelerations", "motor_torques", "applied_torques",
                     "body_positions", "body_rotations"):
            np.testing.assert_array_equal(getattr(piped, name), getattr(inline, name), err_msg=name)

def _state(model, controller, heading=np.pi, position=(0.0, 0.0)):
    from eelsim.control import ControlState

    half = heading - np.pi  # the nose is −x_0: a head yaw of heading − π
    q = np.array([0.0, 0.0, np.sin(half / 2), np.cos(half / 2)])
    n = model.n_modules
    return ControlState(model, np.array([*position, 0.0]), q, np.zeros(6), np.zeros((n, 3)), np.zeros((n, 3)),
                        np.asarray(controller, dtype=float))


def test_cpg_from_gait_locks_onto_the_gaits_wave(fluid_model):
    from eelsim.control import CPG

    cpg = CPG.from_gait(GAIT, fluid_model)
    n = fluid_model.n_modules
    # the locked, converged state at t: φ_k = ωt − arg c_k + π/2, r = R: the setpoints are the steady wave
    t = 10.0  # past the gait's 4 s ramp
    X = fluid_model.joint_positions
    z = GAIT.amplitude * np.exp((GAIT.alpha + 2j * np.pi / GAIT.wavelength) * X)
    c = z[1:] - z[:-1]
    phi = 2 * np.pi * t / GAIT.period - np.angle(c) + np.pi / 2
    st = _state(fluid_model, np.concatenate([phi, np.abs(c), np.zeros(n)]))
    ref = cpg.reference(t, st, fluid_model)
    np.testing.assert_allclose(ref.theta, GAIT.evaluate(t, fluid_model).theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.theta_dot, GAIT.evaluate(t, fluid_model).theta_dot, rtol=0, atol=1e-12)
    # from rest the oscillators lock (phase differences → the lags) and the amplitudes converge
    from scipy.integrate import solve_ivp

    y0 = cpg.initial_controller_state(fluid_model, 0.0)
    y0[:n] += 0.3 * np.sin(np.arange(n))  # unlocked start
    sol = solve_ivp(lambda s, y: cpg.controller_rate(s, _state(fluid_model, y)), (0.0, 60.0), y0, rtol=1e-10,
                    atol=1e-12)
    yT = sol.y[:, -1]
    lags = -np.diff(yT[:n])
    assert np.max(np.abs(np.angle(np.exp(1j * (lags - cpg.drive.lags(n)))))) < 1e-6
    np.testing.assert_allclose(yT[n:2 * n], np.abs(c), rtol=1e-6)


def test_cpg_drive_inputs_are_validated():
    from eelsim.control import CPG, CPGDrive

    with pytest.raises(ValueError, match="CPG.frequency"):
        CPGDrive(frequency=-1.0)
    with pytest.raises(ValueError, match="CPG.amplitude"):
        CPGDrive(amplitude=[0.1, np.nan])
    with pytest.raises(ValueError, match="CPG.amplitude: expected one value or 12 values, got 3"):
        CPG(CPGDrive(amplitude=[0.1, 0.2, 0.3])).controller_rate(0.0, _state(eelsim.paper_model(leg_length=None),
                                                                              np.zeros(36)))


def test_heading_pid_steers_towards_the_target(fluid_model):
    from eelsim.control import Heading

    h = Heading(PD(GAIT), heading=np.pi - 0.2)  # the target 0.2 rad clockwise of the start
    c0 = h.initial_controller_state(fluid_model, 0.0, np.array([0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0]))
    assert c0[0] == c0[1] == pytest.approx(np.pi)  # the filter starts at the initial heading
    # heading error −0.2 (target to the right): a positive turn offset (which turns clockwise, measured)
    assert h.turn_offset(_state(fluid_model, c0)) == pytest.approx(0.15 * 0.2)
    assert Heading(PD(GAIT), heading=np.pi + 1.0).turn_offset(_state(fluid_model, c0)) == -0.1  # clipped
    w = Heading(PD(GAIT), waypoint=(-10.0, -10.0))
    assert w.target(_state(fluid_model, c0)) == pytest.approx(-3 * np.pi / 4)


def test_positive_turn_offset_turns_clockwise():
    from eelsim.control import TurnBias, nose_heading

    model = eelsim.paper_model(leg_length=None)
    r = eelsim.simulate(model, TurnBias(GAIT, 0.05), 16.0, 5e-3)
    heading = np.unwrap([nose_heading(q) for q in r.head_orientation])
    assert heading[-1] - heading[0] < -0.5  # clockwise seen from +z_w: what Heading's sign relies on
    m0 = GAIT.evaluate(5.0, model)
    m1 = TurnBias(GAIT, 0.05).evaluate(5.0, model)
    np.testing.assert_allclose(m1.theta[:, 2] - m0.theta[:, 2], np.full(12, 0.05), rtol=0, atol=1e-15)


def test_heading_controller_recovers_a_45_degree_error(legged_model):
    # the default gains: the period-averaged heading within 2° of the target from 12 s on (measured
    # 7.0 s, overshoot 2.6°; docs/control.md §4)
    from eelsim.control import Heading, nose_heading

    target = np.pi - np.radians(45.0)
    r = eelsim.simulate(legged_model, Heading(PD(GAIT), heading=target), 24.0, 5e-3, record_every=10)
    psi = np.unwrap([nose_heading(q) for q in r.head_orientation])
    w = int(round(3.0 / (r.time[1] - r.time[0])))  # one gait period
    mean = np.convolve(psi, np.ones(w) / w, mode="valid")
    t_mid = r.time[w // 2:w // 2 + len(mean)]
    err = np.degrees(np.abs(mean - target))
    bf.report("heading 45° step: max error of the period mean after 12 s [deg]", float(err[t_mid >= 12.0].max()))
    assert err[t_mid >= 12.0].max() < 2.0 and abs(np.degrees(psi[0] - target) - 45.0) < 1e-9


def test_review_regressions(legged_model, tmp_path):
    # non-C arrays from a controller; the legs checked at unrecorded steps; gains set after construction;
    # initial Θ with chunks; read-only state views; custom outputs
    from eelsim.runs import simulate_in_chunks

    class Fortran(Controller):
        output = "motor"

        def torques(self, t, state):
            return np.asfortranarray(-0.1 * state.theta_dot)

    class Contiguous(Fortran):
        def torques(self, t, state):
            return np.ascontiguousarray(super().torques(t, state))

    spin = np.full((12, 3), 0.2)  # moving joints, so the damping torques are not all zero
    f = eelsim.simulate(legged_model, Fortran(), 0.05, 5e-3, initial_theta_dot=spin)
    c = eelsim.simulate(legged_model, Contiguous(), 0.05, 5e-3, initial_theta_dot=spin)
    assert np.abs(f.applied_torques).max() > 1e-3  # a Fortran-ordered command is read as the same numbers
    np.testing.assert_array_equal(f.head_position, c.head_position)
    np.testing.assert_array_equal(f.applied_torques, c.applied_torques)
    pitch = ComputedTorque(eelsim.TravellingWave(amplitude=0.42, axis="pitch"))
    for every in (1, 10000):
        with pytest.raises(eelsim.WorkspaceError, match="module 12"):
            eelsim.simulate(legged_model, pitch, 2.8, 5e-3, record_every=every, actuators=Actuators(stops=None))
    pd = PD(GAIT, kp=20.0)
    pd.kp = 5.0
    a = eelsim.simulate(legged_model, pd, 0.5, 5e-3)
    b = eelsim.simulate(legged_model, pd, 0.5, 5e-3, backend="reference")
    c = eelsim.simulate(legged_model, PD(GAIT, kp=5.0), 0.5, 5e-3, backend="reference")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(b.theta, c.theta)
    th0 = np.full((12, 3), 0.01)
    whole = eelsim.simulate(legged_model, PD(GAIT), 0.2, 5e-3, initial_theta=th0)
    parts = simulate_in_chunks(legged_model, PD(GAIT), 0.2, 5e-3, tmp_path / "ck", chunk=0.05, initial_theta=th0)
    np.testing.assert_array_equal(parts.theta, whole.theta)

    class Writes(Controller):
        def torques(self, t, state):
            state.theta[:] = 0.0
            return np.zeros((12, 3))

    with pytest.raises(ValueError, match="read-only"):
        eelsim.simulate(legged_model, Writes(), 0.01, 5e-3)

    class Motors(Zero):
        output = "motors"

    with pytest.raises(ValueError, match="Motors.output: expected 'joint' or 'motor', got 'motors'"):
        eelsim.simulate(legged_model, Motors(), 0.01, 5e-3)
