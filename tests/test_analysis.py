"""Swim summary on synthetic results with known answers."""

import math

import numpy as np
import pytest

from eelsim.analysis.metrics import (
    SETTLED_TOLERANCE,
    format_summary,
    motor_table,
    swim_summary,
    workspace_margin_series,
)


def _result(t, p, n=3, wrenches=None):
    N = t.size
    q = np.tile([0.0, 0.0, 0.0, 1.0], (N, 1))
    return {"time": t, "head_position": p, "head_orientation": q,
            "wrenches": np.zeros((N, n, 6)) if wrenches is None else wrenches}


def test_straight_line_at_known_speed():
    c, ang, T = 0.37, math.radians(30.0), 2.0
    t = np.linspace(0.0, 10.0, 1001)
    u = np.array([math.cos(ang), math.sin(ang), 0.0])
    s = swim_summary(_result(t, np.outer(t, c * u) + [1.0, -2.0, 0.5]), T)
    assert s["distance"] == pytest.approx(10 * c, rel=1e-14)
    assert s["distance_along_heading"] == pytest.approx(10 * c, rel=1e-14)
    assert s["mean_speed"] == pytest.approx(c, rel=1e-13)
    assert s["heading_angle"] == pytest.approx(ang, abs=1e-14)
    np.testing.assert_allclose(s["heading"], u, atol=1e-14)
    assert s["lateral_amplitude"] == pytest.approx(0.0, abs=1e-14)
    assert s["vertical_amplitude"] == pytest.approx(0.0, abs=1e-14)
    assert s["speed_change"] == pytest.approx(0.0, abs=1e-12) and s["settled"] is True
    assert s["speed_window"] == T


def test_sinusoid_known_amplitude_and_heading():
    # swim towards −x_w at 0.5 m/s with a 0.03 m lateral sway of period T; samples hit the peaks
    c, A, T = 0.5, 0.03, 3.0
    t = np.arange(0, 4001) * (T / 400)  # 30 periods
    p = np.column_stack([-c * t, A * np.sin(2 * np.pi * t / T), 0.01 * np.sin(2 * np.pi * t / T)])
    s = swim_summary(_result(t, p), T)
    assert s["mean_speed"] == pytest.approx(c, rel=1e-12)  # the sway is periodic: no net lateral motion
    assert abs(abs(s["heading_angle"]) - math.pi) < 1e-12
    assert s["lateral_amplitude"] == pytest.approx(A, rel=1e-12)
    assert s["vertical_amplitude"] == pytest.approx(0.01, rel=1e-12)
    assert s["distance"] == pytest.approx(c * t[-1], rel=1e-12)
    assert s["settled"] is True


def test_accelerating_is_not_settled():
    T = 1.0
    t = np.linspace(0.0, 5.0, 501)
    s = swim_summary(_result(t, np.column_stack([0.1 * t**2, 0 * t, 0 * t])), T)
    # last period [4, 5]: 0.1 (25 − 16) = 0.9 m/s; previous [3, 4]: 0.7 m/s
    assert s["mean_speed"] == pytest.approx(0.9, rel=1e-12)
    assert s["previous_speed"] == pytest.approx(0.7, rel=1e-12)
    assert s["speed_change"] == pytest.approx(0.2 / 0.9, rel=1e-12)
    assert s["settled"] is False


def test_settled_threshold_is_one_per_mille():
    T = 1.0
    t = np.linspace(0.0, 3.0, 301)
    for ratio, settled in ((1 + 0.5 * SETTLED_TOLERANCE, True), (1 + 2 * SETTLED_TOLERANCE, False)):
        x = np.where(t <= 2.0, t, 2.0 + ratio * (t - 2.0))  # speed 1 then `ratio`
        s = swim_summary(_result(t, np.column_stack([x, 0 * t, 0 * t])), T)
        assert s["settled"] is settled, ratio


def test_short_run_uses_whole_run_and_cannot_tell_settled():
    t = np.linspace(0.0, 0.5, 51)
    s = swim_summary(_result(t, np.column_stack([2 * t, 0 * t, 0 * t])), 3.0)
    assert s["mean_speed"] == pytest.approx(2.0, rel=1e-13) and s["speed_window"] == 0.5
    assert s["settled"] is None and math.isnan(s["speed_change"])
    assert any(line.startswith("settled") and line.endswith("n/a") for line in format_summary(s))


