"""The workspace of a parallel module: how far along a ray s·Θ the legs stay reachable and regular.

:func:`workspace_margin` returns, for each module k and pose Θ_k, the largest s such that s'Θ_k is
reachable and non-singular for every s' ≤ s (the margin: the pose is inside with room to spare iff
s > 1). It is the one margin search of eelsim: :func:`eelsim.check_gait` runs it over every module
and sample of a gait at once.

The search, vectorised over all rays: a grid scan over [0, s_max] (halved for short rays while its
step in pose space stays ≤ 0.05 rad) that stops at a ray's first failing sample and takes one
sample past s_max, so a singular set touched in the last grid interval is seen; golden-section
refinement of the interior local minima of the feasibility measure before the first failure,
which catches singular sets a ray only touches (pure yaw at ψ = π/2) and thin non-convex
excursions; then bisection of the first failing bracket.

References: paper appendix (43)–(45); docs/model.md §9.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import SINGULAR_TOL, GeometryArrays, GeometryLike, geometry_arrays
from .legs import feasibility, module_array

__all__ = ["workspace_margin", "ray_margins", "stop_box", "POSE_STEP", "YAW_STOP", "STOP_MARGIN"]

_CHUNK = 1 << 16  # scan elements (samples × rays) per batch: bounds the memory of the temporaries
_RAYS = 40000  # rays per search (bounds the memory of the scan table)
POSE_STEP = 0.05  # [rad] coarsest scan step in pose space (the default grid has 0.1 ‖Θ‖ per step)
YAW_STOP = 0.8  # [rad] the default stops' yaw half-width (stop_box): the swimming axis first
STOP_MARGIN = 0.03  # [rad] room left between the stops and the workspace's edge, on every axis: a compliant stop
# is always penetrated (random joint torques of ±1 N m: up to 0.055, 0.041, 0.070 rad in roll, pitch, yaw)
_PITCH_CAP = math.acos(SINGULAR_TOL)  # |cos φ| = 1e-3: Ω of eq. 12 is singular beyond


def workspace_margin(geometry: GeometryLike, theta, *, s_max: float = 10.0, samples: int = 101,
                     iterations: int = 50) -> np.ndarray:
    """Largest s ∈ [0, s_max] such that s'Θ_k is reachable and non-singular for all s' ≤ s.

    Parameters
    ----------
    geometry : ModuleGeometry or sequence of n
    theta : (n, 3)
        Direction and scale of each ray, Θ_k [rad].
    s_max, samples, iterations : the search: its cap, grid samples over [0, s_max] and the
        golden-section and bisection steps.

    Returns
    -------
    s : (n,)
        s > 1: Θ_k is inside with margin; s = s_max: no failure found on the ray.
    """
    theta = module_array("theta", theta)
    if not (np.isfinite(s_max) and s_max > 0) or int(samples) < 3 or int(iterations) < 1:
        raise ValueError(f"workspace_margin: expected s_max > 0, samples ≥ 3, iterations ≥ 1, "
                         f"got {s_max!r}, {samples!r}, {iterations!r}")
    g = geometry_arrays(geometry, len(theta))
    return ray_margins(g, theta, float(s_max), int(samples), int(iterations))[0]


def ray_margins(g: GeometryArrays, theta, s_max: float, samples: int, iterations: int):
    """(lo, hi) per ray (M,), one geometry row per ray: lo = the margin (≤ s_max); hi > lo a failing
    scale (≥ s_max if none was found)."""
    out = [_ray_margins_chunk(g.take(r), theta[r], s_max, samples, iterations)
           for r in np.array_split(np.arange(len(theta)), max(1, -(-len(theta) // _RAYS)))]
    return np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out])


def _grid_sizes(theta, s_max, samples):
    """Scan samples per ray: ``samples`` over [0, s_max], halved while the pose step stays ≤ POSE_STEP."""
    reach = s_max * np.abs(theta).max(-1)  # ‖s_max Θ‖_∞ [rad]
    K, k = np.full(len(theta), samples), samples
    while (k - 1) % 2 == 0 and (k - 1) // 2 + 1 >= 5:
        k = (k - 1) // 2 + 1
        K = np.where(reach <= POSE_STEP * (k - 1), k, K)
    return K


def _ray_margins_chunk(G, theta, s_max, samples, iterations):
    M = len(theta)
    tol = SINGULAR_TOL
    lo, hi = np.full(M, s_max), np.full(M, s_max)
    cand = []  # (rays, lo, hi) brackets [good, failing]
    K = _grid_sizes(theta, s_max, samples)
    for k in np.unique(K):
        rb = np.flatnonzero(K == k)
        # k samples on [0, s_max] and one beyond, so that the last one is interior (a touch there is seen)
        s = s_max / (k - 1) * np.arange(k + 1)
        # march outwards in blocks; a ray stops at its first failing sample
        m = np.full((k + 1, len(rb)), np.inf)
        jfail = np.full(len(rb), k + 1)
        act, block = np.arange(len(rb)), max(4, _CHUNK // max(len(rb), 1))
        for j0 in range(0, k + 1, block):
            j1 = min(k + 1, j0 + block)
            mb = feasibility(G.take(rb[act]), s[j0:j1, None, None] * theta[rb[act]])
            m[j0:j1, act] = mb
            bad = mb < tol
            out = bad.any(0)
            jfail[act[out]] = j0 + np.argmax(bad[:, out], 0)
            act = act[~out]
            if not len(act):
                break
        f = jfail <= k
        cand.append((rb[f], s[np.maximum(jfail[f] - 1, 0)], s[jfail[f]]))
        # interior local minima before the first failure: a singular set may be touched between samples
        jj, kk = np.nonzero((m[1:-1] < m[:-2]) & (m[1:-1] <= m[2:]) & (m[1:-1] >= tol))
        keep = jj + 1 < jfail[kk]
        cand.append(_golden(G, theta, rb[kk[keep]], s[jj[keep]], s[jj[keep] + 2], iterations))
    rays, blo, bhi = (np.concatenate(v) for v in zip(*cand, strict=True))
    # the earliest failing bracket of each ray
    order = np.lexsort((bhi, rays))
    first = order[np.r_[True, rays[order][1:] != rays[order][:-1]]] if len(order) else order
    act = rays[first]
    lo[act], hi[act] = blo[first], bhi[first]
    # bisection of the first failure
    Ga, ta, la, ha = G.take(act), theta[act], lo[act], hi[act]
    for _ in range(iterations):
        mid = 0.5 * (la + ha)
        good = feasibility(Ga, mid[:, None] * ta) >= tol
        la, ha = np.where(good, mid, la), np.where(good, ha, mid)
    lo[act], hi[act] = la, ha
    return np.minimum(lo, s_max), hi


def _golden(G, theta, rays, a, b, iterations):
    """Golden-section search of the measure's minimum on [a, b] per ray; returns failing brackets."""
    tol, gr = SINGULAR_TOL, (math.sqrt(5.0) - 1) / 2
    a0, found = a.copy(), np.full(len(rays), np.nan)
    act = np.arange(len(rays))  # brackets still searched: a probe that fails ends the search
    a, b = a.copy(), b.copy()
    for _ in range(iterations):
        Gk, tk, aa, bb = G.take(rays[act]), theta[rays[act]], a[act], b[act]
        c1, c2 = bb - gr * (bb - aa), aa + gr * (bb - aa)
        m1, m2 = feasibility(Gk, c1[:, None] * tk), feasibility(Gk, c2[:, None] * tk)
        left = m1 < m2
        a[act], b[act] = np.where(left, aa, c1), np.where(left, c2, bb)
        hit = (m1 < tol) | (m2 < tol)
        found[act[hit]] = np.where(m1[hit] < tol, c1[hit], c2[hit])
        act = act[~hit]
        if not len(act):
            break
    x = 0.5 * (a[act] + b[act])
    fail_x = feasibility(G.take(rays[act]), x[:, None] * theta[rays[act]]) < tol
    found[act[fail_x]] = x[fail_x]
    f = ~np.isnan(found)
    return rays[f], a0[f], found[f]


