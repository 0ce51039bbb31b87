"""Plain-array layouts of a model, its work buffer and a gait, for the compiled kernels.

Nothing here needs numba. A model is packed once into one float64 buffer ``buf`` and one int64
header ``hdr`` (a single buffer keeps the per-call cost of a compiled entry point low: every array
argument costs about 65 ns to unbox); the packed form is cached on the model.

Header ``hdr`` (int64): the slots ``H_*`` below —

* n; the fluid's compiled terms (``REACTIVE``: 0 none, 1 the Morison term β_am of eq. (40), 2 the
  Kirchhoff term; drag when there are drag nodes; the Lighthill tail term when ``H_TAIL`` is 1);
  whether legs are modelled;
* offsets into ``buf`` of d (n), MS (n+1, 3), I (n+1, 3, 3), J^tot (n+1, 6, 6), J^a (n+1, 6, 6),
  m1, m2 (n+1, 3), X (n+1) = X_1..X_{n+1}, the drag nodes (M, 6) = [s, weight, C_ld1 r, C_ld2 r,
  C_ld3 r, C_ad1 r⁴], the legs (n, 26) = [L, c, σ_1, σ_2, opposed, A_1, A_2, ^kP_C1, ^kP_C2, I_a, F_v,
  F_s] and the tail data (4) = [m_a(ℓ_n) diagonal, ℓ_n];
* the offsets of every field of the work buffer (:data:`WORK_FIELDS`: the fields of
  :class:`~eelsim.dynamics.results.InverseDynamicsResult` in its layout, then the scratch β^c, J^c
  and the Cholesky factor of J^c_0) and its size;
* node_start (n+2): the drag nodes of body k are rows node_start[k]:node_start[k+1].
"""

from __future__ import annotations

import numpy as np

from ..dynamics.results import RESULT_FIELDS, result_layout
from ..robot.gait import AXES, GaitSum, TravellingWave

__all__ = ["PackedModel", "packed", "pack_model", "pack_gait", "gait_supported", "unsupported_reason",
           "WORK_FIELDS", "REACTIVE", "LEG_WIDTH", "NODE_WIDTH", "WAVE_WIDTH"]

REACTIVE = {"morison": 1, "kirchhoff": 2}  # FastFluid.reactive → hdr[H_REACTIVE]; 0 = no fluid
LEG_WIDTH, NODE_WIDTH = 26, 6
WAVE_WIDTH = 8  # A, α, λ, T, t_f, axis, phase, unused
SCRATCH_FIELDS = (("betac", ("b", 6)), ("Jc", ("b", 6, 6)), ("L", (6, 6)))
WORK_FIELDS = tuple(name for name, _ in RESULT_FIELDS) + tuple(name for name, _ in SCRATCH_FIELDS)

# header slots
H_N, H_REACTIVE, H_TAIL, H_LEGS = 0, 1, 2, 3
H_D, H_MS, H_I, H_JT, H_JA, H_M1, H_M2, H_X, H_NODES, H_LEG, H_TAILDATA = range(4, 15)
H_WORK = 15  # hdr[H_WORK + i] = offset of WORK_FIELDS[i] in the work buffer
H_WORK_SIZE = H_WORK + len(WORK_FIELDS)
H_RESULT_SIZE = H_WORK_SIZE + 1  # the InverseDynamicsResult part comes first
H_NODE_START = H_RESULT_SIZE + 1


class PackedModel:
    """A model as (buf float64, hdr int64); ``n`` modules, ``work_size`` floats of work buffer."""

    __slots__ = ("buf", "hdr", "n", "has_legs", "work_size", "result_size")

    def __init__(self, buf, hdr):
        self.buf, self.hdr = buf, hdr
        self.n, self.has_legs = int(hdr[H_N]), bool(hdr[H_LEGS])
        self.work_size, self.result_size = int(hdr[H_WORK_SIZE]), int(hdr[H_RESULT_SIZE])


def unsupported_reason(model) -> str | None:
    """None when the fast path can compute ``model``, else what it does not support (a phrase)."""
    terms = model.fluid_terms
    if terms is not None and (getattr(terms, "fast", None) is None or terms.fast.reactive not in REACTIVE):
        return (f"the fluid model {type(model.fluid).__name__} (it has no compiled form; the fast path runs "
                f"{', '.join(sorted(REACTIVE))}-type strip models)")
    return None


