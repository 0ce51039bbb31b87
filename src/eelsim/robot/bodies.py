"""Body shapes and their slice integrals (docs/model.md §10).

Each body k is the segment s ∈ [0, ℓ_k] of its x_k axis, cut into elliptic sections of semi-axes
a·r(s) (along y_k) and b·r(s) (along z_k). The head's first ``nose_length`` metres are half an
ellipsoid (r(s) = √(s(2c − s))/c); everywhere else r = 1. Mass, first moment, inertia, drag and
added mass are all integrals of per-slice quantities over s, taken by Gauss–Legendre quadrature
per segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "BodyGeometry", "Ballast", "body_segments", "quadrature", "mass_properties", "point_mass"]


@dataclass(frozen=True)
class Segment:
    """A piece [s0, s1] of a body; ``cap`` > 0 makes it an ellipsoidal nose cap of that length."""

    s0: float
    s1: float
    cap: float = 0.0

    def scale(self, s: np.ndarray) -> np.ndarray:
        """Section scale r(s) on this segment."""
        if self.cap <= 0.0:
            return np.ones_like(s)
        c = self.cap
        return np.sqrt(np.clip(s * (2.0 * c - s), 0.0, None)) / c


def body_segments(lengths: np.ndarray, nose_length: float) -> list[list[Segment]]:
    """Segments of each body: the head is [cap, cylinder], every other body one cylinder."""
    out = []
    for k, ell in enumerate(lengths):
        if k == 0 and nose_length > 0.0:
            segs = [Segment(0.0, nose_length, cap=nose_length)]
            if ell > nose_length:
                segs.append(Segment(nose_length, float(ell)))
            out.append(segs)
        else:
            out.append([Segment(0.0, float(ell))])
    return out


def quadrature(segments: list[list[Segment]], points: int):
    """Gauss–Legendre nodes per body, padded with zero weights.

    Returns ``s`` (n+1, Q), ``weight`` (n+1, Q) and ``scale`` r(s) (n+1, Q), Q = ``points`` × the
    largest number of segments of a body.
    """
    x, w = np.polynomial.legendre.leggauss(points)
    Q = points * max(len(s) for s in segments)
    nb = len(segments)
    S, W, Rs = np.zeros((nb, Q)), np.zeros((nb, Q)), np.ones((nb, Q))
    for k, segs in enumerate(segments):
        for j, seg in enumerate(segs):
            half = 0.5 * (seg.s1 - seg.s0)
            s = seg.s0 + half * (x + 1.0)
            sl = slice(j * points, (j + 1) * points)
            S[k, sl], W[k, sl], Rs[k, sl] = s, half * w, seg.scale(s)
    return S, W, Rs


# mass and added-mass integrands are polynomials of degree ≤ 6 in s: ≥ 4 points are exact
_EXACT_POINTS = 6


def mass_properties(segments, semi_y, semi_z, density):
    """Mass M (n+1,), first moment MS (n+1, 3) and inertia I_O (n+1, 3, 3) about O_k, in Σ_k.

    μ(s) = ρ π a b r², M = ∫ μ, MS = [∫ s μ, 0, 0],
    I = diag(∫ μ r²(a²+b²)/4, ∫ μ (r² b²/4 + s²), ∫ μ (r² a²/4 + s²)).
    """
    S, W, Rs = quadrature(segments, _EXACT_POINTS)
    a, b, rho = (np.asarray(v, dtype=float)[:, None] for v in (semi_y, semi_z, density))
    mu = W * rho * np.pi * a * b * Rs**2
    M = mu.sum(axis=1)
    MS = np.zeros((len(M), 3))
    MS[:, 0] = (mu * S).sum(axis=1)
    I = np.zeros((len(M), 3, 3))
    I[:, 0, 0] = (mu * Rs**2 * (a**2 + b**2) / 4).sum(axis=1)
    I[:, 1, 1] = (mu * (Rs**2 * b**2 / 4 + S**2)).sum(axis=1)
    I[:, 2, 2] = (mu * (Rs**2 * a**2 / 4 + S**2)).sum(axis=1)
    return M, MS, I


def point_mass(mass, position):
    """Mass m, first moment m p (3,) and inertia m (|p|² 1 − p pᵀ) (3, 3) about O_k of a point mass at p."""
    p = np.asarray(position, dtype=float)
    return float(mass), mass * p, mass * (np.dot(p, p) * np.eye(3) - np.outer(p, p))


@dataclass(frozen=True)
class Ballast:
    """A point mass in a body's section (docs/model.md §21).

    body : int        k, 0 (the head) … n.
    mass : float      m_b [kg], > 0.
    offset : (y, z)   its position in the body's section through the centre of buoyancy, in Σ_k [m]
                      (z < 0: below the centroid line, a centre of mass below the centre of buoyancy).
    """

    body: int
    mass: float
    offset: tuple = (0.0, 0.0)


@dataclass(frozen=True, eq=False)
class BodyGeometry:
    """The shapes of the n+1 bodies, as a fluid model sees them (:meth:`eelsim.fluid.FluidModel.bind`).

    lengths, semi_y, semi_z : (n+1,)  ℓ_k and the section semi-axes a (y_k), b (z_k) [m].
    segments : per body, its :class:`Segment` list (the head: nose cap, then cylinder).
    """

    lengths: np.ndarray
    semi_y: np.ndarray
    semi_z: np.ndarray
    segments: tuple

    @property
    def count(self) -> int:
        """n+1, the number of bodies."""
        return len(self.lengths)

    def quadrature(self, points: int):
        """Gauss–Legendre nodes s, weights and section scales r(s) of every body, each (n+1, Q)."""
        return quadrature(self.segments, points)

    def tail_section(self):
        """(ℓ_n, r(ℓ_n)): the tail tip abscissa on body n and its section scale."""
        seg = self.segments[-1][-1]
        return float(seg.s1), float(seg.scale(np.array([float(seg.s1)]))[0])
