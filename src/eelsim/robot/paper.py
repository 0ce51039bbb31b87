"""The paper's robot (section VI) with the defaults of docs/model.md §12: the one place they are set.

:data:`PAPER` holds the numbers; :func:`paper_model` builds the model, and the config schema
(:mod:`eelsim.config`) reads its defaults from here, from the fluid model's and the gait's
dataclass fields, and from :class:`~eelsim.mechanism.ModuleGeometry`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import limits as lim
from ..core.validation import integer, real_array, real_number
from ..fluid import FLUID_MODELS, StripFluid
from ..mechanism.geometry import DEFAULT_ROD_LENGTH, ModuleGeometry
from .bodies import Ballast
from .model import EelModel, build_model, neutral_density

__all__ = ["PaperRobot", "PAPER", "paper_model"]


@dataclass(frozen=True)
class PaperRobot:
    """The robot of the paper's section VI (values it does not give: docs/model.md §12)."""

    n_modules: int = 12  # paper: 12 identical modules, 13 bodies
    length: float = 0.16  # d_k = 2.08 m / 13 bodies (the paper gives only the total length)
    semi_y: float = 0.065  # paper: small axis 2a = 13 cm, along y_k
    semi_z: float = 0.09  # paper: great axis 2b = 18 cm, along z_k
    density: float = 1000.0  # water, robot and fluid (the paper's "ρ = 1" only divides torques by 1000)
    fluid: str = "morison"  # paper section V
    leg_length: float = DEFAULT_ROD_LENGTH  # L_k (not given; q(Θ) and the torques do not depend on it)

    def nose_length(self, head_length: float) -> float:
        """c: half the head length (the paper says only "half of a spheroid")."""
        return head_length / 2


PAPER = PaperRobot()


def _fluid_from_name(fluid, density, drag, options):
    if fluid is None:
        return None
    if not isinstance(fluid, str):
        return fluid
    try:
        cls = FLUID_MODELS[fluid]
    except KeyError:
        raise ValueError(f"fluid: expected one of {sorted(FLUID_MODELS)} or None, got {fluid!r}") from None
    if not issubclass(cls, StripFluid):  # a model of one's own: its parameters are its own
        raise ValueError(f"fluid: {fluid!r} is not a strip model, so paper_model cannot pass it the strip "
                         f"parameters; pass an instance instead: paper_model(fluid={cls.__name__}(...))")
    for name, value in options.items():  # the strip coefficients' plausibility bound (points: the model's own)
        if name[:1] == "C":
            real_number(f"fluid.{name}", value, low=0.0, high=lim.MAX_COEFFICIENT, why=lim.REASONS["coefficient"])
    return cls(density=density, drag=drag, **options)


