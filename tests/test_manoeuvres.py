"""3-D motion laws (eelsim.robot.manoeuvres, docs/model.md §20): derivatives, identities with the
travelling wave and TurnBias, the workspace check, and what the swims must show: turning follows
the bias sign with a constant radius, monotone in the bias; a pitch offset dives monotonically; a
planar law keeps z = 0 exactly; in vacuum every law keeps the momentum zero and the centre of mass fixed."""

from __future__ import annotations

import brute_force as bf
import numpy as np
import pytest

import eelsim
from eelsim import GaitSum, TravellingWave, simulate
from eelsim.analysis.metrics import fit_turn
from eelsim.control import TurnBias
from eelsim.robot.gait import quintic_ramp
from eelsim.robot.gait_check import require_inside
from eelsim.robot.manoeuvres import AsymmetricWave, GaitSequence, JointOffset

WAVE = TravellingWave()
TURN = GaitSum((WAVE, JointOffset("yaw", 0.2, ramp_time=0)))
LAWS = {
    "yaw offset, ramped in and out": JointOffset("yaw", 0.1, start=1.0, ramp_time=2.0, stop=5.0),
    "pitch offset on modules 1, 3": JointOffset("pitch", -0.2, modules=(1, 3), ramp_time=1.5),
    "roll offset": JointOffset("roll", 0.15, start=0.5, ramp_time=3.0),
    "asymmetric yaw wave": AsymmetricWave(asymmetry=0.4, phase=0.3),
    "asymmetric pitch wave, no ramp": AsymmetricWave(axis="pitch", amplitude=0.05, asymmetry=-1.0, ramp_time=0.0),
    "sequence swim, turn, asymmetric": GaitSequence([(0.0, WAVE), (3.0, TURN), (6.0, AsymmetricWave(asymmetry=0.5))],
                                                blend=1.5),
}


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(leg_length=None)


@pytest.mark.parametrize("name", LAWS)
def test_rates_are_the_central_differences_of_the_angles(model, name):
    # central differences with h = 1e-5 s: truncation h²/6 |Θ'''| ≲ 1e-9, rounding 1e-16/h ≲ 1e-11;
    # tolerance 1e-8 (1 + max |Θ̇|, |Θ̈|) (measured ≤ 6e-10), at 81 times across ramps and blends
    law, h = LAWS[name], 1e-5
    worst = 0.0
    for t in np.linspace(0.05, 8.05, 81):
        m, up, dn = (law.evaluate(x, model) for x in (t, t + h, t - h))
        for fd, exact in (((up.theta - dn.theta) / (2 * h), m.theta_dot),
                          ((up.theta_dot - dn.theta_dot) / (2 * h), m.theta_ddot)):
            worst = max(worst, np.max(np.abs(fd - exact)) / (1 + np.max(np.abs(exact))))
    bf.report(f"manoeuvre {name}: finite-difference error of the rates", worst)
    assert worst < 1e-8


@pytest.mark.parametrize("name", LAWS)
def test_vectorised_angles_equal_evaluate(model, name):
    # the same formulas vectorised: equal to rounding (1e-15 rad)
    law, t = LAWS[name], np.linspace(0.0, 9.0, 91)
    assert np.max(np.abs(law.angles(t, model) - np.array([law.evaluate(x, model).theta for x in t]))) < 1e-15


def test_yaw_offset_is_the_controllers_turn_bias(model):
    # GaitSum(wave, JointOffset("yaw", δ)) is TurnBias(wave, δ) (same ramp, same sign), bit for bit
    law, bias = GaitSum((WAVE, JointOffset("yaw", 0.3, start=2.0, ramp_time=3.0))), TurnBias(WAVE, 0.3, 2.0, 3.0)
    for t in np.linspace(0.0, 8.0, 33):
        assert all(np.array_equal(a, b) for a, b in zip(law.evaluate(t, model), bias.evaluate(t, model), strict=True))


def test_asymmetric_wave_is_two_travelling_waves_and_a_static_bend(model):
    # sin a + κ sin² a = sin a + κ/2 − κ/2 cos 2a: the wave (A), a wave of κA/2 at λ/2, T/2, phase 2φ − π/2,
    # and the ramped bend f κA/2 e^{αs}; rounding only (1e-15 rad). κ = 0 is the TravellingWave exactly.
    k, A, ph = 0.4, 0.2, 0.3
    law = AsymmetricWave(asymmetry=k, phase=ph)
    waves = GaitSum((TravellingWave(phase=ph), TravellingWave(amplitude=k * A / 2, wavelength=0.75, period=1.5,
                                                              phase=2 * ph - np.pi / 2)))
    E = np.exp(0.8 * model.joint_positions)
    for t in (0.7, 2.0, 5.0, 9.3):
        static = quintic_ramp(t, 4.0)[0] * k * A / 2 * (E[1:] - E[:-1])
        assert np.max(np.abs(law.evaluate(t, model).theta[:, 2] - waves.evaluate(t, model).theta[:, 2] - static)) \
            < 1e-15
        assert np.array_equal(AsymmetricWave(phase=ph).evaluate(t, model).theta,
                              TravellingWave(phase=ph).evaluate(t, model).theta)


