"""Issue 5: with drag on, the mean motor power over a settled period is drag (+ wake) dissipation.

For "kirchhoff" and "lighthill" the mean actuator power over the last gait period is positive and
equals the drag dissipation (plus the wake energy for "lighthill") plus Δ(KE_body + KE_fluid)/T; for
the paper's "morison" the balance closes only with its imbalance power, which feeds energy in, and
the motors receive power (docs/fluid_models.md §5, §6).

The swims are those of the docs' settled numbers, on the compiled fast path (under a second each):
the default gait from rest at dt = 10 ms up to t_s, then the last period [t_s, t_s + T] again from
that state at dt = 5 ms (t_s = 117 s for "kirchhoff", which settles slowest, 57 s otherwise). At
10 ms the period identity closes only to ~2e-8 (relative to the largest power), at 5 ms to ≤ 3e-9,
so 1e-8 is asserted on the fine period and 1e-7 on the coarse run's own last period. The residual
is numerical: the quintic-spline quadrature (O(dt⁶)), the energy consistency of RK4 (O(dt⁴)) and the
lower order where the |V|V drag has kinks (zero crossings of a slice's normal velocity), not
round-off (the per-sample balance holds to 3e-14). For "kirchhoff"/"lighthill" the identity is
asserted without any imbalance term (that is the claim: nothing but drag, wake and ΔKE takes the
motor work); with energy_budget's imbalance_power included it would follow from the per-sample
balance alone, which is how "morison" is checked.

Settled: |ΔKE/T| is 1e-6 ("kirchhoff", [117, 120] s) and 3e-5 ("lighthill", [57, 60] s) of the
motor power, so mean motor power = drag (+ wake) is asserted to 1e-3.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import eelsim
from eelsim.analysis.energy import energy_budget

GAIT = eelsim.TravellingWave()
T = GAIT.period
COARSE_DT, FINE_DT = 1e-2, 5e-3
# settling time t_s [s] (last period [t_s, t_s + T]) and the bound on |ΔKE/T| / P, measured 9.8e-7, 2.7e-5
SETTLE = {"kirchhoff": (117.0, 1e-3), "lighthill": (57.0, 1e-3), "morison": (57.0, None)}
# relative to the largest mean power of the balance; measured ≤ 2.9e-9 (fine), ≤ 2.1e-8 (coarse)
IDENTITY_FINE, IDENTITY_COARSE = 1e-8, 1e-7


def period_means(result, budget):
    """Means over the last period [t_end − T, t_end]: joint (motor), drag, wake, imbalance powers and
    ΔKE_total/T [W]."""
    t_end = result.time[-1]
    t_start = t_end - T
    i = int(np.argmin(np.abs(result.time - t_start)))
    assert abs(result.time[i] - t_start) < 1e-9 and result.time[0] <= t_start + 1e-9
    out = {name: budget.mean(name, t_start) for name in ("joint", "drag", "wake", "imbalance")}
    out["dke"] = float((budget.kinetic[-1] - budget.kinetic[i]) / T)
    # without the imbalance term: the physical claim, P = drag + wake + ΔKE/T ("kirchhoff", "lighthill");
    # with it the identity follows from the per-sample balance alone (imbalance = reactive − d KE_fluid/dt − wake)
    out["residual"] = out["joint"] - out["drag"] - out["wake"] - out["dke"]
    out["residual_imb"] = out["residual"] - out["imbalance"]
    return out


def settled_swim(name):
    """The default gait from rest to t_s at dt = 10 ms, then [t_s, t_s + T] at dt = 5 ms from that state.

    Returns (coarse period means, fine period means, fine budget, wall time [s]); no legs, so the
    motor power is τ_Θ·Θ̇ (= Σ Γ·q̇ with massless frictionless legs, test_energy.py)."""
    t_s = SETTLE[name][0]
    model = eelsim.paper_model(fluid=name, leg_length=None)
    start = time.perf_counter()
    coarse = eelsim.simulate(model, GAIT, t_s, COARSE_DT)
    fine = eelsim.simulate(model, GAIT, T, FINE_DT, initial_state=coarse.final_state, t0=t_s)
    wall = time.perf_counter() - start
    b = energy_budget(model, fine, gait=GAIT)
    return period_means(coarse, energy_budget(model, coarse, gait=GAIT)), period_means(fine, b), b, wall


def report(name, c, f, wall):
    print(f"\nMEASURED {name}, drag on, [{SETTLE[name][0]:g}, {SETTLE[name][0] + T:g}] s at dt = 5 ms "
          f"({wall:.1f} s wall): motor {f['joint']:.6g} W, drag {f['drag']:.6g} W, wake {f['wake']:.6g} W, "
          f"imbalance {f['imbalance']:.4g} W, ΔKE/T {f['dke']:.4g} W (ΔKE/T / P = {f['dke'] / f['joint']:.3g}); "
          f"P − drag − wake − ΔKE/T − imbalance = {f['residual_imb']:.3g} W = "
          f"{f['residual_imb'] / abs(f['joint']):.3g} of |P| "
          f"(coarse last period, dt = 10 ms: {c['residual_imb'] / abs(c['joint']):.3g}); "
          f"without the imbalance: {f['residual'] / abs(f['joint']):.3g} of |P|")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["kirchhoff", "lighthill"])
def test_settled_motor_power_is_drag_plus_wake(name):
    c, f, b, wall = settled_swim(name)
    report(name, c, f, wall)
    P = f["joint"]
    # energy identity over the period with no imbalance term: P = drag + wake + ΔKE/T
    assert abs(f["residual"]) < IDENTITY_FINE * abs(P)
    assert abs(c["residual"]) < IDENTITY_COARSE * abs(c["joint"])
    assert abs(f["imbalance"]) < 1e-12 * abs(P)
    # the motors do positive work, the drag dissipates, the wake takes energy away ("lighthill" only)
    assert P > 0 and np.all(b.drag_power >= 0) and f["drag"] > 0.3 * P
    if name == "lighthill":
        assert f["wake"] > 0.3 * P
    else:
        assert np.all(b.wake_power == 0)
    # settled: motor power = drag (+ wake); what is left is the ΔKE/T of a not quite periodic swim
    bound = SETTLE[name][1]
    assert abs(f["dke"]) < bound * P
    assert abs(P - f["drag"] - f["wake"]) < bound * P


def test_morison_motor_power_needs_the_imbalance():
    # the paper's model: the imbalance power Π_M < 0 gives the robot more than the drag dissipates,
    # so the motors receive power (P < 0); the balance closes only with Π_M
    c, f, b, wall = settled_swim("morison")
    report("morison", c, f, wall)
    P, D, I = f["joint"], f["drag"], f["imbalance"]
    # the balance's largest term is Π_M here (P is the small difference of drag and Π_M)
    assert abs(f["residual_imb"]) < IDENTITY_FINE * abs(I)
    assert abs(c["residual_imb"]) < IDENTITY_COARSE * abs(c["imbalance"])
    assert np.all(b.wake_power == 0) and np.all(b.drag_power >= 0)
    assert I < -D < 0  # Π_M feeds in more than the drag dissipates (measured −0.894 W vs 0.733 W)
    assert abs(f["residual"]) > D  # without Π_M the balance misses by more than the whole drag
    assert P < 0  # measured −0.1612 W (docs: −0.161 W over 57–60 s)