def stop_box(geometry) -> np.ndarray:
    """The default joint stops of a module of ``geometry``: a box ``[[θ_lo, θ_hi], [φ_lo, φ_hi], [ψ_lo, ψ_hi]]``
    (3, 2) [rad], centred on the home pose, inside the workspace with :data:`STOP_MARGIN` to spare on every
    axis (the box grown by the margin is inscribed in it: every pose reachable and non-singular), computed
    once per geometry (cached).

    The workspace is far from a box: its yaw range shrinks fast with pitch (the paper's module: ψ ∈ ±1.565
    at θ = φ = 0, [−0.995, 1.345] at φ = 0.1), so the box of largest volume (±0.29, ±0.31, ±0.35 rad) would
    stop the paper's gait, whose tail joint swings to 0.664 rad in yaw. The swimming axis comes first: the
    yaw half-width is :data:`YAW_STOP` (or 90 % of the module's planar yaw reach less the margin, if less),
    and roll and pitch get the largest half-widths the workspace then admits with the margin, in proportion to
    their single-axis reaches (the paper's module: ±0.089, ±0.097, ±0.8 rad; the grown box ±0.119, ±0.127,
    ±0.83; docs/model.md §9.4). The grown box is found by bisection on a 17³ grid, then checked along 1014
    rays to its surface (:func:`ray_margins`, every pose of each segment), shrunk by 0.5 % steps until that
    holds; each half-width is the grown one less the margin, and at least half the grown one.
    """
    g = geometry_arrays(geometry, 1)
    key = tuple(np.ascontiguousarray(getattr(g, f)).tobytes() for f in g.__dataclass_fields__)
    if key not in _BOXES:
        _BOXES[key] = _stop_box(g)
    return _BOXES[key].copy()