def test_asymmetric_half_strokes(model):
    # Q(s, t) peaks at A(1 + κ) e^{αs} and −A(1 − κ) e^{αs}: sampled over a period at the tail, to 1e-6 relative
    law = AsymmetricWave(asymmetry=0.5, ramp_time=0.0)
    s = model.joint_positions[-1:][None, :]
    q = law._q(s, np.linspace(0, 3.0, 30001)[:, None])[0][:, 0]
    env = 0.2 * np.exp(0.8 * s[0, 0])
    assert abs(q.max() / env - 1.5) < 1e-6 and abs(q.min() / env + 0.5) < 1e-6


def test_sequence_blends_are_c2(model):
    # before t_1 the first law, after t_i + blend law i, exactly; Θ, Θ̇, Θ̈ continuous at both ends of a
    # blend (one-sided values 1e-9 s apart differ by ≤ 1e-7 · max|Θ'''| scale)
    turn = GaitSum((WAVE, JointOffset("yaw", 0.2, ramp_time=0.0)))
    seq = GaitSequence([(0, WAVE), (10.0, turn)], blend=2.0)
    for t in (3.0, 9.999):
        assert all(np.array_equal(a, b) for a, b in zip(seq.evaluate(t, model), WAVE.evaluate(t, model), strict=True))
    for t in (12.0, 15.0):
        assert all(np.array_equal(a, b) for a, b in zip(seq.evaluate(t, model), turn.evaluate(t, model), strict=True))
    for edge in (10.0, 12.0):
        a, b = seq.evaluate(edge - 1e-9, model), seq.evaluate(edge + 1e-9, model)
        assert all(np.max(np.abs(x - y)) < 1e-7 for x, y in zip(a, b, strict=True))
    assert np.max(np.abs(seq.evaluate(11.0, model).theta[:, 2] - WAVE.evaluate(11.0, model).theta[:, 2] - 0.1)) \
        < 1e-15  # halfway: half the offset


@pytest.mark.parametrize(("make", "match"), [
    (lambda: JointOffset("yw", 0.1), "JointOffset.axis"),
    (lambda: JointOffset("yaw", 7.0), "JointOffset.offset"),
    (lambda: JointOffset("yaw", float("nan")), "JointOffset.offset"),
    (lambda: JointOffset("yaw", 0.1, start=-1.0), "JointOffset.start"),
    (lambda: TurnBias(TravellingWave(), 0.1, start=-1.0), "TurnBias.start: expected .*≥ 0"),
    (lambda: TurnBias(TravellingWave(), 0.1, start=1e300), "TurnBias.start"),
    (lambda: JointOffset("yaw", 0.1, start=2.0, ramp_time=2.0, stop=3.0), "JointOffset.stop"),
    (lambda: JointOffset("yaw", 0.1, modules=(0, 2)), "JointOffset.modules"),
    (lambda: JointOffset("yaw", 0.1, modules=()), "JointOffset.modules"),
    (lambda: AsymmetricWave(asymmetry=1.5), "AsymmetricWave.asymmetry"),
    (lambda: AsymmetricWave(period=0.0), "gait.period"),
    (lambda: GaitSequence([]), "GaitSequence.steps"),
    (lambda: GaitSequence([(1.0, WAVE)]), r"GaitSequence.steps\[0\].start"),
    (lambda: GaitSequence([(0.0, WAVE), (0.5, WAVE)], blend=1.0), r"GaitSequence.steps\[1\].start"),
    (lambda: GaitSequence([(0.0, WAVE)], blend=0.0), "GaitSequence.blend"),
    (lambda: GaitSequence([(0.0, WAVE), 3.0]), r"GaitSequence.steps\[1\]"),
])
def test_bad_arguments_are_refused_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_law_and_missing_module_are_refused(model):
    with pytest.raises(TypeError, match=r"GaitSequence.steps\[0\]"):
        GaitSequence([(0.0, "swim")])
    with pytest.raises(ValueError, match="module 13 does not exist"):
        JointOffset("yaw", 0.1, modules=(13,)).evaluate(1.0, model)


@pytest.mark.parametrize(("axis", "value"), [("pitch", 0.9), ("roll", -1.2)])
def test_excessive_offset_is_refused_by_the_workspace_check(axis, value):
    # module 5 ramped to 0.9 rad of pitch (1.2 of roll) over [1, 3] s leaves its legs' reach (eelsim.check_gait)
    legged = eelsim.paper_model()
    gait = GaitSum((WAVE, JointOffset(axis, value, modules=(5,), start=1.0, ramp_time=2.0)))
    report = eelsim.check_gait(legged, gait, 4.0)
    assert not report.ok and report.first.module == 5 and 1.0 < report.first.time < 3.0
    with pytest.raises(eelsim.WorkspaceError, match=r"module 5, leg \d.*at t = 2\.\d+ s") as err:
        require_inside(report)
    assert err.value.module == 5
    with pytest.raises(eelsim.WorkspaceError, match="module 5"):
        simulate(legged, gait, 4.0, 0.01)
    assert eelsim.check_gait(legged, GaitSum((WAVE, JointOffset(axis, value / 2, modules=(5,)))), 4.0).ok


