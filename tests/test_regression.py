"""Regression values (docs/model.md §15 check 11).

These numbers were computed by this implementation after it passed checks 1–10. They are
regression values, not truth: they detect unintended changes, and must be regenerated (with a
reason in the commit) when the model is changed on purpose.
"""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim import GaitSum, TravellingWave, simulate
from eelsim.core.rotations import quat_to_matrix

pytestmark = pytest.mark.regression

SPATIAL = GaitSum((TravellingWave(), TravellingWave(axis="pitch", amplitude=0.1, period=2.0, phase=0.7),
                   TravellingWave(axis="roll", amplitude=0.05, period=2.5, wavelength=1.0)))

RTOL = 1e-10  # loose enough for a different BLAS or summation order, tight enough for any model change


def close(actual, expected):
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * np.max(np.abs(expected)))


def _reference_state():
    rng = np.random.default_rng(2024)
    return (0.5 * rng.standard_normal(6), rng.uniform(-0.3, 0.3, (12, 3)), rng.standard_normal((12, 3)),
            rng.standard_normal((12, 3)))


def test_reference_state():
    # paper robot in water, a random 3-D state (seed 2024): head acceleration, f_1, f_6, f_12, τ_Θ1, τ_Θ12
    r = eelsim.inverse_dynamics(eelsim.paper_model(leg_length=None), *_reference_state())
    head = [5.306529599047039, -7.857758144240638, 17.20849367559216, -127.638361907853, 55.08006659771062,
            -6.306597932086793]
    f = [[-25.69448666164376, 49.255449161347315, -42.70493192232561, 0.6052946074765657, -3.74400851618293,
          -3.6574716007207826],
         [-91.68386310667407, 29.439654949082524, -4.668934405475284, 8.401859869116379, -15.065474775819098,
          -68.22420439338975],
         [-31.513485140340094, -67.1048973212745, -35.2098417283479, -1.0109001144620764, 2.9244484556172385,
          -5.2068062314708]]
    tau = [[0.9791162024498283, -3.7816535450014466, -3.6574716007207826],
           [0.35500234389918783, 3.0623529445591484, -5.2068062314708]]
    close(r.head_acceleration, head)
    close(r.wrenches[[0, 5, 11]], f)
    close(r.generalized_forces[[0, 11]], tau)


def test_short_spatial_swim():
    # 3 s of the 3-D gait in water, dt = 10 ms: final head position, orientation (xyzw) and twist
    s = simulate(eelsim.paper_model(leg_length=None), SPATIAL, 3.0, 0.01, record_every=100)
    np.testing.assert_allclose(s.head_position[-1], [-0.00529537182617447, 0.00868086560990131, 0.03734866502877096],
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(s.head_orientation[-1],
                               [-0.7648486820775738, 0.02651654673250896, 0.06658481980755161, 0.6402107684542466],
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(s.head_twist[-1], [-0.0685885553090729, -0.09329033710099945, -0.02764512867696054,
                                                  -1.2203689536303506, 0.1693295522110331, -0.11300657414761404],
                               rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def default_swim():
    # the paper's 20 s swim (docs/model.md §12–§14): RK4, dt = 5 ms; legs off (they do not change the motion)
    return simulate(eelsim.paper_model(leg_length=None), TravellingWave(), 20.0, 5e-3, record_every=20)


def _at(res, t):
    i = int(np.argmin(np.abs(res.time - t)))
    assert abs(res.time[i] - t) < 1e-9
    return res.head_position[i]


@pytest.mark.slow
def test_default_swim_positions(default_swim):
    # head first towards −x_w; head positions at 10 s and 20 s
    np.testing.assert_allclose(_at(default_swim, 10.0), [-1.7740886271175276, 0.02616100196378796, 0.0],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(_at(default_swim, 20.0), [-5.862438071796949, 0.27682305633881565, 0.0],
                               rtol=0, atol=1e-9)


@pytest.mark.slow
def test_default_swim_heads_forward(default_swim):
    # swims towards −x_w (nose first: the nose points along −x_0) at ~0.44 m/s over the last period
    p = default_swim.head_position
    assert np.all(np.diff(p[default_swim.time >= 5.0, 0]) < 0)
    speed = np.linalg.norm(_at(default_swim, 20.0) - _at(default_swim, 17.0)) / 3.0
    assert abs(speed - 0.4415470293968445) < 1e-9
    R = quat_to_matrix(default_swim.head_orientation[-1])
    assert R[:, 0] @ [1.0, 0.0, 0.0] > 0.99  # x_0 still along +x_w: head first means −x_0 forward
