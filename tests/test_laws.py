"""Every built-in motion law and controller on the compiled loops, by capability (issue 21).

Per call, each compiled formula against its Python twin to |Δ| ≤ 1e-14·max(1, scale) (scale: the largest
magnitude of that quantity over the times tried); the subclass rule and its one warning per class;
batches of mixed laws equal to single swims bit for bit; a torque-driven failure raised from the
compiled loop's code after replaying one step only.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import eelsim
from eelsim import control
from eelsim.errors import EelsimWarning, SingularityError, WorkspaceError
from eelsim.fast.kernels import control as kc
from eelsim.fast.kernels.laws import law_eval, new_law
from eelsim.fast.pack.laws import law_supported, pack_law
from eelsim.fast.torque_run import _parts, pack_control, supported
from eelsim.sim.torque import TorqueSystem

N = 5
MODEL = eelsim.paper_model(N)
W = eelsim.TravellingWave()


def _laws():
    ts = np.linspace(0.0, 3.0, 31)
    off = eelsim.JointOffset("pitch", 0.1, modules=(2, 4), start=0.5, ramp_time=0.8, stop=2.0)
    turn = eelsim.GaitSum((W, eelsim.JointOffset("yaw", 0.05, ramp_time=0.5)))
    return {
        "wave": W,
        "pitch_wave": eelsim.TravellingWave(axis="pitch", amplitude=0.05, period=2.0, phase=0.4, ramp_time=0.0),
        "asymmetric": eelsim.AsymmetricWave(asymmetry=0.4, axis="roll", ramp_time=1.0),
        "offset": off,
        "offset_step": eelsim.JointOffset("yaw", -0.2, start=1.0, ramp_time=0.0),
        "turn_bias": control.TurnBias(W, 0.05, start=0.5, ramp_time=1.0),
        "sum": eelsim.GaitSum((W, off, eelsim.AsymmetricWave(asymmetry=-0.3, axis="pitch"))),
        "sampled": eelsim.SampledGait(ts, W.angles(ts, MODEL) + 0.01),
        "sequence": eelsim.GaitSequence([(0.0, W), (0.8, turn), (1.6, eelsim.GaitSum((turn, off)))], blend=0.5),
        "nested": eelsim.GaitSequence([(0.0, control.TurnBias(turn, -0.02)),
                                       (1.0, eelsim.GaitSequence([(0.0, W), (1.5, off)], blend=0.3))], blend=0.4),
    }


LAWS = _laws()
TIMES = np.concatenate([np.linspace(-0.3, 3.5, 191), [0.5, 0.8, 1.0, 1.3, 1.6, 2.1, 3.0]])


@pytest.mark.parametrize("name", sorted(LAWS))
def test_each_law_compiles_and_matches_its_python_twin_per_call(name):
    law = LAWS[name]
    assert law_supported(law)
    packed = new_law(*pack_law(law, MODEL))
    got = np.empty((len(TIMES), 3, N, 3))
    want = np.empty_like(got)
    for r, t in enumerate(TIMES):
        law_eval(packed, float(t), *got[r])
        want[r] = law.evaluate(float(t), MODEL)
    for q, label in enumerate(("theta", "theta_dot", "theta_ddot")):
        scale = max(1.0, float(np.abs(want[:, q]).max()))
        err = float(np.abs(got[:, q] - want[:, q]).max())
        assert err <= 1e-14 * scale, f"{name}.{label}: |Δ| = {err:.3g}, scale {scale:.3g}"


def test_a_law_of_another_model_size_is_refused_when_packed():
    with pytest.raises(ValueError, match=r"^SampledGait: samples are for 5 modules, the model has 12"):
        pack_law(LAWS["sampled"], eelsim.paper_model())
    with pytest.raises(ValueError, match=r"^JointOffset\.modules: module 4 does not exist"):
        pack_law(LAWS["offset"], eelsim.paper_model(3))


@pytest.mark.parametrize("name", ["sequence", "sampled", "turn_bias"])
def test_a_prescribed_swim_of_any_law_runs_compiled_and_equals_the_python_gait_loop(name):
    law = LAWS[name]
    fast = eelsim.simulate(MODEL, law, 0.6, 5e-3)
    assert fast.info["gait"] == "compiled"
    python = eelsim.simulate(MODEL, eelsim.FunctionGait(lambda t: law.evaluate(t, MODEL)), 0.6, 5e-3)
    assert python.info["gait"] == "python"
    for a, b in ((fast.head_position, python.head_position), (fast.head_acceleration, python.head_acceleration)):
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


@pytest.mark.parametrize("name", ["sequence", "asymmetric", "sampled"])
def test_pd_and_heading_track_any_law_on_the_compiled_loop(name):
    for ctl in (control.PD(LAWS[name]), control.Heading(control.ComputedTorque(LAWS[name]), heading=3.0)):
        assert supported(ctl)
        r = eelsim.simulate(MODEL, ctl, 0.2, 5e-3)
        assert r.info["loop"] == "compiled"


class _SamePD(control.PD):
    """Overrides nothing it computes."""


class _OtherPD(control.PD):
    def torques(self, t, state):
        return 0.5 * super().torques(t, state)


class _OtherWave(eelsim.TravellingWave):
    def evaluate(self, t, model):
        m = super().evaluate(t, model)
        return type(m)(*(2 * a for a in m))


class _SameWave(eelsim.TravellingWave):
    pass


class _Own(control.Controller):
    def torques(self, t, state):
        return np.zeros((state.model.n_modules, 3))


def test_subclasses_stay_compiled_unless_they_override_what_is_computed():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning for these
        assert law_supported(_SameWave()) and supported(_SamePD(W)) and supported(control.PD(_SameWave()))
        assert not supported(_Own()) and not law_supported(eelsim.FunctionGait(lambda t: None))
    with pytest.warns(EelsimWarning, match=r"^_OtherWave overrides TravellingWave\.evaluate: .* Python loop"):
        assert not law_supported(_OtherWave())
    with pytest.warns(EelsimWarning, match=r"^_OtherPD overrides PD\.torques: .* Python loop"):
        assert not supported(control.Heading(_OtherPD(W)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per class and process
        assert not law_supported(eelsim.GaitSum((W, _OtherWave()))) and not supported(_OtherPD(W))
    r = eelsim.simulate(MODEL, _OtherPD(W), 0.05, 5e-3)
    assert r.info["loop"] == "python"


def test_a_batch_of_different_laws_equals_the_single_swims_bit_for_bit():
    laws = [LAWS[k] for k in ("sequence", "sampled", "turn_bias", "nested")]
    batch = eelsim.simulate_batch(MODEL, laws, 0.3, 5e-3)
    for b, law in enumerate(laws):
        one = eelsim.simulate(MODEL, law, 0.3, 5e-3)
        np.testing.assert_array_equal(batch.head_position[b], one.head_position)
        np.testing.assert_array_equal(batch.head_acceleration[b], one.head_acceleration)


def test_the_two_computed_torque_loops_agree_to_the_catalogue_bound():
    # tests/catalogue.py's LOOPS bound: the compiled and Python computed-torque loops on the plain wave
    class Python(control.ComputedTorque):
        def torques(self, t, state):
            return super().torques(t, state)

    model = eelsim.paper_model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        a = eelsim.simulate(model, control.ComputedTorque(W), 1.0, 5e-3)
        b = eelsim.simulate(model, Python(W), 1.0, 5e-3)
    assert (a.info["loop"], b.info["loop"]) == ("compiled", "python")
    err = np.abs(a.head_acceleration - b.head_acceleration).max() / np.abs(b.head_acceleration).max()
    assert 0 < err <= 5e-12


def _state(system, y, t=0.0):
    head, th, thd, c = system.split(y)
    return control.ControlState(system.model, head[:3], head[3:7], head[7:13], th, thd, np.array(c))


def test_compiled_heading_cpg_and_limits_match_their_python_twins_per_call():
    rng = np.random.default_rng(4)
    cpg = control.CPG(control.CPGDrive(0.7, rng.uniform(0.05, 0.2, N), rng.uniform(0.2, 0.8, N - 1), 0.03),
                      coupling=7.0, axis="pitch")
    for inner_target in ({"heading": 2.0}, {"waypoint": (3.0, -1.0)}):
        ctl = control.Heading(cpg, kp=0.3, ki=0.05, kd=0.2, max_offset=0.08, **inner_target)
        act = control.Actuators(torque_limit=(0.4, 0.3, 0.2), speed_limit=(2.0, 3.0, 4.0))
        system = TorqueSystem.build(MODEL, ctl, act)
        c = pack_control(_parts(ctl), MODEL, system.actuators)
        for _ in range(20):
            y = system.initial(0.0)
            y[:3] = rng.normal(size=3)
            q = rng.normal(size=4)
            y[3:7] = q / np.linalg.norm(q)
            y[13:] = y[13:] + rng.normal(scale=0.3, size=len(y) - 13)
            state = _state(system, y)
            dy = np.zeros_like(y)
            m0 = 13 + 6 * N
            delta = kc.heading_pid(c, y, m0, dy)
            want_delta, want_rates = ctl._pid(state)
            assert abs(delta - want_delta) <= 1e-14 and np.abs(dy[m0:m0 + 3] - want_rates).max() <= 1e-14 * max(
                1.0, np.abs(want_rates).max())
            thr, thdr, thddr = (np.zeros((N, 3)) for _ in range(3))
            kc.cpg(c, y, m0 + 3, delta, thr, thdr, thddr, dy)
            inner = state.inner(state.controller[3:], delta)
            ref = cpg.reference(0.0, inner, MODEL)
            rates = cpg.controller_rate(0.0, inner)
            for got, want in ((thr, ref.theta), (thdr, ref.theta_dot), (dy[m0 + 3:m0 + 3 + 3 * N], rates)):
                assert np.abs(got - want).max() <= 1e-14 * max(1.0, np.abs(want).max())
            cmd, speed, out = rng.normal(scale=0.5, size=(N, 3)), rng.normal(scale=3.0, size=(N, 3)), np.empty((N, 3))
            kc.limit(cmd, speed, c, out)
            np.testing.assert_array_equal(out, system.actuators.apply(cmd, speed))


def test_a_torque_driven_failure_is_raised_from_the_compiled_code_replaying_one_step(monkeypatch):
    # a stiff PD on a wave too large for the legs: the compiled loop stops at the first pose they cannot reach
    ctl = control.PD(eelsim.TravellingWave(amplitude=1.2, ramp_time=0.5), kp=60.0)
    model = eelsim.paper_model(N)
    calls = []
    real = TorqueSystem.evaluate

    def counted(self, *a, **k):
        calls.append(a[0])
        return real(self, *a, **k)

    monkeypatch.setattr(TorqueSystem, "evaluate", counted)
    with pytest.raises((WorkspaceError, SingularityError)) as err:  # without the stops that would hold it
        eelsim.simulate(model, ctl, 2.0, 5e-3, actuators=control.Actuators(stops=None))
    assert err.value.module == 5 and 1.5 < err.value.time < 1.6  # the reference's message and data
    assert 1 <= len(calls) <= 4 and min(calls) >= err.value.time - 5e-3  # one step replayed, not the swim


@pytest.mark.parametrize("output", ["joint", "motor"])
def test_a_computed_torque_with_its_own_model_runs_compiled_and_agrees_with_the_python_loop(output):
    class Python(control.ComputedTorque):
        def torques(self, t, state):
            return super().torques(t, state)

    own = eelsim.paper_model(N, C2=2.0)  # the controller's model of the lateral drag is off by a factor 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        a = eelsim.simulate(MODEL, control.ComputedTorque(W, output=output, model=own), 0.5, 5e-3)
        b = eelsim.simulate(MODEL, Python(W, output=output, model=own), 0.5, 5e-3)
        c = eelsim.simulate(MODEL, control.ComputedTorque(W, output=output), 0.5, 5e-3)
    assert (a.info["loop"], b.info["loop"]) == ("compiled", "python")
    for name in ("head_position", "theta", "applied_torques", "head_acceleration"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 5e-12 * np.abs(y).max(), name
    assert np.abs(a.applied_torques - c.applied_torques).max() > 1e-6  # the model error shows


def test_the_pd_velocity_feed_forward_compiles_and_agrees_with_its_python_twin():
    class Python(control.PD):
        def torques(self, t, state):
            return super().torques(t, state)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        a = eelsim.simulate(MODEL, control.PD(W, kv=(0.1, 0.1, 0.05), output="motor"), 1.0, 5e-3)
        b = eelsim.simulate(MODEL, Python(W, kv=(0.1, 0.1, 0.05), output="motor"), 1.0, 5e-3)
    plain = eelsim.simulate(MODEL, control.PD(W, output="motor"), 1.0, 5e-3)
    assert (a.info["loop"], b.info["loop"]) == ("compiled", "python")
    for name in ("head_position", "theta", "applied_torques"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max(), name
    # the fluid loads the joints roughly viscously: feeding Θ̇_ref forward tracks the wave more closely
    assert np.abs(a.tracking_error).max() < 0.99 * np.abs(plain.tracking_error).max()
    for bad in (-0.1, (1.0, 2.0), np.nan, np.ones((N, 3))):
        with pytest.raises(ValueError, match=r"^PD\.kv: expected a number or 3 per-axis values"):
            control.PD(W, kv=bad)
