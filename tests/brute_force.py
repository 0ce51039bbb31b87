"""Independent reference implementations for the validation tests (docs/model.md §15).

Nothing here imports eelsim's kinematics, fluid or dynamics recursions: poses are composed from
4×4 homogeneous matrices, body twists come from a geometric Jacobian (checked against complex-step
derivatives of those poses), the fluid is a slice-by-slice evaluation of eq. (31)–(35), and the
head acceleration comes from the principle of virtual power on the free-floating mass matrix
M = Σ_k Jac_kᵀ J_k Jac_k. Every function accepts complex arrays, so the tests can take
complex-step derivatives of them.

Generalized velocity: x = [ν; Θ̇] (6 + 3n), ν = [v_0; ω_0] the head twist in Σ_0, and
Θ̇ flattened module by module (θ̇_1, φ̇_1, ψ̇_1, θ̇_2, …). Body twists V_k = Jac_k(Θ) x are in Σ_k.
"""

from __future__ import annotations

import numpy as np

CS = 1e-30  # complex step


def report(name, value):
    """Print a measured error (visible with ``pytest -s``; docs/validation.md quotes these)."""
    print(f"\nMEASURED {name}: {value:.3g}")


def random_state(rng, n, amp=0.4, rate=1.0, head=0.5):
    """A random 3-D state: head twist (6,), Θ within ±amp, Θ̇ and Θ̈ ~ N(0, rate²), each (n, 3)."""
    return (head * rng.standard_normal(6), rng.uniform(-amp, amp, (n, 3)),
            rate * rng.standard_normal((n, 3)), rate * rng.standard_normal((n, 3)))


def hat(u):
    """Skew matrix of a 3-vector (real or complex)."""
    u = np.asarray(u)
    return np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]], dtype=np.result_type(u, float))


def vee(S):
    """Inverse of :func:`hat`, taking the antisymmetric part."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def rot(axis, a):
    """Elementary rotation about x (0), y (1) or z (2) by angle a (complex allowed)."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((3, 3), dtype=np.result_type(a, float))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[axis, axis] = 1
    R[i, i] = c
    R[j, j] = c
    R[i, j] = -s
    R[j, i] = s
    return R


def homogeneous(R, p):
    H = np.zeros((4, 4), dtype=np.result_type(R, p))
    H[:3, :3] = R
    H[:3, 3] = p
    H[3, 3] = 1
    return H


def world_poses(d, theta, R0=None, p0=None):
    """World poses (R_wk (n+1, 3, 3), p_wk (n+1, 3)) by composing Trans(x, d) Rx Ry Rz (eq. 1)."""
    theta = np.asarray(theta)
    dt = np.result_type(theta, float if R0 is None else R0, float if p0 is None else p0)
    H = homogeneous(np.eye(3) if R0 is None else R0, np.zeros(3) if p0 is None else p0).astype(dt)
    out = [H]
    for k, (th, ph, ps) in enumerate(theta):
        step = homogeneous(np.eye(3), np.array([d[k], 0.0, 0.0])) @ homogeneous(
            rot(0, th) @ rot(1, ph) @ rot(2, ps), np.zeros(3))
        H = H @ step
        out.append(H)
    out = np.array(out)
    return out[:, :3, :3], out[:, :3, 3]


def jacobians(d, theta):
    """Geometric Jacobians Jac_k (n+1, 6, 6+3n): V_k = Jac_k [ν; Θ̇], V_k in Σ_k.

    Head frame = world frame (body twists do not depend on the head pose). Joint axes: module j
    turns about x_{j−1} (θ), then y of Σ_{j−1}Rx(θ) (φ), then z_j (ψ), all through O_j.
    """
    theta = np.asarray(theta)
    n = len(theta)
    dtp = np.result_type(theta, float)
    N = 6 + 3 * n
    R = [np.eye(3, dtype=dtp)]
    p = [np.zeros(3, dtype=dtp)]
    axes = []  # world axis and point of each of the 3n joint rates
    for j in range(n):
        th, ph, ps = theta[j]
        Ra = R[-1] @ rot(0, th)
        Rb = Ra @ rot(1, ph)
        Rc = Rb @ rot(2, ps)
        pj = p[-1] + R[-1][:, 0] * d[j]
        axes += [(R[-1][:, 0], pj), (Ra[:, 1], pj), (Rc[:, 2], pj)]
        R.append(Rc)
        p.append(pj)
    Jac = np.zeros((n + 1, 6, N), dtype=dtp)
    for k in range(n + 1):
        Jw = np.zeros((6, N), dtype=dtp)  # world linear velocity of O_k, world angular velocity
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1
            Jw[:3, i] = e
            Jw[3:, 3 + i] = e
            Jw[:3, 3 + i] = np.cross(e, p[k] - p[0])
        for m in range(3 * k):
            a, pj = axes[m]
            Jw[3:, 6 + m] = a
            Jw[:3, 6 + m] = np.cross(a, p[k] - pj)
        Jac[k, :3] = R[k].T @ Jw[:3]
        Jac[k, 3:] = R[k].T @ Jw[3:]
    return Jac


