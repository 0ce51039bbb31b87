"""The fluid interface: a model's parameters (:class:`FluidModel`) and its terms on one robot
(:class:`FluidTerms`), the only things the dynamics knows of a fluid (docs/model.md §7, §11).

The three passes of section IV.B need two things from a fluid, both at O_k in Σ_k:

* ``terms.added_inertia`` (n+1, 6, 6): J^a_k, added to the body inertia (eq. 38), and
* ``terms.velocity_wrench(V)`` (..., n+1, 6): f'_ek, the wrench exerted by each body on the fluid
  without its acceleration term J^a_k V̇_k (eq. 37), from the body twists V (..., n+1, 6).

The energy books split f'_ek further: ``drag_wrench(V)`` is the part that dissipates and
``wake_wrench(V)`` the part shed into a wake (both zero unless a model says otherwise). A model
that the compiled fast path can run says how in ``terms.fast`` (a :class:`FastFluid`); any other
model runs on the reference path. So adding a fluid model means one class, in one file:

    class LinearDrag(FluidTerms):                 # the terms: f'_e = c V, no added mass
        def __init__(self, n_bodies, c):
            super().__init__(n_bodies)
            self.c = c
        def velocity_wrench(self, V):
            return self.c * V

    @dataclass(frozen=True)
    class LinearDragFluid(FluidModel, name="linear-drag"):  # the parameters; registered by name
        c: float = 20.0
        def bind(self, bodies):
            return LinearDrag(bodies.count, self.c)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = ["FluidModel", "FluidTerms", "FastFluid", "FLUID_MODELS"]

FLUID_MODELS: dict[str, type] = {}
"""Fluid models by name (for configs and the command line): every subclass of :class:`FluidModel`
declared with ``name=...``."""


class FluidModel:
    """Base class of fluid-model parameters (frozen dataclasses, typically).

    Subclasses implement :meth:`bind`. Declaring ``class M(FluidModel, name="m")`` registers the
    class in :data:`FLUID_MODELS` under that name. ``density`` [kg/m³] is the fluid's, checked
    against the robot's by :func:`eelsim.build_model` (neutral buoyancy); None skips the check.
    """

    name: ClassVar[str] = ""
    density: float | None = None

    def __init_subclass__(cls, *, name: str | None = None, **kwargs):
        super().__init_subclass__(**kwargs)
        if name is not None:
            if name in FLUID_MODELS and FLUID_MODELS[name].__qualname__ != cls.__qualname__:
                raise ValueError(f"fluid model name {name!r} is already taken by {FLUID_MODELS[name].__qualname__}")
            cls.name = name
            FLUID_MODELS[name] = cls

    def bind(self, bodies) -> FluidTerms:
        """The terms of this model on a robot whose bodies are ``bodies``.

        ``bodies`` (:class:`eelsim.robot.bodies.BodyGeometry`) has ``count`` (n+1), ``lengths``,
        ``semi_y``, ``semi_z`` (n+1,) and ``quadrature(points)`` → nodes, weights and section scales
        (n+1, Q) of every body.
        """
        raise NotImplementedError(f"{type(self).__name__}.bind")


@dataclass(frozen=True, eq=False)
class FastFluid:
    """How the compiled fast path computes a model's f'_ek: which compiled terms, and their data.

    reactive : "morison" | "kirchhoff"   the compiled velocity term of the added mass: β_amk of
        eq. (40), or Kirchhoff's V ×* (J^a V) − J^a [ω × v; 0].
    tail : bool                          add Lighthill's tail wrench at O_n.
    s, weight : (n+1, Q); c_lin : (n+1, Q, 3); c_roll : (n+1, Q)   drag nodes (zero-weight padding
        allowed), or None when the model has no drag.
    m1, m2 : (n+1, 3)                    diagonals of the added-mass moments m_1, m_2.
    tail_added_mass : (3,), tail_length : float   m_a at the tail tip and ℓ_n (tail term).
    tail_added_inertia : float           i_a = C_am1 r⁴ at the tail tip (the tail term's roll flux).
    """

    reactive: str
    tail: bool
    s: np.ndarray | None
    weight: np.ndarray | None
    c_lin: np.ndarray | None
    c_roll: np.ndarray | None
    m1: np.ndarray
    m2: np.ndarray
    tail_added_mass: np.ndarray
    tail_length: float
    tail_added_inertia: float = 0.0


class FluidTerms:
    """A fluid model's terms on one robot of ``n_bodies`` bodies (subclass and override
    :meth:`velocity_wrench`; the default added inertia is zero).

    Attributes
    ----------
    added_inertia : (n+1, 6, 6)  J^a_k, symmetric positive semi-definite, read-only.
    fast : FastFluid or None     the compiled form, None for the reference path only.
    """

    fast: FastFluid | None = None

    def __init__(self, n_bodies: int, added_inertia=None):
        J = np.zeros((n_bodies, 6, 6)) if added_inertia is None else np.array(added_inertia, dtype=float)
        if J.shape != (n_bodies, 6, 6):
            raise ValueError(f"added_inertia: expected shape ({n_bodies}, 6, 6), got {J.shape}")
        J.setflags(write=False)
        self.added_inertia = J

    @property
    def count(self) -> int:
        """n+1, the number of bodies."""
        return self.added_inertia.shape[0]

    def velocity_wrench(self, V: np.ndarray) -> np.ndarray:
        """f'_ek (..., n+1, 6) from the body twists V (..., n+1, 6), eq. (37)."""
        raise NotImplementedError(f"{type(self).__name__}.velocity_wrench")

    def drag_wrench(self, V: np.ndarray) -> np.ndarray:
        """The dissipative part of f'_ek (..., n+1, 6); zero unless the model has drag."""
        return np.zeros(np.shape(V))

    def wake_wrench(self, V: np.ndarray) -> np.ndarray:
        """The part of f'_ek whose power is shed into a wake (..., n+1, 6); zero by default."""
        return np.zeros(np.shape(V))
