"""The columns of a sweep's table: what one run is worth, from its result.

Every metric of a run, in SI units (docs/sweeps.md has the table):

* ``speed`` = |p(t_end) − p(t_end − T)| / T [m/s], as :func:`eelsim.swim_summary`'s mean speed;
  ``settled``: its change from the period before is < 0.1 % (False when the run is shorter than two
  periods);
* ``heading_drift`` [rad]: the turn of the swimming direction between the period before and the last
  period (wrapped to (−π, π]; 0 for a settled straight swim, whatever its direction);
* ``lateral_amplitude`` [m]: half the head's peak-to-peak sway across the heading over the last period;
* ``peak_joint_moment`` [N m]: max over time and modules of |n_k|;
* ``peak_motor_torque``, ``rms_motor_torque`` [N m]: max over the run of |Γ|, and the largest RMS of
  one motor over the run (a motor's thermal rating);
* ``net_motor_work`` = ∫ Σ Γ·q̇ dt and ``positive_motor_work`` = ∫ Σ max(Γ·q̇, 0) dt [J] over the last
  full period (the one of ``speed``), trapezoids over the recorded samples and, from t_end − T to the
  first sample, over the power interpolated linearly at t_end − T;
* ``cost_of_transport`` = positive_motor_work / (total mass × distance over that period) [J/(kg m)];
* ``min_workspace_margin``: the smallest amplitude scale at which a module leaves its workspace along
  the gait, capped at :data:`MARGIN_CAP` (≥ 1: the gait is feasible; the run fails below 1);
* ``wall_time`` [s]: the run's own time (a batched run: its share of the batch).

Motor columns are empty (NaN) for a robot without legs.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.metrics import swim_summary

__all__ = ["METRIC_COLUMNS", "MARGIN_CAP", "run_metrics", "workspace_margin", "failed_metrics"]

MARGIN_CAP = 2.0  # the margin search stops here: a gait that could double its amplitude is "≥ 2"
METRIC_COLUMNS = ("speed", "settled", "heading_drift", "lateral_amplitude", "peak_joint_moment", "peak_motor_torque",
                  "rms_motor_torque", "net_motor_work", "positive_motor_work", "cost_of_transport",
                  "min_workspace_margin", "wall_time")


def failed_metrics(margin=None) -> dict:
    """The metric columns of a failed run: all empty but the margin (when known)."""
    out = dict.fromkeys(METRIC_COLUMNS, None)
    out["min_workspace_margin"] = margin
    return out


def _window(t, period):
    """Index of the first sample of the last full period, the one before it, and the period's start."""
    t0 = max(t[-1] - period, t[0])
    i0 = int(np.searchsorted(t, t0 - 1e-9 * period))
    return i0, max(i0 - 1, 0), t0


def _integral(t, y, i0, t0):
    """∫ y dt from t0 to the end: trapezoids over the samples from i0, and over [t0, t_i0] with y
    interpolated linearly at t0 (so the window is a whole period whatever the record rate)."""
    tt, yy = t[i0:], y[i0:]
    if i0 > 0 and tt[0] > t0:
        w = (t0 - t[i0 - 1]) / (t[i0] - t[i0 - 1])
        tt, yy = np.concatenate([[t0], tt]), np.concatenate([[(1 - w) * y[i0 - 1] + w * y[i0]], yy])
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt))) if tt.size > 1 else 0.0


def _drift(p, t, period):
    """Turn of the displacement direction from the period before to the last one [rad]."""
    if t[-1] - t[0] < 2 * period - 1e-9 * period:
        return None
    d = [np.array([np.interp(t1, t, p[:, i]) - np.interp(t0, t, p[:, i]) for i in range(2)])
         for t0, t1 in ((t[-1] - 2 * period, t[-1] - period), (t[-1] - period, t[-1]))]
    if min(np.linalg.norm(x) for x in d) == 0:
        return None
    a = math.atan2(d[1][1], d[1][0]) - math.atan2(d[0][1], d[0][0])
    w = (a + math.pi) % (2 * math.pi) - math.pi  # in [−π, π)
    return float(math.pi if w == -math.pi else w)  # in (−π, π]


def run_metrics(result, model, period: float, margin: float | None, wall_time: float) -> dict:
    """The metric columns of one finished run (see the module docstring)."""
    t = np.asarray(result.time, dtype=float)
    p = np.asarray(result.head_position, dtype=float)
    # the kinematic and joint-moment metrics only (the per-motor tables are not columns)
    s = swim_summary({"time": t, "head_position": p, "wrenches": getattr(result, "wrenches", None)}, period)
    out = failed_metrics(margin)
    out.update(speed=s["mean_speed"], settled=bool(s["settled"]) if s["settled"] is not None else False,
               heading_drift=_drift(p, t, period), lateral_amplitude=s["lateral_amplitude"],
               peak_joint_moment=s.get("peak_joint_moment"), wall_time=float(wall_time))
    G, qd = getattr(result, "motor_torques", None), getattr(result, "motor_rates", None)
    if G is not None and qd is not None and np.size(G):
        G, qd = np.asarray(G, dtype=float), np.asarray(qd, dtype=float)
        i0, before, t0 = _window(t, period)
        P = np.einsum("nki,nki->nki", G[before:], qd[before:])  # each motor's power, from the sample before t0
        net = _integral(t[before:], P.sum(axis=(1, 2)), i0 - before, t0)
        pos = _integral(t[before:], np.maximum(P, 0).sum(axis=(1, 2)), i0 - before, t0)
        distance = float(np.linalg.norm(p[-1] - np.array([np.interp(t0, t, p[:, i]) for i in range(3)])))
        dur = float(t[-1] - t[0])
        rms = np.sqrt(np.sum(0.5 * (G[1:] ** 2 + G[:-1] ** 2) * np.diff(t)[:, None, None], axis=0) / dur) \
            if dur > 0 else np.abs(G[0])
        out.update(peak_motor_torque=float(np.max(np.abs(G))), rms_motor_torque=float(np.max(rms)),
                   net_motor_work=net, positive_motor_work=pos,
                   cost_of_transport=pos / (model.total_mass * distance) if distance > 0 else None)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def workspace_margin(model, gait, duration: float, *, t0: float = 0.0, search=None) -> float | None:
    """min over time and modules of the workspace margin along the gait, capped at :data:`MARGIN_CAP`.

    Sampled at the pre-check's step (:func:`eelsim.robot.gait_check.pre_check`: no module's pose moves
    more than 0.05 rad between samples); None for a model without legs.
    """
    from ..robot.gait_check import POSE_STEP, check_gait, pose_jump

    if not model.modules:
        return None
    step, jump = pose_jump(model, gait, duration, t0=t0)
    if jump > POSE_STEP and math.isfinite(jump):
        step = max(step * POSE_STEP / jump, duration / 200_000)
    report = check_gait(model, gait, duration, dt=min(step, duration), t0=t0, s_max=MARGIN_CAP, samples=11,
                        search=search)
    return float(min(report.max_amplitude_scale, MARGIN_CAP))