def jacobians_complex_step(d, theta):
    """Jac_k from complex-step derivatives of :func:`world_poses` (a second, pose-based route)."""
    theta = np.asarray(theta, dtype=float)
    n = len(theta)
    R, p = world_poses(d, theta)
    Jac = np.zeros((n + 1, 6, 6 + 3 * n))
    for col in range(6 + 3 * n):
        th = theta.astype(complex)
        R0 = np.eye(3, dtype=complex)
        p0 = np.zeros(3, dtype=complex)
        if col < 3:
            p0[col] = 1j * CS  # head moved along its own axis
        elif col < 6:
            e = np.zeros(3)
            e[col - 3] = 1
            R0 = R0 + 1j * CS * hat(e)  # first order of exp(ε ê): enough for a complex step
        else:
            th.reshape(-1)[col - 6] += 1j * CS
        Rc, pc = world_poses(d, th, R0, p0)
        for k in range(n + 1):
            Jac[k, :3, col] = R[k].T @ (pc[k].imag / CS)
            Jac[k, 3:, col] = vee(R[k].T @ (Rc[k].imag / CS))
    return Jac


def rigid_inertia(M, MS, I):
    """J_k = [[M 1, −M̂S], [M̂S, I_O]] (eq. 18), built here from mass, first moment, inertia."""
    J = np.zeros((len(M), 6, 6))
    for k in range(len(M)):
        J[k, :3, :3] = M[k] * np.eye(3)
        J[k, :3, 3:] = -hat(MS[k])
        J[k, 3:, :3] = hat(MS[k])
        J[k, 3:, 3:] = I[k]
    return J


def rigid_bias(V, MS, I):
    """Velocity terms of Newton–Euler at O_k with classical accelerations: [ω×(ω×MS); ω×(I ω)]."""
    w = V[3:]
    return np.concatenate([np.cross(w, np.cross(w, MS)), np.cross(w, I @ w)])


# --- fluid: eq. (31)–(35) slice by slice (docs/model.md §11) --------------------------------------

def line_coefficients(rho, a, b, C=(0.01, 1, 1, 1, 1, 1, 1)):
    C1, C2, C3, C4, C5, C6, C7 = C
    return dict(ld1=0.5 * rho * C1 * np.pi * (a + b) / 2, ld2=0.5 * rho * C2 * 2 * b, ld3=0.5 * rho * C3 * 2 * a,
                ad1=0.5 * rho * C4 * (b**2 - a**2) ** 2, lm2=rho * np.pi * b**2 * C5, lm3=rho * np.pi * a**2 * C6,
                am1=rho * np.pi * C7 * (b**2 - a**2) ** 2 / 8)


def slices(length, cap, points, rule="gauss"):
    """Nodes s, weights w and section scale r(s) of a body: [0, cap] nose cap + cylinder."""
    segs = [(0.0, cap, True), (cap, length, False)] if cap > 0 else [(0.0, length, False)]
    S, W, Rr = [], [], []
    for s0, s1, is_cap in segs:
        if s1 <= s0:
            continue
        if rule == "gauss":
            x, w = np.polynomial.legendre.leggauss(points)
            s = s0 + (s1 - s0) * (x + 1) / 2
            w = w * (s1 - s0) / 2
        else:  # midpoint rule
            h = (s1 - s0) / points
            s = s0 + h * (np.arange(points) + 0.5)
            w = np.full(points, h)
        r = np.sqrt(s * (2 * cap - s)) / cap if is_cap else np.ones_like(s)
        S.append(s)
        W.append(w)
        Rr.append(r)
    return np.concatenate(S), np.concatenate(W), np.concatenate(Rr)


