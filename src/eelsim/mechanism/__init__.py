"""Layer 1, the parallel modules: leg geometry, the inverse geometric and kinematic models, the motor
torques, and the workspace of a module along a gait (paper appendix; docs/model.md §8, §9).

Imports only :mod:`eelsim.core` and :mod:`eelsim.errors`.
"""

from .geometry import SINGULAR_TOL, GeometryArrays, ModuleGeometry, geometry_arrays, module_geometries
from .legs import (
    MotorMotion,
    inverse_jacobian,
    module_jacobian,
    motor_accelerations,
    motor_angles,
    motor_motion,
    motor_rates,
    motor_torques,
)
from .workspace import workspace_margin

__all__ = ["SINGULAR_TOL", "GeometryArrays", "ModuleGeometry", "geometry_arrays", "module_geometries", "MotorMotion",
           "inverse_jacobian", "module_jacobian", "motor_accelerations", "motor_angles", "motor_motion",
           "motor_rates", "motor_torques", "workspace_margin"]