def test_peak_joint_moment_and_module():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 11)
    w = rng.uniform(-1, 1, (11, 4, 6))
    w[6, 2, 3:] = [3.0, -4.0, 12.0]  # |n| = 13 at t = 0.6, module 3; forces are not moments
    w[2, 0, :3] = 100.0
    s = swim_summary(_result(t, np.zeros((11, 3)), n=4, wrenches=w), 0.5)
    assert s["peak_joint_moment"] == pytest.approx(13.0, rel=1e-15)
    assert s["peak_joint_moment_module"] == 3 and s["peak_joint_moment_time"] == pytest.approx(0.6)


def test_format_summary_one_line_per_metric_with_units():
    t = np.linspace(0.0, 4.0, 401)
    s = swim_summary(_result(t, np.column_stack([-0.25 * t, 0 * t, 0 * t])), 1.0)
    lines = format_summary(s)
    assert "mean speed over the last period (displacement / T): 0.2500 m/s" in lines
    assert "heading in the x_w–y_w plane (from +x_w): 180.00 deg" in lines
    assert "settled (speed change < 0.1 %): yes" in lines
    assert all("\n" not in line for line in lines)


def test_bad_period():
    t = np.linspace(0.0, 1.0, 3)
    with pytest.raises(ValueError, match=r"^period: expected a finite number of seconds > 0, got 0"):
        swim_summary(_result(t, np.zeros((3, 3))), 0)


# --- motor metrics ---------------------------------------------------------------------------------

def _motor_result():
    """2 modules over [0, 2] s, dt = 0.01 s, with motor series whose metrics are known in closed form.

    module 1, motor 1: Γ = 3, q̇ = t − 1: P = 3(t − 1), net work 0, drawn ∫_1^2 3(t − 1) dt = 1.5 J.
    module 2, motor 2: Γ = 4 sin 2πt, q̇ = 0.5 sin 2πt: P = 2 sin² 2πt ≥ 0, ∫ = 2 J; RMS 4/√2.
    module 2, motor 3: a single spike Γ = −5 at t = 1.5 s with q̇ = 0 (no power): the overall peak.
    """
    t = np.linspace(0.0, 2.0, 201)
    g, qd = np.zeros((201, 2, 3)), np.zeros((201, 2, 3))
    g[:, 0, 0], qd[:, 0, 0] = 3.0, t - 1.0
    g[:, 1, 1], qd[:, 1, 1] = 4 * np.sin(2 * np.pi * t), 0.5 * np.sin(2 * np.pi * t)
    g[150, 1, 2] = -5.0
    return {**_result(t, np.zeros((201, 3)), n=2), "motor_torques": g, "motor_rates": qd}


