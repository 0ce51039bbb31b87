"""Torque-driven swims of the paper's eel: five studies for the closing note.

1. speed loss of the default gait against a motor-torque limit (computed torque, motor output);
2. joint-PD tracking error against the gains;
3. a CPG swim: settled speed, and the turn radius against the CPG's turn offset;
4. the Heading controller recovering a 45° heading error, and reaching a waypoint;
5. a passive tail (modules 10–12 unpowered, spring–damper joints): its effect on speed.

Run all:           nice -n 10 python examples/torque_studies.py
One table:         nice -n 10 python examples/torque_studies.py --table 3
Smoke test:        nice -n 10 python examples/torque_studies.py --quick

Each table is printed as Markdown with a one-line note of its settings, then its wall time. The
progress of each simulation (and its wall time) goes to stderr. A run that diverges or leaves the
legs' workspace (SimulationDivergedError, WorkspaceError, SingularityError) is a table entry: its
exception class and message are printed in the row.

Tables 2–5 also run from a "seeded" start: 1e-6 rad of noise on every module's roll and pitch at
t = 0. The yaw gaits leave roll and pitch at exactly 0, and a joint-output controller keeps them so by
symmetry; with kp = 20 N m/rad joint PD (the default of PD, CPG and Heading(PD)) that planar swim is
unstable (the noise grows ≈0.4 1/s to ≈0.13 rad, independent of dt and of the backend), so the exact
and the seeded numbers differ.

Uses only the public eelsim API and numpy; one simulation at a time (single process). About 2–3 min
of wall time for all tables on the compiled fast path (after its one-off compilation).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

import eelsim
from eelsim.analysis.metrics import swim_summary
from eelsim.control import CPG, PD, Actuators, ComputedTorque, CPGDrive, Heading, Passive, nose_heading

PERIOD = 3.0  # s, the paper's gait period (TravellingWave default)
SEED_AMPLITUDE = 1e-6  # rad, the roll/pitch noise of a "seeded" start
FAILURES = (eelsim.SimulationDivergedError, eelsim.WorkspaceError, eelsim.SingularityError)


# ---------------------------------------------------------------------------------------------- helpers

def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(label: str, model, driver, duration: float, dt: float, **kw):
    """simulate(...) or the exception (one of FAILURES), with the wall time logged to stderr."""
    t0 = time.perf_counter()
    try:
        r = eelsim.simulate(model, driver, duration, dt, **kw)
    except FAILURES as e:
        log(f"  [{label}] {type(e).__name__} after {time.perf_counter() - t0:.1f} s wall")
        return e
    log(f"  [{label}] {duration:g} s simulated in {time.perf_counter() - t0:.1f} s wall")
    return r


def failed(r) -> bool:
    return isinstance(r, BaseException)


def err_text(e: BaseException) -> str:
    msg = str(e).replace("|", "\\|")
    return f"**{type(e).__name__}**: {msg}"


def markdown(headers, rows) -> str:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def fmt(x, spec=".4f") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return format(x, spec)


def period_average(t, x, period=PERIOD):
    """Centred moving average of x (samples along axis 0) over one period: the mean of the
    round(period/Δt) samples covering [t − T/2, t + T/2); returns (times, averages)."""
    dt = float(t[1] - t[0])
    w = int(round(period / dt))
    if len(t) < w + 1:
        return t[:0], x[:0]
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    avg = (c[w:] - c[:-w]) / w
    tc = t[: len(avg)] + 0.5 * w * dt
    return tc, avg


def headings(result, near: float | None = None):
    """Unwrapped nose heading ψ(t) [rad]; shifted by 2πk so that ψ(0) is nearest ``near``."""
    psi = np.unwrap([nose_heading(q) for q in result.head_orientation])
    if near is not None:
        psi = psi + 2 * math.pi * round((near - psi[0]) / (2 * math.pi))
    return psi


def fit_circle(xy):
    """Least-squares (Kåsa) circle through the points (N, 2): (centre, radius)."""
    x, y = xy[:, 0], xy[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(A, -(x * x + y * y), rcond=None)
    centre = np.array([-a / 2, -b / 2])
    r2 = centre @ centre - c
    return centre, math.sqrt(r2) if r2 > 0 else math.nan


def saturated_fraction(r) -> float:
    """Fraction of the recorded samples at which any motor's applied torque differs from its command."""
    d = np.abs(np.asarray(r.commanded_torques) - np.asarray(r.applied_torques)) > 1e-9
    return float(d.any(axis=(1, 2)).mean())


