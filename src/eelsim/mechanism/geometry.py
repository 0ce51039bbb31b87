"""Geometry and motor parameters of a parallel module, and their array form (docs/model.md §9.1).

Each module k is equivalent to a spherical joint at O_k with pose Θ_k = [θ, φ, ψ] (roll, pitch,
yaw), ^{k−1}R_k = Rx(θ) Ry(φ) Rz(ψ). Legs 1 and 2 are cranks turning about axes parallel to
z_{k−1} through the pivots A_i, joined to the platform points C_i by rods of length L; leg 3 is a
roll shaft along x_{k−1}, so q_3 = θ. Every vector has its origin at O_k; base quantities are
projected in Σ_{k−1}, platform quantities in Σ_k.

Opposition mounting (paper §II, "each structure is connected in opposition"). A module with
``opposed=True`` is the same mechanism turned by π about x_{k−1}: its own base and platform frames
are Σ'_{k−1} = Σ_{k−1} Rx(π) and Σ'_k = Σ_k Rx(π), and the geometry fields are given in those
frames. With S = Rx(π) = diag(1, −1, −1) the mechanism sees the pose S R S, i.e. Θ' = SΘ =
(θ, −φ, −ψ), and vectors w' = S w, n' = S n. Motors are labelled in the robot frames: motor 1
is the one on the z_{k−1} < 0 side, which is leg 2 of the turned mechanism. With the swap
P = [[0,1,0],[1,0,0],[0,0,1]] this gives, for any Θ, Θ̇, Θ̈ and moment ^kn_k:

    q_opp(Θ)      = P q(SΘ)                       = [q2(SΘ), q1(SΘ), θ]
    q̇_opp, q̈_opp = P q̇(SΘ, SΘ̇),  P q̈(SΘ, SΘ̇, SΘ̈)
    J⁻¹_opp(Θ)    = P J⁻¹(SΘ) S                   (^{k−1}w_k → q̇, robot frames)
    Γ_opp(Θ, n)   = P Γ(SΘ, S n)                  (same virtual-power relation)

Motor angles of turned motors are measured about their own axis −z_{k−1}. Rotor inertia and
friction entries are indexed by the robot-frame motor label. The Θ dynamics are unchanged. A plain
"swap the labels, flip the torque signs" (Γ_opp ≈ −P Γ(Θ, n)) holds only to first order about home
(and exactly for planar poses); at |Θ| ≈ 0.3 rad it is off by O(1) (docs/model.md §9.1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..core import limits as lim
from ..core.validation import real_number

__all__ = ["ModuleGeometry", "GeometryLike", "module_geometries", "GeometryArrays", "geometry_arrays",
           "SINGULAR_TOL", "LEG_SIGNS"]

SINGULAR_TOL = 1e-3  # |cos φ| and |u_i·B_i'|/(L c) below this are singular (docs/model.md §9.3)
DEFAULT_ROD_LENGTH = 0.06  # [m] L_k (docs/model.md §12); results do not depend on it


def frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only: module constants and cached arrays are shared by every caller."""
    a.setflags(write=False)
    return a


LEG_SIGNS = frozen(np.array([1.0, -1.0]))  # e_i of the appendix, legs 1 and 2


# motor parameter → (its plausibility bound, unit, reason): eelsim.core.limits
_MOTOR_BOUNDS = {"rotor_inertia": (lim.MAX_ROTOR_INERTIA, "kg m²", lim.REASONS["rotor_inertia"]),
                 "viscous_friction": (lim.MAX_FRICTION, "N m s", lim.REASONS["friction"]),
                 "coulomb_friction": (lim.MAX_FRICTION, "N m", lim.REASONS["friction"])}


def _vec3(name, value, *, nonneg=False):
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    if nonneg and a.ndim == 0:
        a = np.full(3, float(a))
    high, unit, why = _MOTOR_BOUNDS[name] if nonneg else (lim.MAX_LENGTH, "m", lim.REASONS["length"])
    if a.shape != (3,) or not np.all(np.isfinite(a)) or (nonneg and np.any(a < 0)) or np.any(np.abs(a) > high):
        allowed = f"3 finite values in [0, {high:g}] {unit} (or a scalar)" if nonneg else \
            f"a finite 3-vector, each coordinate within ±{high:g} m"
        reason = f" ({why})" if a.shape == (3,) and np.all(np.isfinite(a)) and np.any(np.abs(a) > high) else ""
        raise ValueError(f"ModuleGeometry.{name}: expected {allowed}{reason}, got {value!r}")
    return tuple(float(x) for x in a)


