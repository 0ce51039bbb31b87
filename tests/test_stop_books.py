"""Joint stops on by default, and what a swim on them records (issue 23, item 1): the stops' torques, the energy
their dampers dissipate (integrated with the swim as a state), the energy books, the time on the stops in the
summary, the ``[control.stops]`` config table, and runs continued from ``final_state``.

Measured (the paper's robot, PD with motor output, Γ_max = 1 N m, 20 s, dt 5 → 0.3125 ms): the work balance's
residual, relative to the largest |joint work|, 2.3e-4, 3.9e-5, 2.3e-6, 1.7e-6, 4.7e-7; the dissipated energy
1.0881, 1.0718, 1.06941, 1.06956, 1.06946 J. The power identities close to round-off at every sample (1e-15).
"""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim.analysis.control import control_summary
from eelsim.analysis.energy import energy_budget
from eelsim.config import load_config
from eelsim.config.build import run_parts
from eelsim.control import CPG, PD, Actuators, ComputedTorque, HeldTorques
from eelsim.control.actuators import stops_of
from eelsim.errors import ConfigError
from eelsim.mechanism.workspace import stop_box

DT = 5e-3
WAVE = eelsim.TravellingWave()
HARD = eelsim.TravellingWave(amplitude=1.2, ramp_time=0.2)  # a reference far past the yaw stops


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model()


@pytest.fixture(scope="module")
def small():
    return eelsim.paper_model(4)


def test_the_stops_are_on_by_default_with_legs_and_off_without():
    assert Actuators().stops == "auto"
    legged, legless = eelsim.paper_model(3), eelsim.paper_model(3, leg_length=None)
    st = stops_of(legged, "auto")
    np.testing.assert_array_equal(np.stack([st.lo, st.hi], axis=-1), np.stack([stop_box(m) for m in legged.modules]))
    assert stops_of(legless, "auto") is None
    r = eelsim.simulate(legless, PD(WAVE), 0.1, DT)
    assert r.stop_torques is None and r.stop_dissipation is None and r.final_state.shape == (13 + 18,)


@pytest.mark.parametrize("make", [lambda m: PD(WAVE, output="motor"), lambda m: CPG.from_gait(WAVE, m, output="motor")],
                         ids=["pd", "cpg"])
def test_the_one_newton_metre_runs_swim_their_twenty_seconds_with_the_default_stops(model, make):
    """The issue's runs: without stops the PD dies at 4.12 s (module 10's yaw at the legs' singularity), the CPG
    at 3.41 s; with the default stops both swim the whole 20 s."""
    ctl = make(model)
    with pytest.raises((eelsim.errors.SingularityError, eelsim.errors.WorkspaceError)) as err:
        eelsim.simulate(model, ctl, 20.0, DT, actuators=Actuators(torque_limit=1.0, stops=None))
    assert err.value.result is not None and err.value.result.time[-1] < 5.0  # the samples before it kept
    r = eelsim.simulate(model, ctl, 20.0, DT, actuators=Actuators(torque_limit=1.0), record_every=4)
    assert r.time[-1] == pytest.approx(20.0) and r.info["loop"] == "compiled"
    s = control_summary(r)
    # measured: the PD's modules 9, 10, 11 on their yaw stops 21 %, 36 %, 6 % of the time, the CPG's 19 %, 41 %, 7 %
    assert 2.0 < s["stop_time_module"][9] < 10.0 and np.all(s["stop_time_module"][:4] == 0.0)
    assert s["stop_time"] == s["stop_time_module"].max() and s["stop_time_module_max"] == 10
    assert r.head_position[-1, 0] < -4.0  # it swims on


