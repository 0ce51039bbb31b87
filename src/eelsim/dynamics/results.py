"""The result of the inverse dynamics: named views of one flat buffer, as Pinocchio's ``Data``.

Both backends fill the same layout (:func:`result_layout`): the buffer holds four groups of rows,
by the shape of a row — (·, 6), (·, 3), (·, 3, 3), (·, 6, 6) — and every field is a block of rows
of one group, so a view is a slice along the first axis. The reference copies its arrays in, the
compiled path writes the buffer directly; a result costs one allocation and its arrays are made
only when read. Fields, n modules, b = n+1 bodies, all at O_k in Σ_k:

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

__all__ = ["InverseDynamicsResult", "ForwardDynamicsResult", "FORWARD_FIELDS", "forward_layout", "RESULT_FIELDS",
           "MOTOR_FIELDS", "GROUPS", "result_layout", "buffer_size", "groups"]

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


GROUPS = ((6,), (3,), (3, 3), (6, 6))  # the row shapes of the four buffers


@lru_cache(maxsize=64)
def result_layout(n: int):
    """(fields, rows): ``fields`` maps each name to (group, first row, rows), group an index into
    :data:`GROUPS`; ``rows`` (4,) is the length of each buffer."""
    out, rows = {}, [0, 0, 0, 0]
    for name, sym in RESULT_FIELDS:
        g = GROUPS.index(tuple(sym[1:]))
        count = {"n": n, "b": n + 1}[sym[0]]
        out[name] = (g, rows[g], count)
        rows[g] += count
    return out, tuple(rows)


def buffer_size(rows) -> int:
    """Float64 entries of a flat buffer holding groups of ``rows`` (4,) rows."""
    return sum(r * int(np.prod(shape)) for r, shape in zip(rows, GROUPS, strict=True))


def groups(buffer, rows) -> tuple:
    """The four group arrays, (rows[g],) + GROUPS[g], viewing the flat ``buffer`` one after the other."""
    out, o = [], 0
    for r, shape in zip(rows, GROUPS, strict=True):
        size = r * int(np.prod(shape))
        out.append(buffer[o:o + size].reshape((r,) + shape))
        o += size
    return tuple(out)


class _JointViews:
    """The properties both results derive from their views (``_view(name)``)."""

    __slots__ = ()

    @property
    def head_acceleration(self) -> np.ndarray:
        """(6,) ^0V̇_0 = [v̇_0; ω̇_0], classical (absolute acceleration of O_0), in Σ_0 (eq. 26)."""
        return self._view("body_accelerations")[0]

    @property
    def joint_moments(self) -> np.ndarray:
        """(n, 3) ^kn_k, the moment part of f_k (= ^ka_k^T ^kf_k)."""
        return self._view("wrenches")[:, 3:]


class InverseDynamicsResult(_JointViews):
    """Everything the three passes compute at one instant (see the module docstring for the fields).

    Also: ``head_acceleration`` (6,) = ``body_accelerations[0]``, the classical [v̇_0; ω̇_0] of eq.
    (26) in Σ_0; ``joint_moments`` (n, 3) = ``wrenches[:, 3:]``, ^kn_k; ``kinematics``, a
    :class:`BodyKinematics`; ``buffers``, the four arrays every field is a view of; ``backend``,
    which computed it.
    """

    __slots__ = ("buffer", "rows", "n_modules", "has_motors", "backend", "_views")

    def __init__(self, buffer: np.ndarray, n_modules: int, has_motors: bool, backend: str, rows=None):
        """``buffer``: the flat float64 array; ``rows`` (4,): its rows per group (default: the result's
        own; the compiled path's work buffer has scratch rows after each group's result rows)."""
        self.buffer, self.n_modules, self.has_motors, self.backend = buffer, n_modules, has_motors, backend
        self.rows = result_layout(n_modules)[1] if rows is None else rows
        self._views = {}

    @classmethod
    def from_arrays(cls, n_modules: int, backend: str = "reference", **arrays) -> InverseDynamicsResult:
        """A result holding copies of ``arrays`` (every field of the layout; motor fields may be None)."""
        fields, rows = result_layout(n_modules)
        res = cls(np.empty(buffer_size(rows)), n_modules, arrays.get("motor_torques") is not None, backend)
        for name, (g, start, count) in fields.items():
            value = arrays[name]
            res._group(g)[start:start + count] = np.nan if value is None else value
        return res

    def _group(self, g):
        key = ("group", g)
        v = self._views.get(key)
        if v is None:
            v = self._views[key] = groups(self.buffer, self.rows)[g]
        return v

    def _view(self, name):
        v = self._views.get(name)
        if v is None:
            g, start, count = result_layout(self.n_modules)[0][name]
            v = self._views[name] = self._group(g)[start:start + count]
        return v

    @property
    def kinematics(self) -> BodyKinematics:
        """The step-i quantities (^kR_{k−1}, ^kT_{k−1}, offsets, twists, γ, w, ẇ)."""
        v = self._view
        return BodyKinematics(v("R_child_parent"), v("T"), v("offsets"), v("body_twists"), v("gamma"),
                              v("rel_omega"), v("rel_omega_dot"))

    def __repr__(self) -> str:
        legs = "with" if self.has_motors else "without"
        return f"InverseDynamicsResult(n_modules={self.n_modules}, {legs} motor terms, backend={self.backend!r})"


def _field(name):
    def get(self):
        if name in MOTOR_FIELDS and not self.has_motors:
            return None
        return self._view(name)
    return property(get, doc=f"``{name}``: see :mod:`eelsim.dynamics.results`.")


for _name, _ in RESULT_FIELDS:
    setattr(InverseDynamicsResult, _name, _field(_name))


# the forward dynamics' fields in its flat buffer: (name, columns, extra rows) — n (+ extra) rows each
FORWARD_FIELDS: tuple[tuple[str, int, int], ...] = (
    ("theta_ddot", 3, 0), ("body_accelerations", 6, 1), ("wrenches", 6, 0), ("motor_angles", 3, 0),
    ("motor_rates", 3, 0), ("motor_accelerations", 3, 0), ("body_twists", 6, 1), ("fluid_wrenches", 6, 1),
    ("generalized_forces", 3, 0))
_FORWARD_MOTOR = ("motor_angles", "motor_rates", "motor_accelerations")


@lru_cache(maxsize=64)
def forward_layout(n: int):
    """name → (start, rows, columns) in the flat buffer of n modules, and its size (39 n + 18)."""
    out, o = {}, 0
    for name, c, e in FORWARD_FIELDS:
        out[name] = (o, n + e, c)
        o += c * (n + e)
    return out, o


class ForwardDynamicsResult(_JointViews):
    """The forward dynamics at one instant (:func:`eelsim.forward_dynamics`); n modules, b = n+1 bodies.

    Fields (views of one flat buffer, made when read; both backends fill the same layout,
    :data:`FORWARD_FIELDS`):

    head_acceleration : (6,)     classical [v̇_0; ω̇_0] in Σ_0 (as :class:`InverseDynamicsResult`).
    theta_ddot : (n, 3)          Θ̈_k.
    wrenches : (n, 6)            f_k on body k by body k−1, at O_k in Σ_k; joint_moments (n, 3) = its [:, 3:].
    body_accelerations : (b, 6)  ^kV̇_k, classical; body_twists (b, 6) ^kV_k.
    fluid_wrenches : (b, 6)      f_ek = J^a_k V̇_k + f'_ek, by body k on the fluid.
    generalized_forces : (n, 3)  τ_Θk = ^kΩ^T ^kn_k transmitted to the bodies (equal to ``tau`` without
                                 rotors; with them, the motors' share less M_r Θ̈ + b_r).
    joint_torques, motor_torques : (n, 3) or None   the τ_Θ or Γ applied (as given).
    motor_angles, motor_rates, motor_accelerations : (n, 3) or None   q, q̇, q̈ with ``motor_torques``.
    """

    __slots__ = ("buffer", "n_modules", "joint_torques", "motor_torques", "backend", "_views")

    def __init__(self, buffer, n_modules, joint_torques=None, motor_torques=None, backend="reference"):
        self.buffer, self.n_modules, self.backend = buffer, n_modules, backend
        self.joint_torques, self.motor_torques = joint_torques, motor_torques
        self._views = {}

    @classmethod
    def from_arrays(cls, n_modules, *, joint_torques=None, motor_torques=None, backend="reference", **arrays):
        fields, size = forward_layout(n_modules)
        buf = np.empty(size)
        for name, (o, r, c) in fields.items():
            v = arrays.get(name)
            buf[o:o + r * c] = np.nan if v is None else np.ravel(v)
        return cls(buf, n_modules, joint_torques, motor_torques, backend)

    def _view(self, name):
        v = self._views.get(name)
        if v is None:
            o, r, c = forward_layout(self.n_modules)[0][name]
            v = self._views[name] = self.buffer[o:o + r * c].reshape(r, c)
        return v

    def __repr__(self) -> str:
        how = "motor torques" if self.motor_torques is not None else "joint torques"
        return f"ForwardDynamicsResult(n_modules={self.n_modules}, {how}, backend={self.backend!r})"


def _forward_field(name):
    def get(self):
        if name in _FORWARD_MOTOR and self.motor_torques is None:
            return None
        return self._view(name)
    return property(get, doc=f"``{name}``: see :class:`ForwardDynamicsResult`.")


for _name, _, _ in FORWARD_FIELDS:
    setattr(ForwardDynamicsResult, _name, _forward_field(_name))