def test_motor_metrics_known_answers():
    s = swim_summary(_motor_result(), 1.0)
    # trapezoid sums: exact for the piecewise-linear P (its kink t = 1 is a sample) and, to rounding, for
    # sin² over whole periods (100 samples per period)
    assert s["motor_energy_drawn"] == pytest.approx(3.5, rel=1e-13)
    assert s["motor_net_work"] == pytest.approx(2.0, rel=1e-13)
    # one shared supply: motor 1 of module 1 brakes while module 2 drives, so net ≤ shared ≤ drawn
    t = np.linspace(0.0, 2.0, 201)
    total = 3 * (t - 1) + 2 * np.sin(2 * np.pi * t) ** 2
    assert s["motor_energy_drawn_shared"] == pytest.approx(np.trapezoid(np.maximum(total, 0), t), rel=1e-14)
    assert 2.0 < s["motor_energy_drawn_shared"] < 3.5
    np.testing.assert_allclose(s["motor_work_module"], [0.0, 2.0], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(s["motor_peak_torque"], [[3, 0, 0], [0, 4, 5]], rtol=1e-15)
    np.testing.assert_allclose(s["motor_peak_torque_module"], [3, 5], rtol=1e-15)
    # RMS = √(∫ Γ² dt / 2 s): 3; 4/√2; the spike's trapezoid ∫ = 25 × 0.01 s, so √(0.25 / 2)
    np.testing.assert_allclose(s["motor_rms_torque"], [[3, 0, 0], [0, 4 / np.sqrt(2), np.sqrt(0.125)]], rtol=1e-13)
    np.testing.assert_allclose(s["motor_rms_torque_module"], [3, 4 / np.sqrt(2)], rtol=1e-13)
    np.testing.assert_allclose(s["motor_peak_speed"], [[1, 0, 0], [0, 0.5, 0]], rtol=1e-15)
    np.testing.assert_allclose(s["motor_peak_speed_module"], [1, 0.5], rtol=1e-15)
    assert (s["peak_motor_torque"], s["peak_motor_torque_module"], s["peak_motor_torque_motor"]) == (5.0, 2, 3)
    assert s["peak_motor_torque_time"] == pytest.approx(1.5, abs=1e-15)
    assert (s["peak_motor_speed"], s["peak_motor_speed_module"]) == (1.0, 1)


def test_motor_summary_lines_and_compact_table():
    s = swim_summary(_motor_result(), 1.0)
    lines = format_summary(s)
    assert "energy drawn by the motors ∫ Σ max(Γ q̇, 0) dt (trapezoid, no regeneration): 3.5 J" in lines
    assert "net motor work ∫ Σ Γ q̇ dt (trapezoid): 2 J" in lines
    assert "peak motor torque max |Γ|: 5 N m" in lines
    assert lines[-3] == "motors, all 2 modules; motors 1 / 2 / 3:"
    assert lines[-1] == "  module 2: peak |Γ| 0 / 4 / 5 N m, RMS Γ 0 / 2.83 / 0.354 N m, peak |q̇| 0.5 rad/s, work 2 J"
    top = motor_table(s, rows=1)  # only the module with the largest peak torque
    assert top[0].startswith("motors, the 1 of 2 modules with the largest peak |Γ|") and len(top) == 2
    assert top[1].startswith("  module 2:")


def test_no_motor_series_no_motor_metrics():
    t = np.linspace(0.0, 1.0, 11)
    s = swim_summary(_result(t, np.zeros((11, 3))), 0.5)
    assert not any(k.startswith(("motor", "peak_motor")) for k in s)
    assert motor_table(s) == []


def test_workspace_margin_series_is_per_sample_margin_subsampled():
    from eelsim.mechanism import module_geometries, workspace_margin

    geos = module_geometries(2)
    t = np.linspace(0.0, 0.9, 10)
    theta = np.zeros((10, 2, 3))
    theta[:, 0, 2] = 0.2 + t  # pure yaw: singular at ψ = π/2 (the parallelogram folds), docs/model.md §9.1
    theta[:, 1, 0] = -t  # roll (θ = 0 at t = 0: no failure found on the ray, margin = s_max = 10)
    ts, m = workspace_margin_series(geos, t, theta, max_points=4)
    np.testing.assert_array_equal(ts, t[[0, 3, 6, 9]])
    for row, i in zip(m, [0, 3, 6, 9], strict=True):
        np.testing.assert_array_equal(row, workspace_margin(geos, theta[i]))
    assert m[0, 1] == 10.0
    # the boundaries, reached 1e-3 short of the singular set (SINGULAR_TOL): |ψ| < π/2 and |θ| < π/4
    np.testing.assert_allclose(m[:, 0] * theta[[0, 3, 6, 9], 0, 2], np.pi / 2, rtol=2e-3)
    np.testing.assert_allclose(m[1:, 1] * t[[3, 6, 9]], np.pi / 4, rtol=2e-3)
    with pytest.raises(ValueError, match=r"theta: expected shape \(10, 2, 3\)"):
        workspace_margin_series(geos, t, theta[:, :1])


# --- 3-D metrics: attitude, depth, turn (docs/model.md §20) --------------------------------------

def _posed(t, p, roll, pitch, yaw):
    from scipy.spatial.transform import Rotation

    q = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_quat()  # scalar-last, Rz Ry Rx
    return {"time": t, "head_position": p, "head_orientation": q}


def test_head_angles_are_the_zyx_angles_and_yaw_is_unwrapped():
    # roll, pitch, yaw recovered from scipy's quaternions to 1e-12 rad; yaw 3.5 turns without a jump
    from eelsim.analysis.metrics import head_angles

    t = np.linspace(0.0, 10.0, 2001)
    roll, pitch, yaw = 2.5 * np.sin(t), 1.2 * np.sin(0.7 * t), 2.2 * t - 1.0
    ang = head_angles(_posed(t, np.zeros((t.size, 3)), roll, pitch, yaw)["head_orientation"])
    assert np.max(np.abs(ang - np.column_stack([roll, pitch, yaw]))) < 1e-12


def test_the_summary_counts_the_roll_turns_its_wrapped_range_hides():
    t = np.linspace(0.0, 10.0, 2001)
    s = swim_summary(_posed(t, np.zeros((t.size, 3)), 1.5 * t, 0 * t, 0 * t), 2.0)  # 15 rad: 2.39 turns
    np.testing.assert_allclose(s["head_roll_range"], [-np.pi, np.pi], atol=1e-2)  # wrapped: says little
    assert s["head_roll_turns"] == pytest.approx(15.0 / (2 * np.pi), rel=1e-12)


def test_attitude_ranges_and_rolled_over():
    t = np.linspace(0.0, 10.0, 2001)
    s = swim_summary(_posed(t, np.zeros((t.size, 3)), 1.4 * np.sin(t), 0.1 * np.cos(t), 0.3 + 0 * t), 2.0)
    np.testing.assert_allclose(s["head_roll_range"], [-1.4, 1.4], atol=1e-5)  # sampled extremes of sin
    np.testing.assert_allclose(s["head_pitch_range"], [-0.1, 0.1], atol=1e-6)
    np.testing.assert_allclose(s["head_yaw_range"], [0.3, 0.3], atol=1e-12)
    assert s["rolled_over"] is False and s["max_abs_roll"] == pytest.approx(1.4, abs=1e-5)
    s = swim_summary(_posed(t, np.zeros((t.size, 3)), 1.6 * np.sin(t), 0 * t, 0 * t), 2.0)
    assert s["rolled_over"] is True  # |roll| > 90° at some sample
    assert "rolled_over" not in swim_summary({"time": t, "head_position": np.zeros((t.size, 3))}, 2.0)


def test_depth_change_and_dive_rate_of_a_steady_dive_with_heave():
    # z = −0.1 t + 0.05 sin(2πt/T): Δz = z(10) − z(0) exactly; the period mean removes the heave, so the
    # dive rate is −0.1 m/s and the period-averaged change over the 4 periods between the first and last is −0.8 m
    # (trapezoid on 2001 samples of a whole-period sine: 1e-12)
    T, t = 2.0, np.linspace(0.0, 10.0, 2001)
    z = -0.1 * t + 0.05 * np.sin(2 * np.pi * t / T)
    s = swim_summary(_result(t, np.column_stack([-0.4 * t, 0 * t, z])), T)
    assert s["depth_change"] == pytest.approx(z[-1] - z[0], abs=1e-15)
    assert s["dive_rate"] == pytest.approx(-0.1, abs=1e-12)
    assert s["period_depth_change"] == pytest.approx(-0.8, abs=1e-12)
    short = swim_summary(_result(t[:300], np.column_stack([t[:300], 0 * t[:300], z[:300]])), T)
    assert short["dive_rate"] is None and short["depth_change"] == pytest.approx(z[299], abs=1e-15)


def test_turn_radius_of_a_circle_with_sway():
    # a head circling (R = 2.5 m, centre (1, −3)) clockwise with a radial sway at the gait period: the
    # per-phase fit finds the centre to 1e-9 m and the mean radius (R, the sway averages out) to 1e-9 m
    # (samples every T/64, on the fit's phases: no interpolation error)
    from eelsim.analysis.metrics import fit_turn

    T, W, R, c = 2.0, 0.15, 2.5, np.array([1.0, -3.0])
    t = np.linspace(0.0, 30.0, 961)
    r = R + 0.2 * np.sin(2 * np.pi * t / T)
    p = np.column_stack([c[0] + r * np.cos(-W * t), c[1] + r * np.sin(-W * t), 0 * t])
    fit = fit_turn(t, p, 24.0, 30.0, T)
    assert np.max(np.abs(fit["centre"] - c)) < 1e-9 and fit["direction"] == "clockwise"
    s = swim_summary(_result(t, p), T)
    assert s["turn_radius"] == pytest.approx(R, abs=1e-9) and s["turn_direction"] == "clockwise"
    assert s["turn_rate"] == pytest.approx(-W, abs=1e-9) and s["turn_window"] == 3 * T
    mirrored = swim_summary(_result(t, p * [1, -1, 1]), T)
    assert mirrored["turn_direction"] == "counterclockwise" and mirrored["turn_rate"] == pytest.approx(W, abs=1e-9)


def test_circle_fit_is_exact_and_straight_is_inf():
    from eelsim.analysis.metrics import fit_circle, fit_turn

    th = np.linspace(0.3, 1.0, 50)  # a short arc of a large circle: still exact (1e-9 relative)
    centre, radius = fit_circle([40.0, -7.0] + 123.0 * np.column_stack([np.cos(th), np.sin(th)]))
    assert np.max(np.abs(centre - [40.0, -7.0])) < 1e-7 and radius == pytest.approx(123.0, rel=1e-9)
    t = np.linspace(0.0, 12.0, 1201)
    line = np.column_stack([0.4 * t, 0.03 * np.sin(np.pi * t), 0 * t])  # straight with sway: inf, "straight"
    s = swim_summary(_result(t, line), 2.0)
    assert s["turn_radius"] == math.inf and s["turn_direction"] == "straight"
    # at 1 m/s on a circle of radius R the head turns 6 s / R over the 6 s window: straight below 0.01 rad
    arc = {R: fit_turn(t, np.column_stack([R * np.sin(t / R), R * (1 - np.cos(t / R)), 0 * t]), 6.0, 12.0, 2.0)
           for R in (400.0, 1000.0)}
    assert arc[400.0]["radius"] == pytest.approx(400.0, rel=1e-9) and arc[400.0]["direction"] == "counterclockwise"
    assert arc[1000.0]["radius"] == math.inf and arc[1000.0]["direction"] == "straight"
    short = swim_summary(_result(t[:500], line[:500]), 2.0)  # under 3 periods: no fit
    assert short["turn_radius"] is None and short["turn_direction"] is None and short["turn_rate"] is None


def test_format_summary_shows_3d_metrics_in_degrees():
    t = np.linspace(0.0, 10.0, 2001)
    lines = format_summary(swim_summary(_posed(t, np.zeros((t.size, 3)), 0.5 * np.sin(t), 0 * t, 0 * t), 2.0))
    assert any(line.startswith("head roll range") and "[-28.65, 28.65] deg" in line for line in lines)
    assert any(line.startswith("rolled over") and line.endswith("no") for line in lines)


def test_3d_metrics_reach_summary_json_as_valid_json():
    # summary.json is written by eelsim.io.atomic.json_text: the straight swim's inf radius and NaN centre
    # become null, the ranges lists, the flags booleans
    import json

    from eelsim.io.atomic import json_text

    t = np.linspace(0.0, 12.0, 1201)
    d = json.loads(json_text(swim_summary(_result(t, np.column_stack([-0.4 * t, 0 * t, 0 * t])), 2.0)))
    assert d["turn_radius"] is None and d["turn_centre"] == [None, None] and d["turn_direction"] == "straight"
    assert d["head_roll_range"] == [0.0, 0.0] and d["rolled_over"] is False and d["depth_change"] == 0.0


def test_motor_table_shows_rounding_as_zero():
    """A planar swim's roll-shaft motor carries ≈1e-31 N m of rounding: the table prints 0, as the figure
    leaves it out (analysis.metrics.ROUNDING); a small real torque (1e-9 of the peak) still prints."""
    s = swim_summary(_motor_result(), 1.0)
    s["motor_peak_torque"] = np.array([[3.0, 2e-31, 5e-9], [0.0, 4.0, 5.0]])
    s["motor_rms_torque"] = np.array([[3.0, 1e-31, 2e-9], [0.0, 2.83, 0.354]])
    line = motor_table(s)[1]
    assert line.startswith("  module 1: peak |Γ| 3 / 0 / 5e-09 N m, RMS Γ 3 / 0 / 2e-09 N m,"), line