# --- swims -------------------------------------------------------------------------------------------

FAST = TravellingWave(period=1.0, ramp_time=1.0)  # the paper's wave at 1 Hz: a turn settles within 6 s


@pytest.fixture(scope="module")
def turns(model):
    # 15 s at dt = 5 ms; the turn fitted over successive windows of 3 periods after the 6 s transient
    out = {}
    for b in (-0.06, 0.06, 0.09, 0.12):
        res = simulate(model, GaitSum((FAST, JointOffset("yaw", b, ramp_time=1.0))), 15.0, 5e-3, record_every=2)
        out[b] = [fit_turn(res.time, res.head_position, a, a + 3.0, FAST.period) for a in (6.0, 9.0, 12.0)]
    return out


def test_turn_direction_follows_the_bias_sign(turns):
    # positive yaw bias: clockwise seen from +z_w (as TurnBias); negative: counterclockwise
    assert all(f["direction"] == "counterclockwise" for f in turns[-0.06])
    assert all(f["direction"] == "clockwise" for b in (0.06, 0.09, 0.12) for f in turns[b])


def test_turn_radius_is_constant_and_monotone_in_the_bias(turns):
    # after the transient, the radius of successive 3-period windows agrees within 1 %;
    # it shrinks as the bias grows, and ±b turn alike (mirror images; within 3 %: different start phases)
    radius = {b: np.array([f["radius"] for f in fits]) for b, fits in turns.items()}
    for b, r in radius.items():
        bf.report(f"turn radius spread, bias {b}", np.ptp(r) / r.mean())
        assert np.ptp(r) / r.mean() < 0.01
    mean = [radius[b].mean() for b in (0.06, 0.09, 0.12)]
    assert mean[0] > mean[1] > mean[2] > 0
    assert abs(radius[-0.06].mean() / mean[0] - 1) < 0.03


def test_pitch_offset_dives_monotonically_and_planar_laws_stay_in_the_plane(model):
    # a positive pitch offset on every module: the period-averaged head depth falls every period (z_w up)
    res = simulate(model, GaitSum((FAST, JointOffset("pitch", 0.05, ramp_time=1.0))), 8.0, 5e-3)
    t, z = res.time, res.head_position[:, 2]
    zbar = np.array([z[(t >= k) & (t < k + 1.0)].mean() for k in range(1, 8)])
    assert np.all(np.diff(zbar) < 0) and zbar[-1] < -0.1
    # yaw-only laws (wave, bias, asymmetric wave, sequence): z of every body is 0.0 exactly
    for law in (FAST, GaitSum((FAST, JointOffset("yaw", 0.1, ramp_time=1.0))), AsymmetricWave(asymmetry=0.3),
                GaitSequence([(0, FAST), (2.0, GaitSum((FAST, JointOffset("yaw", -0.1, ramp_time=0))))], blend=1.0)):
        res = simulate(model, law, 4.0, 1e-2)
        assert np.all(res.head_position[:, 2] == 0.0) and np.all(res.body_positions[..., 2] == 0.0)


VACUUM_LAWS = {
    "turn": GaitSum((WAVE, JointOffset("yaw", 0.1, ramp_time=2.0))),
    "dive": GaitSum((WAVE, JointOffset("pitch", 0.1, modules=(1, 2, 3), ramp_time=2.0))),
    "roll": GaitSum((WAVE, JointOffset("roll", 0.1, ramp_time=2.0, stop=3.0))),
    "asymmetric pitch wave": GaitSum((WAVE, AsymmetricWave(axis="pitch", amplitude=0.05, asymmetry=0.5))),
    "sequence": GaitSequence([(0, WAVE), (2.0, GaitSum((WAVE, JointOffset("pitch", -0.1, ramp_time=0))))], blend=1.0),
}


@pytest.mark.parametrize("name", VACUUM_LAWS)
def test_vacuum_momentum_and_centre_of_mass_are_conserved(vacuum_model, name):
    # as tests/test_invariants.py check 4: 5 s at dt = 2.5 ms; |p| ≤ 1e-9 M ℓ/T, |h_O| ≤ 1e-9 M ℓ²/T,
    # centre-of-mass drift ≤ 1e-9 ℓ, from the recorded body twists, poses and rigid inertias
    res = simulate(vacuum_model, VACUUM_LAWS[name], duration=5.0, dt=2.5e-3, record_every=10)
    p_err, h_err, drift = bf.vacuum_errors(vacuum_model, res, WAVE.period)
    bf.report(f"vacuum {name}: |p|, |h|, CoM drift (scaled)", max(p_err, h_err, drift))
    assert p_err < 1e-9 and h_err < 1e-9 and drift < 1e-9
    assert np.max(np.abs(res.head_twist[:, 3:])) > 1e-2  # not trivial: the head turns
