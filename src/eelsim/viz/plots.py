"""Figures of a swim: the paper's Fig. 5 and Fig. 6, joint angles, joint moments, body snapshots,
with the legs modelled the motor torques, the motor power and the workspace margin of each module,
and for a 3-D run a side view beside the top view and the head's roll, pitch and yaw.

The figures themselves are drawn by :mod:`eelsim.viz.figures` (on Agg figures, never through
``pyplot``); this module names them, draws those whose data are present and writes them.
"""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io.atomic import write_atomic
from ..io.results import result_arrays
from .figures import is_3d
from .figures.body import snapshot_figure
from .figures.head import attitude_figure, trajectory_figure, velocity_figure
from .figures.modules import (
    control_figure,
    joint_angle_figure,
    joint_moment_figure,
    motor_power_figure,
    motor_torque_figure,
    workspace_margin_figure,
)

__all__ = ["save_figures", "FIGURES", "trajectory_figure", "velocity_figure", "attitude_figure", "joint_angle_figure",
           "joint_moment_figure", "snapshot_figure", "motor_torque_figure", "motor_power_figure",
           "workspace_margin_figure", "control_figure", "comparison_figure", "MARGIN_POINTS"]

MARGIN_POINTS = 400  # samples of the recorded Θ at most in workspace_margin.png when it is computed here


# file name → (function, needed keys)
FIGURES = {
    "head_trajectory.png": (trajectory_figure, ("head_position",)),
    "head_velocity.png": (velocity_figure, ("head_orientation", "head_twist")),
    "head_attitude.png": (attitude_figure, ("head_orientation",)),  # 3-D runs only
    "joint_angles.png": (joint_angle_figure, ("theta",)),
    "joint_moments.png": (joint_moment_figure, ("wrenches",)),
    "motor_torques.png": (motor_torque_figure, ("motor_torques",)),
    "motor_power.png": (motor_power_figure, ("motor_torques", "motor_rates")),
    "workspace_margin.png": (workspace_margin_figure, ("workspace_time", "workspace_margin")),
    "snapshots.png": (snapshot_figure, ("body_positions", "body_rotations")),
    "control.png": (control_figure, ("commanded_torques", "applied_torques")),
}


def save_figures(result, directory, *, model=None, workspace=None, snapshots: int = 6, dpi: int = 120,
                 limits=None, control_output: str | None = None) -> list[Path]:
    """Draw every figure whose data is present and write them as PNG into ``directory``.

    Parameters
    ----------
    result : SimulationResult (in memory or from :func:`eelsim.io.load_results`), or the dict of
        :func:`eelsim.io.load_arrays`.
    directory : path  created if missing; files are written atomically, all or none.
    model : EelModel, optional  gives the tail length for the snapshots of a SimulationResult, and
        the leg geometry for workspace_margin.png when neither ``workspace`` nor the result has the
        margins (then computed from the recorded Θ, at most :data:`MARGIN_POINTS` samples).
    workspace : GaitWorkspaceReport, optional  margins of a gait check (:func:`eelsim.check_gait`).
    snapshots : int  number of body outlines in snapshots.png (0: no snapshot figure).
    dpi : int
    limits : eelsim.control.Actuators, optional  the torque limit and passive modules of control.png
        (torque-driven runs); control_output: "motor" or "joint", what the torques there are.

    Returns
    -------
    list of Path  the files written.
    """
    d = result_arrays(result, model, workspace=workspace)
    if limits is not None and limits.torque_limit is not None:
        d["_torque_limit"] = float(np.max(limits.torque_limit))
    info = {} if isinstance(result, dict) else result.info
    d["_output"], d["_actuators"] = control_output or info.get("control_output"), limits
    if "workspace_margin" in d:
        step = np.diff(d["workspace_time"])
        d = {**d, "_workspace_note": f"sampled every {np.median(step):.3g} s" if step.size else "1 sample"}
    elif getattr(model, "modules", ()) and "theta" in d:
        from ..analysis.metrics import workspace_margin_series

        t, m = workspace_margin_series(model.modules, d["time"], d["theta"], max_points=MARGIN_POINTS)
        note = f"{t.size} of {d['time'].size} samples" if t.size < d["time"].size else f"{t.size} samples"
        d = {**d, "workspace_time": t, "workspace_margin": m, "_workspace_note": note}
    images = {}
    for name, (draw, needs) in FIGURES.items():
        if any(d.get(k) is None for k in needs) or (name == "snapshots.png" and snapshots < 1):
            continue
        if name == "head_attitude.png" and not is_3d(d):  # a planar run's roll and pitch are 0
            continue
        fig = draw(d, snapshots) if name == "snapshots.png" else draw(d)
        buf = _io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        images[name] = buf.getvalue()
    written = write_atomic(directory, {name: (lambda fh, b=data: fh.write(b)) for name, data in images.items()})
    return list(written.values())


def comparison_figure(comp) -> Figure:
    """One figure of a fluid comparison (:func:`eelsim.analysis.studies.compare_fluids`): speed per
    period, mean motor and drag power per period, head paths."""
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for name, s in comp.series.items():
        (line,) = ax1.plot(s["period_end"], s["period_speed"], "o-", ms=3, label=name)
        ax2.plot(s["period_end"], s["period_motor_power"], "o-", ms=3, color=line.get_color(), label=f"{name}: motors")
        ax2.plot(s["period_end"], s["period_drag_power"], "--", color=line.get_color(), label=f"{name}: drag")
        ax3.plot(s["head_xy"][:, 0], s["head_xy"][:, 1], color=line.get_color(), label=name)
    ax1.set(xlabel="end of period [s]", ylabel="centre-of-mass speed over the period [m/s]", title="speed per period")
    ax2.axhline(0.0, color="0.5", lw=0.8)
    ax2.set(xlabel="end of period [s]", ylabel="mean power over the period [W]",
            title="motor power and drag dissipation")
    ax3.set(xlabel="x_w [m]", ylabel="y_w [m]", title="nose path (swims towards −x_w)")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=7, ncol=2, loc="best")
    return fig
