"""Array helpers of the fast path's Python entry points."""

from __future__ import annotations

import numpy as np

from ..sim.options import check_model
from .pack.model import packed

__all__ = ["c_array", "packed_model"]

_F8 = np.dtype(np.float64)


def c_array(x):
    """x as a C-contiguous, writable float64 array (the one type the entry kernels are compiled for)."""
    if type(x) is np.ndarray and x.dtype is _F8 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=np.float64, order="C")


def packed_model(model):
    """The PackedModel of ``model``; for anything but an EelModel, the TypeError of the reference API."""
    try:
        return packed(model)
    except (AttributeError, TypeError):
        check_model(model)
        raise