def test_the_paper_gait_under_pd_never_touches_a_stop_and_is_unchanged(model):
    for output in ("joint", "motor"):
        a = eelsim.simulate(model, PD(WAVE, output=output), 2.0, DT)
        b = eelsim.simulate(model, PD(WAVE, output=output), 2.0, DT, actuators=Actuators(stops=None))
        assert np.all(a.stop_torques == 0.0) and np.all(a.stop_dissipation == 0.0)
        for name in ("head_position", "theta", "motor_torques", "commanded_torques", "controller_state"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("ctl", [PD(HARD, output="joint"), PD(HARD, output="motor"),
                                 ComputedTorque(HARD, output="joint")], ids=["pd-joint", "pd-motor", "ct-joint"])
def test_compiled_and_reference_agree_on_what_the_stops_record(small, ctl):
    # the computed torque fights the stops with its whole model: at dt = 5 ms that run is unstable in both loops
    # (their chaotic swims part), at 2.5 ms both agree; the PD runs at the default 5 ms
    dt = 2.5e-3 if isinstance(ctl, ComputedTorque) else DT
    fast = eelsim.simulate(small, ctl, 1.5, dt, backend="fast")
    ref = eelsim.simulate(small, ctl, 1.5, dt, backend="reference")
    assert fast.info["loop"] == "compiled" and ref.info["loop"] == "python"
    assert (fast.stop_torques != 0).any(-1).mean() > 0.3 and fast.stop_dissipation[-1] > 0.1
    scale = np.abs(ref.stop_torques).max()
    # measured 2.5e-12 N m on 150 N m (PD), the computed torque's alike; the dissipated energy 3e-13 J
    np.testing.assert_allclose(fast.stop_torques, ref.stop_torques, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fast.stop_dissipation, ref.stop_dissipation, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(fast.theta, ref.theta, rtol=0, atol=1e-12)
    assert np.all(np.diff(fast.stop_dissipation) >= 0.0)  # a damper only takes energy


def test_the_energy_books_with_stops(model):
    """The power identities at every sample to round-off; the work balance converges with dt (the contacts'
    kinks keep it from round-off: see the module docstring for the measured sequence)."""
    residual = {}
    for dt in (5e-3, 2.5e-3):
        r = eelsim.simulate(model, PD(WAVE, output="motor"), 20.0, dt, actuators=Actuators(torque_limit=1.0))
        b = energy_budget(model, r, gait=WAVE)
        assert np.max(np.abs(b.power_residual)) <= 1e-12 * np.max(np.abs(b.joint_power))  # measured 3e-15
        assert np.max(np.abs(b.stop_power_residual)) <= 1e-12 * np.max(np.abs(b.stop_power))  # measured 1e-16
        assert b.stop_dissipation[-1] > 1.0 and np.all(b.stop_dissipation_rate >= 0.0)
        np.testing.assert_allclose(b.stop_work, -(b.stop_energy - b.stop_energy[0]) - b.stop_dissipation, atol=1e-14)
        residual[dt] = np.max(np.abs(b.work_residual)) / np.max(np.abs(b.joint_work))
    # measured 2.3e-4 and 3.9e-5 (×5.9 for half the step)
    assert residual[2.5e-3] <= 1e-4 and residual[5e-3] / residual[2.5e-3] > 4.0


def test_a_run_on_the_stops_continued_from_its_final_state_is_the_long_run(small):
    ctl = PD(HARD, output="joint")
    whole = eelsim.simulate(small, ctl, 1.0, DT)
    first = eelsim.simulate(small, ctl, 0.5, DT)
    assert first.stop_dissipation[-1] > 0.0 and first.final_state.shape == (13 + 24 + 1,)
    rest = eelsim.simulate(small, ctl, 0.5, DT, initial_state=first.final_state, t0=0.0, start_step=100)
    np.testing.assert_array_equal(rest.theta, whole.theta[100:])
    np.testing.assert_array_equal(rest.stop_dissipation, whole.stop_dissipation[100:])


def _stops_of_config(tmp_path, text):
    path = tmp_path / "c.toml"
    path.write_text('[robot]\nn_modules = 3\n[control]\ntype = "pd"\n' + text)
    model, _, _, act, _, _ = run_parts(load_config(path))
    return model, act


def test_the_config_stops_table(tmp_path):
    model, act = _stops_of_config(tmp_path, "")
    assert act.stops == "auto"
    _, act = _stops_of_config(tmp_path, '[control.stops]\ntype = "none"\n')
    assert act.stops is None
    model, act = _stops_of_config(tmp_path, "[control.stops]\nyaw = [-0.5, 0.6]\n")
    st, box = stops_of(model, act.stops), stops_of(model, "box")
    np.testing.assert_array_equal(st.lo[:, 2], -0.5)
    np.testing.assert_array_equal(st.hi[:, 2], 0.6)
    np.testing.assert_array_equal(st.lo[:, :2], box.lo[:, :2])  # roll and pitch: the box's


@pytest.mark.parametrize("text, match", [
    ("[control.stops]\nyaw = [0.5, -0.5]\n", "control.stops.yaw: expected \\[lo, hi\\] with lo < hi"),
    ("[control.stops]\nyaw = [0.5]\n", "control.stops.yaw: expected \\[lo, hi\\]"),
    ("[control.stops]\nyaw = [-4.0, 0.5]\n", "control.stops.yaw\\[0\\]"),
    ('[control.stops]\ntype = "none"\nroll = [-0.1, 0.1]\n', 'control.stops.roll: not read with control.stops.type'),
    ('[control.stops]\ntype = "boxes"\n', 'control.stops.type: expected one of'),
    ("[modules]\nlegs = false\n[control.stops]\nyaw = [-0.5, 0.5]\n", "control.stops.roll: without the legs"),
])
def test_bad_config_stops_are_refused_naming_the_key(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        _stops_of_config(tmp_path, text)


def test_random_joint_torques_swim_on_the_stops_without_leaving_the_workspace(model):
    """The issue's random-torque study, shortened (benchmarks/random_torques.py runs it whole: 100 runs × 20 s
    per level; measured ±1 and ±0.1 N m 100/100, ±5 N m 0/100 at the default stops and dt = 5 ms)."""
    for level in (1.0, 0.1):
        for seed in range(5):
            values = np.random.default_rng(seed).uniform(-level, level, size=(51, 12, 3))
            r = eelsim.simulate(model, HeldTorques(values, 0.1), 5.0, DT, record_every=20)
            assert r.time[-1] == pytest.approx(5.0) and r.info["loop"] == "compiled"
    assert np.any(r.stop_torques != 0.0)  # they did press the stops
    with pytest.raises(eelsim.errors.EelsimError):  # without the stops: out of the workspace or diverged, early
        eelsim.simulate(model, HeldTorques(values * 10, 0.1), 5.0, DT, actuators=Actuators(stops=None))


@pytest.mark.parametrize("output", ["joint", "motor"])
def test_held_torques_compile_and_agree_with_the_python_loop(small, output):
    values = np.random.default_rng(3).uniform(-0.05, 0.05, size=(12, 4, 3))
    ctl = HeldTorques(values, 0.1, t0=0.05, output=output)
    fast = eelsim.simulate(small, ctl, 1.0, DT, backend="fast")
    ref = eelsim.simulate(small, ctl, 1.0, DT, backend="reference")
    assert fast.info["loop"] == "compiled" and ref.info["loop"] == "python"
    assert fast.tracking_error is None and ref.tracking_error is None
    np.testing.assert_array_equal(fast.commanded_torques, ref.commanded_torques)  # the same value at every sample
    # value i on [t0 + 0.1 i, t0 + 0.1 (i + 1)), the first before t0, the last after the end
    assert [ctl.index(t) for t in (0.0, 0.1, 0.16, 0.3, 1.24, 1.26, 9.0)] == [0, 0, 1, 2, 11, 11, 11]
    for k, t in enumerate(fast.time):
        np.testing.assert_array_equal(fast.commanded_torques[k], values[ctl.index(t)])
    # measured 1e-16 rad after 1 s (no contact)
    np.testing.assert_allclose(fast.theta, ref.theta, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.head_position, ref.head_position, rtol=0, atol=1e-13)


@pytest.mark.parametrize("kw, match", [
    (dict(values=np.zeros((3, 4)), period=0.1), "values: expected finite values of shape \\(K, n, 3\\)"),
    (dict(values=np.full((3, 4, 3), np.nan), period=0.1), "non-finite"),
    (dict(values=np.zeros((3, 4, 3)), period=0.0), "period"),
    (dict(values=np.zeros((3, 4, 3)), period=0.1, output="legs"), "output: expected one of"),
])
def test_bad_held_torques_are_refused_naming_the_argument(kw, match):
    with pytest.raises(ValueError, match=match):
        HeldTorques(**kw)


def _explicit_stop_swim(model):
    act = Actuators(stops=[[-0.05, 0.05], [-0.05, 0.05], [-0.02, 0.02]])  # narrower than the box
    th0 = np.zeros((model.n_modules, 3))
    th0[:, 2] = 0.06  # every yaw past its stop at once
    return act, eelsim.simulate(model, PD(WAVE), 0.3, DT, actuators=act, initial_theta=th0)


def test_the_books_of_a_loaded_or_chunked_result_are_those_of_the_swim(small, tmp_path):
    from eelsim.io import load_results, save_results
    from eelsim.runs import simulate_in_chunks

    act, r = _explicit_stop_swim(small)
    assert np.abs(r.stop_torques).max() > 0.0
    books = energy_budget(small, r)
    save_results(r, small, None, tmp_path)
    loaded = load_results(tmp_path / "results.npz")
    np.testing.assert_array_equal(np.array(loaded.info["stop_ranges"]), np.array(r.info["stop_ranges"]))
    again = energy_budget(small, loaded)
    for name in ("stop_work", "joint_work", "stop_power_residual", "work_residual"):
        np.testing.assert_array_equal(getattr(again, name), getattr(books, name))
    chunked = simulate_in_chunks(small, PD(WAVE), 0.3, DT, tmp_path / "ck", chunk=0.1, actuators=act,
                                 initial_theta=r.theta[0])
    np.testing.assert_array_equal(chunked.stop_dissipation, r.stop_dissipation)
    np.testing.assert_array_equal(np.array(chunked.info["stop_ranges"]), np.array(r.info["stop_ranges"]))
    del loaded.info["stop_ranges"]
    with pytest.raises(ValueError, match="the result has stop torques but not the stops it was swum with"):
        energy_budget(small, loaded)
    np.testing.assert_array_equal(energy_budget(small, loaded, stops=act.stops).stop_work, books.stop_work)


def test_a_checkpoint_is_not_resumed_under_other_stops(small, tmp_path):
    from eelsim.runs import simulate_in_chunks

    simulate_in_chunks(small, PD(WAVE), 0.2, DT, tmp_path / "ck", chunk=0.1)
    with pytest.raises(ValueError, match="stop_ranges"):
        simulate_in_chunks(small, PD(WAVE), 0.4, DT, tmp_path / "ck", chunk=0.1, resume=True,
                           actuators=Actuators(stops=None))


@pytest.mark.parametrize("stops, match", [
    ([[0.1, -0.1], [-0.1, 0.1], [-0.1, 0.1]], r"got \[0.1, -0.1\] for roll"),
    ([[-0.1, 0.1], [-0.1, np.inf], [-0.1, 0.1]], r"got \[-0.1, inf\] for pitch"),
])
def test_a_bad_stop_range_is_refused_at_once_naming_it(stops, match):
    with pytest.raises(ValueError, match="stops: expected finite \\[lo, hi\\] with lo < hi \\[rad\\], " + match):
        Actuators(stops=stops)


def test_held_torques_for_another_robot_are_refused_on_either_backend(small):
    for backend in ("fast", "reference"):
        with pytest.raises(ValueError, match="HeldTorques.values: 5 modules, the robot has 4"):
            eelsim.simulate(small, HeldTorques(np.zeros((2, 5, 3)), 0.1), 0.1, DT, backend=backend)


def test_a_hold_switches_at_the_same_stage_whatever_the_rounding(small):
    """Every switch of a 0.1 s hold at dt = 5 ms: the step ending on it takes the new value at its last stage
    only, so the swim equals one under a controller that switches a hair early (1e-9 of the period)."""
    values = np.random.default_rng(5).uniform(-0.05, 0.05, size=(20, 4, 3))
    ctl = HeldTorques(values, 0.1)
    assert [ctl.index(0.1 * i) for i in range(20)] == list(range(20))  # 0.1 × i rounds both ways of the step grid
    assert [ctl.index(0.1 * i - 1e-6) for i in range(1, 20)] == list(range(19))
    fast = eelsim.simulate(small, ctl, 1.0, DT, backend="fast")
    ref = eelsim.simulate(small, ctl, 1.0, DT, backend="reference")
    np.testing.assert_array_equal(fast.commanded_torques, ref.commanded_torques)
