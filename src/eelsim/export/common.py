"""What every export shares: the model check, each body's mass properties, number formatting.

References: paper eq. (18); docs/model.md §6, §10.
"""

from __future__ import annotations

import numpy as np

__all__ = ["body_inertias", "check_model", "finite", "fmt", "fmt_vec"]


def check_model(model):
    """TypeError unless ``model`` is an :class:`eelsim.EelModel`."""
    from ..robot.model import EelModel  # a core import is fine from an edge

    if not isinstance(model, EelModel):
        raise TypeError(f"model: expected an eelsim.EelModel (e.g. eelsim.paper_model()), got {type(model).__name__}")


def body_inertias(model):
    """Mass, centre of mass and inertia about the centre of mass of every body.

    Returns
    -------
    mass : (n+1,)  M_k [kg].
    com : (n+1, 3)  MS_k / M_k, expressed in Σ_k [m].
    inertia : (n+1, 3, 3)  I_k − M_k (|c|² 1 − c cᵀ), about the centre of mass, axes of Σ_k [kg·m²].
    """
    check_model(model)
    m = np.asarray(model.mass, dtype=float)
    c = model.first_moment / m[:, None]
    cc = np.einsum("ki,ki->k", c, c)[:, None, None] * np.eye(3) - np.einsum("ki,kj->kij", c, c)
    return m, c, model.inertia - m[:, None, None] * cc  # parallel-axis theorem


def finite(name, value, shape):
    """``value`` as a finite float array of exactly ``shape``; ValueError naming ``name`` otherwise."""
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a.tolist()}")
    return a


def fmt(x) -> str:
    return repr(float(x))  # shortest text that reads back as the same float64


def fmt_vec(v) -> str:
    return " ".join(fmt(x) for x in v)


def write_export(path, text: str, replace: bool):
    """``text`` written to ``path`` atomically, by the single-file rule of :mod:`eelsim.io.outputs`: an
    existing file is replaced only with ``replace`` (else OutputExistsError), a symlink, FIFO or device is
    refused (ValueError), never replaced; a reader never sees a half-written file."""
    from ..io.atomic import write_bytes

    return write_bytes(path, text.encode(), replace=replace)


def per_hinge(name, value, unit) -> np.ndarray | None:
    """None, or a number or 3 per-axis values (roll, pitch, yaw), each finite and > 0, as (3,)."""
    if value is None:
        return None
    try:
        a = np.array([np.nan]) if isinstance(value, (bool, str)) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.array([np.nan])
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape != (3,) or not np.all(np.isfinite(a) & (a > 0)):
        raise ValueError(f"{name}: expected a finite number > 0 [{unit}] or 3 of them (roll, pitch, yaw), or None, "
                         f"got {value!r}")
    return a
