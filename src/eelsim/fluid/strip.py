"""The strip models: per-slice drag and added mass of section V, integrated over each body.

Three models share the strip coefficients of section VI, the drag (31)–(32) and J^a_k; they differ
in the velocity term of the reactive (added-mass) wrench only (derivations: docs/fluid_models.md):

* :class:`Morison` (the paper's): slice force m_a A(s), A the absolute acceleration; β_amk of
  eq. (40). Not energy-consistent.
* :class:`Kirchhoff`: each slice's force and moment are the rate of change of the impulse of its
  2-D cross-flow; per body, the Kirchhoff wrench of J^a_k. Conserves body + fluid energy and
  impulse when drag is off.
* :class:`Lighthill`: Kirchhoff plus the tail term of Lighthill's large-amplitude elongated-body
  theory, the cross-flow impulse convected and the pressure ½ V_nᵀ m_a V_n acting across the plane
  through the tail tip.

Each model is a parameter class (a :class:`~eelsim.fluid.FluidModel`) and a terms class (a
:class:`~eelsim.fluid.FluidTerms`); the formulas are the module-level functions below, one per
equation. All wrenches are by the body on the fluid, at O_k, in Σ_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..core.spatial import cross
from ..core.validation import boolean, integer, real_number
from .base import FLUID_MODELS, FastFluid, FluidModel, FluidTerms

__all__ = ["StripFluid", "StripTerms", "Morison", "Kirchhoff", "Lighthill", "added_inertia", "drag_wrench",
           "added_mass_bias", "kirchhoff_bias", "tail_wrench"]

# added-mass moments are polynomial in s (degree ≤ 6): exact with 6 Gauss–Legendre points per segment
_EXACT_POINTS = 6


@dataclass(frozen=True)
class StripFluid(FluidModel):
    """Shared parameters of the strip models (section VI); use a concrete subclass.

    Parameters
    ----------
    density : float     ρ of the fluid [kg/m³].
    C1 … C7 : float     dimensionless coefficients of section VI (C1 axial drag, C2/C3 normal drag
                        along y/z, C4 roll drag, C5/C6 added mass along y/z, C7 roll added inertia).
    points : int        Gauss–Legendre points per body (per segment for the head) for the drag.
    drag : bool         include the drag wrench (False leaves the reactive part only).
    """

    density: float = 1000.0
    C1: float = 0.01
    C2: float = 1.0
    C3: float = 1.0
    C4: float = 1.0
    C5: float = 1.0
    C6: float = 1.0
    C7: float = 1.0
    points: int = 10
    drag: bool = True

    terms_class = None  # the FluidTerms subclass of a concrete model

    def __post_init__(self):
        real_number("fluid.density", self.density, low=0.0, strict=True, unit="kg/m³")
        for f in fields(self):
            if f.name.startswith("C"):
                real_number(f"fluid.{f.name}", getattr(self, f.name), low=0.0)
        integer("fluid.points", self.points, low=1, high=200)
        boolean("fluid.drag", self.drag)
        if self.terms_class is None:
            raise TypeError(f"{type(self).__name__}: use one of {sorted(FLUID_MODELS)}, not the StripFluid base")

    def line_coefficients(self, a: float, b: float) -> dict[str, float]:
        """C_ld1..3, C_ad1, C_lm2, C_lm3, C_am1 of section VI for semi-axes a (y), b (z)."""
        rho = self.density
        return {
            "C_ld1": 0.5 * rho * self.C1 * math.pi * (a + b) / 2,
            "C_ld2": 0.5 * rho * self.C2 * 2 * b,
            "C_ld3": 0.5 * rho * self.C3 * 2 * a,
            "C_ad1": 0.5 * rho * self.C4 * (b**2 - a**2) ** 2,
            "C_lm2": rho * math.pi * b**2 * self.C5,
            "C_lm3": rho * math.pi * a**2 * self.C6,
            "C_am1": rho * math.pi * self.C7 * (b**2 - a**2) ** 2 / 8,
        }

    def bind(self, bodies) -> StripTerms:
        return self.terms_class(self, bodies)


class StripTerms(FluidTerms):
    """Per-body arrays of a strip model (all in Σ_k, about O_k) and its drag; see :class:`StripFluid`.

    Attributes
    ----------
    s, weight : (n+1, Q)        drag quadrature nodes [m] and weights [m] (zero-weight padding).
    c_lin : (n+1, Q, 3)         C_ld1, C_ld2, C_ld3 scaled by r(s) at each node.
    c_roll : (n+1, Q)           C_ad1 r(s)⁴ at each node.
    m0, m1, m2 : (n+1, 3)       diagonals of m_j = ∫ s^j m_a ds, m_a = diag(0, C_lm2 r², C_lm3 r²).
    i0 : (n+1, 3)               diagonal of i_0 = diag(∫ C_am1 r⁴ ds, 0, 0).
    added_inertia : (n+1, 6, 6) J^a_k of eq. (36), docs/model.md §11.3.
    drag : bool                 whether the drag part is on.
    tail_added_mass : (3,)      m_a(ℓ_n) = diag(0, C_lm2 r², C_lm3 r²) at the tail tip [kg/m].
    tail_added_inertia : float  i_a(ℓ_n) = C_am1 r⁴ at the tail tip, the section's roll added inertia [kg m].
    tail_length : float         ℓ_n: the tail tip is O_n + ℓ_n x_n [m].
    """

    reactive = "morison"  # the compiled velocity term (FastFluid.reactive)
    tail = False  # Lighthill's tail term
    compiled = False  # True only on a class whose terms are exactly the compiled ones it names

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # a subclass that changes a term runs on the reference path unless it says it is compiled
        cls.compiled = bool(cls.__dict__.get("compiled", False))

    def __init__(self, model: StripFluid, bodies):
        nb = bodies.count
        S, W, Rs = bodies.quadrature(model.points)
        Se, We, Re = bodies.quadrature(_EXACT_POINTS)
        c_lin, c_roll = np.zeros(S.shape + (3,)), np.zeros(S.shape)
        m0, m1, m2, i0 = (np.zeros((nb, 3)) for _ in range(4))
        for k in range(nb):
            c = model.line_coefficients(float(bodies.semi_y[k]), float(bodies.semi_z[k]))
            c_lin[k] = np.stack([c["C_ld1"] * Rs[k], c["C_ld2"] * Rs[k], c["C_ld3"] * Rs[k]], axis=-1)
            c_roll[k] = c["C_ad1"] * Rs[k] ** 4
            ma = np.stack([0 * Re[k], c["C_lm2"] * Re[k] ** 2, c["C_lm3"] * Re[k] ** 2], axis=-1)
            for j, mj in enumerate((m0, m1, m2)):
                mj[k] = (We[k, :, None] * Se[k, :, None] ** j * ma).sum(axis=0)
            i0[k, 0] = (We[k] * c["C_am1"] * Re[k] ** 4).sum()
        super().__init__(nb, added_inertia(m0, m1, m2, i0))
        ell, r = bodies.tail_section()  # section at the tail tip s = ℓ_n (r = 1 unless the tail is a cap)
        c = model.line_coefficients(float(bodies.semi_y[-1]), float(bodies.semi_z[-1]))
        self.s, self.weight, self.c_lin, self.c_roll = S, W, c_lin, c_roll
        self.m0, self.m1, self.m2, self.i0 = m0, m1, m2, i0
        self.drag = bool(model.drag)
        self.tail_added_mass = np.array([0.0, c["C_lm2"] * r**2, c["C_lm3"] * r**2])
        self.tail_added_inertia = float(c["C_am1"] * r**4)
        self.tail_length = float(ell)
        for a in (S, W, c_lin, c_roll, m0, m1, m2, i0, self.tail_added_mass):
            a.setflags(write=False)
        on = self.drag
        self.fast = None if not type(self).compiled else FastFluid(
            self.reactive, self.tail, S if on else None, W if on else None, c_lin if on else None,
            c_roll if on else None, m1, m2, self.tail_added_mass, self.tail_length, self.tail_added_inertia)

    def reactive_wrench(self, V):
        """The velocity term of the reactive (added-mass) wrench (..., n+1, 6), drag excluded."""
        raise NotImplementedError

    def velocity_wrench(self, V):
        """f'_ek = f_dragk + β_k (eq. 37), β_k this model's reactive velocity term."""
        out = self.reactive_wrench(V)
        if self.drag:
            out += drag_wrench(self, V)
        return out

    def drag_wrench(self, V):
        return drag_wrench(self, V) if self.drag else np.zeros(np.shape(V))


class MorisonTerms(StripTerms):
    reactive = "morison"
    compiled = True

    def reactive_wrench(self, V):
        return added_mass_bias(self, V)


class KirchhoffTerms(StripTerms):
    reactive = "kirchhoff"
    compiled = True

    def reactive_wrench(self, V):
        return kirchhoff_bias(self, V)


class LighthillTerms(KirchhoffTerms):
    tail = True
    compiled = True

    def reactive_wrench(self, V):
        return kirchhoff_bias(self, V) + tail_wrench(self, V)

    def wake_wrench(self, V):
        return tail_wrench(self, V)


@dataclass(frozen=True)
class Morison(StripFluid, name="morison"):
    """The paper's Morison strip model (eq. 29–40) with the coefficients of section VI.

    The slice added-mass force is m_a A(s), A the absolute acceleration of the slice centre, and
    the moment C_am1 ω̇_t (eq. 33–34): the velocity term is β_amk of eq. (40). This wrench is not
    the rate of change of a fluid impulse, so the model is not energy-consistent (docs/model.md
    §11.3, docs/fluid_models.md). Parameters: see :class:`StripFluid`.
    """

    terms_class = MorisonTerms


@dataclass(frozen=True)
class Kirchhoff(StripFluid, name="kirchhoff"):
    """Energy-consistent strip model: the slice wrench is the rate of its cross-flow impulse.

    Per unit length, with P = m_a V(s), π = i_a ω (m_a = diag(0, C_lm2, C_lm3), i_a = diag(C_am1, 0, 0))
    and ′ the derivative of Σ_k components:
    f = P′ + ω × P = m_a V′ + ω × (m_a V),   m = π′ + ω × π + V × P (Munk moment).
    Integrated over body k it is Kirchhoff's wrench of J^a_k: f_amk = J^a_k V̇_k + β_Kk with
    β_Kk = V ×* (J^a V) − J^a [ω × v; 0] (docs/fluid_models.md). Drag as the paper's.
    Parameters: see :class:`StripFluid`.
    """

    terms_class = KirchhoffTerms


@dataclass(frozen=True)
class Lighthill(StripFluid, name="lighthill"):
    """Kirchhoff slices plus the tail term of Lighthill's large-amplitude elongated-body theory.

    At the tail tip T = O_n + ℓ_n x_n, with V_T its velocity, u = V_T·x_n, P_T = m_a(ℓ_n) V_T, the
    section's roll impulse π_T = i_a(ℓ_n) ω_x and K_T = ½ (V_T·P_T + ω_x π_T), the fluid acts on the
    tail with the force u P_T − K_T x_n and the moment u π_T x_n (Lighthill 1971; Boyer et al. 2008,
    Porez et al. 2014; the roll flux is eelsim's, docs/fluid_models.md §4). Its power is the kinetic
    energy shed into the wake, −u K_T; it assumes u < 0 (:func:`eelsim.sim.tail.check_tail_speed`).
    Parameters: see :class:`StripFluid`.
    """

    terms_class = LighthillTerms


# --- the formulas, one per equation -----------------------------------------------------------

def added_inertia(m0, m1, m2, i0) -> np.ndarray:
    """J^a = [[m_0, −m_1 ê1], [ê1 m_1, i_0 − ê1 m_2 ê1]] from the diagonals (n+1, 3) (docs/model.md §11.3).

    With m = diag(0, p, q): −m ê1 = [[0,0,0],[0,0,p],[0,−q,0]] and ê1 m ê1 = −diag(0, q, p).
    """
    nb = m0.shape[0]
    J = np.zeros((nb, 6, 6))
    J[:, [0, 1, 2], [0, 1, 2]] = m0
    # −m_1 ê1 (upper right) and its transpose ê1 m_1 (lower left)
    J[:, 1, 5] = m1[:, 1]
    J[:, 2, 4] = -m1[:, 2]
    J[:, 5, 1] = m1[:, 1]
    J[:, 4, 2] = -m1[:, 2]
    J[:, 3, 3] = i0[:, 0]
    J[:, 4, 4] = m2[:, 2]
    J[:, 5, 5] = m2[:, 1]
    return J


def drag_wrench(terms: StripTerms, V: np.ndarray) -> np.ndarray:
    """f_dragk (..., n+1, 6): eq. (31)–(32) integrated over each body by Gauss–Legendre (eq. 35).

    ``V`` (..., n+1, 6) are the body twists in Σ_k; leading axes (e.g. time) broadcast.
    """
    v, w = V[..., None, :3], V[..., None, 3:]
    s = terms.s
    vt = v[..., 0]
    vn2 = v[..., 1] + s * w[..., 2]
    vn3 = v[..., 2] - s * w[..., 1]
    vn = np.sqrt(vn2**2 + vn3**2)
    c = terms.c_lin
    f1 = c[..., 0] * np.abs(vt) * vt
    f2 = c[..., 1] * vn * vn2
    f3 = c[..., 2] * vn * vn3
    wt = w[..., 0]
    m1 = terms.c_roll * np.abs(wt) * wt
    q = terms.weight
    out = np.empty(V.shape[:-1] + (6,))
    out[..., 0] = (q * f1).sum(axis=-1)
    out[..., 1] = (q * f2).sum(axis=-1)
    out[..., 2] = (q * f3).sum(axis=-1)
    out[..., 3] = (q * m1).sum(axis=-1)
    out[..., 4] = -(q * s * f3).sum(axis=-1)  # s e1 × f = [0, −s f3, s f2]
    out[..., 5] = (q * s * f2).sum(axis=-1)
    return out


def added_mass_bias(terms: StripTerms, V: np.ndarray) -> np.ndarray:
    """β_amk (..., n+1, 6) = [m_1 (ω̂ω̂e1); ê1 m_2 (ω̂ω̂e1)] (eq. 40, docs/model.md §11.3): the paper's."""
    w = V[..., 3:]
    # ω × (ω × e1) = [−(ω_y² + ω_z²), ω_x ω_y, ω_x ω_z]
    c = np.stack([-(w[..., 1] ** 2 + w[..., 2] ** 2), w[..., 0] * w[..., 1], w[..., 0] * w[..., 2]], axis=-1)
    lin = terms.m1 * c
    m2c = terms.m2 * c
    ang = np.stack([np.zeros(w.shape[:-1]), -m2c[..., 2], m2c[..., 1]], axis=-1)  # e1 × (m_2 c)
    return np.concatenate([lin, ang], axis=-1)


def kirchhoff_bias(terms: FluidTerms, V: np.ndarray) -> np.ndarray:
    """β_Kk (..., n+1, 6) = V ×* (J^a V) − J^a [ω × v; 0]: Kirchhoff's velocity term at O_k in Σ_k.

    With the impulse h = J^a V = [p; L]: V ×* h = [ω × p; v × p + ω × L]. The second term turns the
    classical acceleration used by the three passes into the derivative of the Σ_k components.
    """
    J = terms.added_inertia
    h = np.einsum("...kij,...kj->...ki", J, V)
    v, w = V[..., :3], V[..., 3:]
    p, L = h[..., :3], h[..., 3:]
    out = np.concatenate([cross(w, p), cross(v, p) + cross(w, L)], axis=-1)
    out -= np.einsum("...kij,...kj->...ki", J[..., :3], cross(w, v))
    return out


def tail_wrench(terms: StripTerms, V: np.ndarray) -> np.ndarray:
    """Lighthill's tail term (..., n+1, 6) by the tail on the fluid, at O_n in Σ_n (other rows 0).

    V_T = v_n + ω_n × ℓ_n e1, u = V_T·e1, P_T = m_a(ℓ_n) V_T, π_T = i_a(ℓ_n) ω_x: at the tail tip the
    force ½ (V_T·P_T + ω_x π_T) e1 − u P_T (pressure and impulse flux across the tail plane) and the
    moment −u π_T e1 (flux of the roll impulse), moved to O_n (moment + ℓ_n e1 × force). Its power
    V_n·f is −½ u (V_T·P_T + ω_x π_T). In a planar swim ω_x = 0 and the roll parts vanish.
    """
    out = np.zeros(V.shape[:-1] + (6,))
    ell = terms.tail_length
    v, w = V[..., -1, :3], V[..., -1, 3:]
    VT = v + cross(w, np.array([ell, 0.0, 0.0]))
    P = terms.tail_added_mass * VT
    pi = terms.tail_added_inertia * w[..., 0]
    u = VT[..., 0]
    f = -u[..., None] * P
    f[..., 0] += 0.5 * ((VT * P).sum(axis=-1) + w[..., 0] * pi)
    out[..., -1, :3] = f
    out[..., -1, 3] = -u * pi
    out[..., -1, 4] = -ell * f[..., 2]
    out[..., -1, 5] = ell * f[..., 1]
    return out
