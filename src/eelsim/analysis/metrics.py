"""Swim metrics computed from a simulation result.

:func:`swim_summary` returns a flat dict of metrics; each metric group is a function registered in
:data:`METRICS` that adds its keys, and :data:`METRIC_INFO` gives each key a label and a unit for
printing (:func:`format_summary`). Further groups are added by appending to both.

Motor metrics (when the result has the motor series): per module and motor the peak |Γ|, the RMS
of Γ and the peak |q̇| over the whole run, and two works over the whole run, integrated by the
trapezoid rule on the recorded samples: the energy drawn by all motors ∫ Σ max(Γ·q̇, 0) dt (no
regeneration: a motor braking a load gives nothing back) and the net motor work ∫ Σ Γ·q̇ dt. The
printed summary shows the overall peaks, the two works and a table of the few modules with the
largest torques; summary.json holds every per-module array.

"Mean speed" is the mean velocity magnitude: the head displacement over one gait period divided
by the period, not the mean of |v(t)|, so the lateral sway does not count as progress.

3-D metrics (docs/model.md §20): the head's roll, pitch and yaw (:func:`head_angles`), its depth
change and dive rate, and the turn radius fitted to the head path over the last periods
(:func:`fit_turn`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..core.rotations import quat_to_matrix

__all__ = ["swim_summary", "format_summary", "motor_table", "workspace_margin_series", "METRICS", "METRIC_INFO",
           "SETTLED_TOLERANCE", "MOTOR_TABLE_ROWS", "head_angles", "fit_circle", "fit_turn", "TURN_PERIODS",
           "STRAIGHT_ANGLE"]

SETTLED_TOLERANCE = 1e-3  # relative change of the per-period mean speed below which the swim is settled
ROUNDING = 1e-12  # a component this small against the largest is rounding noise, not a signal
MOTOR_TABLE_ROWS = 4  # modules shown in the printed motor table (those with the largest peak torque)
TURN_PERIODS = 3  # the turn is fitted over the last 3 gait periods (NaN when the run is shorter)
STRAIGHT_ANGLE = 0.01  # [rad] a fitted arc turning less than this over its window is straight (R = inf)

_Z = np.array([0.0, 0.0, 1.0])


class _Series:
    """Uniform read access to a SimulationResult or a dict of result arrays (eelsim.io)."""

    def __init__(self, result):
        get = result.get if isinstance(result, dict) else lambda k: getattr(result, k, None)
        self.get = get
        self.t = np.asarray(get("time"), dtype=float)
        self.p = np.asarray(get("head_position"), dtype=float)

    def position_at(self, t: float) -> np.ndarray:
        """Head position at time t, linear between samples (exact on a sample)."""
        return np.array([np.interp(t, self.t, self.p[:, i]) for i in range(3)])


def _window(s: _Series, period: float, k: int):
    """Displacement over the k-th last full period (k = 1: the last) and its start time, or None."""
    t_end = s.t[-1]
    t1, t0 = t_end - (k - 1) * period, t_end - k * period
    if t0 < s.t[0] - 1e-9 * period:
        return None
    return s.position_at(t1) - s.position_at(t0), t0


def _kinematic_metrics(s: _Series, period: float) -> dict:
    p0, p1 = s.p[0], s.p[-1]
    out = {"duration": float(s.t[-1] - s.t[0]), "distance": float(np.linalg.norm(p1 - p0)),
           "final_position": p1}
    last = _window(s, period, 1)
    if last is None:  # shorter than one period: use the whole run
        disp, t0, span = p1 - p0, s.t[0], float(s.t[-1] - s.t[0])
    else:
        (disp, t0), span = last, period
    speed = float(np.linalg.norm(disp)) / span if span > 0 else math.nan
    heading = disp / np.linalg.norm(disp) if np.linalg.norm(disp) > 0 else np.full(3, math.nan)
    out.update(mean_speed=speed, speed_window=span, heading=heading,
               heading_angle=float(math.atan2(heading[1], heading[0])),
               distance_along_heading=float((p1 - p0) @ heading))
    # lateral and vertical sway of the head over that window, across the heading (in the x_w–y_w plane)
    sel = s.t >= t0 - 1e-9 * max(span, 1.0)
    lateral = np.cross(_Z, heading)
    lateral = lateral / np.linalg.norm(lateral) if np.linalg.norm(lateral) > 0 else np.full(3, math.nan)
    q = s.p[sel]
    for name, axis in (("lateral_amplitude", lateral), ("vertical_amplitude", _Z)):
        e = q @ axis
        out[name] = float((e.max() - e.min()) / 2)
    prev = _window(s, period, 2)
    if last is None or prev is None:
        out.update(previous_speed=math.nan, speed_change=math.nan, settled=None)
    else:
        prev_speed = float(np.linalg.norm(prev[0])) / period
        change = abs(speed - prev_speed) / speed if speed > 0 else math.inf
        out.update(previous_speed=prev_speed, speed_change=change, settled=bool(change < SETTLED_TOLERANCE))
    return out


def _moment_metrics(s: _Series, period: float) -> dict:
    w = s.get("wrenches")
    if w is None:
        return {}
    norms = np.linalg.norm(np.asarray(w)[..., 3:], axis=-1)  # |n_k|, (N, n)
    i, k = np.unravel_index(int(np.argmax(norms)), norms.shape)
    return {"peak_joint_moment": float(norms[i, k]), "peak_joint_moment_module": int(k) + 1,
            "peak_joint_moment_time": float(s.t[i])}


def _orientation_metrics(s: _Series, period: float) -> dict:
    q = s.get("head_orientation")
    if q is None:
        return {}
    x0 = quat_to_matrix(np.asarray(q)[-1])[:, 0]  # the nose points along −x_0
    return {"final_nose_direction": -x0}


def head_angles(quaternions) -> np.ndarray:
    """Roll, pitch, yaw (N, 3) [rad] of the head frame in Σ_w: the Z-Y-X Tait–Bryan angles of
    ^wR_0 = Rz(yaw) Ry(pitch) Rx(roll), from scalar-last quaternions (N, 4); yaw unwrapped in time.

    roll ∈ (−π, π] about x_0, pitch ∈ [−π/2, π/2], yaw about z_w (0: x_0 along +x_w).
    """
    R = quat_to_matrix(np.asarray(quaternions, dtype=float))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.unwrap(np.arctan2(R[..., 1, 0], R[..., 0, 0]))
    return np.stack([roll, pitch, yaw], axis=-1)


def fit_circle(xy, groups=None) -> tuple[np.ndarray, float]:
    """Least-squares circles with one common centre through points (N, 2): (centre (2,), radius).

    The algebraic (Kåsa) fit, min Σ (x² + y² + D x + E y + F_g)², with one F_g per group of points
    (``groups`` (N,) integer labels; default: one group, one circle), solved on centred and scaled
    points, so it is exact for points on concentric circles. The radius returned is the mean distance
    of the points from the centre; inf (and a NaN centre) when the points are collinear.
    """
    xy = np.asarray(xy, dtype=float)
    g = np.zeros(len(xy), dtype=int) if groups is None else np.unique(groups, return_inverse=True)[1]
    mean = xy.mean(axis=0)
    scale = float(np.sqrt(((xy - mean) ** 2).sum(axis=1).mean())) if len(xy) else 0.0
    if len(xy) < g.max(initial=0) + 3 or not scale > 0:
        return np.full(2, math.nan), math.inf
    u = (xy - mean) / scale
    # F_g enters only its own group's rows: eliminated exactly by subtracting each group's mean, which
    # leaves a 2-unknown problem (a dense N × (2 + groups) solve cost 2–20 ms a swim in OpenBLAS)
    counts = np.bincount(g)
    demean = lambda v: v - (np.bincount(g, weights=v) / counts)[g]  # noqa: E731
    A = np.column_stack([demean(u[:, 0]), demean(u[:, 1])])
    sol, _, rank, _ = np.linalg.lstsq(A, -demean((u**2).sum(axis=1)), rcond=None)
    c = -sol[:2] / 2
    if rank < 2 or not np.all(np.isfinite(c)) or c @ c > 1e12:  # collinear: the centre runs off
        return np.full(2, math.nan), math.inf
    centre = mean + scale * c
    return centre, float(np.linalg.norm(xy - centre, axis=1).mean())


def fit_turn(time, position, t_start: float, t_end: float, period: float, phases: int = 64) -> dict:
    """The turn of the head path in the x_w–y_w plane over [t_start, t_end], K ≥ 3 whole periods T
    inside the recorded times.

    A settled turn is periodic up to a rotation about a vertical axis: the head positions one
    period apart, p(τ + jT), lie on a circle about that axis for every phase τ. So the head path is
    sampled (linear interpolation) at ``phases`` phases τ_i = iT/M of the first period and at
    τ_i + jT, j < K, and :func:`fit_circle` fits one centre and one circle per phase: the lateral sway
    does not bias the centre (a circle fitted to the raw path over a short arc does). The radius is
    the mean distance of those points from the centre (the head's mean turning radius).

    Returns ``radius`` [m] (inf when straight, NaN under 3 periods), ``centre`` (2,) [m], ``swept``
    the signed angle the head turns about the centre over the window [rad] (> 0: counterclockwise
    seen from +z_w) and ``direction`` "counterclockwise" | "clockwise" | "straight" (None under 3
    periods). Straight: the head turns by less than :data:`STRAIGHT_ANGLE` (0.01 rad) about the fitted
    centre over the window (so R > 100 × the arc length), or the points are collinear.
    """
    t, p = np.asarray(time, dtype=float), np.asarray(position, dtype=float)
    k = int((t_end - t_start) / period + 1e-9)
    if k < 3 or t_start < t[0] - 1e-9 * period or t_end > t[-1] + 1e-9 * period:  # the data must cover the window
        return {"radius": math.nan, "centre": np.full(2, math.nan), "swept": math.nan, "direction": None}
    tau = t_start + np.arange(phases) * (period / phases)
    ts = (tau[None, :] + period * np.arange(k)[:, None]).ravel()
    xy = np.column_stack([np.interp(ts, t, p[:, 0]), np.interp(ts, t, p[:, 1])])
    centre, radius = fit_circle(xy, np.tile(np.arange(phases), k))
    swept = 0.0
    if math.isfinite(radius):
        sel = (t >= t_start - 1e-9 * period) & (t <= t_end + 1e-9 * period)
        d = p[sel, :2] - centre
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        swept = float(ang[-1] - ang[0])
    if abs(swept) < STRAIGHT_ANGLE:
        return {"radius": math.inf, "centre": np.full(2, math.nan), "swept": swept, "direction": "straight"}
    return {"radius": radius, "centre": centre, "swept": swept,
            "direction": "counterclockwise" if swept > 0 else "clockwise"}


def _period_mean(s: _Series, axis: int, t0: float, period: float) -> float:
    """Time average of a head coordinate over [t0, t0 + T] (trapezoid on the samples, ends interpolated)."""
    inner = (s.t > t0) & (s.t < t0 + period)
    t = np.concatenate([[t0], s.t[inner], [t0 + period]])
    y = np.concatenate([[s.position_at(t0)[axis]], s.p[inner, axis], [s.position_at(t0 + period)[axis]]])
    return float(_integral(t, y)) / period


def _attitude_metrics(s: _Series, period: float) -> dict:
    z = s.p[:, 2]
    out = {"depth_change": float(z[-1] - z[0])}
    n_periods = int((s.t[-1] - s.t[0]) / period + 1e-9)
    if n_periods >= 2:
        t_last = s.t[-1] - period
        last, prev = _period_mean(s, 2, t_last, period), _period_mean(s, 2, t_last - period, period)
        out.update(period_depth_change=last - _period_mean(s, 2, s.t[0], period), dive_rate=(last - prev) / period)
    else:  # None, not NaN, for "cannot tell" (as settled): it compares equal and prints n/a
        out.update(period_depth_change=None, dive_rate=None)
    q = s.get("head_orientation")
    if q is not None:
        ang = head_angles(q)
        for j, name in enumerate(("roll", "pitch", "yaw")):
            out[f"head_{name}_range"] = np.array([ang[:, j].min(), ang[:, j].max()])
        out["head_roll_turns"] = float((np.unwrap(ang[:, 0])[-1] - ang[0, 0]) / (2 * math.pi))
        out["max_abs_roll"] = float(np.abs(ang[:, 0]).max())
        out["rolled_over"] = bool(out["max_abs_roll"] > math.pi / 2)
    span = TURN_PERIODS * period
    turn = fit_turn(s.t, s.p, s.t[-1] - span, s.t[-1], period)
    if turn["direction"] is None:  # under 3 periods
        out.update(turn_radius=None, turn_centre=None, turn_direction=None, turn_rate=None, turn_window=span)
    else:
        out.update(turn_radius=turn["radius"], turn_centre=turn["centre"], turn_direction=turn["direction"],
                   turn_rate=turn["swept"] / span, turn_window=span)
    return out


def _integral(t, y):
    """∫ y dt over the run by the trapezoid rule on the samples, along axis 0 (any trailing shape)."""
    return np.tensordot(np.diff(t), 0.5 * (y[1:] + y[:-1]), axes=(0, 0))


def _motor_metrics(s: _Series, period: float) -> dict:
    gamma, rate = s.get("motor_torques"), s.get("motor_rates")
    if gamma is None or rate is None:
        return {}
    gamma, rate = np.asarray(gamma, dtype=float), np.asarray(rate, dtype=float)  # (N, n, 3)
    span = float(s.t[-1] - s.t[0])
    abs_g, abs_r = np.abs(gamma), np.abs(rate)
    peak = abs_g.max(axis=0)  # (n, 3)
    rms = np.sqrt(_integral(s.t, gamma**2) / span) if span > 0 else np.full(peak.shape, math.nan)
    power = gamma * rate  # (N, n, 3)
    work = _integral(s.t, power.sum(axis=-1))  # (n,) per module
    i, k, j = np.unravel_index(int(np.argmax(abs_g)), abs_g.shape)
    ir, kr, _ = np.unravel_index(int(np.argmax(abs_r)), abs_r.shape)
    return {
        "motor_peak_torque": peak, "motor_rms_torque": rms, "motor_peak_speed": abs_r.max(axis=0),
        "motor_peak_torque_module": peak.max(axis=1), "motor_rms_torque_module": rms.max(axis=1),
        "motor_peak_speed_module": abs_r.max(axis=(0, 2)), "motor_work_module": work,
        "peak_motor_torque": float(abs_g[i, k, j]), "peak_motor_torque_module": int(k) + 1,
        "peak_motor_torque_motor": int(j) + 1, "peak_motor_torque_time": float(s.t[i]),
        "peak_motor_speed": float(abs_r[ir, kr].max()), "peak_motor_speed_module": int(kr) + 1,
        # no regeneration: each motor's negative power is lost, not returned to the others
        "motor_energy_drawn": float(_integral(s.t, np.maximum(power, 0.0).sum(axis=(1, 2)))),
        # if the motors shared one supply that takes back braking power: only the net total is drawn
        "motor_energy_drawn_shared": float(_integral(s.t, np.maximum(power.sum(axis=(1, 2)), 0.0))),
        "motor_net_work": float(work.sum()),
    }


METRICS: list[Callable[[_Series, float], dict]] = [_kinematic_metrics, _moment_metrics, _orientation_metrics,
                                                   _attitude_metrics, _motor_metrics]

# key → (label, unit, format, display scale); keys missing here are not printed by format_summary
METRIC_INFO: dict[str, tuple[str, str, str, float]] = {
    "duration": ("simulated time", "s", ".3f", 1.0),
    "distance": ("distance swum |p(end) − p(0)|", "m", ".4f", 1.0),
    "distance_along_heading": ("distance along the heading", "m", ".4f", 1.0),
    "mean_speed": ("mean speed over the last period (displacement / T)", "m/s", ".4f", 1.0),
    "heading_angle": ("heading in the x_w–y_w plane (from +x_w)", "deg", ".2f", 180 / math.pi),
    "heading": ("heading unit vector (world)", "", ".4f", 1.0),
    "lateral_amplitude": ("lateral head amplitude (half peak-to-peak)", "m", ".4f", 1.0),
    "vertical_amplitude": ("vertical head amplitude (half peak-to-peak)", "m", ".4f", 1.0),
    "speed_change": ("speed change between the last two periods", "%", ".3f", 100.0),
    "settled": ("settled (speed change < 0.1 %)", "", "", 1),
    "depth_change": ("depth change z(end) − z(0) of the head (z_w up)", "m", ".4f", 1.0),
    "dive_rate": ("dive rate: change of the period-averaged z over the last period / T", "m/s", ".4g", 1.0),
    "head_roll_range": ("head roll range [min, max] (Z-Y-X angles, wrapped to ±180°)", "deg", ".2f", 180 / math.pi),
    "head_roll_turns": ("net head roll, unwrapped (end − start; the figure's curve)", "turns", ".2f", 1.0),
    "head_pitch_range": ("head pitch range [min, max]", "deg", ".2f", 180 / math.pi),
    "head_yaw_range": ("head yaw range [min, max] (unwrapped)", "deg", ".2f", 180 / math.pi),
    "rolled_over": ("rolled over (|roll| > 90° at some time)", "", "", 1),
    "turn_radius": ("turn radius (circle fitted to the head path of the last 3 periods; n/a: straight)", "m", ".4g",
                    1.0),
    "turn_direction": ("turn direction seen from +z_w", "", "s", 1),
    "peak_joint_moment": ("peak joint moment max |n_k|", "N m", ".4g", 1.0),
    "peak_joint_moment_module": ("  at module", "", "d", 1),
    "peak_joint_moment_time": ("  at time", "s", ".3f", 1.0),
    "peak_motor_torque": ("peak motor torque max |Γ|", "N m", ".4g", 1.0),
    "peak_motor_torque_module": ("  at module", "", "d", 1),
    "peak_motor_torque_motor": ("  motor", "", "d", 1),
    "peak_motor_torque_time": ("  at time", "s", ".3f", 1.0),
    "peak_motor_speed": ("peak motor speed max |q̇|", "rad/s", ".4g", 1.0),
    "peak_motor_speed_module": ("  at module", "", "d", 1),
    "motor_energy_drawn": ("energy drawn by the motors ∫ Σ max(Γ q̇, 0) dt (trapezoid, no regeneration)", "J",
                           ".4g", 1.0),
    "motor_net_work": ("net motor work ∫ Σ Γ q̇ dt (trapezoid)", "J", ".4g", 1.0),
    "control_output": ("torque-driven: the controller commands", "", "", 1),
    "max_tracking_error": ("max tracking error |Θ_ref − Θ|", "rad", ".4g", 1.0),
    "rms_tracking_error": ("RMS tracking error", "rad", ".4g", 1.0),
    "peak_commanded_torque": ("peak commanded torque", "N m", ".4g", 1.0),
    "peak_applied_torque": ("peak applied torque", "N m", ".4g", 1.0),
    "torque_limit": ("torque limit", "N m", ".4g", 1.0),
    "saturated_fraction": ("fraction of samples with a saturated actuator", "%", ".2f", 100.0),
    "stop_time": ("longest time a module spent on its joint stops", "s", ".3f", 1.0),
    "stop_time_module_max": ("  module", "", "d", 1),
    "peak_stop_torque": ("peak joint-stop torque", "N m", ".4g", 1.0),
    "workspace_max_amplitude_scale": ("largest amplitude scale inside the workspace (gait check; capped at 10)", "",
                                      ".4g", 1.0),
}


def swim_summary(result, period: float) -> dict:
    """Metrics of a swim, as a flat dict.

    Parameters
    ----------
    result : SimulationResult or dict of result arrays (:func:`eelsim.io.load_results`).
    period : float  gait period T [s]; the speed and heading are taken over the last period.

    Returns
    -------
    dict with (SI units, angles in radians):
        duration [s]; distance = |p(t_end) − p(0)| [m]; final_position (3,) [m];
        mean_speed = |p(t_end) − p(t_end − T)| / T [m/s] (the whole run if shorter than T; the span
        used is ``speed_window``); heading (3,) unit vector of the mean head velocity over that span;
        heading_angle = atan2(h_y, h_x) [rad]; distance_along_heading = (p(t_end) − p(0))·h [m];
        lateral_amplitude, vertical_amplitude: half the peak-to-peak head excursion along
        z_w × h and along z_w over the span [m]; peak_joint_moment = max over time and modules of
        |n_k| [N m] with ``_module`` (k, 1-based) and ``_time`` [s]; previous_speed over the
        period before; speed_change = |v_last − v_prev| / v_last; settled = speed_change < 0.1 %
        (None when the run is shorter than two periods); final_nose_direction (3,).

        3-D (docs/model.md §20): depth_change = z(t_end) − z(0) of the head [m] (z_w up);
        period_depth_change = z̄(last period) − z̄(first period) and dive_rate = (z̄(last) − z̄(previous
        period)) / T [m/s], z̄ the time average over a period (None under two periods);
        head_roll_range, head_pitch_range, head_yaw_range (2,) [min, max] of :func:`head_angles`
        [rad] (roll wrapped to (−π, π]); head_roll_turns, the net roll unwrapped in time (end − start)
        in turns; max_abs_roll [rad]; rolled_over = |roll| > π/2 at some sample; turn_radius [m]
        (inf when straight), turn_centre (2,), turn_direction, turn_rate = swept angle / window
        [rad/s] (> 0 counterclockwise) of :func:`fit_turn` over the last ``turn_window`` = 3T [s]
        (None when the run is shorter).

        With motor series (motor_torques, motor_rates (N, n, 3)), over the whole run:
        motor_peak_torque (n, 3) max_t |Γ| [N m]; motor_rms_torque (n, 3) √(∫ Γ² dt / duration)
        [N m]; motor_peak_speed (n, 3) max_t |q̇| [rad/s]; their max over the three motors
        ``*_module`` (n,); motor_work_module (n,) ∫ Σ_i Γ_i q̇_i dt [J]; peak_motor_torque with
        ``_module``, ``_motor`` (1-based) and ``_time``; peak_motor_speed with ``_module``;
        motor_energy_drawn = ∫ Σ max(Γ q̇, 0) dt (no regeneration), motor_energy_drawn_shared =
        ∫ max(Σ Γ q̇, 0) dt (one supply shared by all motors, braking power reused) and
        motor_net_work = ∫ Σ Γ q̇ dt [J]. Integrals are trapezoid sums over the recorded samples
        (the clipped power max(P, 0) is integrated as sampled, so a sign change between samples is
        smoothed over one interval).
    """
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise ValueError(f"period: expected a finite number of seconds > 0, got {period!r}")
    s = _Series(result)
    if s.t.ndim != 1 or s.t.size < 2 or s.p.shape != (s.t.size, 3):
        raise ValueError(f"result: expected at least 2 samples with head_position (N, 3), got time {s.t.shape} "
                         f"and head_position {s.p.shape}")
    out: dict = {"period": float(period)}
    for metric in METRICS:
        out.update(metric(s, float(period)))
    return out


def _fmt(value, spec):
    if value is None:
        return "n/a"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, np.ndarray):
        return "[" + ", ".join(format(float(v), spec) for v in value) + "]"
    if isinstance(value, float) and not math.isfinite(value):
        return "n/a"
    return format(value, spec)


def motor_table(summary: dict, rows: int = MOTOR_TABLE_ROWS) -> list[str]:
    """One line per module for the ``rows`` modules with the largest peak |Γ| (in module order).

    Each line: the peak |Γ| and the RMS Γ of motors 1, 2, 3 (0 within :data:`ROUNDING` of the largest
    peak: rounding), the peak |q̇| and the net work of the module. Empty when the summary has no motor
    metrics.
    """
    if "motor_peak_torque" not in summary:
        return []
    peak, rms = np.asarray(summary["motor_peak_torque"]), np.asarray(summary["motor_rms_torque"])
    speed, work = np.asarray(summary["motor_peak_speed_module"]), np.asarray(summary["motor_work_module"])
    n = len(peak)
    top = np.sort(np.argsort(-peak.max(axis=1), kind="stable")[:rows])
    which = f"all {n} modules" if len(top) == n else f"the {len(top)} of {n} modules with the largest peak |Γ| " \
                                                         "(all in summary.json)"
    finite = peak[np.isfinite(peak)]
    floor = ROUNDING * float(finite.max()) if finite.size else 0.0  # a planar roll shaft: ≈1e-31 N m of rounding
    trio = lambda v: " / ".join(format(0.0 if abs(x) <= floor else float(x), ".3g") for x in v)  # noqa: E731
    return [f"motors, {which}; motors 1 / 2 / 3:"] + [
        f"  module {k + 1}: peak |Γ| {trio(peak[k])} N m, RMS Γ {trio(rms[k])} N m, peak |q̇| {speed[k]:.3g} rad/s, "
        f"work {work[k]:.3g} J" for k in top]


def format_summary(summary: dict) -> list[str]:
    """One line per metric, ``label: value unit``, in the order of :data:`METRIC_INFO`, then :func:`motor_table`."""
    lines = []
    for key, (label, unit, spec, scale) in METRIC_INFO.items():
        if key not in summary:
            continue
        value = summary[key]
        if scale != 1 and value is not None:
            value = value * scale
        text = _fmt(value, spec)
        lines.append(f"{label}: {text}{' ' + unit if unit and text != 'n/a' else ''}")
    return lines + motor_table(summary)


def workspace_margin_series(geometry, time, theta, *, max_points: int = 400):
    """Workspace margin m_k(t) of every module along recorded joint angles.

    m_k(t) is the largest s such that s'Θ_k(t) is reachable and non-singular for all s' ≤ s
    (:func:`eelsim.mechanism.workspace_margin`, one ray per module and sample, all in one
    call). Long runs are subsampled to at most ``max_points``
    evenly spaced samples (the first and last included).

    Parameters
    ----------
    geometry : sequence of n ModuleGeometry (``model.modules``).
    time : (N,) [s];  theta : (N, n, 3) Θ_k [rad].
    max_points : int ≥ 2.

    Returns
    -------
    t : (M,) [s], margin : (M, n), with M = min(N, max_points); margins are capped at 10.
    """
    from ..mechanism.workspace import workspace_margin

    time, theta = np.asarray(time, dtype=float), np.asarray(theta, dtype=float)
    geos = tuple(geometry)
    N, n = theta.shape[:2]
    if theta.shape != (time.size, len(geos), 3) or int(max_points) < 2:
        raise ValueError(f"theta: expected shape ({time.size}, {len(geos)}, 3) to match time and the {len(geos)} "
                         f"module geometries (and max_points ≥ 2), got {theta.shape} and max_points = {max_points!r}")
    idx = np.unique(np.linspace(0, N - 1, min(N, int(max_points))).round().astype(int))
    margin = workspace_margin(geos * len(idx), theta[idx].reshape(-1, 3))
    return time[idx], margin.reshape(len(idx), n)

