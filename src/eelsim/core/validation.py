"""Input checks shared by the public boundary of every layer.

Each raises ``ValueError`` (or ``TypeError`` for a value of the wrong kind) with a message that
starts with the argument's name, shows the value and says what is allowed (STYLE: "expected …,
got …"). Inner kernels never check.
"""

from __future__ import annotations

import math
import reprlib

import numpy as np

__all__ = ["real_array", "real_number", "integer", "boolean", "finite_array", "check_joint_arrays", "joint_arrays",
           "check_shapes", "check_out"]


def real_array(name: str, value, expected: str) -> np.ndarray:
    """``value`` as a float array; ``expected`` completes "{name}: expected …" in the errors.

    Raises ValueError for non-numeric input and TypeError for complex input (which numpy would
    otherwise truncate to its real part with only a ComplexWarning).
    """
    try:
        is_complex = np.iscomplexobj(value)
        arr = None if is_complex else np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {expected}, got {reprlib.repr(value)} ({exc})") from None
    if is_complex:
        raise TypeError(f"{name}: expected real numbers, got complex values {reprlib.repr(value)}")
    return arr


def _bounds(low, strict, high, unit) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if strict else '≥'} {low:g}")
    if high is not None:
        parts.append(f"≤ {high:g}")
    return (" " + " and ".join(parts) if parts else "") + (f" [{unit}]" if unit else "")


def real_number(name: str, value, *, low: float | None = None, strict: bool = False, high: float | None = None,
                unit: str = "", why: str = "") -> float:
    """A finite real number within the bounds (``strict`` makes ``low`` exclusive), as a float.

    ``why`` (the reason for the bounds) is shown when a finite number falls outside them (outside
    ``high``, or outside a ``low`` other than the sign rule 0).
    """
    want = f"a finite number{_bounds(low, strict, high, unit)}"
    if isinstance(value, (bool, np.bool_, str, bytes)) or isinstance(value, (complex, np.complexfloating)):
        kind = TypeError if isinstance(value, (complex, np.complexfloating)) else ValueError
        raise kind(f"{name}: expected {want}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {want}, got {reprlib.repr(value)}") from None
    bad = not math.isfinite(v) or (low is not None and (v < low or (strict and v == low))) or \
        (high is not None and v > high)
    if bad:
        # the reason is for the plausibility bounds, not for the sign rule low = 0
        reason = f" ({why})" if why and math.isfinite(v) and ((high is not None and v > high) or
                                                              (low is not None and low != 0 and v < low)) else ""
        shown = value.item() if isinstance(value, np.generic) else value
        raise ValueError(f"{name}: expected {want}{reason}, got {shown!r}")
    return v


def integer(name: str, value, *, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool, not a float) within the bounds."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or \
            (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name}: expected an integer{_bounds(low, False, high, '')}, got {value!r}")
    return int(value)


def boolean(name: str, value) -> bool:
    """True or False (numpy booleans accepted), else TypeError."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: expected true or false, got {value!r}")
    return bool(value)


def finite_array(name: str, value, shape: tuple, hint: str = "") -> np.ndarray:
    """A real, finite float array of exactly ``shape`` (``hint`` ends the shape error)."""
    a = real_array(name, value, f"an array of real numbers of shape {shape}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}{hint}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {reprlib.repr(a.tolist())}")
    return a


def check_joint_arrays(n: int, head_twist, theta, theta_dot, theta_ddot):
    """The arguments of the dynamics as float arrays: ``head_twist`` (6,) and Θ, Θ̇, Θ̈ (n, 3)."""
    rows = " (columns θ, φ, ψ; row k−1 = module k)"
    return (finite_array("head_twist", head_twist, (6,), " ([v; ω] in Σ_0)"),
            finite_array("theta", theta, (n, 3), rows), finite_array("theta_dot", theta_dot, (n, 3), rows),
            finite_array("theta_ddot", theta_ddot, (n, 3), rows))


def joint_arrays(n: int, head_twist, theta, theta_dot, theta_ddot) -> tuple:
    """The dynamics arguments as real float arrays of the shapes of :func:`check_joint_arrays`, with
    finiteness unchecked: what ``check=False`` still checks (named errors for ragged, non-numeric or
    complex input, which the kernels would otherwise see)."""
    arrs = tuple(real_array(name, a, f"an array of real numbers of shape {shape}") for name, a, shape in
                 zip(("head_twist", "theta", "theta_dot", "theta_ddot"), (head_twist, theta, theta_dot, theta_ddot),
                     ((6,), (n, 3), (n, 3), (n, 3)), strict=True))
    check_shapes(n, *arrs)
    return arrs


def check_shapes(n: int, head_twist, theta, theta_dot, theta_ddot) -> None:
    """Only the shapes of :func:`check_joint_arrays` (what ``check=False`` still checks)."""
    for name, a, shape in (("head_twist", head_twist, (6,)), ("theta", theta, (n, 3)), ("theta_dot", theta_dot, (n, 3)),
                           ("theta_ddot", theta_ddot, (n, 3))):
        if np.shape(a) != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {np.shape(a)}")


def check_out(out) -> None:
    """An ``out=`` buffer for a head acceleration: a writable C-contiguous float64 array of shape (6,)."""
    if not (type(out) is np.ndarray and out.dtype == np.float64 and out.shape == (6,) and out.flags.c_contiguous
            and out.flags.writeable):
        raise ValueError(f"out: expected a writable C-contiguous float64 array of shape (6,), got {reprlib.repr(out)}")
