"""Metrics of a torque-driven swim: tracking, torques against their limits, saturation, time on the joint stops
(docs/control.md §8)."""

from __future__ import annotations

import numpy as np

__all__ = ["control_summary", "saturated"]


def _get(result, name):
    return result.get(name) if isinstance(result, dict) else getattr(result, name, None)


def saturated(commanded, applied, actuators=None) -> np.ndarray:
    """(N, n, 3) bool: where a driven actuator's applied torque differs from its command (the passive
    modules, whose command is replaced by 0 on purpose, are never counted)."""
    cmd, app = np.asarray(commanded), np.asarray(applied)
    out = np.abs(cmd - app) > 1e-12 * max(float(np.max(np.abs(cmd))), 1e-300)
    if actuators is not None and actuators.passive is not None:
        out[:, actuators.passive.mask(cmd.shape[1])] = False
    return out


def control_summary(result, actuators=None, *, output: str | None = None) -> dict:
    """Tracking error, torques and saturation of a torque-driven swim, as a flat dict ({} for a prescribed one).

    Keys: control_output ("joint" | "motor"); max_tracking_error, rms_tracking_error [rad] (over the whole
    run; None without a reference); peak_commanded_torque, peak_applied_torque [N m]; torque_limit [N m]
    (max over axes, None when unlimited); saturated_fraction: the fraction of samples at which some
    driven actuator's applied torque differs from its command (passive modules excluded);
    saturated_fraction_motor (3,): the same per motor label (or joint axis). With joint stops
    (``stop_torques``): stop_time_module (n,) [s], the time each module spent past a stop (samples past one ×
    the sample spacing), stop_time [s] the largest of them and stop_time_module_max its module (1-based; 0 when
    no module touched a stop), and
    peak_stop_torque [N m].
    """
    if actuators is not None and not hasattr(actuators, "passive"):
        raise TypeError(f"actuators: expected the run's eelsim.control.Actuators or None, got "
                        f"{type(actuators).__name__} (control_summary needs no model)")
    cmd, app = _get(result, "commanded_torques"), _get(result, "applied_torques")
    if cmd is None or app is None:
        return {}
    if output is None:  # the result says what its commands are
        output = getattr(result, "info", {}).get("control_output")
    cmd, app = np.asarray(cmd), np.asarray(app)
    diff = saturated(cmd, app, actuators)
    out = {"control_output": output or "", "peak_commanded_torque": float(np.max(np.abs(cmd))),
           "peak_applied_torque": float(np.max(np.abs(app))),
           "saturated_fraction": float(diff.any(axis=(1, 2)).mean()) if diff.size else 0.0,
           "saturated_fraction_motor": diff.any(axis=1).mean(axis=0) if diff.size else np.zeros(3)}
    lim = None if actuators is None or actuators.torque_limit is None else float(np.max(actuators.torque_limit))
    out["torque_limit"] = lim
    stop = _get(result, "stop_torques")
    if stop is not None:
        t, on = np.asarray(_get(result, "time")), np.any(np.asarray(stop) != 0.0, axis=2)
        spacing = (t[-1] - t[0]) / (len(t) - 1) if len(t) > 1 else 0.0
        per = on.sum(axis=0) * spacing
        out.update(stop_time_module=per, stop_time=float(per.max()) if per.size else 0.0,
                   stop_time_module_max=int(np.argmax(per)) + 1 if per.size and per.max() > 0 else 0,
                   peak_stop_torque=float(np.max(np.abs(stop))) if np.size(stop) else 0.0)
    err = _get(result, "tracking_error")
    if err is not None:
        e = np.asarray(err)
        out["max_tracking_error"] = float(np.max(np.abs(e)))
        out["rms_tracking_error"] = float(np.sqrt(np.mean(e * e)))
    return out
