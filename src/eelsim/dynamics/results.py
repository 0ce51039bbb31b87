"""The result of the inverse dynamics: named views of one flat buffer, as Pinocchio's ``Data``.

Both backends fill the same layout (:func:`result_layout`): the reference copies its arrays in,
the compiled path writes the buffer directly, so a result costs one allocation and its arrays are
made only when read. Fields, n modules, b = n+1 bodies, all at O_k in Σ_k:

==========================  ==========  ==================================================================
field                       shape       meaning
==========================  ==========  ==================================================================
body_accelerations          (b, 6)      ^kV̇_k, classical (absolute acceleration of O_k); row 0 = V̇_0
wrenches                    (n, 6)      f_k on body k by body k−1 (row k−1 = module k)
body_twists                 (b, 6)      ^kV_k = [v_k; ω_k]
fluid_wrenches              (b, 6)      full f_ek = J^a_k V̇_k + f'_ek, by body k on the fluid
fluid_velocity_wrenches     (b, 6)      f'_ek alone (drag and velocity terms of the fluid)
generalized_forces          (n, 3)      τ_Θk = ^kΩ^T ^kn_k, the force conjugate to Θ_k
R_child_parent, T, offsets, gamma, rel_omega, rel_omega_dot        the step-i quantities (:class:`BodyKinematics`)
motor_angles … motor_torques (n, 3)     q_k, q̇_k, q̈_k, Γ_k (None without legs or with ``motors=False``)
==========================  ==========  ==================================================================
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .kinematics import BodyKinematics

__all__ = ["InverseDynamicsResult", "RESULT_FIELDS", "MOTOR_FIELDS", "result_layout"]

# name → shape in symbols ("n" modules, "b" = n+1 bodies), in buffer order
RESULT_FIELDS: tuple[tuple[str, tuple], ...] = (
    ("body_accelerations", ("b", 6)), ("wrenches", ("n", 6)), ("body_twists", ("b", 6)),
    ("fluid_wrenches", ("b", 6)), ("fluid_velocity_wrenches", ("b", 6)), ("generalized_forces", ("n", 3)),
    ("R_child_parent", ("n", 3, 3)), ("T", ("n", 6, 6)), ("offsets", ("n", 3)), ("gamma", ("n", 6)),
    ("rel_omega", ("n", 3)), ("rel_omega_dot", ("n", 3)),
    ("motor_angles", ("n", 3)), ("motor_rates", ("n", 3)), ("motor_accelerations", ("n", 3)),
    ("motor_torques", ("n", 3)),
)
MOTOR_FIELDS = ("motor_angles", "motor_rates", "motor_accelerations", "motor_torques")


@lru_cache(maxsize=64)
def result_layout(n: int):
    """(fields, size): ``fields`` maps each name to (offset, shape) in a buffer of ``size`` float64."""
    out, o = {}, 0
    for name, sym in RESULT_FIELDS:
        shape = tuple({"n": n, "b": n + 1}.get(d, d) for d in sym)
        out[name] = (o, shape)
        o += int(np.prod(shape))
    return out, o


class InverseDynamicsResult:
    """Everything the three passes compute at one instant (see the module docstring for the fields).

    Also: ``head_acceleration`` (6,) = ``body_accelerations[0]``, the classical [v̇_0; ω̇_0] of eq.
    (26) in Σ_0; ``joint_moments`` (n, 3) = ``wrenches[:, 3:]``, ^kn_k; ``kinematics``, a
    :class:`BodyKinematics`; ``buffer``, the flat array every field is a view of.
    """

    __slots__ = ("buffer", "n_modules", "has_motors", "_views")

    def __init__(self, buffer: np.ndarray, n_modules: int, has_motors: bool):
        self.buffer, self.n_modules, self.has_motors = buffer, n_modules, has_motors
        self._views = {}

    @classmethod
    def from_arrays(cls, n_modules: int, **arrays) -> InverseDynamicsResult:
        """A result holding copies of ``arrays`` (every field of the layout; motor fields may be None)."""
        fields, size = result_layout(n_modules)
        buf = np.full(size, np.nan)
        has_motors = arrays.get("motor_torques") is not None
        for name, (o, shape) in fields.items():
            value = arrays[name]
            if value is not None:
                buf[o:o + int(np.prod(shape))] = np.asarray(value, dtype=float).reshape(-1)
        return cls(buf, n_modules, has_motors)

    def _view(self, name):
        v = self._views.get(name)
        if v is None:
            o, shape = result_layout(self.n_modules)[0][name]
            v = self._views[name] = self.buffer[o:o + int(np.prod(shape))].reshape(shape)
        return v

    @property
    def head_acceleration(self) -> np.ndarray:
        """(6,) ^0V̇_0 = [v̇_0; ω̇_0], classical (absolute acceleration of O_0), in Σ_0 (eq. 26)."""
        return self._view("body_accelerations")[0]

    @property
    def joint_moments(self) -> np.ndarray:
        """(n, 3) ^kn_k, the moment part of f_k (= ^ka_k^T ^kf_k)."""
        return self._view("wrenches")[:, 3:]

    @property
    def kinematics(self) -> BodyKinematics:
        """The step-i quantities (^kR_{k−1}, ^kT_{k−1}, offsets, twists, γ, w, ẇ)."""
        v = self._view
        return BodyKinematics(v("R_child_parent"), v("T"), v("offsets"), v("body_twists"), v("gamma"),
                              v("rel_omega"), v("rel_omega_dot"))

    def __repr__(self) -> str:
        legs = "with" if self.has_motors else "without"
        return f"InverseDynamicsResult(n_modules={self.n_modules}, {legs} motor terms)"


def _field(name):
    def get(self):
        if name in MOTOR_FIELDS and not self.has_motors:
            return None
        return self._view(name)
    return property(get, doc=f"``{name}``: see :mod:`eelsim.dynamics.results`.")


for _name, _ in RESULT_FIELDS:
    setattr(InverseDynamicsResult, _name, _field(_name))