# ---------------------------------------------------------------------------------------------- tables

def table1(model, gait, quick):
    """Speed against the motor-torque limit: ComputedTorque(gait, output="motor") + Actuators(torque_limit)."""
    T = 8.0 if quick else 24.0
    t_err = T / 2
    dt = 5e-3
    pres = run("prescribed", model, gait, T, dt)
    peak = float(np.abs(pres.motor_torques).max())
    i, k, j = np.unravel_index(int(np.argmax(np.abs(pres.motor_torques))), pres.motor_torques.shape)
    v_pres = swim_summary(pres, PERIOD)["mean_speed"]
    # 100 %, then the narrow band where the limit starts to bite (found by exploration), then the
    # coarse fractions 50 … 5 %
    fractions = [1.0, 0.93, 0.50, 0.10] if quick else [1.0, 0.95, 0.93, 0.92, 0.90, 0.75, 0.50, 0.25, 0.10, 0.05]
    ctl = lambda: ComputedTorque(gait, kp=100.0, kd=20.0, output="motor")  # noqa: E731
    ref = run("CT unlimited", model, ctl(), T, dt)
    rows = []
    if failed(ref):
        rows.append(["none (∞)", "—", err_text(ref), "—", "—", "—", "—", "—"])
        v_ref = math.nan
    else:
        v_ref = swim_summary(ref, PERIOD)["mean_speed"]
        rows.append(["none (∞)", "—", fmt(v_ref), "100.0", fmt(saturated_fraction(ref), ".3f"),
                     fmt(float(np.abs(ref.tracking_error[ref.time > t_err]).max()), ".3g"),
                     fmt(float(np.abs(ref.motor_torques).max()), ".3f"), fmt(max_roll_pitch(ref, t_err), ".1e")])
    for f in fractions:
        L = f * peak
        r = run(f"CT limit {L:.4f}", model, ctl(), T, dt, actuators=Actuators(torque_limit=L))
        if failed(r):
            rows.append([f"{L:.4f}", f"{100 * f:.1f}", err_text(r), "—", "—", "—", "—", "—"])
            continue
        v = swim_summary(r, PERIOD)["mean_speed"]
        rows.append([f"{L:.4f}", f"{100 * f:.1f}", fmt(v), fmt(100 * v / v_ref, ".2f"),
                     fmt(saturated_fraction(r), ".3f"),
                     fmt(float(np.abs(r.tracking_error[r.time > t_err]).max()), ".3g"),
                     fmt(float(np.abs(r.applied_torques).max()), ".3f"), fmt(max_roll_pitch(r, t_err), ".1e")])
    print(f"### Table 1 — speed against the motor-torque limit ({T:g} s swims)\n")
    print(markdown(["limit Γ_max [N m]", "limit / prescribed peak [%]", "mean speed [m/s]",
                    "speed vs unlimited [%]", "fraction of samples saturated [–]",
                    f"max \\|tracking error\\|, t > {t_err:g} s [rad]", "peak \\|applied Γ\\| [N m]",
                    f"max \\|roll\\|, \\|pitch\\|, t > {t_err:g} s [rad]"], rows))
    print(f"\nSettings: ComputedTorque(gait, kp=100, kd=20, output='motor'), Actuators(torque_limit=Γ_max) on "
          f"every motor, paper_model(), TravellingWave(), RK4 dt = {dt * 1e3:g} ms, {T:g} s; mean speed = "
          f"swim_summary over the last period (3 s). Peak |Γ| of the prescribed swim = {peak:.4f} N m "
          f"(module {k + 1}, motor {j + 1}, t = {pres.time[i]:.3f} s); prescribed mean speed = {v_pres:.4f} m/s. "
          f"Saturated: any motor with |commanded − applied| > 1e-9 N m, over all samples of the run. ComputedTorque "
          f"rather than PD: unlimited, it reproduces the prescribed swim (tracking error ~1e-9 rad), while "
          f"PD(kp=20) tracks the gait with 0.3–0.4 rad of error and swims at ~0.25–0.27 m/s.")


