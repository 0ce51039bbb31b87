"""Lighthill's tail term in 3-D and its validity check (docs/fluid_models.md §4, eelsim.sim.tail).

* The roll flux: the tail section's roll impulse π_T = i_a ω_x (i_a = C_am1 r⁴ at the tail tip)
  crosses the tail plane with the cross-flow, so the tail term sheds −½ u (V_T·P_T + ω_x π_T); the
  energy books close with a roll wave, and the compiled path computes the same term.
* The check: the tail term assumes a tail moving headwards (u < 0); a swim whose tail moves
  tailwards warns once (:class:`~eelsim.errors.EelsimWarning`), the default gait never does.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import eelsim
from eelsim import GaitSum, TravellingWave
from eelsim.analysis.energy import cumulative_integral, energy_budget
from eelsim.errors import EelsimWarning
from eelsim.robot.gait import JointMotion, quintic_ramp
from eelsim.sim.tail import TAIL_SPEED_TOLERANCE, tail_backflow

ROLL = GaitSum((TravellingWave(), TravellingWave(axis="roll", amplitude=0.1, period=2.0, wavelength=1.0)))


def rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


class HeadwardWave:
    """The paper's wave travelling towards the head: Θ(t) = f(t) Q(−t), f the quintic ramp (1 s)."""

    wave = TravellingWave(ramp_time=0.0)

    def evaluate(self, t, model):
        q = self.wave.evaluate(-t, model)  # Q, Q̇, Q̈ at −t; d/dt Q(−t) = −Q̇(−t)
        f, fd, fdd = quintic_ramp(t, 1.0)
        return JointMotion(f * q.theta, fd * q.theta - f * q.theta_dot,
                           fdd * q.theta - 2 * fd * q.theta_dot + f * q.theta_ddot)


def _tail_warnings(record):
    return [w for w in record if issubclass(w.category, EelsimWarning) and "tail moves tailwards" in str(w.message)]


# --- the roll flux --------------------------------------------------------------------------------

def test_roll_swim_energy_balance_with_the_roll_flux():
    # "lighthill", drag off, yaw + roll wave, 5 s at dt = 5 ms: actuator work = Δ(KE_body + KE_fluid) +
    # wake work to 1e-9 relative (measured 5.2e-11); the wake power is −½ u (V_T·P_T + ω_x π_T) at every
    # sample (1e-12 of its peak); the roll part is not negligible (measured 0.42 % of the wake work)
    model = eelsim.paper_model(fluid="lighthill", drag=False, leg_length=None)
    r = eelsim.simulate(model, ROLL, 5.0, 5e-3)
    b = energy_budget(model, r, gait=ROLL)
    dE = b.kinetic[-1] - b.kinetic[0]
    err = abs(b.joint_work[-1] - dE - b.wake_work[-1]) / abs(b.joint_work[-1])
    t = model.fluid_terms
    V = r.body_twists[:, -1]
    VT = V[:, :3] + np.cross(V[:, 3:], [t.tail_length, 0.0, 0.0])
    u, wx = VT[:, 0], V[:, 3]
    roll = -0.5 * u * t.tail_added_inertia * wx**2
    wake = -0.5 * u * np.einsum("ni,i,ni->n", VT, t.tail_added_mass, VT) + roll
    roll_work = cumulative_integral(r.time, roll, breakpoints=(4.0,))[-1]
    print(f"\nMEASURED lighthill roll swim: work {b.joint_work[-1]:.6g} J = ΔKE {dE:.6g} J + wake "
          f"{b.wake_work[-1]:.6g} J (residual {err:.3g}); roll part of the wake work {roll_work / b.wake_work[-1]:.3g}")
    assert err < 1e-9
    assert np.max(np.abs(b.wake_power - wake)) < 1e-12 * np.max(np.abs(wake))
    assert np.max(np.abs(b.imbalance_power)) < 1e-12 * np.max(np.abs(b.joint_power))
    assert roll_work > 1e-3 * b.wake_work[-1] > 0


