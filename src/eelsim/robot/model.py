"""The immutable robot model (docs/model.md §10, §12).

:class:`EelModel` holds the description (lengths, sections, density, fluid, module geometry) and
the quantities derived from it once (mass properties, spatial inertias, the fluid's terms). Arrays
are read-only: a model is shared freely between simulations and threads.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from ..core import limits as lim
from ..core.spatial import spatial_inertia
from ..core.validation import real_array
from .bodies import BodyGeometry, body_segments, mass_properties

__all__ = ["EelModel", "build_model"]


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
    density : (n+1,)      body density ρ_b [kg/m³].
    fluid : FluidModel | None  the fluid model's parameters (:mod:`eelsim.fluid`), None for vacuum.
    modules : tuple       per-module leg geometry (:class:`eelsim.mechanism.ModuleGeometry`),
                          or () when legs are not modelled.
    bodies : BodyGeometry the body shapes (what the fluid model is bound to).
    mass (n+1,), first_moment (n+1, 3), inertia (n+1, 3, 3), rigid_inertia (n+1, 6, 6):
                          M_k, MS_k, I_k about O_k and J_k of eq. (18), all in Σ_k.
    fluid_terms : FluidTerms | None  the fluid bound to these bodies: J^a_k and f'_ek.
    inertia_total (n+1, 6, 6): J_k + J^a_k (eq. 38).
    """

    lengths: np.ndarray
    semi_y: np.ndarray
    semi_z: np.ndarray
    nose_length: float
    density: np.ndarray
    fluid: object | None = None
    modules: tuple = ()
    bodies: BodyGeometry = field(init=False, repr=False)
    mass: np.ndarray = field(init=False, repr=False)
    first_moment: np.ndarray = field(init=False, repr=False)
    inertia: np.ndarray = field(init=False, repr=False)
    rigid_inertia: np.ndarray = field(init=False, repr=False)
    fluid_terms: object = field(init=False, repr=False)
    inertia_total: np.ndarray = field(init=False, repr=False)
    cache: dict = field(init=False, repr=False)

    def __post_init__(self):
        set_ = object.__setattr__
        for name in ("lengths", "semi_y", "semi_z", "density"):
            set_(self, name, _readonly(getattr(self, name)))
        segs = body_segments(self.lengths, self.nose_length)
        bodies = BodyGeometry(self.lengths, self.semi_y, self.semi_z, tuple(tuple(s) for s in segs))
        M, MS, I = mass_properties(segs, self.semi_y, self.semi_z, self.density)
        J = spatial_inertia(M, MS, I)
        terms = None if self.fluid is None else self.fluid.bind(bodies)
        Jtot = J if terms is None else J + terms.added_inertia
        for name, val in [("mass", M), ("first_moment", MS), ("inertia", I), ("rigid_inertia", J),
                          ("inertia_total", Jtot)]:
            set_(self, name, _readonly(val))
        set_(self, "bodies", bodies)
        set_(self, "fluid_terms", terms)
        # derived data of other layers (the fast path's packed arrays), filled on first use
        set_(self, "cache", {})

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

    @property
    def fingerprint(self) -> str:
        """A hash of the description (arrays bit for bit, fluid and leg parameters): equal models,
        however built, have equal fingerprints."""
        h = hashlib.sha256()
        for a in (self.lengths, self.semi_y, self.semi_z, self.density, np.array([self.nose_length])):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(self.fluid).encode())
        h.update(repr(tuple(self.modules)).encode())
        return h.hexdigest()[:16]

    def with_fluid(self, fluid) -> EelModel:
        """The same robot with another fluid model (None for vacuum)."""
        return self.replace(fluid=fluid)

    def replace(self, **changes) -> EelModel:
        """A copy with some description fields changed (derived quantities recomputed)."""
        kw = dict(lengths=self.lengths, semi_y=self.semi_y, semi_z=self.semi_z, nose_length=self.nose_length,
                  density=self.density, fluid=self.fluid, modules=self.modules)
        unknown = set(changes) - set(kw)
        if unknown:
            raise TypeError(f"replace: unknown field(s) {sorted(unknown)}; expected some of {sorted(kw)}")
        kw.update(changes)
        return build_model(kw.pop("lengths"), kw.pop("semi_y"), kw.pop("semi_z"), **kw)


def build_model(lengths, semi_y, semi_z, *, nose_length=0.0, density=1000.0, fluid=None, modules=()) -> EelModel:
    """Validate a robot description and build its :class:`EelModel`.

    Parameters
    ----------
    lengths : (n+1,)  body lengths ℓ_0..ℓ_n [m], > 0 (n ≥ 1).
    semi_y, semi_z : float or (n+1,)  section semi-axes a, b [m], > 0.
    nose_length : float  head nose-cap length c, 0 ≤ c ≤ ℓ_0 [m].
    density : float or (n+1,)  body density [kg/m³], > 0; must equal the fluid density when the
        fluid model has one (the model has no gravity or buoyancy, so it assumes neutral buoyancy).
    fluid : a :class:`eelsim.fluid.FluidModel` (e.g. :class:`eelsim.Morison`) or None for vacuum.
    modules : sequence of n :class:`eelsim.mechanism.ModuleGeometry`, or empty.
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
    if fluid is not None:
        if not callable(getattr(fluid, "bind", None)):
            raise TypeError(f"fluid: expected an eelsim.fluid.FluidModel (e.g. eelsim.Morison()) or None, "
                            f"got {type(fluid).__name__}")
        rho = getattr(fluid, "density", None)
        if rho is not None and not np.allclose(density, float(rho), rtol=1e-12, atol=0):
            raise ValueError(
                f"density: the robot density {density.tolist() if np.ptp(density) else density[0]} differs from the "
                f"fluid density {float(rho)}; the model has no gravity or buoyancy and needs a neutrally buoyant "
                "robot (set them equal, or use fluid=None)")
    modules = tuple(modules)
    if modules and len(modules) != nb - 1:
        raise ValueError(f"modules: expected {nb - 1} module geometries (one per module), got {len(modules)}")
    return EelModel(lengths, semi_y, semi_z, c, density, fluid, modules)
