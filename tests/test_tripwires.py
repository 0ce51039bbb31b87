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

