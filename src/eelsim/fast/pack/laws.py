"""A motion law as one table for the compiled loops: its tree of primitives (:mod:`eelsim.robot.primitives`)
in postfix order, evaluated by :func:`eelsim.fast.kernels.laws.law_eval` on a small stack.

``ops`` (K, 4) int64: row 0 = [K, stack depth, n, 0]; then one row per primitive, [code, a, b, 0] with
``a`` (and ``b``) offsets into ``vals`` (float64):

- WAVE / ASYMMETRIC at a: [A, α, λ, T, t_f, axis, phase, κ], then E_k = A e^{α X_k}, sin a_k, cos a_k at
  X_1..X_{n+1} (3 (n+1) values, a_k = 2π X_k/λ + phase);
- OFFSET at a: [axis, δ, start, t_f, has stop, stop], then one weight per module (1: offset, 0: not);
- SAMPLES at a: [t0, t1, degree k, pieces P], the P + 1 breaks, then the power-basis coefficients
  (P, k + 1, 3n) of each piece (as scipy's PPoly);
- SUM: a = how many entries of the stack it adds; BLEND: a = how many laws, b = offset of [blend,
  start_0, …, start_{a−1}].

No law or combination compiles code of its own: every table has the same numba type.
"""

from __future__ import annotations

import numpy as np

from ...robot.gait import check_envelope, check_sample_modules
from ...robot.manoeuvres import check_offset_modules
from ...robot.primitives import Blend, Offset, Samples, Sum, Wave, compiled_primitive

__all__ = ["WAVE", "ASYMMETRIC", "OFFSET", "SAMPLES", "SUM", "BLEND", "law_supported", "pack_law", "no_law",
           "stack_depth", "pad_laws"]

WAVE, ASYMMETRIC, OFFSET, SAMPLES, SUM, BLEND = 1, 2, 3, 4, 5, 6
_PRIMITIVES = (Wave, Offset, Samples, Sum, Blend)


def _tree(law):
    """The primitive tree of ``law`` (records whose members are trees), or None if any part cannot compile."""
    p = law if isinstance(law, _PRIMITIVES) else compiled_primitive(law)
    if isinstance(p, (Sum, Blend)):
        kids = []
        for member in p.laws:
            k = _tree(member)
            if k is None:
                return None
            kids.append(k)
        return p._replace(laws=tuple(kids))
    return p if isinstance(p, _PRIMITIVES) else None


def law_supported(law) -> bool:
    """Whether the compiled loops evaluate ``law`` (every built-in motion law not overridden by a subclass)."""
    return _tree(law) is not None


def _size(vals):
    return sum(len(v) for v in vals)


def _emit(p, model, ops, vals):
    """Append the postfix rows of the tree ``p`` to ``ops`` and their values (a list of blocks) to ``vals``."""
    n, X = model.n_modules, model.joint_positions
    a = _size(vals)
    if isinstance(p, Wave):
        kappa = 0.0 if p.asymmetry is None else p.asymmetry
        check_envelope(p.amplitude * (1 + abs(kappa)), p.alpha, X)  # refused as the law's evaluate refuses it
        ak = 2 * np.pi * (X / p.wavelength) + p.phase
        vals += [[p.amplitude, p.alpha, p.wavelength, p.period, p.ramp_time, p.axis, p.phase, kappa],
                 p.amplitude * np.exp(p.alpha * X), np.sin(ak), np.cos(ak)]
        ops.append([WAVE if p.asymmetry is None else ASYMMETRIC, a, 0, 0])
    elif isinstance(p, Offset):
        check_offset_modules(p.modules, n)
        w = np.ones(n) if p.modules is None else np.isin(np.arange(1, n + 1), p.modules).astype(float)
        vals += [[p.axis, p.offset, p.start, p.ramp_time, p.stop is not None, 0.0 if p.stop is None else p.stop], w]
        ops.append([OFFSET, a, 0, 0])
    elif isinstance(p, Samples):
        m, k1 = p.coefficients.shape[:2]
        check_sample_modules(p.coefficients.shape[2], n)
        vals += [[p.t0, p.t1, k1 - 1, m], p.breaks, np.ravel(p.coefficients)]
        ops.append([SAMPLES, a, 0, 0])
    elif isinstance(p, Sum):
        for q in p.laws:
            _emit(q, model, ops, vals)
        ops.append([SUM, len(p.laws), 0, 0])
    else:  # Blend
        for q in p.laws:
            _emit(q, model, ops, vals)
        b = _size(vals)
        vals += [[p.blend, *p.starts]]
        ops.append([BLEND, len(p.laws), b, 0])


def stack_depth(ops) -> int:
    """The deepest the evaluation stack gets over the postfix rows ``ops`` (row 0 excluded)."""
    sp = depth = 0
    for code, a, _, _ in ops:
        sp = sp - a + 1 if code in (SUM, BLEND) else sp + 1
        depth = max(depth, sp)
    return depth


def pack_law(law, model):
    """(ops, vals) of ``law`` on ``model`` (see the module docstring); ValueError for a law the compiled
    loops do not evaluate, or one the law itself would refuse on this model."""
    tree = _tree(law)
    if tree is None:
        raise ValueError(f"gait: the compiled loops evaluate the built-in motion laws (eelsim.robot.primitives), "
                         f"got {type(law).__name__}")
    ops: list = []
    vals: list = []
    _emit(tree, model, ops, vals)
    head = [len(ops) + 1, stack_depth(ops), model.n_modules, 0]
    return np.array([head] + ops, dtype=np.int64), np.concatenate([np.asarray(v, dtype=np.float64) for v in vals])


def no_law(n: int):
    """The table of no motion law (for a controller that reads none, the CPG): evaluating it does nothing."""
    return np.array([[1, 1, n, 0]], dtype=np.int64), np.zeros(1)


def pad_laws(tables):
    """The tables [(ops, vals), …] of a batch as two arrays (B, K, 4), (B, V), zero-padded (row 0 of
    each member's ops says how many rows are its own)."""
    K = max(o.shape[0] for o, _ in tables)
    V = max(v.shape[0] for _, v in tables)
    ops, vals = np.zeros((len(tables), K, 4), dtype=np.int64), np.zeros((len(tables), V))
    for b, (o, v) in enumerate(tables):
        ops[b, :o.shape[0]], vals[b, :v.shape[0]] = o, v
    return ops, vals
