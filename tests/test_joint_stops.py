"""Joint stops (issue 23, item 1; on by default, tests/test_stop_books.py): ``Actuators(stops="box")`` puts a
compliant unilateral spring–damper past each axis's stop (eelsim.control.actuators.Stops), in the compiled torque
stage and in the reference loop alike.

What is shown: the 1 N m PD run that died at the legs' singularity swims its 20 s; the compiled and the
reference loops agree on runs that sit on the stops half the time; a run that never touches a stop is bit
for bit the run without stops; the law is continuous at contact and its spring conservative; bad stops
are refused in one line.
"""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim.control import PD, Actuators, Controller
from eelsim.control.actuators import STOP_DEPTH, STOP_PERIOD, stops_of
from eelsim.errors import SingularityError

DT = 5e-3


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model()


def test_the_one_newton_metre_pd_swims_its_twenty_seconds_on_the_stops(model):
    ctl = PD(eelsim.TravellingWave(), output="motor")
    with pytest.raises(SingularityError):  # without stops: module 10's yaw runs into the legs' singularity
        eelsim.simulate(model, ctl, 5.0, DT, actuators=Actuators(torque_limit=1.0, stops=None))
    r = eelsim.simulate(model, ctl, 20.0, DT, actuators=Actuators(torque_limit=1.0, stops="box"), record_every=4)
    stops = stops_of(model, "box")
    pen = stops.penetration(r.theta)
    on = (pen != 0).any(-1).mean(0)  # the fraction of samples on a stop, per module
    # measured: modules 9, 10, 11 on their yaw stops 21 %, 36 %, 6 % of the time, at most 14 mrad past them
    assert on[9] > 0.2 and np.all(on[:5] == 0) and np.abs(pen).max() < 2 * STOP_DEPTH
    assert r.head_position[-1, 0] < -4.0  # it swims on, along −x_w


@pytest.mark.parametrize("output", ["joint", "motor"])
def test_compiled_and_reference_agree_on_the_stops(output):
    model = eelsim.paper_model(4)
    gait = eelsim.TravellingWave(amplitude=1.2, ramp_time=0.2)  # a reference far past the yaw stops
    act = Actuators(stops="box")
    fast = eelsim.simulate(model, PD(gait, output=output), 1.5, DT, actuators=act, backend="fast")
    ref = eelsim.simulate(model, PD(gait, output=output), 1.5, DT, actuators=act, backend="reference")
    assert fast.info["loop"] == "compiled" and ref.info["loop"] == "python"
    on = (stops_of(model, "box").penetration(fast.theta) != 0).any(-1).mean(0)
    assert np.all(on > 0.3)  # every module on its stops a third of the time or more
    # measured 1e-15 (joint output); rounding only, though the stops are stiff
    np.testing.assert_allclose(fast.theta, ref.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.head_position, ref.head_position, rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_swim_that_never_touches_a_stop_is_the_swim_without_stops(model, backend):
    ctl = PD(eelsim.TravellingWave(), output="motor")  # the paper's gait peaks at 0.664 rad of yaw: 0.83 × the box
    a = eelsim.simulate(model, ctl, 2.0, DT, backend=backend)
    b = eelsim.simulate(model, ctl, 2.0, DT, actuators=Actuators(stops="box"), backend=backend)
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.head_position, b.head_position)