def table2(model, gait, quick):
    """Joint-PD tracking against the gains."""
    T = 6.0 if quick else 16.0
    t_err = T / 2
    # kd: the largest value on the grid (…, 0.5, 1, 1.5, 2 at 5 ms; 2, 5, 8 at 1 ms) with which the
    # roll/pitch modes stay stable (see the probe below): explicit RK4 bounds kd·dt, not kp
    cases = [(5.0, 1.0, 5e-3), (20.0, 1.0, 5e-3), (50.0, 1.0, 5e-3),
             (100.0, 5.0, 1e-3), (200.0, 5.0, 1e-3), (500.0, 5.0, 1e-3)]
    if quick:
        cases = [cases[1], cases[3]]
    probes = [] if quick else [(20.0, 1.5, 5e-3), (50.0, 2.0, 5e-3), (100.0, 8.0, 1e-3), (500.0, 8.0, 1e-3)]
    # seed the roll and pitch (not driven by the gait) with 1e-6 rad of noise: a joint-output PD
    # keeps them exactly 0 by symmetry otherwise, which hides an unstable roll/pitch mode
    theta0 = seeded_theta(PD(gait), model)
    rows = []
    for kp, kd, dt in cases:
        rec = max(1, int(round(5e-3 / dt)))
        r = run(f"PD kp={kp:g} kd={kd:g} dt={dt:g}", model, PD(gait, kp=kp, kd=kd), T, dt, record_every=rec,
                initial_theta=theta0)
        head = [f"{kp:g}", f"{kd:g}", f"{dt * 1e3:g}"]
        if failed(r):
            rows.append(head + [err_text(r), "—", "—", "—", "—"])
            continue
        m = r.time > t_err
        e = np.asarray(r.tracking_error)[m]
        rows.append(head + [fmt(float(np.abs(e).max()), ".4f"),
                            fmt(float(np.sqrt(np.mean(e[..., 2] ** 2))), ".4f"),
                            fmt(swim_summary(r, PERIOD)["mean_speed"]),
                            fmt(float(np.abs(r.joint_torques).max()), ".3f"),
                            fmt(float(np.abs(np.asarray(r.theta)[m][..., :2]).max()), ".1e")])
    pres = run("prescribed", model, gait, T, 5e-3)
    v_pres = swim_summary(pres, PERIOD)["mean_speed"]
    print(f"### Table 2 — joint-PD tracking against the gains ({T:g} s swims)\n")
    print(markdown(["kp [N m/rad]", "kd [N m s/rad]", "dt [ms]", f"max \\|tracking error\\|, t > {t_err:g} s [rad]",
                    f"RMS yaw tracking error, t > {t_err:g} s [rad]", "mean speed [m/s]",
                    "peak \\|joint torque\\| [N m]", f"max \\|roll\\|, \\|pitch\\|, t > {t_err:g} s [rad]"], rows))
    print(f"\nSettings: PD(gait, kp, kd) joint output (τ_Θ), paper_model(), TravellingWave(), RK4, {T:g} s, "
          f"recorded every 5 ms; initial Θ = the gait's at t = 0 plus 1e-6 rad noise on roll/pitch (seed 1); "
          f"RMS over all modules' yaw (the driven axis) and samples after {t_err:g} s; peak joint torque over the "
          f"whole run; mean speed = swim_summary over the last 3 s. Prescribed swim at the same duration: "
          f"{v_pres:.4f} m/s (the swim is still accelerating at {T:g} s). kd = the largest value of the grid "
          f"0.5, 1, 1.5, 2 (5 ms) / 2, 5, 8 (1 ms) with which the seeded roll/pitch stay bounded (probe below): "
          f"explicit RK4 bounds kd·dt, so no kd near critical damping of the yaw loop is reachable.")
    if probes:
        prow = []
        for kp, kd, dt in probes:
            r = run(f"probe PD kp={kp:g} kd={kd:g} dt={dt:g}", model, PD(gait, kp=kp, kd=kd), 4.0, dt,
                    record_every=max(1, int(round(5e-3 / dt))), initial_theta=theta0)
            prow.append([f"{kp:g}", f"{kd:g}", f"{dt * 1e3:g}",
                         err_text(r) if failed(r) else
                         f"ran 4 s; max \\|roll\\|, \\|pitch\\| = "
                         f"{np.abs(np.asarray(r.theta)[..., :2]).max():.1e} rad"])
        print("\nkd stability probe (the next kd up on the grid; same seeded start, 4 s):\n")
        print(markdown(["kp [N m/rad]", "kd [N m s/rad]", "dt [ms]", "outcome"], prow))


