"""Plain-array layouts of a model, its work buffer and a gait, for the compiled kernels.

Nothing here needs numba. A model is packed once into one float64 buffer ``buf`` and one int64
header ``hdr`` (a single buffer keeps the per-call cost of a compiled entry point low: every array
argument costs about 65 ns to unbox); the packed form is cached on the model.

Header ``hdr`` (int64): the slots ``H_*`` below —

* n; the fluid's compiled terms (``REACTIVE``: 0 none, 1 the Morison term β_am of eq. (40), 2 the
  Kirchhoff term; drag when there are drag nodes; the Lighthill tail term when ``H_TAIL`` is 1);
  whether legs are modelled;
* offsets into ``buf`` of d (n), MS (n+1, 3), I (n+1, 3, 3), J^tot (n+1, 6, 6), J^a (n+1, 6, 6),
  m1, m2 (n+1, 3), X (n+1) = X_1..X_{n+1}, the drag nodes as four blocks of M (s, weight, C_ld2 r,
  C_ld3 r: contiguous, so the node loop reads them in order), the per-body drag sums (n+1, 2) =
  [Σ weight C_ld1 r, Σ weight C_ad1 r⁴] (the axial force and roll moment are |v_x| v_x and |ω_x| ω_x
  times these), the legs (n, 26) = [L, c, σ_1, σ_2, opposed, A_1, A_2, ^kP_C1, ^kP_C2, I_a, F_v, F_s]
  and the tail data (5) = [m_a(ℓ_n) diagonal, ℓ_n, i_a(ℓ_n)], the gravity data (1 + 4(n+1)) =
  [g, Δm_k (n+1), ΔMS_k (n+1, 3)] (docs/model.md §21; ``H_GRAVITY`` is 1 when g ≠ 0);
* the first row of every field of the work buffers (:data:`WORK_FIELDS`) and the length of each of
  the four buffers: they are those of :class:`~eelsim.dynamics.results.InverseDynamicsResult`
  (rows of 6, 3, 3×3, 6×6 values) followed by the scratch β^c, J^c and the Cholesky factor of J^c_0;
* node_start (n+2): the drag nodes of body k are rows node_start[k]:node_start[k+1].
"""

from __future__ import annotations

import numpy as np

from ...core.derived import PerObject
from ...dynamics.results import RESULT_FIELDS, buffer_size, forward_layout, result_layout
from ...sim.options import check_model

__all__ = ["PackedModel", "packed", "pack_model", "unsupported_reason",
           "WORK_FIELDS", "PASS_FIELDS", "EXTRA_FIELDS", "work_layout", "REACTIVE", "LEG_WIDTH",
           "LEG_IA", "LEG_FV", "LEG_FS", "LANES", "LANE_PARAMS", "LEG_ROD", "LEG_CRANK", "LEG_BRANCH", "LEG_OPPOSED",
           "LEG_PIVOT", "LEG_PLATFORM"]

REACTIVE = {"morison": 1, "kirchhoff": 2}  # FastFluid.reactive → hdr[H_REACTIVE]; 0 = no fluid
# a leg row (_leg_rows), by field: the rod length L, the crank length c, the branches σ_1, σ_2, the opposed
# mounting flag, the pivots A_1, A_2 (3 each), the platform points ^kP_C1, ^kP_C2 (3 each), then the motors'
# I_a, F_v, F_s (3 each)
LEG_ROD, LEG_CRANK, LEG_BRANCH, LEG_OPPOSED, LEG_PIVOT, LEG_PLATFORM = 0, 1, 2, 4, 5, 11
LEG_IA, LEG_FV, LEG_FS = 17, 20, 23
LEG_WIDTH = 26
# modules per block of the legs' lane table (LLVM's loop vectoriser leaves loops of under 16 trips
# alone) and the parameters of each: the leg row's geometry, before the motors'
LANES, LANE_PARAMS = 16, LEG_IA
SCRATCH_FIELDS = (("betac", 0, "b"), ("Jc", 3, "b"), ("L", 3, 1))  # (name, buffer, rows)
# the arrays of the three passes (kernels.Work), then those only the full inverse dynamics fills (kernels.Extra)
PASS_FIELDS = ("R_child_parent", "body_twists", "gamma", "rel_omega", "rel_omega_dot", "fluid_velocity_wrenches",
               "body_accelerations", "wrenches", "betac", "Jc", "L")
EXTRA_FIELDS = ("fluid_wrenches", "generalized_forces", "T", "offsets", "motor_angles", "motor_rates",
                "motor_accelerations", "motor_torques")
WORK_FIELDS = PASS_FIELDS + EXTRA_FIELDS

# header slots
H_N, H_REACTIVE, H_TAIL, H_LEGS, H_GRAVITY = 0, 1, 2, 3, 4
H_D, H_MS, H_I, H_JT, H_JA, H_M1, H_M2, H_X, H_NODES, H_DRAG, H_LEG, H_TAILDATA, H_GDATA, H_LANES = range(5, 19)
H_WORK = 19  # hdr[H_WORK + i] = offset of WORK_FIELDS[i] in the work buffer
H_EXTRA = H_WORK + len(PASS_FIELDS)  # the first Extra field
H_ROWS = H_WORK + len(WORK_FIELDS)  # hdr[H_ROWS + g] = rows of work buffer g (GROUPS order)
H_NODE_START = H_ROWS + 4