def test_the_law_is_continuous_at_contact_and_its_spring_conservative(model):
    stops = stops_of(model, "box")
    hi = stops.hi[3, 2]
    theta, rate = np.zeros((12, 3)), np.zeros((12, 3))
    rate[3, 2] = 2.0  # moving into the stop

    def torque(x):
        theta[3, 2] = x
        return stops.torques(theta, rate)[3, 2]

    assert torque(hi) == 0.0 and torque(np.nextafter(hi, 1.0)) == pytest.approx(0.0, abs=1e-12)
    assert torque(hi + 0.5 * STOP_DEPTH) < 0.0 and torque(hi - 1e-3) == 0.0
    # the spring is −dU/dΘ of U = ½ k p² (the damping is what is left): finite differences, 1e-7 relative
    rate[3, 2] = 0.0
    x, h = hi + 0.003, 1e-7
    theta[3, 2] = x + h
    up = stops.energy(theta)[3, 2]
    theta[3, 2] = x - h
    down = stops.energy(theta)[3, 2]
    assert torque(x) == pytest.approx(-(up - down) / (2 * h), rel=1e-7)
    # its stiffness: a period of STOP_PERIOD on the inertia the axis feels at rest (the rest free)
    from eelsim.dynamics.mass_matrix import mass_matrix

    Minv = np.linalg.inv(mass_matrix(model, np.zeros((12, 3))))
    felt = 1.0 / np.diag(Minv)[6:].reshape(12, 3)
    rho = np.max(np.abs(np.linalg.eigvals(Minv[6:, 6:] * felt.ravel()[None, :])))
    assert 2.5 < rho < 3.5  # measured 3.0: every joint on its stops, the modes couple
    np.testing.assert_allclose(2 * np.pi * np.sqrt(felt / (rho * stops.k)), STOP_PERIOD, rtol=1e-12)
    np.testing.assert_allclose(stops.c, 2 * np.sqrt(stops.k * felt / rho), rtol=1e-12)  # critical from STOP_DEPTH
    # the fastest mode of M⁻¹ K, every stop engaged, has the period STOP_PERIOD
    K = np.zeros_like(Minv)
    K[6:, 6:] = np.diag(stops.k.ravel())
    fastest = np.sqrt(np.max(np.linalg.eigvals(Minv @ K).real))
    assert fastest == pytest.approx(2 * np.pi / STOP_PERIOD, rel=1e-9)


class _Zero(Controller):
    output = "joint"

    def torques(self, t, state):
        return np.zeros((state.theta.shape[0], 3))


def test_a_joint_thrown_at_its_stop_comes_back_with_less_energy():
    model = eelsim.paper_model(2, fluid=None, leg_length=None)  # vacuum, no legs: explicit stops
    act = Actuators(stops=[[-0.5, 0.5], [-0.5, 0.5], [-0.2, 0.2]])
    rate = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    r = eelsim.simulate(model, _Zero(), 0.6, 1e-3, actuators=act, initial_theta_dot=rate)
    yaw = r.theta[:, 0, 2]
    assert yaw.max() > 0.2 and yaw.max() < 0.2 + STOP_DEPTH  # it hit the stop, a few mrad deep
    turned = np.flatnonzero(np.diff(np.sign(r.theta_dot[:, 0, 2])))[0]  # the stop turned it back
    assert r.theta_dot[turned + 5, 0, 2] < 0 < r.theta_dot[0, 0, 2]
    m = eelsim.mass_matrix(model, r.theta[0])
    u0 = np.concatenate([r.head_twist[0], r.theta_dot[0].ravel()])
    u1 = np.concatenate([r.head_twist[-1], r.theta_dot[-1].ravel()])
    k0, k1 = 0.5 * u0 @ m @ u0, 0.5 * u1 @ eelsim.mass_matrix(model, r.theta[-1]) @ u1
    assert stops_of(model, act.stops).energy(r.theta[-1]).sum() == 0.0  # off the stop again
    assert 0.05 * k0 < k1 < 0.999 * k0  # the damping took some of it, not all


@pytest.mark.parametrize("stops, match", [
    ("boxes", 'stops: expected None, "auto", "box" or \\[lo, hi\\] per axis, got \'boxes\''),
    ([[0.1, -0.1], [-0.1, 0.1], [-0.1, 0.1]], "lo < hi"),
    ([[-0.1, 0.1], [-0.1, 0.1]], "got shape \\(2, 2\\)"),
    ([[-0.1, np.nan], [-0.1, 0.1], [-0.1, 0.1]], "stops"),
])
def test_bad_stops_are_refused_in_one_line(stops, match):
    with pytest.raises(ValueError, match=match):
        eelsim.simulate(eelsim.paper_model(2), PD(eelsim.TravellingWave()), 0.1, DT, actuators=Actuators(stops=stops))


def test_the_box_needs_the_legs():
    legless = eelsim.paper_model(2, leg_length=None)
    with pytest.raises(ValueError, match='"box" is the legs\' workspace box, but the model has no legs'):
        eelsim.simulate(legless, PD(eelsim.TravellingWave()), 0.1, DT, actuators=Actuators(stops="box"))