def paper_model(n_modules: int = PAPER.n_modules, *, fluid: object = PAPER.fluid, drag: bool = True,
                length: float = PAPER.length, semi_y: float = PAPER.semi_y, semi_z: float = PAPER.semi_z,
                nose_length: float | None = None, density: float = PAPER.density,
                leg_length: float | None = PAPER.leg_length, gravity: float = 0.0, body_density=None,
                ballast_mass: float = 0.0, ballast_offset=(0.0, 0.0), ballast_bodies=None,
                **fluid_options) -> EelModel:
    """The paper's robot (section VI) with the defaults of docs/model.md §12.

    Parameters
    ----------
    n_modules : int     n (default 12: 13 bodies of ``length`` = 0.16 m, 2.08 m in all).
    fluid : str | FluidModel | None  a name from :data:`eelsim.FLUID_MODELS` (default ``"morison"``,
                        the paper's), a fluid-model object, or None for vacuum.
    drag : bool         keep the resistive drag of the named fluid model.
    length : float | (n+1,)  body lengths [m].
    semi_y, semi_z : float  section semi-axes a = 0.065 m (y) and b = 0.09 m (z).
    nose_length : float  head nose cap c, default half the head length (0.08 m).
    density : float     ρ of the water [kg/m³] (and of the robot unless ``body_density`` is given).
    leg_length : float | None  L_k of every module's legs (docs/model.md §9.1); None: no legs.
    gravity : float     g [m/s²] along −z_w, e.g. 9.81; 0 (the default, the paper's): no gravity, no buoyancy.
    body_density : float | (n+1,) | None  ρ_b of the bodies [kg/m³], their mean density with the ballast
                        inside (as ``robot.density`` in a config); None (default): neutrally buoyant, each
                        body's mass with its ballast equal to its displaced water (``density`` in vacuum).
    ballast_mass : float  m_b [kg] of a point mass in each of ``ballast_bodies`` (0: none).
    ballast_offset : (y, z)  its place in the section through the body's centre of buoyancy, in Σ_k [m]
                        (z < 0 puts the centre of mass below the centre of buoyancy: a roll-restoring moment).
    ballast_bodies : sequence of int | None  the bodies that carry one (None: every body).
    **fluid_options     further parameters of the named fluid model (C1…C7, points).

    docs/model.md §21 defines gravity, buoyancy and the ballast.
    """
    integer("n_modules", n_modules, low=1)
    length = real_array("length", length, "a real number or an array of real numbers")
    if length.ndim > 1 or length.size not in (1, n_modules + 1):
        raise ValueError(f"length: expected a number or an array of shape ({n_modules + 1},) (one per body), "
                         f"got shape {length.shape}")
    for i, x in enumerate(length.ravel()):
        real_number("length" if length.ndim == 0 else f"length[{i}]", float(x), low=0.0, strict=True,
                    high=lim.MAX_LENGTH, unit="m", why=lim.REASONS["length"])
    lengths = np.broadcast_to(length, (n_modules + 1,)).copy()
    c = PAPER.nose_length(lengths[0]) if nose_length is None else nose_length
    if leg_length is not None:
        real_number("leg_length", leg_length, low=0.0, strict=True, high=lim.MAX_LENGTH, unit="m",
                    why=lim.REASONS["length"])
    modules = () if leg_length is None else (ModuleGeometry(rod_length=leg_length),) * n_modules
    ballast = _ballast(n_modules, ballast_mass, ballast_offset, ballast_bodies)
    fluid = _fluid_from_name(fluid, density, drag, fluid_options)
    if body_density is None:  # neutral: ρ_f − m_b / V_k, exactly ρ_f without ballast (``density`` in vacuum)
        rho_f = getattr(fluid, "density", None) if fluid is not None else None
        body_density = density if rho_f is None else rho_f
    if ballast:  # the ballast is inside the body: ρ_b is the mean density, ballast included (as in a config)
        body_density = neutral_density(lengths, semi_y, semi_z, c, body_density, ballast)
    return build_model(lengths, semi_y, semi_z, nose_length=c, density=body_density, fluid=fluid, modules=modules,
                       gravity=gravity, ballast=ballast)


def _ballast(n_modules, mass, offset, bodies):
    """One :class:`Ballast` of ``mass`` at ``offset`` per body of ``bodies`` (None: all); () when mass = 0."""
    m = real_number("ballast_mass", mass, low=0.0, unit="kg")
    if m == 0.0:
        return ()
    if bodies is None:
        bodies = range(n_modules + 1)
    elif isinstance(bodies, (int, np.integer)) and not isinstance(bodies, bool):
        bodies = (bodies,)
    ks = [integer(f"ballast_bodies[{i}]", k, low=0, high=n_modules) for i, k in enumerate(bodies)]
    if len(set(ks)) != len(ks):
        raise ValueError(f"ballast_bodies: expected distinct body indices, got {ks}")
    off = tuple(offset) if isinstance(offset, (list, tuple, np.ndarray)) else offset  # checked by build_model
    return tuple(Ballast(k, m, off) for k in ks)
