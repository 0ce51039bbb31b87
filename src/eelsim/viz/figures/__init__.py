"""The figures of a swim, drawn on :class:`matplotlib.figure.Figure` objects with an Agg canvas, never
through ``pyplot`` (no global figure state, safe in threads and headless runs).

``common``: figures, heat maps, legends off the data, the head's attitude, the 3-D test; ``head``: the
head's path, velocity and attitude; ``modules``: per-module series; ``body``: snapshots and the body
surface shared by :mod:`eelsim.viz.animate` and :mod:`eelsim.viz.view`. :mod:`eelsim.viz.plots` draws
and writes them all (:func:`eelsim.viz.plots.save_figures`).
"""

from .body import BodyMesh, backbone, body_mesh, snapshot_figure
from .common import HEATMAP_MODULES, PLANAR_TOL, head_attitude, is_3d, legend_overlaps
from .head import attitude_figure, trajectory_figure, velocity_figure
from .modules import (
    control_figure,
    joint_angle_figure,
    joint_moment_figure,
    motor_power_figure,
    motor_torque_figure,
    workspace_margin_figure,
)

__all__ = ["BodyMesh", "backbone", "body_mesh", "snapshot_figure", "HEATMAP_MODULES", "PLANAR_TOL", "head_attitude",
           "is_3d", "legend_overlaps", "attitude_figure", "trajectory_figure", "velocity_figure", "control_figure",
           "joint_angle_figure", "joint_moment_figure", "motor_power_figure", "motor_torque_figure",
           "workspace_margin_figure"]