def seeded_theta(controller, model, amplitude=SEED_AMPLITUDE):
    """The controller's reference Θ at t = 0 (its default start) plus ``amplitude`` rad of Gaussian noise
    (numpy seed 1) on every module's roll θ and pitch φ, which the yaw gaits leave at exactly 0."""
    th = np.array(controller.reference(0.0, None, model).theta, dtype=float)
    th[:, :2] += amplitude * np.random.default_rng(1).standard_normal((model.n_modules, 2))
    return th


def max_roll_pitch(r, t_from: float) -> float:
    return float(np.abs(np.asarray(r.theta)[r.time >= t_from][..., :2]).max())


STARTS = (("exact", False), ("seeded", True))


def table3(model, gait, quick):
    """CPG: settled speed; turn radius against the turn offset."""
    T_settle = 12.0 if quick else 40.0
    T_turn = 15.0 if quick else 60.0
    dt, rec = 5e-3, 10
    kp, kd = 20.0, 0.5
    base = CPG.from_gait(gait, model, kp=kp, kd=kd)
    d = base.drive
    deltas = [0.0, 0.1] if quick else [0.0, 0.02, 0.05, 0.1]
    rows, settle_rows = [], []
    for start, seeded in STARTS:
        for delta in deltas:
            cpg = CPG(CPGDrive(frequency=d.frequency, amplitude=d.amplitude, phase_lag=d.phase_lag, offset=delta),
                      kp=kp, kd=kd, axis="yaw")
            kw = {"initial_theta": seeded_theta(cpg, model)} if seeded else {}
            r = run(f"CPG δ={delta:g} {start}", model, cpg, T_turn, dt, record_every=rec, **kw)
            if failed(r):
                rows.append([start, f"{delta:g}", err_text(r), "—", "—", "—", "—", "—"])
                if delta == 0.0:
                    settle_rows.append([start, f"{T_settle:g}", err_text(r), "—", "—", "—", "—"])
                continue
            if delta == 0.0:  # the settled speed: the same run cut at T_settle (bit-identical to a T_settle run)
                cut = r.time <= T_settle + 1e-9
                s40 = swim_summary({"time": r.time[cut], "head_position": r.head_position[cut]}, PERIOD)
                settle_rows.append([start, f"{T_settle:g}", fmt(s40["mean_speed"]), fmt(s40["previous_speed"]),
                                    fmt(100 * s40["speed_change"], ".3f"),
                                    "yes" if s40["speed_change"] < 1e-3 else "no",
                                    fmt(max_roll_pitch(r, T_settle - 2 * PERIOD), ".1e")])
            s = swim_summary(r, PERIOD)
            v = s["mean_speed"]
            tp, xy = period_average(r.time, np.asarray(r.head_position)[:, :2])
            tpsi, psi = period_average(r.time, headings(r, near=math.pi))
            span = 2 * PERIOD
            sel_xy = tp >= tp[-1] - span
            sel_psi = tpsi >= tpsi[-1] - span
            rate = float(np.polyfit(tpsi[sel_psi], psi[sel_psi], 1)[0])  # rad/s
            _, R_fit = fit_circle(xy[sel_xy])
            R_rate = v / abs(rate) if rate != 0 else math.inf
            radius = lambda R: fmt(R, ".3g") if R < 1e4 else f"straight ({R:.1e})"  # noqa: E731
            rows.append([start, f"{delta:g}", fmt(v), fmt(math.degrees(rate), "+.3f"), radius(R_rate), radius(R_fit),
                         fmt(math.degrees(float(psi[-1] - math.pi)), "+.1f"),
                         fmt(max_roll_pitch(r, T_turn - 2 * PERIOD), ".1e")])
    print("### Table 3 — CPG swim: settled speed and turn radius\n")
    print(markdown(["start", "swim [s]", "mean speed, last period [m/s]", "mean speed, previous period [m/s]",
                    "change [%]", "settled (< 0.1 %)", "max \\|roll\\|, \\|pitch\\|, last 2 periods [rad]"],
                   settle_rows))
    print(f"\nSettings: CPG.from_gait(TravellingWave(), paper_model(), kp={kp:g}, kd={kd:g}) (coupling 10 rad/s, "
          f"convergence 4 1/s, joint output), RK4 dt = {dt * 1e3:g} ms, recorded every {rec * dt * 1e3:g} ms; "
          f"speeds from swim_summary (last two 3 s periods). Start 'exact': the default (roll, pitch = 0, which "
          f"a joint-output controller then keeps exactly 0 by symmetry); 'seeded': {SEED_AMPLITUDE:g} rad of noise "
          f"on every roll and pitch at t = 0.\n")
    print(markdown(["start", "turn offset δ [rad]", "mean speed [m/s]", "mean yaw rate [°/s]",
                    "turn radius v / \\|ψ̇̄\\| [m]", "turn radius, circle fit [m]",
                    "heading change, period-averaged [°]", "max \\|roll\\|, \\|pitch\\|, last 2 periods [rad]"], rows))
    print(f"\nSettings: CPG(CPGDrive(frequency, amplitude, phase_lag of CPG.from_gait(gait, model).drive, offset=δ), "
          f"kp={kp:g}, kd={kd:g}, axis='yaw'), {T_turn:g} s swims, RK4 dt = {dt * 1e3:g} ms. ψ̄ and the positions "
          f"are period-averaged (centred 3 s moving average); mean yaw rate = least-squares slope of ψ̄ over the "
          f"last 2 periods (6 s) of the averaged series; radius 1 = mean speed / |yaw rate|; radius 2 = Kåsa "
          f"least-squares circle through the period-averaged head x–y positions over the same 6 s. Heading "
          f"change: ψ̄ at the end of the averaged series minus π (negative = clockwise seen from +z_w).")