_BOXES: dict = {}


def _stop_box(g) -> np.ndarray:
    rays = np.concatenate([np.eye(3), -np.eye(3)])
    reach = ray_margins(g.take(np.zeros(6, dtype=int)), rays, math.pi, 101, 50)[0]
    reach = np.minimum(reach.reshape(2, 3).min(0), [math.pi, _PITCH_CAP, math.pi])  # the nearer side of each axis
    yaw = min(YAW_STOP + STOP_MARGIN, 0.9 * float(reach[2]))
    u = np.linspace(-1.0, 1.0, 17)
    grid = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3)

    def inside(half):
        return bool(feasibility(g, (grid * half)[:, None, :])[:, 0].min() >= SINGULAR_TOL)

    lo, hi = 0.0, 1.0  # the roll and pitch scale, of their reaches
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(np.array([mid * reach[0], mid * reach[1], yaw])) else (lo, mid)
    half = np.array([lo * reach[0], lo * reach[1], yaw])
    face = np.linspace(-1.0, 1.0, 13)
    A, B = (x.ravel() for x in np.meshgrid(face, face, indexing="ij"))
    surface = []
    for ax in range(3):
        o = [a for a in range(3) if a != ax]
        for side in (-1.0, 1.0):
            pts = np.empty((len(A), 3))
            pts[:, ax], pts[:, o[0]], pts[:, o[1]] = side, A, B
            surface.append(pts)
    surface = np.concatenate(surface)
    G = g.take(np.zeros(len(surface), dtype=int))
    while ray_margins(G, surface * half, 1.0, 11, 30)[0].min() < 1.0:  # every pose of every segment from home
        half = 0.995 * half
    half = np.maximum(half - STOP_MARGIN, 0.5 * half)  # the stops, the margin inside the grown box
    return np.stack([-half, half], axis=-1)