def _leg_rows(modules):
    rows = np.zeros((len(modules), LEG_WIDTH))
    for j, g in enumerate(modules):
        rows[j] = [g.rod_length, g.crank_length, g.branch[0], g.branch[1], float(g.opposed), *g.pivot1, *g.pivot2,
                   *g.platform_point1, *g.platform_point2, *g.rotor_inertia, *g.viscous_friction, *g.coulomb_friction]
    return rows


def _work_offsets(n):
    fields, o = result_layout(n)
    offsets = [fields[name][0] for name, _ in RESULT_FIELDS]
    result_size = o
    for _, sym in SCRATCH_FIELDS:
        offsets.append(o)
        o += int(np.prod([{"n": n, "b": n + 1}.get(d, d) for d in sym]))
    return offsets, result_size, o


def pack_model(model) -> PackedModel:
    """Pack ``model`` (an :class:`eelsim.EelModel` whose fluid has a compiled form, or none)."""
    why = unsupported_reason(model)
    if why is not None:
        raise ValueError(f"model.fluid: the fast path cannot run {why}")
    n = model.n_modules
    nb = n + 1
    fast = None if model.fluid_terms is None else model.fluid_terms.fast
    zeros3 = np.zeros((nb, 3))
    Ja, m1, m2 = np.zeros((nb, 6, 6)), zeros3, zeros3
    nodes, counts, tail = np.zeros((0, NODE_WIDTH)), np.zeros(nb, int), np.zeros(4)
    if fast is not None:
        Ja, m1, m2 = model.fluid_terms.added_inertia, fast.m1, fast.m2
        tail = np.r_[fast.tail_added_mass, fast.tail_length]
        if fast.s is not None:
            keep = fast.weight != 0.0  # the reference pads bodies with zero-weight nodes
            counts = keep.sum(axis=1)
            nodes = np.column_stack([fast.s[keep], fast.weight[keep], fast.c_lin[keep], fast.c_roll[keep]])
    legs = _leg_rows(model.modules) if model.modules else np.zeros((0, LEG_WIDTH))
    parts = [model.joint_offsets, model.first_moment, model.inertia, model.inertia_total, Ja, m1, m2,
             model.joint_positions, nodes, legs, tail]
    offsets = np.cumsum([0] + [p.size for p in parts])
    buf = np.ascontiguousarray(np.concatenate([np.ravel(p) for p in parts]), dtype=np.float64)
    hdr = np.zeros(H_NODE_START + nb + 1, dtype=np.int64)
    hdr[H_N], hdr[H_LEGS] = n, bool(model.modules)
    hdr[H_REACTIVE] = 0 if fast is None else REACTIVE[fast.reactive]
    hdr[H_TAIL] = 0 if fast is None else int(fast.tail)
    hdr[H_D:H_TAILDATA + 1] = offsets[:-1]
    work, result_size, work_size = _work_offsets(n)
    hdr[H_WORK:H_WORK_SIZE] = work
    hdr[H_WORK_SIZE], hdr[H_RESULT_SIZE] = work_size, result_size
    hdr[H_NODE_START:] = np.concatenate([[0], np.cumsum(counts)])
    return PackedModel(buf, hdr)  # writable: numba types read-only arrays differently


def packed(model) -> PackedModel:
    """The :class:`PackedModel` of ``model``, packed on first use and kept in ``model.cache``."""
    pk = model.cache.get("fast")
    if pk is None:
        pk = model.cache["fast"] = pack_model(model)
    return pk


def _waves(gait, out):
    if type(gait) is TravellingWave:
        out.append([gait.amplitude, gait.alpha, gait.wavelength, gait.period, gait.ramp_time, AXES[gait.axis],
                    gait.phase, 0.0])
        return True
    if type(gait) is GaitSum:
        return all(_waves(law, out) for law in gait.laws)
    return False


def gait_supported(gait) -> bool:
    """True when the gait can be evaluated inside the compiled loop (TravellingWave, GaitSum of them)."""
    return _waves(gait, [])


def pack_gait(gait, model):
    """(waves (W, 8), amps (W, n+1)): rows [A, α, λ, T, t_f, axis, phase, 0] of the travelling waves of
    ``gait`` in sum order, and A e^{α X_k} at X_1..X_{n+1}."""
    rows: list = []
    if not _waves(gait, rows):
        raise ValueError(f"gait: the compiled loop supports TravellingWave and GaitSum of them, "
                         f"got {type(gait).__name__}")
    waves = np.array(rows, dtype=np.float64).reshape(-1, WAVE_WIDTH)
    X = model.joint_positions
    amps = np.ascontiguousarray([w[0] * np.exp(w[1] * X) for w in waves]).reshape(len(waves), len(X))
    return waves, amps