def heading_metrics(r, target, tol_deg=2.0):
    """(time to within tol and staying [s], overshoot [°], final error [°], last window centre [s]) of the
    period-averaged heading against ``target``."""
    psi = headings(r, near=target)
    tc, avg = period_average(r.time, psi)
    e = avg - target
    inside = np.abs(e) < math.radians(tol_deg)
    if inside[-1]:
        out_idx = np.nonzero(~inside)[0]
        t_settle = float(tc[out_idx[-1] + 1]) if len(out_idx) else float(tc[0])
    else:
        t_settle = math.nan
    s0 = math.copysign(1.0, e[0]) if e[0] != 0 else 1.0
    overshoot = max(0.0, float(np.max(-s0 * e)))
    return t_settle, math.degrees(overshoot), math.degrees(float(e[-1])), float(tc[-1])


def d_term_amplitude(r, kd, period=PERIOD):
    """Half the peak-to-peak of the PID's derivative term kd·dψ̄/dt over the last period, from the recorded
    filter states (ψ̄₁, ψ̄₂): dψ̄/dt = (ψ̄₁ − ψ̄₂)/τ_f, τ_f = T/2 (Heading's documented filter)."""
    cs = np.asarray(r.controller_state)
    d2 = (cs[:, 0] - cs[:, 1]) / (period / 2)
    m = r.time >= r.time[-1] - period
    return kd * float(np.ptp(d2[m])) / 2