class PackedModel:
    """A model as (buf float64, hdr int64); ``n`` modules; ``work_rows`` (4,) and ``work_size``: the
    rows of each group of the work buffer and its float64 entries."""

    __slots__ = ("buf", "hdr", "n", "has_legs", "gravity", "work_rows", "work_size", "zero_rows", "forward_size")

    def __init__(self, buf, hdr):
        self.buf, self.hdr = buf, hdr
        self.n, self.has_legs, self.gravity = int(hdr[H_N]), bool(hdr[H_LEGS]), bool(hdr[H_GRAVITY])
        self.work_rows = tuple(int(r) for r in hdr[H_ROWS:H_ROWS + 4])
        self.work_size = buffer_size(self.work_rows)
        self.zero_rows = np.zeros((self.n, 3))  # the (n, 3) zeros of an absent torque (kernels never write inputs)
        self.forward_size = forward_layout(self.n)[1]  # the flat output of the compiled forward dynamics


def unsupported_reason(model) -> str | None:
    """None when the fast path can compute ``model``, else what it does not support (a phrase)."""
    try:
        terms = model.fluid_terms
    except AttributeError:
        check_model(model)  # not an EelModel: the TypeError of the reference API
        raise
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


def _lane_table(rows):
    """The legs' geometry (the first LANE_PARAMS entries of each leg row) in blocks of LANES modules, one
    parameter after another, the last module repeated into the last block's spare lanes: the layout
    eelsim.fast.kernels.motors.legs_rate_map computes LANES modules at a time from (in SIMD registers)."""
    n = len(rows)
    blocks = -(-n // LANES)
    pick = np.minimum(np.arange(blocks * LANES), n - 1)
    return rows[pick, :LANE_PARAMS].reshape(blocks, LANES, LANE_PARAMS).transpose(0, 2, 1)


def work_layout(n):
    """(first row by WORK_FIELDS name, rows of each buffer, extra rows beyond the result's)."""
    fields, rows = result_layout(n)
    first = {name: fields[name][1] for name, _ in RESULT_FIELDS}
    rows, extra = list(rows), [0, 0, 0, 0]
    for name, g, count in SCRATCH_FIELDS:
        first[name] = rows[g]
        k = n + 1 if count == "b" else count
        rows[g] += k
        extra[g] += k
    return first, tuple(rows), tuple(extra)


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
    nodes, sums, counts, tail = np.zeros((4, 0)), np.zeros((nb, 2)), np.zeros(nb, int), np.zeros(5)
    if fast is not None:
        Ja, m1, m2 = model.fluid_terms.added_inertia, fast.m1, fast.m2
        tail = np.r_[fast.tail_added_mass, fast.tail_length, fast.tail_added_inertia]
        if fast.s is not None:
            keep = fast.weight != 0.0  # the reference pads bodies with zero-weight nodes
            counts = keep.sum(axis=1)
            nodes = np.stack([fast.s[keep], fast.weight[keep], fast.c_lin[..., 1][keep], fast.c_lin[..., 2][keep]])
            sums = np.stack([(fast.weight * fast.c_lin[..., 0]).sum(1), (fast.weight * fast.c_roll).sum(1)], 1)
    legs = _leg_rows(model.modules) if model.modules else np.zeros((0, LEG_WIDTH))
    grav = np.r_[model.gravity, model.net_mass, np.ravel(model.net_first_moment)]
    lanes = _lane_table(legs) if model.modules else np.zeros(0)
    parts = [model.joint_offsets, model.first_moment, model.inertia, model.inertia_total, Ja, m1, m2,
             model.joint_positions, nodes, sums, legs, tail, grav, lanes]
    offsets = np.cumsum([0] + [p.size for p in parts])
    buf = np.ascontiguousarray(np.concatenate([np.ravel(p) for p in parts]), dtype=np.float64)
    hdr = np.zeros(H_NODE_START + nb + 1, dtype=np.int64)
    hdr[H_N], hdr[H_LEGS], hdr[H_GRAVITY] = n, bool(model.modules), model.gravity != 0.0
    hdr[H_REACTIVE] = 0 if fast is None else REACTIVE[fast.reactive]
    hdr[H_TAIL] = 0 if fast is None else int(fast.tail)
    hdr[H_D:H_LANES + 1] = offsets[:-1]
    first, rows, _ = work_layout(n)
    hdr[H_WORK:H_ROWS] = [first[name] for name in WORK_FIELDS]
    hdr[H_ROWS:H_ROWS + 4] = rows
    hdr[H_NODE_START:] = np.concatenate([[0], np.cumsum(counts)])
    return PackedModel(buf, hdr)  # writable: numba types read-only arrays differently


PACKED = PerObject()
"""model → its :class:`PackedModel` (beside the frozen model, not in it; gone with the model)."""


def packed(model) -> PackedModel:
    """The :class:`PackedModel` of ``model``, packed on first use and kept in :data:`PACKED`."""
    pk = PACKED.get(model)
    if pk is None:
        pk = PACKED[model] = pack_model(model)
    return pk