def fluid_wrench(V, Vdot, nodes, coef, drag=True):
    """Full wrench f_ek (6,) of a body on the fluid, at O_k in Σ_k: ∫ [f; s e1 × f + m] ds.

    ``V``: twist, ``Vdot``: classical acceleration of the body (Σ_k); ``nodes`` = (s, w, r).
    """
    s, w, r = nodes
    v, om = V[:3], V[3:]
    vd, omd = Vdot[:3], Vdot[3:]
    x = np.zeros((len(s), 3))
    x[:, 0] = s  # slice centres
    Vs = v + np.cross(om, x)  # slice centre velocities
    As = vd + np.cross(omd, x) + np.cross(om, np.cross(om, x))  # their absolute accelerations
    zero = np.zeros_like(s)
    f = np.stack([zero, coef["lm2"] * r**2 * As[:, 1], coef["lm3"] * r**2 * As[:, 2]], axis=1)
    m = np.stack([coef["am1"] * r**4 * omd[0] + zero, zero, zero], axis=1)
    if drag:
        vn = np.sqrt(Vs[:, 1] ** 2 + Vs[:, 2] ** 2)
        f = f + np.stack([coef["ld1"] * r * np.abs(Vs[:, 0]) * Vs[:, 0], coef["ld2"] * r * vn * Vs[:, 1],
                          coef["ld3"] * r * vn * Vs[:, 2]], axis=1)
        m[:, 0] += coef["ad1"] * r**4 * abs(om[0]) * om[0]
    return np.concatenate([w @ f, w @ (np.cross(x, f) + m)])


class FluidBrute:
    """Slice-by-slice Morison fluid of a whole robot (body k: nodes of [0, ℓ_k], head with its cap)."""

    def __init__(self, lengths, cap, a, b, rho, points=10, drag=True, rule="gauss", C=(0.01, 1, 1, 1, 1, 1, 1)):
        self.nodes = [slices(L, cap if k == 0 else 0.0, points, rule) for k, L in enumerate(lengths)]
        self.coef = line_coefficients(rho, a, b, C)
        self.drag = drag

    def wrench(self, k, V, Vdot):
        return fluid_wrench(V, Vdot, self.nodes[k], self.coef, self.drag)

    def split(self, k, V):
        """(J^a_k, f'_ek): the acceleration matrix and the velocity part, by linearity in V̇."""
        f0 = self.wrench(k, V, np.zeros(6))
        Ja = np.array([self.wrench(k, V, e) - f0 for e in np.eye(6)]).T
        return Ja, f0


# --- free-floating dynamics by virtual power ----------------------------------------------------

