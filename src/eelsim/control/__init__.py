"""Layer 4, control: what drives a torque-driven swim (docs/control.md).

:class:`Controller` is the interface (``torques(t, state)`` → τ_Θ or Γ, with ``output = "joint" |
"motor"``, and optional internal dynamics); the built-ins are :class:`PD`, :class:`ComputedTorque`,
:class:`CPG` (Ijspeert's coupled oscillators) and :class:`Heading` (a PID on the head's mean yaw
that steers any of them through the turn offset). :class:`Actuators` holds the motors' torque and
speed limits and the passive modules; :class:`TurnBias` is a motion law with a ramped yaw bias;
:class:`MotorCommand` is motor torques that keep the τ_Θ they came from; :class:`HeldTorques` a
piecewise-constant command (random or learned torques, compiled).
Pass a controller to :func:`eelsim.simulate` instead of a gait.

Imports core, mechanism, robot and dynamics only.
"""

from .actuators import Actuators, Passive
from .base import OUTPUTS, Controller, ControlState, nose_heading
from .cpg import CPG, CPGDrive
from .heading import Heading, wrap_angle
from .held import HeldTorques
from .tracking import PD, ComputedTorque, MotorCommand, TurnBias

__all__ = ["Actuators", "ComputedTorque", "ControlState", "Controller", "CPG", "CPGDrive", "Heading",
           "HeldTorques", "MotorCommand", "nose_heading", "OUTPUTS", "Passive", "PD", "TurnBias", "wrap_angle"]