def table4(model, gait, quick):
    """The Heading controller: a 45° step in the heading target; a waypoint 10 m away, 45° off course."""
    T = 30.0 if quick else 60.0
    T_wp = 30.0 if quick else 80.0
    dt, rec = 5e-3, 10
    target = math.pi - math.radians(45.0)
    sets = [dict(kp=0.3, ki=0.02, kd=0.5, max_offset=0.1)]  # the first defaults (now kp = 0.15, ki = kd = 0)
    if not quick:
        # the defaults' derivative term passes the heading's gait-frequency oscillation: δ swings by
        # ±max_offset every period and the swim nearly stops; so: no D, then a softer P, then a small D
        sets += [dict(kp=0.3, ki=0.02, kd=0.0, max_offset=0.1),
                 dict(kp=0.15, ki=0.0, kd=0.0, max_offset=0.1),
                 dict(kp=0.3, ki=0.02, kd=0.1, max_offset=0.1)]
    rows = []
    for start, seeded in STARTS:
        for g in sets:
            ctl = Heading(PD(gait), heading=target, **g)
            kw = {"initial_theta": seeded_theta(ctl, model)} if seeded else {}
            r = run(f"Heading {g} {start}", model, ctl, T, dt, record_every=rec, **kw)
            head = [start, f"{g['kp']:g}", f"{g['ki']:g}", f"{g['kd']:g}", f"{g['max_offset']:g}"]
            if failed(r):
                rows.append(head + [err_text(r), "—", "—", "—", "—", "—"])
                continue
            t_s, over, final, t_last = heading_metrics(r, target)
            rows.append(head + [fmt(t_s, ".1f") if not math.isnan(t_s) else "not within 2° at the end",
                                fmt(over, ".2f"), fmt(final, "+.2f"), fmt(swim_summary(r, PERIOD)["mean_speed"]),
                                fmt(d_term_amplitude(r, g["kd"]), ".3f"), fmt(max_roll_pitch(r, T / 2), ".1e")])
    print(f"### Table 4a — Heading controller, 45° heading step ({T:g} s swims)\n")
    print(markdown(["start", "kp [rad/rad]", "ki [rad/(rad s)]", "kd [rad s/rad]", "max_offset [rad]",
                    "time to within 2° and staying [s]", "overshoot [°]", "final error [°]", "mean speed [m/s]",
                    "D-term swing kd·\\|dψ̄/dt\\|, last period [rad]",
                    f"max \\|roll\\|, \\|pitch\\|, t > {T / 2:g} s [rad]"], rows))
    print(f"\nSettings: Heading(PD(gait) (kp=20, kd=0.5, joint output), heading = π − 45° = {target:.4f} rad), "
          f"start heading π, paper_model(), TravellingWave(), RK4 dt = {dt * 1e3:g} ms, recorded every "
          f"{rec * dt * 1e3:g} ms. Heading ψ = nose_heading(head quaternion), unwrapped, period-averaged by a "
          f"centred 3 s moving average (so defined on [1.5 s, T − 1.5 s]); time = the centre of the first "
          f"window after which |ψ̄ − target| < 2° to the end; overshoot = the largest excursion of ψ̄ past the "
          f"target; final error = ψ̄ − target over the last 3 s of the swim; mean speed over the last 3 s. "
          f"Start 'exact' / 'seeded' as in Table 3 ({SEED_AMPLITUDE:g} rad of roll/pitch noise at t = 0).")

    # waypoint 10 m away, 45° off the initial course (the same side as the heading step)
    ang = math.pi - math.radians(45.0)
    wp = (10.0 * math.cos(ang), 10.0 * math.sin(ang))
    wsets = [sets[0]] + ([dict(kp=0.15, ki=0.0, kd=0.0, max_offset=0.1)] if not quick else [])
    wrow = []
    for start, seeded in STARTS:
        for g in wsets:
            ctl = Heading(PD(gait), waypoint=wp, **g)
            kw = {"initial_theta": seeded_theta(ctl, model)} if seeded else {}
            r = run(f"Heading waypoint {g} {start}", model, ctl, T_wp, dt, record_every=rec, **kw)
            head = [start, f"({wp[0]:.3f}, {wp[1]:.3f})",
                    f"{g['kp']:g}, {g['ki']:g}, {g['kd']:g}, {g['max_offset']:g}"]
            if failed(r):
                wrow.append(head + [err_text(r), "—", "—", "—"])
                continue
            dist = np.linalg.norm(np.asarray(r.head_position)[:, :2] - np.array(wp), axis=1)
            i = int(np.argmin(dist))
            within = np.nonzero(dist < 0.5)[0]
            wrow.append(head + [fmt(float(r.time[within[0]]), ".2f") if len(within) else "never",
                                fmt(float(dist[i]), ".3f"), fmt(float(r.time[i]), ".2f"),
                                fmt(float(dist[-1]), ".3f")])
    print(f"\n### Table 4b — Heading controller, waypoint ({T_wp:g} s swims)\n")
    print(markdown(["start", "waypoint (x, y) [m]", "kp, ki, kd, max_offset", "first time within 0.5 m [s]",
                    "closest approach [m]", "time of closest approach [s]", "distance at the end [m]"], wrow))
    print(f"\nSettings: Heading(PD(gait), waypoint=(x, y), kp, ki, kd, max_offset) with the default gains and "
          f"with the best set of Table 4a (kp=0.15, ki=0, kd=0); the waypoint is 10 m from the start, 45° to the "
          f"right of the initial course (bearing 135° from +x_w); distance from the head-frame origin "
          f"(head_position) in x_w–y_w, at the recorded samples ({rec * dt * 1e3:g} ms).")


