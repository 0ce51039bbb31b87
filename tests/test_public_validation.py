"""Bad input at the public boundary raises a clear ValueError/TypeError that names the argument,
shows the value and says what is allowed (STYLE: errors name the argument, value and rule)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eelsim
from eelsim import mechanism as pm
from eelsim.analysis.energy import body_accelerations, energy_budget, total_impulse
from eelsim.robot.gait import FunctionGait, GaitSum, SampledGait, TravellingWave, quintic_ramp

N = 12
Z = np.zeros((N, 3))
H = np.zeros(6)


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(leg_length=None)


# --- model construction -------------------------------------------------------------------------

def test_paper_model_rejects_a_non_numeric_length():
    with pytest.raises(ValueError, match=r"^length: expected a real number .*'a'"):
        eelsim.paper_model(length="a")


def test_paper_model_rejects_a_length_array_of_the_wrong_size():
    with pytest.raises(ValueError, match=r"^length: .*shape \(13,\).*got shape \(2,\)"):
        eelsim.paper_model(length=[0.1, 0.2])


def test_build_model_rejects_non_numeric_lengths():
    with pytest.raises(ValueError, match=r"^lengths: expected a real number .*\['a', 1\]"):
        eelsim.build_model(["a", 1], 0.05, 0.05)


def test_build_model_rejects_complex_lengths():
    with pytest.raises(TypeError, match=r"^lengths: expected real numbers, got complex"):
        eelsim.build_model([0.1 + 1j, 0.1], 0.05, 0.05)


@pytest.mark.parametrize("name", ["semi_y", "semi_z", "density", "nose_length"])
def test_build_model_names_the_non_numeric_argument(name):
    kw = dict(nose_length=0.0, density=1000.0)
    args = {"semi_y": 0.05, "semi_z": 0.05}
    (args if name in args else kw)[name] = "x"
    with pytest.raises(ValueError, match=rf"^{name}: expected a real number .*'x'"):
        eelsim.build_model([0.1, 0.1], args["semi_y"], args["semi_z"], **kw)


@pytest.mark.parametrize("n", [0, -1, 2.0, True, "12"])
def test_paper_model_rejects_a_bad_module_count(n):
    with pytest.raises(ValueError, match=rf"^n_modules: expected an integer ≥ 1, got {n!r}"):
        eelsim.paper_model(n_modules=n)


def test_paper_model_rejects_an_unknown_fluid_name():
    with pytest.raises(ValueError, match=r"^fluid: expected one of \[.*'kirchhoff', 'lighthill'.*'morison'.*\] "
                                         r"or None, got 'foo'"):
        eelsim.paper_model(fluid="foo")


# --- inverse dynamics ---------------------------------------------------------------------------

def test_inverse_dynamics_names_a_non_numeric_theta(model):
    with pytest.raises(ValueError, match=r"^theta: expected an array of real numbers of shape \(12, 3\), got .*'a'"):
        eelsim.inverse_dynamics(model, H, [["a"] * 3] * N, Z, Z)


@pytest.mark.parametrize("arg", ["head_twist", "theta", "theta_dot", "theta_ddot"])
def test_inverse_dynamics_rejects_complex_input(model, arg):
    # would otherwise be truncated to the real part with only a ComplexWarning
    args = {"head_twist": H, "theta": Z, "theta_dot": Z, "theta_ddot": Z}
    bad = args[arg].astype(complex)
    bad.flat[0] = 0.1 + 0.2j
    args[arg] = bad
    with pytest.raises(TypeError, match=rf"^{arg}: expected real numbers, got complex values"):
        eelsim.inverse_dynamics(model, **args)


def test_inverse_dynamics_rejects_a_complex_dtype_even_with_zero_imaginary_part(model):
    # the dtype, not the value, decides: a complex array is refused even if its imaginary part is 0
    with pytest.raises(TypeError, match=r"^head_twist: expected real numbers"):
        eelsim.inverse_dynamics(model, H.astype(complex), Z, Z, Z)


def test_inverse_dynamics_rejects_a_ragged_list(model):
    with pytest.raises(ValueError, match=r"^head_twist: expected an array of real numbers of shape \(6,\)"):
        eelsim.inverse_dynamics(model, [[0.0], [0.0, 1.0]], Z, Z, Z)


def test_inverse_dynamics_still_accepts_integer_lists(model):
    r = eelsim.inverse_dynamics(model, [0] * 6, [[0, 0, 0]] * N, Z.tolist(), Z)
    assert np.array_equal(r.head_acceleration, np.zeros(6))  # at rest, straight: exactly zero


# --- gaits --------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, rule", [("amplitude", r"≥ -6.28319 and ≤ 6.28319 \[rad\]"),
                                         ("alpha", r"≥ -100 and ≤ 100 \[1/m\]"),
                                         ("phase", r"≥ -1000 and ≤ 1000 \[rad\]")])
def test_travelling_wave_rejects_nan_with_clean_wording(field, rule):
    with pytest.raises(ValueError, match=rf"^gait\.{field}: expected a finite number {rule}, got nan$"):
        TravellingWave(**{field: math.nan})


@pytest.mark.parametrize("field, rule", [("wavelength", r"> 0 and ≤ 1e\+06 \[m\]"),
                                         ("period", r"≥ 0.001 and ≤ 1e\+06 \[s\]"),
                                         ("ramp_time", r"≥ 0 and ≤ 1e\+06 \[s\]")])
def test_travelling_wave_states_the_bound(field, rule):
    with pytest.raises(ValueError, match=rf"^gait\.{field}: expected a finite number {rule}( \(.*\))?, got -1.0$"):
        TravellingWave(**{field: -1.0})


def test_travelling_wave_rejects_non_numeric_fields():
    with pytest.raises(ValueError, match=r"^gait\.amplitude: expected a finite number .*\[rad\], got 'big'$"):
        TravellingWave(amplitude="big")
    with pytest.raises(TypeError, match=r"^gait\.period: expected a finite number ≥ 0.001 and ≤ 1e\+06 \[s\], got 1j$"):
        TravellingWave(period=1j)


def test_ramp_time_zero_is_allowed_and_starts_the_wave_at_full_amplitude(model):
    # documented impulsive start: f = 1 at t = 0 and Θ̇(0) ≠ 0 (while the head starts at rest)
    assert quintic_ramp(0.0, 0.0) == (1.0, 0.0, 0.0)
    wave = TravellingWave(ramp_time=0.0)
    m = wave.evaluate(0.0, model)
    ref = TravellingWave(ramp_time=4.0).evaluate(10.0 * 3.0, model)  # t = 10 T after the ramp: same phase
    # the phases differ by 20π, so agreement is to rounding of a 63-rad argument (~1e-14)
    np.testing.assert_allclose(m.theta, ref.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.theta_dot, ref.theta_dot, rtol=0, atol=1e-12)
    assert np.abs(m.theta_dot).max() > 1.0  # 1.31 rad/s: not a start from rest
    assert "impulsive start" in TravellingWave.__doc__


def _gaits():
    wave = TravellingWave()
    t = np.linspace(0.0, 1.0, 8)
    return [("TravellingWave", wave), ("GaitSum", GaitSum((wave, TravellingWave(axis="pitch")))),
            ("SampledGait", SampledGait(t, np.zeros((8, N, 3)))),
            ("FunctionGait", FunctionGait(lambda t: (Z, Z, Z)))]


@pytest.mark.parametrize("name, gait", _gaits(), ids=[g[0] for g in _gaits()])
@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf])
def test_gait_evaluate_rejects_a_non_finite_time(model, name, gait, t):
    with pytest.raises(ValueError, match=rf"^{name}\.evaluate: t must be a finite time \[s\], got {t!r}"):
        gait.evaluate(t, model)


def test_gait_evaluate_rejects_a_non_numeric_time(model):
    with pytest.raises(TypeError, match=r"^TravellingWave\.evaluate: t must be a real number, got '1'"):
        TravellingWave().evaluate("1", model)


# --- energy bookkeeping -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def swim6():
    m6 = eelsim.paper_model(6, leg_length=None)
    return m6, eelsim.simulate(m6, TravellingWave(), 0.05, 0.01)


@pytest.mark.parametrize("fn", [energy_budget, body_accelerations, total_impulse])
def test_energy_functions_reject_a_result_of_another_model(model, swim6, fn):
    _, r6 = swim6
    with pytest.raises(ValueError, match=rf"^{fn.__name__}: result\.body_twists must have shape \(6, 13, 6\) "
                                         r"for this 12-module model .*got \(6, 7, 6\)"):
        fn(model, r6)


def test_energy_budget_rejects_objects_that_are_not_a_model_and_a_result(swim6):
    m6, r6 = swim6
    with pytest.raises(TypeError, match=r"^energy_budget: result must be a SimulationResult, got dict"):
        energy_budget(m6, {})
    with pytest.raises(TypeError, match=r"^energy_budget: model must be an EelModel, got NoneType"):
        energy_budget(None, r6)


def test_energy_budget_still_works_on_the_matching_model(swim6):
    m6, r6 = swim6
    b = energy_budget(m6, r6)
    # its joint power n_k · ^kw_k is τ_Θ · Θ̇ of the inverse dynamics at every sample (Ωᵀn · Θ̇ = n · ΩΘ̇)
    tau = np.array([eelsim.inverse_dynamics(m6, r6.head_twist[i], r6.theta[i], r6.theta_dot[i],
                                            r6.theta_ddot[i]).generalized_forces for i in range(len(r6.time))])
    P = np.einsum("nka,nka->n", tau, r6.theta_dot)
    assert np.abs(P).max() > 0
    np.testing.assert_allclose(b.joint_power, P, rtol=1e-12, atol=1e-13 * np.abs(P).max())
    assert b.joint_work.shape == (6,) and b.joint_work[0] == 0.0


# --- shared read-only arrays --------------------------------------------------------------------

def test_cached_module_geometry_arrays_are_read_only():
    from eelsim.mechanism import geometry, legs

    g = pm.geometry_arrays(pm.ModuleGeometry(), 3)
    assert g is pm.geometry_arrays(pm.ModuleGeometry(), 3)  # the lru_cache shares it between calls
    for name in g.__dataclass_fields__:
        assert not getattr(g, name).flags.writeable, name
    with pytest.raises(ValueError, match="read-only"):
        g.L[0] = 1.0
    for const in (geometry.LEG_SIGNS, legs._S, legs._SWAP):
        assert not const.flags.writeable
