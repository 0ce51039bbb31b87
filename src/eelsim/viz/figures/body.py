"""The body: its backbone and snapshots, and its surface (the elliptic sections of every body) at
any recorded sample, shared by the snapshots, the animation and the HTML viewer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from ...core.rotations import quat_to_matrix
from ...dynamics.kinematics import body_poses
from .common import is_3d, module_colors, new_figure

__all__ = ["snapshot_figure", "backbone", "BodyMesh", "body_mesh", "SHAPE_KEYS"]

SHAPE_KEYS = ("lengths", "semi_y", "semi_z", "nose_length", "theta", "head_position", "head_orientation")


def backbone(d, i):
    """O_0 … O_n (and the tail tip O_{n+1} when the lengths are known) at sample i, (m, 3)."""
    pts = d["body_positions"][i]
    if "lengths" in d:
        tip = pts[-1] + d["lengths"][-1] * d["body_rotations"][i, -1, :, 0]
        pts = np.vstack([pts, tip])
    return pts


def _snapshots(ax, d, idx, colors, j):
    p = d["head_position"]
    ax.plot(p[:, 0], p[:, j], color="0.7", lw=0.8, label="head path")
    for c, i in zip(colors, idx, strict=True):
        b = backbone(d, i)
        ax.plot(b[:, 0], b[:, j], "-", marker=".", ms=4, lw=1.5, color=c, label=f"t = {d['time'][i]:.2f} s")
        ax.plot(b[0, 0], b[0, j], "o", ms=6, color=c)  # the nose
    ax.grid(alpha=0.3)


def snapshot_figure(d: dict, count: int = 6) -> Figure:
    """The backbone O_0 … O_{n+1} seen from above (x_w–y_w) at ``count`` evenly spaced times; for a
    3-D run also from the side (x_w–z_w, below)."""
    t = d["time"]
    idx = np.unique(np.linspace(0, t.size - 1, max(count, 1)).round().astype(int))
    colors = module_colors(len(idx))
    side = is_3d(d)
    fig, axes = new_figure(2 if side else 1, size=(8.0, 7.5 if side else 4.5), sharex=False)
    _snapshots(axes[0], d, idx, colors, 1)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set(xlabel="x_w [m]", ylabel="y_w [m]", title="Body snapshots seen from above (● = nose O_0)")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    if side:
        _snapshots(axes[1], d, idx, colors, 2)
        axes[1].set(xlabel="x_w [m]", ylabel="z_w [m]", title="… and from the side (x_w–z_w, z_w to scale)")
        axes[1].set_aspect("equal", adjustable="datalim")
    return fig


@dataclass(frozen=True)
class BodyMesh:
    """The robot's surface as a fixed quad mesh: ``local`` (V, 3) vertex coordinates in their body's
    frame Σ_k, ``body`` (V,) the body k of each vertex, ``quads`` (F, 4) vertex indices (a quad with
    repeated vertices is a triangle) and ``face_body`` (F,). :meth:`vertices` places it at a sample."""

    local: np.ndarray
    body: np.ndarray
    quads: np.ndarray
    face_body: np.ndarray
    lengths: np.ndarray
    _d: dict

    def poses(self, i):
        """(R_wk (n+1, 3, 3), p_wk (n+1, 3)) at sample ``i``: the head pose recorded and Θ(t_i) through
        the model's kinematics (eq. 1–2: O_k = O_{k−1} + ℓ_{k−1} x_{k−1}, R_wk = R_w,k−1 Rx Ry Rz)."""
        d = self._d
        return body_poses(self.lengths[:-1], d["theta"][i], quat_to_matrix(d["head_orientation"][i]),
                          d["head_position"][i])

    def vertices(self, i) -> np.ndarray:
        """World coordinates (V, 3) of the mesh at sample ``i``."""
        R, p = self.poses(i)
        return p[self.body] + np.einsum("vij,vj->vi", R[self.body], self.local)


def _rings(k, ell, cap, nose_rings, ends):
    """The stations s along body k and the section scale r(s) there (docs/model.md §10)."""
    if k == 0 and cap > 0.0:
        beta = np.linspace(0.0, np.pi / 2, nose_rings)  # half ellipsoid: s = c(1 − cos β), r = sin β
        s, r = cap * (1.0 - np.cos(beta)), np.sin(beta)
        if ell > cap:
            s, r = np.append(s, ell), np.append(r, 1.0)
        return s, r
    return np.linspace(0.0, ell, ends), np.ones(ends)


def body_mesh(d: dict, *, around: int = 16, nose_rings: int = 7) -> BodyMesh:
    """The quad mesh of the elliptic sections of every body: body k spans s ∈ [0, ℓ_k] along x_k, its
    section the ellipse of semi-axes a_k r(s) (along y_k) and b_k r(s) (along z_k), r = 1 except on the
    head's nose cap of length c, a half ellipsoid (docs/model.md §10; eelsim.robot.bodies). The tail
    end is closed by a disc. ``d`` holds the model's arrays of a results file (:data:`SHAPE_KEYS`)."""
    missing = [k for k in SHAPE_KEYS if d.get(k) is None]
    if missing:
        raise ValueError(f"the results lack {', '.join(missing)}: expected a results.npz written by eelsim "
                         "(or the result of a swim together with its model)")
    lengths = np.asarray(d["lengths"], dtype=float)
    a_, b_, cap = np.asarray(d["semi_y"], float), np.asarray(d["semi_z"], float), float(d["nose_length"])
    u = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    local, body, quads, face_body = [], [], [], []
    count = 0
    for k, ell in enumerate(lengths):
        s, r = _rings(k, ell, cap, nose_rings, 2)
        ring = np.stack([np.repeat(s, around), a_[k] * np.outer(r, np.cos(u)).ravel(),
                         b_[k] * np.outer(r, np.sin(u)).ravel()], axis=1)
        if k == len(lengths) - 1:  # the tail's closing disc: its centre
            ring = np.vstack([ring, [ell, 0.0, 0.0]])
        base, m = count, len(s)
        j = np.arange(around)
        for q in range(m - 1):
            lo, hi = base + q * around, base + (q + 1) * around
            quads.append(np.stack([lo + j, lo + (j + 1) % around, hi + (j + 1) % around, hi + j], axis=1))
        if k == len(lengths) - 1:
            centre, last = base + m * around, base + (m - 1) * around
            quads.append(np.stack([last + j, last + (j + 1) % around, np.full(around, centre),
                                   np.full(around, centre)], axis=1))
        n_faces = sum(len(qd) for qd in quads) - sum(len(f) for f in face_body)
        face_body.append(np.full(n_faces, k))
        local.append(ring)
        body.append(np.full(len(ring), k))
        count += len(ring)
    return BodyMesh(np.vstack(local), np.concatenate(body), np.vstack(quads), np.concatenate(face_body),
                    lengths, d)