def _length(name, value):
    return real_number(f"ModuleGeometry.{name}", value, low=0.0, strict=True, high=lim.MAX_LENGTH, unit="m",
                       why=lim.REASONS["length"])


@dataclass(frozen=True)
class ModuleGeometry:
    """Geometry and motor parameters of one parallel module (docs/model.md §9.1).

    Parameters
    ----------
    rod_length : float
        L = ‖B_iC_i‖ [m], default 0.06. The fields left as None default to the proportions of
        docs/model.md §9.1 with r = L/√2.
    crank_length : float, optional
        c = ‖A_iB_i‖ [m], default r.
    pivot1, pivot2 : (3,), optional
        Motor pivots A_1 = (−L, 0, −r), A_2 = (−L, 0, r), in Σ_{k−1}, origin O_k.
    platform_point1, platform_point2 : (3,), optional
        ^kP_C1 = (0, r, −r), ^kP_C2 = (0, r, r), in Σ_k, origin O_k.
    rotor_inertia, viscous_friction, coulomb_friction : (3,) or float
        Diagonals of I_a, F_v, F_s (kg m², N m s, N m), default 0, by motor label.
    opposed : bool
        Mounted in opposition (turned by π about x_{k−1}); see the module docstring.

    Attributes
    ----------
    branch : (2,)
        Derived: σ_i = ±1 per leg, the assembly mode (root of the loop equation) containing home.

    Cranks: B_1 = A_1 + c(−sin q1, cos q1, 0), B_2 = A_2 + c(sin q2, cos q2, 0). Motor angles
    are zero at home (Θ = 0), so the geometry must close there, ‖B_i(0) − ^kP_Ci‖ = L
    (tolerance 1e-9 L), and home must not be singular; otherwise ValueError.
    """

    rod_length: float = DEFAULT_ROD_LENGTH
    crank_length: float | None = None
    pivot1: tuple | None = None
    pivot2: tuple | None = None
    platform_point1: tuple | None = None
    platform_point2: tuple | None = None
    rotor_inertia: tuple = (0.0, 0.0, 0.0)
    viscous_friction: tuple = (0.0, 0.0, 0.0)
    coulomb_friction: tuple = (0.0, 0.0, 0.0)
    opposed: bool = False
    branch: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        L = _length("rod_length", self.rod_length)
        r = L / np.sqrt(2.0)
        put("rod_length", L)
        put("crank_length", float(r) if self.crank_length is None else _length("crank_length", self.crank_length))
        defaults = {"pivot1": (-L, 0.0, -r), "pivot2": (-L, 0.0, r),
                    "platform_point1": (0.0, r, -r), "platform_point2": (0.0, r, r)}
        for name, default in defaults.items():
            value = getattr(self, name)
            put(name, _vec3(name, default if value is None else value))
        for name in ("rotor_inertia", "viscous_friction", "coulomb_friction"):
            put(name, _vec3(name, getattr(self, name), nonneg=True))
        if not isinstance(self.opposed, (bool, np.bool_)):
            raise TypeError(f"ModuleGeometry.opposed: expected a bool, got {self.opposed!r}")
        put("opposed", bool(self.opposed))
        # home closure and assembly mode: q = 0 must solve each leg at Θ = 0
        c = self.crank_length
        branch = []
        for i, (A, C) in enumerate([(self.pivot1, self.platform_point1), (self.pivot2, self.platform_point2)]):
            u = np.array(A) + c * np.array([0.0, 1.0, 0.0]) - np.array(C)
            if abs(np.linalg.norm(u) - L) > 1e-9 * L:
                raise ValueError(
                    f"ModuleGeometry: leg {i + 1} does not close at home: ‖B_{i + 1}(0) − C_{i + 1}‖ = "
                    f"{np.linalg.norm(u):.9g} m, rod_length = {L:.9g} m; motor angles are 0 at Θ = 0, "
                    f"so pick platform_point{i + 1} = pivot{i + 1} + crank·y + L·x (or any point at distance L)")
            ub = c * (-LEG_SIGNS[i] * u[0])  # u·B'(0), B'(0) = c(−e_i, 0, 0)
            if abs(ub) < SINGULAR_TOL * L * c:
                raise ValueError(f"ModuleGeometry: leg {i + 1} is singular at home (u·B' = {ub:.3g}); "
                                 "the rod must not be perpendicular to the crank's motion")
            branch.append(-1.0 if ub > 0 else 1.0)
        put("branch", tuple(branch))


