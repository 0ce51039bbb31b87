"""Layer 1, fluid models behind one small interface (paper section V; docs/model.md §11,
docs/fluid_models.md).

:class:`FluidModel` (parameters) binds to a robot's bodies as :class:`FluidTerms` (its added inertia
J^a_k and its velocity wrench f'_ek); the dynamics never asks which model it is. Imports only
:mod:`eelsim.core`.
"""

from .base import FLUID_MODELS, FastFluid, FluidModel, FluidTerms
from .strip import (
    Kirchhoff,
    Lighthill,
    Morison,
    StripFluid,
    StripTerms,
    added_inertia,
    added_mass_bias,
    drag_wrench,
    kirchhoff_bias,
    tail_wrench,
)

__all__ = ["FLUID_MODELS", "FastFluid", "FluidModel", "FluidTerms", "Kirchhoff", "Lighthill", "Morison",
           "StripFluid", "StripTerms", "added_inertia", "added_mass_bias", "drag_wrench", "kirchhoff_bias",
           "tail_wrench"]
