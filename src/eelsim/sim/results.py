"""The time series of a swim (:class:`SimulationResult`), built by keyword by both backends."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from ..core.rotations import quat_to_matrix

__all__ = ["SimulationResult", "SERIES", "BatchResult"]


@dataclass
class SimulationResult:
    """Time series of a swim. N samples; n modules; body arrays have n+1 rows (row 0 = head).

    Attributes
    ----------
    time : (N,)                     [s]
    head_position : (N, 3)          world position of O_0 (nose tip) [m]
    head_orientation : (N, 4)       quaternion Σ_w ← Σ_0, scalar-last (x, y, z, w)
    head_twist : (N, 6)             [v_0; ω_0] in Σ_0
    head_acceleration : (N, 6)      classical [v̇_0; ω̇_0] in Σ_0 (as :func:`eelsim.inverse_dynamics`)
    theta, theta_dot, theta_ddot : (N, n, 3)  prescribed joint motion
    wrenches : (N, n, 6)            f_k at O_k in Σ_k
    fluid_wrenches : (N, n+1, 6)    f_ek (by body k on the fluid) at O_k in Σ_k
    body_twists : (N, n+1, 6)       ^kV_k in Σ_k
    body_positions : (N, n+1, 3)    world positions of O_k
    body_rotations : (N, n+1, 3, 3) world orientations R_wk
    motor_angles, motor_rates, motor_accelerations, motor_torques : (N, n, 3) or None
    joint_torques : (N, n, 3) or None    torque-driven: τ_Θ = ^kΩ^T n_k transmitted to the bodies
    commanded_torques, applied_torques : (N, n, 3) or None   torque-driven: the controller's output
                                    (τ_Θ or Γ, ``info["control_output"]``) before and after the
                                    actuators' limits and passive modules
    tracking_error : (N, n, 3) or None   Θ_ref − Θ when the controller tracks a reference
    controller_state : (N, m) or None    the controller's internal state (torque-driven)
    stop_torques : (N, n, 3) or None     torque-driven with joint stops: their τ_Θ (0 between the stops)
    stop_dissipation : (N,) or None      torque-driven with joint stops: the energy their dampers have
                                    dissipated since the start [J], integrated with the swim (a state)
    info : dict                     how it was computed: method, dt, backend, record_every,
                                    model_fingerprint, …
    extras : dict                   arrays stored beside the swim in a results file: the model's
                                    ``lengths``, ``semi_y``, ``semi_z``, ``nose_length`` and the gait
                                    check's ``workspace_time``, ``workspace_margin`` (when present)
    """

    time: np.ndarray
    head_position: np.ndarray
    head_orientation: np.ndarray
    head_twist: np.ndarray
    head_acceleration: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    wrenches: np.ndarray
    fluid_wrenches: np.ndarray
    body_twists: np.ndarray
    body_positions: np.ndarray
    body_rotations: np.ndarray
    motor_angles: np.ndarray | None = None
    motor_rates: np.ndarray | None = None
    motor_accelerations: np.ndarray | None = None
    motor_torques: np.ndarray | None = None
    joint_torques: np.ndarray | None = None
    commanded_torques: np.ndarray | None = None
    applied_torques: np.ndarray | None = None
    tracking_error: np.ndarray | None = None
    controller_state: np.ndarray | None = None
    stop_torques: np.ndarray | None = None
    stop_dissipation: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)

    @property
    def head_velocity_world(self) -> np.ndarray:
        """(N, 3) velocity of O_0 in Σ_w."""
        return np.einsum("nij,nj->ni", quat_to_matrix(self.head_orientation), self.head_twist[:, :3])

    @property
    def motor_power(self) -> np.ndarray | None:
        """(N, n, 3) mechanical power Γ·q̇ of every motor [W]."""
        if self.motor_torques is None:
            return None
        return self.motor_torques * self.motor_rates

    @property
    def final_state(self) -> np.ndarray:
        """(13,) [p_0, q_0, v, ω] at the last sample — for a torque-driven swim the whole state
        (13 + 6n + m + d,) [head, Θ, Θ̇, controller, the stops' dissipated energy] — : pass as ``initial_state``
        (with ``start_step`` = the steps done) to continue the run bit for bit."""
        head = [self.head_position[-1], self.head_orientation[-1], self.head_twist[-1]]
        if self.controller_state is None:
            return np.concatenate(head)
        tail = [] if self.stop_dissipation is None else [self.stop_dissipation[-1:]]
        return np.concatenate(head + [self.theta[-1].ravel(), self.theta_dot[-1].ravel(), self.controller_state[-1]]
                              + tail)

    def series(self) -> dict[str, np.ndarray]:
        """The time series by name (the fields of :data:`SERIES` that are not None)."""
        return {name: getattr(self, name) for name in SERIES if getattr(self, name) is not None}


SERIES = tuple(f.name for f in fields(SimulationResult) if f.name not in ("info", "extras"))
"""The names of the time-series fields, in order."""


@dataclass
class BatchResult:
    """Head trajectories of B swims sampled at the same N instants (member b = row b).

    Attributes
    ----------
    time : (N,)                   [s]
    head_position : (B, N, 3)     world position of O_0 [m]
    head_orientation : (B, N, 4)  quaternion Σ_w ← Σ_0, scalar-last (x, y, z, w)
    head_twist : (B, N, 6)        [v_0; ω_0] in Σ_0
    head_acceleration : (B, N, 6) classical [v̇_0; ω̇_0] in Σ_0
    failed : (B,) bool            members that failed (only with ``errors="nan"``): their samples
                                  from the failure on are NaN (all of them for a refused gait)
    reasons : tuple of B str | None  why each failed member failed (divergence or workspace), one line
    info : dict                   method, dt, backend, threads
    results : tuple of B SimulationResult  every field of each member's swim (``full=True`` only; else empty)
    """

    time: np.ndarray
    head_position: np.ndarray
    head_orientation: np.ndarray
    head_twist: np.ndarray
    head_acceleration: np.ndarray
    failed: np.ndarray
    reasons: tuple = ()
    info: dict = field(default_factory=dict)
    results: tuple = ()

    def __len__(self) -> int:
        return self.head_position.shape[0]

    @property
    def head_velocity_world(self) -> np.ndarray:
        """(B, N, 3) velocity of O_0 in Σ_w."""
        return np.einsum("bnij,bnj->bni", quat_to_matrix(self.head_orientation), self.head_twist[..., :3])

    @property
    def final_states(self) -> np.ndarray:
        """(B, 13) [p_0, q_0, v, ω] at the last sample (``initial_states`` to continue)."""
        return np.concatenate([self.head_position[:, -1], self.head_orientation[:, -1], self.head_twist[:, -1]], axis=1)
