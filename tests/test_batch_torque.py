"""simulate_batch of torque-driven members: each member is the swim eelsim.simulate computes for it, bit for
bit (the same compiled loop), compact or full, and the batch refuses what it cannot run in one line."""

import numpy as np
import pytest

import eelsim
from eelsim import TravellingWave, paper_model, simulate
from eelsim.control import CPG, PD, Actuators, ComputedTorque, Heading
from eelsim.errors import SimulationDivergedError

MODEL = paper_model(4)
WAVE = TravellingWave()


def _same(batch, b, single):
    for name in ("head_position", "head_orientation", "head_twist", "head_acceleration"):
        assert np.array_equal(getattr(batch, name)[b], getattr(single, name)), name


@pytest.mark.parametrize("controllers", [
    [PD(WAVE), PD(TravellingWave(amplitude=0.2), output="motor"), ComputedTorque(WAVE),
     ComputedTorque(WAVE, output="motor")],
    [Heading(PD(WAVE), heading=0.3), Heading(ComputedTorque(WAVE), heading=-0.2)],
    [CPG.from_gait(WAVE, MODEL), CPG.from_gait(TravellingWave(period=1.5), MODEL)],
], ids=["tracking", "heading", "cpg"])
def test_each_member_is_its_single_swim(controllers):
    singles = [simulate(MODEL, c, 0.3, 5e-3) for c in controllers]
    assert all(s.info["loop"] == "compiled" for s in singles)
    batch = eelsim.simulate_batch(MODEL, controllers, 0.3, 5e-3)
    assert not batch.failed.any() and batch.reasons == (None,) * len(controllers)
    assert np.array_equal(batch.time, singles[0].time)
    for b, s in enumerate(singles):
        _same(batch, b, s)
    full = eelsim.simulate_batch(MODEL, controllers, 0.3, 5e-3, full=True, threads=1)
    for r, s in zip(full.results, singles, strict=True):
        for name in ("theta", "theta_dot", "theta_ddot", "wrenches", "fluid_wrenches", "joint_torques",
                     "commanded_torques", "applied_torques", "motor_torques", "controller_state",
                     "body_positions", "body_rotations"):
            assert np.array_equal(getattr(r, name), getattr(s, name)), name
        assert r.info["driver"] == "controller" and r.info["loop"] == "compiled"
        assert {k: v for k, v in r.info.items() if k != "threads"} == s.info  # simulate's info, and the threads


def test_members_differ_by_model_actuators_and_start():
    models = [paper_model(4), paper_model(4, length=0.2)]
    acts = [Actuators(torque_limit=5e-4), None]
    y0 = np.zeros((2, 13))
    y0[:, 6] = 1.0
    y0[1, 7] = 0.1  # swimming forward at the start
    batch = eelsim.simulate_batch(models, PD(WAVE), 0.2, 5e-3, actuators=acts, initial_states=y0, record_every=4)
    for b in range(2):
        s = simulate(models[b], PD(WAVE), 0.2, 5e-3, actuators=acts[b], initial_state=y0[b], record_every=4)
        _same(batch, b, s)
    assert np.abs(simulate(models[0], PD(WAVE), 0.2, 5e-3, actuators=acts[0]).applied_torques).max() == \
        pytest.approx(5e-4, abs=1e-18)  # the limit bites: the members really differ


def test_a_failing_member():
    y0 = np.zeros((2, 13))
    y0[:, 6] = 1.0
    y0[1, 7] = 2e3  # above the divergence threshold from the start
    batch = eelsim.simulate_batch(MODEL, PD(WAVE), 0.1, 1e-2, initial_states=y0, errors="nan")
    assert batch.failed.tolist() == [False, True]
    assert batch.reasons[0] is None and batch.reasons[1].startswith("SimulationDivergedError: ")
    assert np.isnan(batch.head_position[1]).all() and np.isfinite(batch.head_position[0]).all()
    _same(batch, 0, simulate(MODEL, PD(WAVE), 0.1, 1e-2))
    with pytest.raises(SimulationDivergedError,
                       match=r"^member 1: simulation diverged at t = 0 s: \|head_velocity\| = 2e\+03 exceeds 1000"):
        eelsim.simulate_batch(MODEL, PD(WAVE), 0.1, 1e-2, initial_states=y0)


def test_a_member_failing_mid_run():
    """A stiff PD (kp = 1000 at dt = 20 ms) diverges at t = 0.08 s: the batch's error is simulate's (message,
    time, quantity), and a compact batch keeps the samples before the failing step (record_every = 3)."""
    stiff = PD(WAVE, kp=1e3, kd=0.0)
    with pytest.raises(SimulationDivergedError) as single:
        simulate(MODEL, stiff, 1.0, 2e-2)
    assert single.value.time == pytest.approx(0.08, abs=1e-12)
    with pytest.raises(SimulationDivergedError) as member:
        eelsim.simulate_batch(MODEL, [PD(WAVE), stiff], 1.0, 2e-2, record_every=3)
    assert str(member.value) == f"member 1: {single.value}"
    assert (member.value.time, member.value.quantity) == (single.value.time, single.value.quantity)
    batch = eelsim.simulate_batch(MODEL, [PD(WAVE), stiff], 1.0, 2e-2, record_every=3, errors="nan")
    assert batch.failed.tolist() == [False, True] and batch.reasons[1] == f"SimulationDivergedError: {single.value}"
    ok = batch.time < single.value.time  # the samples of steps 0 and 3 (t = 0, 0.06 s); from step 6 (0.12 s) NaN
    assert ok.tolist()[:4] == [True, True, False, False]
    assert np.isfinite(batch.head_position[1, ok]).all() and np.isnan(batch.head_position[1, ~ok]).all()
    assert np.isnan(batch.head_acceleration[1, ~ok]).all()
    _same(batch, 0, simulate(MODEL, PD(WAVE), 1.0, 2e-2, record_every=3))


class _Mine(eelsim.control.Controller):
    output = "joint"

    def torques(self, t, state, model):
        return np.zeros((model.n_modules, 3))


def test_refusals():
    with pytest.raises(ValueError, match=r"^gaits\[1\]: members are all prescribed or all torque-driven; "
                                         r"gaits\[0\] is PD, gaits\[1\] TravellingWave"):
        eelsim.simulate_batch(MODEL, [PD(WAVE), WAVE], 0.1, 1e-2)
    with pytest.raises(ValueError, match=r"^gaits\[0\]: simulate_batch compiles the built-in controllers, got _Mine"):
        eelsim.simulate_batch(MODEL, [_Mine()], 0.1, 1e-2)
    with pytest.raises(ValueError, match=r"^gaits\[1\]: its state has 41 values, gaits\[0\]'s 38: members share"):
        eelsim.simulate_batch(MODEL, [PD(WAVE), Heading(PD(WAVE), heading=0.1)], 0.1, 1e-2)
    with pytest.raises(ValueError, match=r"^actuators\[0\]: only for torque-driven members"):
        eelsim.simulate_batch(MODEL, WAVE, 0.1, 1e-2, actuators=Actuators(torque_limit=1.0))
    with pytest.raises(TypeError, match=r"^member 0: actuators: expected an eelsim.control.Actuators, got str"):
        eelsim.simulate_batch(MODEL, PD(WAVE), 0.1, 1e-2, actuators="strong")
