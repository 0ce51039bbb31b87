"""The immutable robot model (docs/model.md §10, §12).

:class:`EelModel` holds the description (lengths, sections, density, fluid, module geometry) and
the quantities derived from it once (mass properties, spatial inertias, the fluid's terms). Arrays
are read-only: a model is shared freely between simulations and threads.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..core import limits as lim
from ..core.spatial import spatial_inertia
from ..core.validation import integer, real_array, real_number
from .bodies import Ballast, BodyGeometry, body_segments, mass_properties, point_mass

__all__ = ["EelModel", "build_model", "neutral_density", "MAX_GRAVITY", "MAX_BALLAST"]

MAX_GRAVITY = 1e3  # [m/s²] g; 100 times the Earth's, 40 times Jupiter's surface gravity
MAX_BALLAST = 1e6  # [kg] a ballast mass; a thousand tonnes is no eel robot's ballast
_WHY_GRAVITY = "10³ m/s² is 100 times the Earth's gravity and 40 times Jupiter's"
_WHY_BALLAST = "10⁶ kg is a thousand tonnes, no eel robot's ballast"


def _readonly(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _float_array(name, value):
    """``value`` as a real float array; a ValueError naming ``name`` if it is not numeric."""
    return real_array(name, value, "a real number or an array of real numbers")


def _per_body(name, value, nb, *, high, unit, why):
    """One positive value per body, at most ``high`` (a plausibility bound of eelsim.core.limits)."""
    arr = _float_array(name, value)
    scalar = arr.ndim == 0
    if scalar:
        arr = np.full(nb, float(arr))
    if arr.shape != (nb,):
        raise ValueError(f"{name}: expected a number or an array of shape ({nb},) (one per body), "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got {arr.tolist()}")
    out = (arr <= 0) | (arr > high)
    if np.any(out):
        bad = int(np.flatnonzero(out)[0])
        reason = f" ({why})" if arr[bad] > high else ""
        raise ValueError(f"{name}{'' if scalar else f'[{bad}]'}: expected a value > 0 and ≤ {high:g} [{unit}]{reason}, "
                         f"got {float(arr[bad])!r}")
    return arr


@dataclass(frozen=True, eq=False)
class EelModel:
    """A hybrid eel robot: a free head (body 0) and n parallel modules in series.

    Attributes
    ----------
    lengths : (n+1,)      ℓ_k = d_{k+1}, length of body k along x_k [m]; module k sits at
                          O_k = O_{k−1} + d_k x_{k−1}, so ``joint_offsets = lengths[:-1]``.
    semi_y, semi_z : (n+1,)  section semi-axes a (along y_k) and b (along z_k) [m].
    nose_length : float   c, length of the head's half-ellipsoid nose cap [m] (0: flat nose).
    density : (n+1,)      body density ρ_b [kg/m³] (of the body without its ballast).
    fluid : FluidModel | None  the fluid model's parameters (:mod:`eelsim.fluid`), None for vacuum.
    modules : tuple       per-module leg geometry (:class:`eelsim.mechanism.ModuleGeometry`),
                          or () when legs are not modelled.
    gravity : float       g [m/s²] along −z_w (0: no gravity and no buoyancy, docs/model.md §21).
    ballast : tuple       :class:`~eelsim.robot.bodies.Ballast` point masses, in the bodies' mass properties.
    bodies : BodyGeometry the body shapes (what the fluid model is bound to).
    mass (n+1,), first_moment (n+1, 3), inertia (n+1, 3, 3), rigid_inertia (n+1, 6, 6):
                          M_k, MS_k, I_k about O_k and J_k of eq. (18), all in Σ_k.
    fluid_terms : FluidTerms | None  the fluid bound to these bodies: J^a_k and f'_ek.
    inertia_total (n+1, 6, 6): J_k + J^a_k (eq. 38).
    volume (n+1,), buoyancy_centre (n+1, 3): V_k and the centre of buoyancy B_k (on x_k) in Σ_k.
    net_mass (n+1,), net_first_moment (n+1, 3): Δm_k = (ρ_b − ρ_f) V_k + Σ m_b and
                          ΔMS_k = (ρ_b − ρ_f) V_k B_k + Σ m_b p_b: weight minus buoyancy (§21).
    """

    lengths: np.ndarray
    semi_y: np.ndarray
    semi_z: np.ndarray
    nose_length: float
    density: np.ndarray
    fluid: object | None = None
    modules: tuple = ()
    gravity: float = 0.0
    ballast: tuple = ()
    bodies: BodyGeometry = field(init=False, repr=False)
    mass: np.ndarray = field(init=False, repr=False)
    first_moment: np.ndarray = field(init=False, repr=False)
    inertia: np.ndarray = field(init=False, repr=False)
    rigid_inertia: np.ndarray = field(init=False, repr=False)
    fluid_terms: object = field(init=False, repr=False)
    inertia_total: np.ndarray = field(init=False, repr=False)
    volume: np.ndarray = field(init=False, repr=False)
    buoyancy_centre: np.ndarray = field(init=False, repr=False)
    net_mass: np.ndarray = field(init=False, repr=False)
    net_first_moment: np.ndarray = field(init=False, repr=False)
    cache: dict = field(init=False, repr=False)

    def __post_init__(self):
        set_ = object.__setattr__
        for name in ("lengths", "semi_y", "semi_z", "density"):
            set_(self, name, _readonly(getattr(self, name)))
        segs = body_segments(self.lengths, self.nose_length)
        bodies = BodyGeometry(self.lengths, self.semi_y, self.semi_z, tuple(tuple(s) for s in segs))
        M, MS, I = mass_properties(segs, self.semi_y, self.semi_z, self.density)
        V, MSV, _ = mass_properties(segs, self.semi_y, self.semi_z, np.ones(len(self.lengths)))
        B = MSV / V[:, None]
        # weight minus buoyancy as (ρ_b − ρ_f) V: exactly zero for a neutral body without ballast (§21)
        dM, dMS, _ = mass_properties(segs, self.semi_y, self.semi_z, self.density - fluid_density(self.fluid))
        for b in self.ballast:  # point masses in the section through B_k
            m, mp, mI = point_mass(b.mass, (B[b.body, 0], *b.offset))
            M[b.body] += m
            MS[b.body] += mp
            I[b.body] += mI
            dM[b.body] += m
            dMS[b.body] += mp
        J = spatial_inertia(M, MS, I)
        terms = None if self.fluid is None else self.fluid.bind(bodies)
        Jtot = J if terms is None else J + terms.added_inertia
        for name, val in [("mass", M), ("first_moment", MS), ("inertia", I), ("rigid_inertia", J),
                          ("inertia_total", Jtot), ("volume", V), ("buoyancy_centre", B), ("net_mass", dM),
                          ("net_first_moment", dMS)]:
            set_(self, name, _readonly(val))
        set_(self, "bodies", bodies)
        set_(self, "fluid_terms", terms)

    @property
    def n_modules(self) -> int:
        """n, the number of parallel modules."""
        return len(self.lengths) - 1

    @property
    def n_bodies(self) -> int:
        return len(self.lengths)

    @property
    def joint_offsets(self) -> np.ndarray:
        """d_k for k = 1..n, shape (n,): O_{k−1} → O_k along x_{k−1}."""
        return self.lengths[:-1]

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    @property
    def total_length(self) -> float:
        return float(self.lengths.sum())

    @property
    def joint_positions(self) -> np.ndarray:
        """X_k = Σ_{j≤k} d_j for k = 1..n+1, shape (n+1,): abscissa of O_k (O_{n+1} = tail tip)."""
        return np.cumsum(self.lengths)

    @cached_property
    def fingerprint(self) -> str:
        """A hash of the description (arrays bit for bit, fluid and leg parameters): equal models,
        however built, have equal fingerprints. Computed once (the model is frozen, its arrays read-only): a
        short swim asks for it several times (the env: 0.37 ms of its 1.4 ms step)."""
        h = hashlib.sha256()
        for a in (self.lengths, self.semi_y, self.semi_z, self.density, np.array([self.nose_length])):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(self.fluid).encode())
        h.update(repr(tuple(self.modules)).encode())
        if self.gravity != 0.0 or self.ballast:  # absent at the defaults: today's fingerprints unchanged
            h.update(repr((float(self.gravity), tuple(self.ballast))).encode())
        return h.hexdigest()[:16]

    def replace(self, **changes) -> EelModel:
        """A copy with some description fields changed (derived quantities recomputed)."""
        kw = dict(lengths=self.lengths, semi_y=self.semi_y, semi_z=self.semi_z, nose_length=self.nose_length,
                  density=self.density, fluid=self.fluid, modules=self.modules, gravity=self.gravity,
                  ballast=self.ballast)
        unknown = set(changes) - set(kw)
        if unknown:
            raise TypeError(f"replace: unknown field(s) {sorted(unknown)}; expected some of {sorted(kw)}")
        kw.update(changes)
        return build_model(kw.pop("lengths"), kw.pop("semi_y"), kw.pop("semi_z"), **kw)


def fluid_density(fluid) -> float:
    """ρ_f of a fluid model [kg/m³]: its ``density``, 0 for vacuum (None) or a model without one (no buoyancy)."""
    rho = None if fluid is None else getattr(fluid, "density", None)
    return 0.0 if rho is None else float(rho)


def _ballast(ballast, lengths, semi_y, semi_z, segs):
    """The ballast as a tuple of :class:`Ballast`, each checked: body index, mass, offset inside the section."""
    if isinstance(ballast, Ballast):
        ballast = (ballast,)
    out = []
    V, MSV, _ = mass_properties(segs, semi_y, semi_z, np.ones(len(lengths)))
    for i, b in enumerate(ballast):
        name = f"ballast[{i}]"
        if not isinstance(b, Ballast):
            raise TypeError(f"{name}: expected an eelsim.robot.bodies.Ballast(body, mass, offset), got {b!r}")
        k = integer(f"{name}.body", b.body, low=0, high=len(lengths) - 1)
        m = real_number(f"{name}.mass", b.mass, low=0.0, strict=True, high=MAX_BALLAST, unit="kg", why=_WHY_BALLAST)
        off = real_array(f"{name}.offset", b.offset, "two real numbers (y, z) [m]")
        if off.shape != (2,) or not np.all(np.isfinite(off)):
            raise ValueError(f"{name}.offset: expected two finite numbers (y, z) [m], got {b.offset!r}")
        xb = float(MSV[k, 0] / V[k])
        seg = next(sg for sg in segs[k] if sg.s0 <= xb <= sg.s1)
        r = float(seg.scale(np.array([xb]))[0])
        e = (off[0] / (semi_y[k] * r)) ** 2 + (off[1] / (semi_z[k] * r)) ** 2
        if e > 1.0:
            raise ValueError(f"{name}.offset: expected a point inside body {k}'s section (semi-axes "
                             f"{semi_y[k] * r:g} × {semi_z[k] * r:g} m), got {tuple(off.tolist())}")
        out.append(Ballast(k, m, (float(off[0]), float(off[1]))))
    return tuple(out)


def neutral_density(lengths, semi_y, semi_z, nose_length, fluid_density_, ballast=()) -> np.ndarray:
    """ρ_b (n+1,) that makes each body's mass with its ballast equal its displaced fluid mass ρ_f V_k
    (a neutrally buoyant robot, docs/model.md §21): ρ_f − Σ m_b / V_k. Without ballast exactly ρ_f.
    More generally, the density around the ballast of bodies whose mean density (ballast included) is
    ``fluid_density_`` (a number or one per body)."""
    lengths = _float_array("lengths", lengths)
    nb = lengths.size
    size = dict(high=lim.MAX_LENGTH, unit="m", why=lim.REASONS["length"])
    lengths = _per_body("lengths", lengths, nb, **size)
    a, b = _per_body("semi_y", semi_y, nb, **size), _per_body("semi_z", semi_z, nb, **size)
    segs = body_segments(lengths, float(nose_length))
    V = mass_properties(segs, a, b, np.ones(nb))[0]
    mean = np.broadcast_to(np.asarray(fluid_density_, dtype=float), (nb,))
    rho = mean.copy()
    for bl in _ballast(ballast, lengths, a, b, segs):
        rho[bl.body] -= bl.mass / V[bl.body]
    bad = np.flatnonzero(rho <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"ballast: the ballast of body {k} weighs more than the fluid it displaces "
                         f"({float(mean[k]) * V[k]:.6g} kg at {float(mean[k]):g} kg/m³), so no body density gives "
                         "that mean")
    return rho


def build_model(lengths, semi_y, semi_z, *, nose_length=0.0, density=1000.0, fluid=None, modules=(), gravity=0.0,
                ballast=()) -> EelModel:
    """Validate a robot description and build its :class:`EelModel`.

    Parameters
    ----------
    lengths : (n+1,)  body lengths ℓ_0..ℓ_n [m], > 0 (n ≥ 1).
    semi_y, semi_z : float or (n+1,)  section semi-axes a, b [m], > 0.
    nose_length : float  head nose-cap length c, 0 ≤ c ≤ ℓ_0 [m].
    density : float or (n+1,)  body density [kg/m³], > 0; with ``gravity`` = 0 each body's mass (its
        ballast included) must equal its displaced fluid mass when the fluid model has a density
        (without gravity there is no buoyancy, so the robot must be neutrally buoyant:
        :func:`neutral_density`).
    fluid : a :class:`eelsim.fluid.FluidModel` (e.g. :class:`eelsim.Morison`) or None for vacuum.
    modules : sequence of n :class:`eelsim.mechanism.ModuleGeometry`, or empty.
    gravity : float  g [m/s²] along −z_w, 0 ≤ g ≤ 1000 (0: off; docs/model.md §21).
    ballast : sequence of :class:`~eelsim.robot.bodies.Ballast`  point masses in the bodies' sections.
    """
    lengths = _float_array("lengths", lengths)
    if lengths.ndim != 1 or lengths.size < 2:
        raise ValueError(f"lengths: expected a 1-D array of n+1 ≥ 2 body lengths, got shape {lengths.shape}")
    nb = lengths.size
    size = dict(high=lim.MAX_LENGTH, unit="m", why=lim.REASONS["length"])
    lengths = _per_body("lengths", lengths, nb, **size)
    semi_y = _per_body("semi_y", semi_y, nb, **size)
    semi_z = _per_body("semi_z", semi_z, nb, **size)
    density = _per_body("density", density, nb, high=lim.MAX_DENSITY, unit="kg/m³", why=lim.REASONS["density"])
    c = _float_array("nose_length", nose_length)
    if c.ndim != 0:
        raise ValueError(f"nose_length: expected a single number, got shape {c.shape}")
    c = float(c)
    if not math.isfinite(c) or c < 0 or c > lengths[0]:
        raise ValueError(f"nose_length: expected 0 ≤ c ≤ head length {lengths[0]}, got {nose_length!r}")
    g = real_number("gravity", gravity, low=0.0, high=MAX_GRAVITY, unit="m/s²", why=_WHY_GRAVITY)
    ballast = _ballast(ballast, lengths, semi_y, semi_z, body_segments(lengths, c))
    if fluid is not None:
        if not callable(getattr(fluid, "bind", None)):
            raise TypeError(f"fluid: expected an eelsim.fluid.FluidModel (e.g. eelsim.Morison()) or None, "
                            f"got {type(fluid).__name__}")
        rho = getattr(fluid, "density", None)
        if ballast and g == 0.0 and rho is not None:
            neutral = neutral_density(lengths, semi_y, semi_z, c, float(rho), ballast)
            if not np.allclose(density, neutral, rtol=1e-12, atol=0):
                raise ValueError(
                    f"density: with its ballast the robot (density {density.tolist()}) is not neutrally buoyant "
                    f"(that needs {neutral.tolist()}); without gravity there is no buoyancy, so set gravity > 0 "
                    "or use eelsim.robot.model.neutral_density")
        elif g == 0.0 and rho is not None and not np.allclose(density, float(rho), rtol=1e-12, atol=0):
            raise ValueError(
                f"density: the robot density {density.tolist() if np.ptp(density) else density[0]} differs from the "
                f"fluid density {float(rho)}; without gravity there is no buoyancy, and the model needs a "
                "neutrally buoyant robot (set them equal, set gravity > 0, or use fluid=None)")
    modules = tuple(modules)
    if modules and len(modules) != nb - 1:
        raise ValueError(f"modules: expected {nb - 1} module geometries (one per module), got {len(modules)}")
    return EelModel(lengths, semi_y, semi_z, c, density, fluid, modules, g, ballast)