class Robot:
    """A robot described by joint offsets d_k and per-body mass properties (M, MS, I about O_k)."""

    def __init__(self, d, M, MS, I, fluid: FluidBrute | None = None):
        self.d = np.asarray(d, dtype=float)
        self.MS = np.asarray(MS, dtype=float)
        self.I = np.asarray(I, dtype=float)
        self.J = rigid_inertia(np.asarray(M, float), self.MS, self.I)
        self.fluid = fluid
        self.n = len(self.d)

    @classmethod
    def from_model(cls, model, fluid=True, rule="gauss", points=None):
        fb = None
        if fluid and model.fluid is not None:
            f = model.fluid
            fb = FluidBrute(model.lengths, model.nose_length, float(model.semi_y[0]), float(model.semi_z[0]),
                            f.density, points or f.points, f.drag, rule, (f.C1, f.C2, f.C3, f.C4, f.C5, f.C6, f.C7))
        return cls(model.joint_offsets, model.mass, model.first_moment, model.inertia, fb)

    def mass_matrix(self, theta):
        """Free-floating rigid mass matrix M(Θ) = Σ Jac_kᵀ J_k Jac_k, (6+3n, 6+3n)."""
        Jac = jacobians(self.d, theta)
        return np.einsum("kai,kab,kbj->ij", Jac, self.J, Jac)

    def kinetic_energy(self, theta, x):
        """Rigid kinetic energy T = ½ Σ V_kᵀ J_k V_k (complex-step friendly)."""
        Jac = jacobians(self.d, theta)
        V = np.einsum("kai,i->ka", Jac, x)
        return 0.5 * np.einsum("ka,kab,kb->", V, self.J, V)

    def velocity_terms(self, theta, x, theta_dot):
        """Jac_k, V_k and the velocity-product part a_k of the classical acceleration:
        V̇_k = Jac_k [ν̇; Θ̈] + a_k, a_k = (∂Jac_k/∂Θ · Θ̇) x + [ω_k × v_k; 0]."""
        theta = np.asarray(theta, dtype=float)
        Jac = jacobians(self.d, theta)
        dJ = jacobians(self.d, theta + 1j * CS * theta_dot).imag / CS
        V = np.einsum("kai,i->ka", Jac, x)
        a = np.einsum("kai,i->ka", dJ, x)
        a[:, :3] += np.cross(V[:, 3:], V[:, :3])
        return Jac, V, a

    def solve(self, head_twist, theta, theta_dot, theta_ddot):
        """Head acceleration and generalized forces by virtual power.

        Σ_k Jac_kᵀ (J_k V̇_k + b_k + f_ek) = [0_6; τ_Θ], where the fluid acts on body k with −f_ek
        and τ_Θ is the generalized actuator force conjugate to Θ. Returns a dict with the classical
        head acceleration ``head_acc`` (6,), ``nu_dot`` (component derivative of ν), ``tau`` (n, 3),
        body twists ``V``, classical accelerations ``Vdot`` (n+1, 6), full fluid wrenches ``fe``,
        and the joint wrenches ``f`` (n, 6) from subtree sums of the body wrenches.
        """
        n = self.n
        theta = np.asarray(theta, float)
        thd = np.asarray(theta_dot, float)
        x = np.concatenate([head_twist, thd.reshape(-1)])
        Jac, V, a = self.velocity_terms(theta, x, thd)
        Mtot = np.zeros((6 + 3 * n,) * 2)
        rhs = np.zeros(6 + 3 * n)
        Ja_all, fp_all = [], []
        for k in range(n + 1):
            Jk = self.J[k].copy()
            fp = np.zeros(6)
            if self.fluid is not None:
                Ja, fp = self.fluid.split(k, V[k])
                Jk = Jk + Ja
                Ja_all.append(Ja)
            fp_all.append(fp)
            Mtot += Jac[k].T @ Jk @ Jac[k]
            rhs += Jac[k].T @ (Jk @ a[k] + rigid_bias(V[k], self.MS[k], self.I[k]) + fp)
        thdd = np.asarray(theta_ddot, float).reshape(-1)
        # head rows: M_νν ν̇ = −M_νΘ Θ̈ − rhs_ν (no actuator acts on the head)
        nu_dot = np.linalg.solve(Mtot[:6, :6], -Mtot[:6, 6:] @ thdd - rhs[:6])
        acc = np.concatenate([nu_dot, thdd])
        tau = Mtot[6:] @ acc + rhs[6:]
        Vdot = np.einsum("kai,i->ka", Jac, acc) + a
        fe = np.array([(Ja_all[k] @ Vdot[k] if Ja_all else 0) + fp_all[k] for k in range(n + 1)])
        head_acc = nu_dot.copy()
        head_acc[:3] += np.cross(head_twist[3:], head_twist[:3])  # component derivative → classical
        # net wrench needed by each body (Σ_k, at O_k), subtree-summed in the world frame
        F = np.array([self.J[k] @ Vdot[k] + rigid_bias(V[k], self.MS[k], self.I[k]) + fe[k] for k in range(n + 1)])
        Rw, pw = world_poses(self.d, theta)
        Fw = np.array([np.concatenate([Rw[k] @ F[k, :3], Rw[k] @ F[k, 3:] + np.cross(pw[k], Rw[k] @ F[k, :3])])
                       for k in range(n + 1)])
        f = np.zeros((n, 6))
        for k in range(1, n + 1):
            S = Fw[k:].sum(axis=0)  # about the world origin, world axes
            force, moment = S[:3], S[3:] - np.cross(pw[k], S[:3])
            f[k - 1] = np.concatenate([Rw[k].T @ force, Rw[k].T @ moment])
        return dict(head_acc=head_acc, nu_dot=nu_dot, tau=tau.reshape(n, 3), V=V, Vdot=Vdot, fe=fe, f=f)


def momenta_world(J, V, Rw, pw):
    """Total linear momentum, angular momentum about the world origin (world axes) and the centre of
    mass, from body twists V (n+1, 6) in Σ_k, spatial inertias J (n+1, 6, 6), world poses."""
    h = np.einsum("kab,kb->ka", J, V)  # [linear momentum; angular momentum about O_k], Σ_k
    lin = np.einsum("kij,kj->ki", Rw, h[:, :3])
    ang = np.einsum("kij,kj->ki", Rw, h[:, 3:]) + np.cross(pw, lin)
    M = J[:, 0, 0]
    MS = np.stack([J[:, 5, 1], J[:, 3, 2], J[:, 4, 0]], axis=1)  # from the M̂S block
    com = (M[:, None] * pw + np.einsum("kij,kj->ki", Rw, MS)).sum(axis=0) / M.sum()
    return lin.sum(axis=0), ang.sum(axis=0), com


def vacuum_errors(model, res, period):
    """(|p| / (M ℓ/T), |h_O| / (M ℓ²/T), CoM drift / ℓ) of a swim: the largest total momentum, angular
    momentum about the world origin and centre-of-mass displacement over its samples, scaled."""
    M, ell = model.total_mass, model.total_length
    J = rigid_inertia(model.mass, model.first_moment, model.inertia)
    lin, ang, com = zip(*(momenta_world(J, res.body_twists[i], res.body_rotations[i], res.body_positions[i])
                          for i in range(len(res.time))), strict=True)
    return (np.max(np.linalg.norm(lin, axis=1)) / (M * ell / period),
            np.max(np.linalg.norm(ang, axis=1)) / (M * ell**2 / period),
            np.max(np.linalg.norm(np.array(com) - com[0], axis=1)) / ell)