GeometryLike = ModuleGeometry | Sequence[ModuleGeometry]  # one per module, or one for all


def module_geometries(n: int, rod_length=DEFAULT_ROD_LENGTH, *, alternate_opposition: bool = False, **fields):
    """n ModuleGeometry with default proportions; ``rod_length`` scalar or (n,).

    With ``alternate_opposition`` the even modules (k = 2, 4, ...) are opposed, as in the paper's
    robot where each module is turned by π relative to the previous one. Other keyword fields
    are passed to every module.
    """
    L = np.broadcast_to(np.asarray(rod_length, dtype=float), (int(n),))
    return tuple(ModuleGeometry(rod_length=float(L[k]), opposed=alternate_opposition and k % 2 == 1, **fields)
                 for k in range(int(n)))


@dataclass(frozen=True, eq=False)
class GeometryArrays:
    """The geometry of n modules as read-only arrays, row k−1 = module k (what the formulas use).

    L, c : (n,)            rod and crank lengths [m].
    A, Pk : (n, 2, 3)      pivots A_i (Σ_{k−1}) and platform points ^kP_Ci (Σ_k), origin O_k.
    Ia, Fv, Fs : (n, 3)    rotor inertia, viscous and Coulomb friction by motor label.
    opp : (n,) bool        opposed mounting.
    sigma : (n, 2)         assembly mode σ_i of each leg.
    """

    L: np.ndarray
    c: np.ndarray
    A: np.ndarray
    Pk: np.ndarray
    Ia: np.ndarray
    Fv: np.ndarray
    Fs: np.ndarray
    opp: np.ndarray
    sigma: np.ndarray

    def take(self, idx) -> GeometryArrays:
        """The rows ``idx`` (e.g. one row per ray of a workspace search)."""
        return GeometryArrays(**{k: getattr(self, k)[idx] for k in self.__dataclass_fields__})

    def __len__(self) -> int:
        return len(self.L)


def geometry_arrays(geometry: GeometryLike, n: int) -> GeometryArrays:
    """:class:`GeometryArrays` of ``geometry`` (one ModuleGeometry for all n modules, or n of them)."""
    geos = (geometry,) * n if isinstance(geometry, ModuleGeometry) else tuple(geometry)
    if len(geos) != n:
        raise ValueError(f"geometry: expected 1 or {n} ModuleGeometry (one per module), got {len(geos)}")
    if not all(isinstance(g, ModuleGeometry) for g in geos):
        raise TypeError("geometry: expected ModuleGeometry objects; build them with module_geometries(n)")
    return _stack(geos)


@lru_cache(maxsize=32)
def _stack(geos) -> GeometryArrays:
    # cached: a model passes the same immutable geometries at every step, so the arrays are shared
    def col(f, dtype=float):
        return frozen(np.array([f(g) for g in geos], dtype=dtype))

    return GeometryArrays(
        L=col(lambda g: g.rod_length), c=col(lambda g: g.crank_length),
        A=col(lambda g: (g.pivot1, g.pivot2)), Pk=col(lambda g: (g.platform_point1, g.platform_point2)),
        Ia=col(lambda g: g.rotor_inertia), Fv=col(lambda g: g.viscous_friction), Fs=col(lambda g: g.coulomb_friction),
        opp=col(lambda g: g.opposed, bool), sigma=col(lambda g: g.branch))