def test_roll_swim_fast_matches_reference():
    # the compiled tail term (fast/fluid.py _tail_into) with its roll flux, a 1 s yaw + roll swim from a
    # moving 3-D state, drag on: every recorded field to 1e-12 relative (as tests/test_fast.py)
    model = eelsim.paper_model(6, fluid="lighthill", leg_length=None)
    gait = GaitSum((TravellingWave(ramp_time=0.5), TravellingWave(axis="roll", amplitude=0.1, ramp_time=0.5)))
    y0 = np.r_[np.zeros(6), 1.0, -0.3, 0.05, 0.02, 0.4, -0.1, 0.2]
    ref = eelsim.simulate(model, gait, 1.0, 1e-2, initial_state=y0, backend="reference")
    res = eelsim.simulate(model, gait, 1.0, 1e-2, initial_state=y0)
    assert res.info["backend"] == "fast"
    worst = max(rel(getattr(res, f), getattr(ref, f)) for f in ("head_position", "head_orientation", "head_twist",
                                                                "head_acceleration", "wrenches", "fluid_wrenches",
                                                                "body_twists"))
    print(f"\nMEASURED lighthill roll swim fast vs reference: {worst:.3g}")
    assert worst <= 1e-12
    # the roll flux is exercised: the tail rolls, and the term moves the result far beyond the tolerance
    assert np.max(np.abs(ref.body_twists[:, -1, 3])) > 0.1
    no_roll = eelsim.paper_model(6, fluid="lighthill", leg_length=None)
    object.__setattr__(no_roll.fluid_terms, "tail_added_inertia", 0.0)  # the reference reads it on each call
    other = eelsim.simulate(no_roll, gait, 1.0, 1e-2, initial_state=y0, backend="reference")
    assert rel(other.head_twist, ref.head_twist) > 1e-9


# --- the validity check ---------------------------------------------------------------------------

def test_tail_backflow_tolerance():
    t = np.arange(5.0)
    assert tail_backflow(t, np.zeros(5)) is None  # at rest
    assert tail_backflow(t, [0.0, -0.5, 1e-17, -0.3, np.nan]) is None  # round-off, NaN ignored
    assert tail_backflow(t, [0.0, -0.5, 0.9 * TAIL_SPEED_TOLERANCE, -0.3, 0.0]) is None
    assert tail_backflow(t, [0.0, -0.5, 2e-3, 1e-3, 0.0]) == (2e-3, 2.0)
    assert tail_backflow(t, [0.0, -5.0, 3e-6, 0.0, 0.0]) is None  # relative to the peak |u| above 1 m/s


@pytest.mark.slow
def test_default_gait_tail_moves_headwards():
    # the paper's gait, 20 s from rest: u ≤ 0 at every sample (measured max 0.0 at t = 0, min −0.53 m/s)
    model = eelsim.paper_model(fluid="lighthill")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        r = eelsim.simulate(model, TravellingWave(), 20.0, 5e-3)
        batch = eelsim.simulate_batch(model, [TravellingWave(), TravellingWave(amplitude=0.3)], 20.0, 5e-3)
    assert _tail_warnings(rec) == [] and not batch.failed.any()
    u = r.body_twists[:, -1, 0]
    assert np.max(u) <= 0.0 and np.min(u) < -0.4


@pytest.mark.parametrize("backend", ["reference", "fast"])
def test_headward_wave_warns_once(backend):
    # a wave travelling towards the head drives the robot tail first: u > 0, one warning per swim
    model = eelsim.paper_model(fluid="lighthill", leg_length=None)
    with pytest.warns(EelsimWarning, match=r"the swim: the tail moves tailwards .*max u = .* m/s at t = .* s.*"
                                           r"feeds energy back from the wake") as rec:
        r = eelsim.simulate(model, HeadwardWave(), 3.0, 1e-2, backend=backend)
    assert len(_tail_warnings(rec)) == 1 and r.info["backend"] == backend
    assert np.max(r.body_twists[:, -1, 0]) > 1e-3
    # the same swim in the Kirchhoff fluid (no tail term) does not warn
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        eelsim.simulate(eelsim.paper_model(fluid="kirchhoff", leg_length=None), HeadwardWave(), 0.5, 1e-2,
                        backend=backend)
    assert _tail_warnings(rec) == []


