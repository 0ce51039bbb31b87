"""Energy and impulse bookkeeping of swims (eelsim.energy) and the fluid-model comparison (eelsim.studies).

The headline check: with drag off, the "kirchhoff" fluid conserves the energy and the impulse of
bodies + fluid, so the actuator work equals Δ(KE_body + KE_fluid) to the accuracy of the quadrature
(docs/fluid_models.md §5). The same bookkeeping on the paper's "morison" fluid does not close
unless its imbalance power is added: that is the model's energy creation, reported, not hidden.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import eelsim
from eelsim import fluid as F
from eelsim.analysis.energy import (
    body_accelerations,
    cumulative_integral,
    energy_budget,
    gait_breakpoints,
    total_impulse,
)
from eelsim.analysis.studies import compare_fluids, swim_metrics
from eelsim.runs.comparison import write_comparison

GAIT = eelsim.TravellingWave()


def swim(name, drag, duration, dt, legs=False, gait=GAIT):
    model = eelsim.paper_model(fluid=name, drag=drag, leg_length=0.06 if legs else None)
    return model, eelsim.simulate(model, gait, duration, dt)


@pytest.mark.slow
def test_kirchhoff_without_drag_conserves_energy_and_impulse():
    # 10 s at dt = 2.5 ms from rest, drag off: ∫ τ_Θ·Θ̇ dt = Δ(KE_body + KE_fluid) to 1e-9 relative
    # (measured 3e-15 with the quintic-spline quadrature split at t_f = 4 s; 8e-8 unsplit, 5e-7 by
    # trapezoid); the world impulse of bodies + fluid stays 0 (docs/model.md §15.4 scales: measured
    # 5e-10 kg m/s against 2.6e-8, while the bodies alone carry up to 2.8 kg m/s).
    model, r = swim("kirchhoff", False, 10.0, 2.5e-3)
    b = energy_budget(model, r, gait=GAIT)
    dE = b.kinetic[-1] - b.kinetic[0]
    err = abs(b.joint_work[-1] - dE) / abs(dE)
    print(f"\nMEASURED kirchhoff drag-off work vs ΔKE, 10 s: {err:.3g} (W = {b.joint_work[-1]:.6g} J)")
    assert err < 1e-9
    assert np.max(np.abs(b.work_residual)) < 1e-9 * np.max(b.kinetic)
    assert np.max(np.abs(b.imbalance_power)) < 1e-12 * np.max(np.abs(b.joint_power))
    assert np.all(b.drag_power == 0) and np.all(b.wake_power == 0)
    M, L, T = model.total_mass, model.total_length, GAIT.period
    I = total_impulse(model, r)
    assert np.max(np.abs(I[:, :3])) < 1e-9 * M * L / T
    assert np.max(np.abs(I[:, 3:])) < 1e-9 * M * L**2 / T
    assert np.max(np.abs(total_impulse(model, r, fluid=False))) > 0.1  # the fluid impulse is not negligible


def test_morison_bookkeeping_shows_the_imbalance():
    # the paper's model: the actuator work is not Δ(KE_body + KE_fluid); the gap is the imbalance
    # work ∫ Σ_k ∫ (m_a V)·(ω × V) ds dt, and with it the balance closes to 1e-9 relative
    model, r = swim("morison", False, 5.0, 5e-3)
    b = energy_budget(model, r, gait=GAIT)
    dE = b.kinetic[-1] - b.kinetic[0]
    gap = b.joint_work[-1] - dE
    print(f"\nMEASURED morison drag-off, 5 s: work {b.joint_work[-1]:.6g} J, ΔKE {dE:.6g} J, "
          f"imbalance work {b.imbalance_work[-1]:.6g} J")
    assert abs(gap) > 1e-3 * abs(dE)
    assert abs(gap - b.imbalance_work[-1]) < 1e-9 * abs(b.joint_work[-1])
    # the imbalance power is exactly V·(β_am − β_K) summed over the bodies
    mk = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    V = r.body_twists
    direct = np.einsum("nka,nka->n", F.added_mass_bias(model.fluid_terms, V) - F.kirchhoff_bias(mk.fluid_terms, V), V)
    assert np.max(np.abs(b.imbalance_power - direct)) < 1e-12 * np.max(np.abs(b.joint_power))


def test_lighthill_without_drag_sheds_wake_energy():
    # "lighthill", drag off: actuator work = Δ(KE_body + KE_fluid) + wake work, to 1e-9 relative
    model, r = swim("lighthill", False, 5.0, 5e-3)
    b = energy_budget(model, r, gait=GAIT)
    dE = b.kinetic[-1] - b.kinetic[0]
    assert abs(b.joint_work[-1] - dE - b.wake_work[-1]) < 1e-9 * abs(b.joint_work[-1])
    assert np.max(np.abs(b.imbalance_power)) < 1e-12 * np.max(np.abs(b.joint_power))
    assert b.wake_work[-1] > 1e-3 * b.joint_work[-1] > 0


@pytest.mark.parametrize("name", ["morison", "kirchhoff", "lighthill"])
def test_power_balance_holds_at_every_sample(name):
    # docs/model.md §15.7 on recorded samples, drag on: τ_Θ·Θ̇ = d KE_body/dt + power into the fluid,
    # and with legs Σ Γ·q̇ = τ_Θ·Θ̇ (massless frictionless legs). Tolerance 1e-10 relative.
    model, r = swim(name, True, 1.0, 5e-3, legs=True)
    b = energy_budget(model, r, gait=GAIT)
    scale = np.max(np.abs(b.joint_power))
    assert np.max(np.abs(b.power_residual)) < 1e-10 * scale
    assert np.max(np.abs(b.motor_power_total - b.joint_power)) < 1e-10 * scale
    assert np.max(np.abs(b.motor_work - b.joint_work)) < 1e-10 * scale
    assert np.all(b.drag_power >= 0)


def test_body_accelerations_match_inverse_dynamics():
    model, r = swim("kirchhoff", True, 0.05, 5e-3)
    acc = body_accelerations(model, r)
    for i in (0, 5, 10):
        m = GAIT.evaluate(r.time[i], model)
        ref = eelsim.inverse_dynamics(model, r.head_twist[i], m.theta, m.theta_dot, m.theta_ddot).body_accelerations
        np.testing.assert_allclose(acc[i], ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


def test_cumulative_integral_is_sixth_order_and_splits_at_kinks():
    # smooth: ∫ sin over 10 s at dt = 2.5 ms to ≤ 1e-12; a kink at a breakpoint is integrated exactly
    # when split there, and only to O(dt²) otherwise
    t = np.linspace(0.0, 10.0, 4001)
    y = np.sin(2.1 * t) + 0.3 * np.cos(5.3 * t)
    exact = (1 - np.cos(2.1 * t)) / 2.1 + 0.3 * np.sin(5.3 * t) / 5.3
    assert np.max(np.abs(cumulative_integral(t, y) - exact)) < 1e-12
    k = np.abs(t - 4.0)  # kink at t = 4
    exact_k = np.where(t < 4, 4 * t - t**2 / 2, 8 + (t - 4) ** 2 / 2)
    assert np.max(np.abs(cumulative_integral(t, k, breakpoints=(4.0,)) - exact_k)) < 1e-12
    assert np.max(np.abs(cumulative_integral(t, k) - exact_k)) > 1e-9
    assert gait_breakpoints(GAIT) == (4.0,) and gait_breakpoints(eelsim.TravellingWave(ramp_time=0.0)) == ()


def test_compare_fluids_table_and_files(tmp_path):
    # a fast gait (T = 1 s) for two periods: every model gives one row, the files are written
    gait = eelsim.TravellingWave(period=1.0, wavelength=1.0, ramp_time=0.5)
    comp = compare_fluids(("morison", "kirchhoff", "lighthill"), duration=2.0, dt=0.01, gait=gait, leg_length=None)
    assert [r["model"] for r in comp.rows] == ["morison", "kirchhoff", "lighthill"]
    for r in comp.rows:
        assert len(r["period_speed"]) == 2 and r["settled_speed"] > 0 and r["lateral_amplitude"] > 0
    # a row is what the same swim run by hand gives (its metrics to 1e-12, the cost by its definition)
    m = eelsim.paper_model(fluid="kirchhoff", leg_length=None)
    own = swim_metrics(m, eelsim.simulate(m, gait, 2.0, 0.01), gait)
    row = comp.rows[1]
    for key in ("settled_speed", "mean_motor_power", "net_cost_of_transport", "lateral_amplitude", "drag_power"):
        assert row[key] == pytest.approx(own[key], rel=1e-12, abs=1e-15), key
    assert row["net_cost_of_transport"] == pytest.approx(row["mean_motor_power"] / (m.total_mass
                                                                                   * row["settled_speed"]), rel=1e-15)
    assert "net_cost_of_transport" in comp.table()
    paths = write_comparison(comp, tmp_path)
    assert json.loads(paths["json"].read_text())["rows"][1]["model"] == "kirchhoff"
    assert paths["png"].stat().st_size > 1000 and paths["csv"].read_text().count("\n") == 4
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def test_swim_metrics_needs_two_periods():
    model, r = swim("kirchhoff", True, 0.05, 5e-3)
    with pytest.raises(ValueError, match="two gait periods"):
        swim_metrics(model, r, GAIT)


def test_energy_budget_refuses_another_models_result():
    a, b = eelsim.paper_model(3), eelsim.paper_model(3, fluid="kirchhoff")
    r = eelsim.simulate(a, eelsim.TravellingWave(ramp_time=0.2), 0.3, 0.01)
    energy_budget(a, r)
    with pytest.raises(ValueError, match=f"swum by model {a.fingerprint}, not by this model {b.fingerprint}"):
        energy_budget(b, r)


def test_a_decimated_result_warns_with_the_size_of_its_work_residual():
    # every step: the balance closes to round-off and nothing is said; every 10th: one EelsimWarning
    # that gives the residual (measured ≈1e-8 relative for this 2 s kirchhoff swim)
    model = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    full = eelsim.simulate(model, GAIT, 2.0, 5e-3)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exact = energy_budget(model, full, gait=GAIT)
    assert np.max(np.abs(exact.work_residual)) < 1e-12 * np.max(np.abs(exact.joint_work))
    coarse = eelsim.simulate(model, GAIT, 2.0, 5e-3, record_every=10)
    with pytest.warns(eelsim.EelsimWarning, match=r"every 10-th step \(record_every = 10\).*closes to (\S+) J") as w:
        budget = energy_budget(model, coarse, gait=GAIT)
    res = float(np.max(np.abs(budget.work_residual)))
    assert f"{res:.2e} J" in str(w[0].message) and res > 1e3 * np.max(np.abs(exact.work_residual))
