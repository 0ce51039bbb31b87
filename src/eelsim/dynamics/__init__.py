"""Layer 3, the reference dynamics: the recursive kinematics (2)–(8) and the three passes of
section IV.B and the forward dynamics (articulated bodies), readable beside the paper (docs/model.md §5–§8),
and the joint-space mass matrix (composite bodies, :mod:`eelsim.dynamics.mass_matrix`, docs/model.md §19; not
re-exported here, so that the name stays the module's).

Imports core, mechanism, fluid and robot only.
"""

from .forward import forward_dynamics
from .kinematics import BodyKinematics, body_poses, forward_kinematics
from .passes import head_acceleration, inverse_dynamics
from .results import ForwardDynamicsResult, InverseDynamicsResult

__all__ = ["BodyKinematics", "body_poses", "forward_dynamics", "forward_kinematics", "ForwardDynamicsResult",
           "head_acceleration", "inverse_dynamics", "InverseDynamicsResult"]