@pytest.mark.parametrize("full", [False, True])
def test_batch_warns_once_naming_the_worst_member(full):
    # members 1 and 2 start backing up (tail first at 0.3 and 0.1 m/s): one warning, for member 1; the compact
    # batch rebuilds the tail speed from the head twist and the gait (member 0: equal to the recorded one to
    # 1e-14 m/s, measured 2e-16)
    model = eelsim.paper_model(fluid="lighthill", leg_length=None)
    y0 = np.zeros((3, 13))
    y0[:, 6] = 1.0
    y0[1, 7], y0[2, 7] = 0.3, 0.1
    with pytest.warns(EelsimWarning, match=r"member 1 \(2 of 3 members\): the tail moves tailwards through the fluid "
                                           r"\(max u = V_T·x_n = 0\.3 m/s at t = 0 s\)") as rec:
        out = eelsim.simulate_batch(model, TravellingWave(), 0.5, 1e-2, initial_states=y0, full=full)
    assert len(_tail_warnings(rec)) == 1
    if not full:
        from eelsim.fast.tail import tail_speed

        r = eelsim.simulate(model, TravellingWave(), 0.5, 1e-2, initial_state=y0[0])
        u = tail_speed(model, TravellingWave(), out.time, out.head_twist[0])
        assert np.max(np.abs(r.body_twists[:, -1, 0])) > 1e-6
        assert np.max(np.abs(u - r.body_twists[:, -1, 0])) < 1e-14


def test_a_chunked_run_warns_once_not_once_per_chunk(tmp_path):
    from eelsim import runs as eruns

    model = eelsim.paper_model(fluid="lighthill", leg_length=None)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        eruns.simulate_in_chunks(model, HeadwardWave(), 3.0, 1e-2, tmp_path / "ck", chunk=0.5)
    assert len(_tail_warnings(rec)) == 1


@pytest.mark.parametrize("full", [False, True])
def test_controlled_batch_warns_once_naming_the_worst_member(full, monkeypatch):
    # torque-driven members 1 and 2 start backing up: one warning, for member 1, as the prescribed batch; the
    # tail speeds the check reads (compact: kept per sample by samples.record_head) are simulate's
    # body_twists[:, -1, 0], bit for bit
    from eelsim.control import PD
    from eelsim.fast import batch as fast_batch

    model = eelsim.paper_model(fluid="lighthill", leg_length=None)
    y0 = np.zeros((3, 13))
    y0[:, 6] = 1.0
    y0[1, 7], y0[2, 7] = 0.3, 0.1
    seen = {}
    real = fast_batch.check_tails

    def spy(models, time, speed, failed, **kw):
        seen.update(time=np.array(time), u=[np.array(speed(b)) for b in range(len(models))])
        return real(models, time, speed, failed, **kw)

    monkeypatch.setattr(fast_batch, "check_tails", spy)
    with pytest.warns(EelsimWarning, match=r"member 1 \(2 of 3 members\): the tail moves tailwards through the fluid "
                                           r"\(max u = V_T·x_n = 0\.3 m/s at t = 0 s\)") as rec:
        eelsim.simulate_batch(model, PD(TravellingWave()), 0.3, 1e-2, initial_states=y0, full=full)
    assert len(_tail_warnings(rec)) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for b in range(3):
            r = eelsim.simulate(model, PD(TravellingWave()), 0.3, 1e-2, initial_state=y0[b])
            assert np.array_equal(seen["time"], r.time)
            assert np.array_equal(seen["u"][b], r.body_twists[:, -1, 0])
    assert np.max(np.abs(seen["u"][0])) > 1e-7 and seen["u"][1][0] == pytest.approx(0.3, abs=1e-15)  # not trivial