def table5(model, gait, quick):
    """A passive tail: modules 10, 11, 12 unpowered, springs and dampers on their joints."""
    T = 8.0 if quick else 24.0
    dt = 5e-3
    damping = 0.05
    stiffness = [2.0, 10.0] if quick else [2.0, 5.0, 7.0, 10.0, 50.0, 200.0]
    ctl = lambda: ComputedTorque(gait, kp=100.0, kd=20.0, output="motor")  # noqa: E731
    rows = []
    for start, seeded in STARTS:
        kw = {"initial_theta": seeded_theta(ctl(), model)} if seeded else {}
        v_ref = math.nan
        for K in [None] + stiffness:
            act = None if K is None else Actuators(passive=Passive(modules=[10, 11, 12], stiffness=K, damping=damping))
            r = run(f"CT {'fully driven' if K is None else f'passive tail K={K:g}'} {start}", model, ctl(), T, dt,
                    actuators=act, **kw)
            head = [start, "fully driven" if K is None else f"{K:g}", "—" if K is None else f"{damping:g}"]
            if failed(r):
                rows.append(head + [err_text(r), "—", "—", "—", "—"])
                continue
            v = swim_summary(r, PERIOD)["mean_speed"]
            if K is None:
                v_ref = v
            th = np.asarray(r.theta)[r.time > T / 2]
            rows.append(head + [fmt(v), fmt(100 * v / v_ref, ".2f"), fmt(float(np.abs(th[:, 9:, 2]).max()), ".3f"),
                                fmt(float(np.abs(th[..., :2]).max()), ".1e"),
                                fmt(float(np.abs(r.applied_torques).max()), ".3f")])
    amp = max(abs(float(gait.evaluate(t, model).theta[k][2])) for t in np.arange(T / 2, T, 0.01) for k in (9, 10, 11))
    print(f"### Table 5 — passive tail (modules 10–12), {T:g} s swims\n")
    print(markdown(["start", "stiffness K [N m/rad]", "damping C [N m s/rad]", "mean speed [m/s]",
                    "speed vs fully driven [%]", f"max \\|yaw\\| of modules 10–12, t > {T / 2:g} s [rad]",
                    f"max \\|roll\\|, \\|pitch\\|, t > {T / 2:g} s [rad]", "peak \\|applied Γ\\| [N m]"], rows))
    print(f"\nSettings: ComputedTorque(gait, kp=100, kd=20, output='motor') on all modules, with "
          f"Actuators(passive=Passive(modules=[10, 11, 12], stiffness=K, damping=C)) (K, C on all three joint axes; "
          f"those motors' commands replaced by 0); no torque limit; paper_model(), TravellingWave(), RK4 dt = "
          f"{dt * 1e3:g} ms, {T:g} s; mean speed = swim_summary over the last 3 s; start 'exact' / 'seeded' as in "
          f"Table 3. The gait's yaw amplitude on modules 10–12: {amp:.3f} rad.")


