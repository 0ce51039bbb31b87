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

__all__ = ["workspace_margin", "ray_margins", "POSE_STEP"]

_CHUNK = 1 << 16  # scan elements (samples × rays) per batch: bounds the memory of the temporaries
_RAYS = 40000  # rays per search (bounds the memory of the scan table)
POSE_STEP = 0.05  # [rad] coarsest scan step in pose space (the default grid has 0.1 ‖Θ‖ per step)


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
