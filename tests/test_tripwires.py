"""What new users tripped on (issue 21, item 11): each fixed behaviour, checked by value."""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim import control
from eelsim.analysis.control import control_summary


def test_cpg_from_gait_starts_on_the_gait_s_phase():
    model, wave = eelsim.paper_model(), eelsim.TravellingWave(ramp_time=0.0)
    cpg = control.CPG.from_gait(wave, model)
    n = model.n_modules
    X = np.asarray(model.joint_positions)
    z = wave.amplitude * np.exp((wave.alpha + 2j * np.pi / wave.wavelength) * X)
    c = z[1:] - z[:-1]
    phi0 = cpg.initial_controller_state(model, 0.0)[:n]
    for t in (0.0, 0.7, 2.9):  # the locked phases φ_k(t) = φ_k(0) + 2πt/T with converged amplitudes |c_k|
        setpoint = np.abs(c) * np.cos(phi0 + 2 * np.pi * t / wave.period)
        assert np.abs(setpoint - wave.evaluate(t, model).theta[:, 2]).max() <= 1e-15
    assert cpg.phase == pytest.approx(-0.8238, abs=1e-4)  # it used to start at 0, 0.82 rad off
    assert control.CPG.from_gait(wave, model, phase=0.0).phase == 0.0  # still chosen at will
    for bad in (10.0, np.nan, "a"):
        with pytest.raises(ValueError, match=r"^CPG\.phase: expected a finite number ≥ -6\.28319 and ≤ 6\.28319"):
            control.CPG(phase=bad)


def test_a_controller_returning_complex_torques_is_refused():
    class Complex(control.Controller):
        def torques(self, t, state):
            return np.zeros((state.model.n_modules, 3)) + 1e-3j

    with pytest.raises(ValueError, match=r"^Complex\.torques at t = 0 s: expected real torques, got complex"):
        eelsim.simulate(eelsim.paper_model(3), Complex(), 0.02, 5e-3)


def test_a_start_time_too_large_for_the_step_is_refused():
    model, wave = eelsim.paper_model(3), eelsim.TravellingWave()
    eelsim.simulate(model, wave, 0.01, 5e-3, t0=1e6, check_workspace=False)  # 1e6 s: fine at dt = 5 ms
    with pytest.raises(ValueError, match=r"^t0: at t = 1e\+12 s consecutive times are 0.000122 s apart"):
        eelsim.simulate(model, wave, 0.01, 5e-3, t0=1e12)


def test_control_summary_reads_the_output_from_the_result_and_refuses_a_model():
    model = eelsim.paper_model(3)
    r = eelsim.simulate(model, control.PD(eelsim.TravellingWave(), output="motor"), 0.05, 5e-3)
    s = control_summary(r)
    assert s["control_output"] == "motor" and s["peak_applied_torque"] == float(np.abs(r.applied_torques).max())
    with pytest.raises(TypeError, match=r"^actuators: expected the run's eelsim.control.Actuators or None, got "
                                        r"EelModel"):
        control_summary(r, model)



def test_a_denser_robot_in_a_config_with_gravity_is_heavier_and_ballast_means_one_thing():
    from eelsim import config

    heavy = config.resolve_config({"robot": {"density": 1100.0}, "environment": {"gravity": 9.81}})
    assert heavy["fluid"]["density"] == 1000.0  # water: the robot sinks, as robot.density > fluid.density says
    m = config.model_from_config(heavy)
    assert m.net_mass.sum() == pytest.approx(m.total_mass / 11, rel=1e-12)  # (ρ_b − ρ_f)/ρ_b: not buoyed
    assert config.resolve_config({"robot": {"density": 1100.0}})["fluid"]["density"] == 1100.0  # g = 0: neutral
    # the ballast is inside the body in Python as in a config: body_density is the bodies' mean density
    kw = dict(gravity=9.81, ballast_mass=0.05, ballast_offset=(0.0, -0.01))
    neutral = eelsim.paper_model(**kw)
    assert eelsim.paper_model(body_density=1000.0, **kw).fingerprint == neutral.fingerprint
    toml = config.model_from_config(config.resolve_config(
        {"environment": {"gravity": 9.81, "ballast_mass": 0.05, "ballast_z": -0.01}}))
    assert toml.total_mass == pytest.approx(neutral.total_mass, rel=1e-14)
    assert np.abs(neutral.net_mass).max() < 1e-15 * neutral.total_mass