def warm_up(model, gait):
    """Short runs of every driver kind used, so that the compiled code is built (or loaded from numba's
    cache) before the tables are timed."""
    cases = [("prescribed", gait, {}),
             ("PD", PD(gait), {"initial_theta": np.array(gait.evaluate(0.0, model).theta)}),
             ("CT motor, limit", ComputedTorque(gait, output="motor"), {"actuators": Actuators(torque_limit=1.0)}),
             ("CT motor, passive", ComputedTorque(gait, output="motor"),
              {"actuators": Actuators(passive=Passive(modules=[10, 11, 12], stiffness=10.0, damping=0.05))}),
             ("CPG", CPG.from_gait(gait, model), {}),
             ("Heading", Heading(PD(gait)), {}),
             ("Heading waypoint", Heading(PD(gait), waypoint=(-5.0, 5.0)), {})]
    for label, driver, kw in cases:
        run(f"warm-up {label}", model, driver, 0.05, 5e-3, **kw)
        run(f"warm-up {label}, 1 ms", model, driver, 0.01, 1e-3, **kw)


TABLES = {1: table1, 2: table2, 3: table3, 4: table4, 5: table5}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="short swims and fewer cases (a smoke test)")
    p.add_argument("--table", type=int, choices=sorted(TABLES), action="append",
                   help="run only this table (repeatable); default: all")
    a = p.parse_args(argv)
    model, gait = eelsim.paper_model(), eelsim.TravellingWave()
    print(f"# Torque-driven studies (eelsim {eelsim.__version__}, numpy {np.__version__}"
          f"{', QUICK' if a.quick else ''})\n")
    t0 = time.perf_counter()
    warm_up(model, gait)
    print(f"_Warm-up (compilation of the fast paths): {time.perf_counter() - t0:.1f} s wall_\n", flush=True)
    walls = {}
    for n in a.table or sorted(TABLES):
        t0 = time.perf_counter()
        TABLES[n](model, gait, a.quick)
        walls[n] = time.perf_counter() - t0
        print(f"\n_Table {n} wall time: {walls[n]:.1f} s_\n", flush=True)
    print(markdown(["table", "wall time [s]"], [[n, f"{w:.1f}"] for n, w in walls.items()] +
                   [["total", f"{sum(walls.values()):.1f}"]]))


if __name__ == "__main__":
    main()
