"""The fluid models beside the paper's: "kirchhoff" and "lighthill" (docs/fluid_models.md).

Checks: the per-slice Kirchhoff wrench integrates to the whole-body Kirchhoff wrench of J^a_k; that
wrench is the rate of change of the world-frame fluid impulse (finite differences); the head
acceleration equals an independent dense Euler–Poincaré solve in which J^a_k is part of the kinetic
energy; Lighthill's tail term reproduces his small-amplitude mean thrust and sheds the wake energy.
Nothing below the "independent model" line uses eelsim's kinematics, fluid or dynamics.
"""

from __future__ import annotations

import numpy as np
import pytest
from brute_force import hat, jacobians, rot, vee

import eelsim
from eelsim import fluid as F
from eelsim import inverse_dynamics

CS = 1e-30  # complex step
NAMES = ("morison", "kirchhoff", "lighthill")


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


def dual_cross(V, h):
    """V ×* h = [ω × p; v × p + ω × L] for V = [v; ω], h = [p; L]."""
    return np.concatenate([np.cross(V[3:], h[:3]), np.cross(V[:3], h[:3]) + np.cross(V[3:], h[3:])])


# --- the public surface --------------------------------------------------------------------------

def test_registry_names_and_switches():
    assert set(NAMES) <= set(eelsim.FLUID_MODELS)
    for name in NAMES:
        for drag in (True, False):
            m = eelsim.paper_model(fluid=name, drag=drag, leg_length=None)
            assert m.fluid.name == name and m.fluid_terms.drag is drag
            assert isinstance(m.fluid, eelsim.FLUID_MODELS[name]) and isinstance(m.fluid_terms, F.FluidTerms)
            # J^a_k is the paper's (39) whatever the model: only the velocity term differs
            np.testing.assert_array_equal(m.fluid_terms.added_inertia,
                                          eelsim.paper_model(leg_length=None).fluid_terms.added_inertia)
    assert not isinstance(F.Kirchhoff(), F.Morison) and not isinstance(F.Lighthill(), F.Kirchhoff)
    assert F.Kirchhoff(C5=2.0) != F.Morison(C5=2.0)


@pytest.mark.parametrize("kw, match", [(dict(fluid="potential"), "fluid: expected one of"),
                                       (dict(fluid="kirchhoff", C2=-1.0), "fluid.C2"),
                                       (dict(fluid="lighthill", points=0), "fluid.points"),
                                       (dict(fluid="lighthill", density=0.0), "fluid.density")])
def test_bad_fluid_arguments_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        eelsim.paper_model(**kw)


def test_drag_flag_must_be_boolean_and_base_is_abstract():
    with pytest.raises(TypeError, match="fluid.drag"):
        F.Kirchhoff(drag="no")
    with pytest.raises(TypeError, match="StripFluid"):
        F.StripFluid()


def test_morison_velocity_term_is_the_slice_integral_of_the_paper(rng):
    # the paper's Morison velocity term, rebuilt here slice by slice with no use of eelsim's fluid
    # code: the added-mass force m_a (ω × (ω × s e1)) of eq. (33) (the velocity part of A(s)) and its
    # moment s e1 × f, integrated by 40-point Gauss–Legendre per segment (exact: polynomial in s),
    # plus the drag of eq. (31)–(32) on the model's own nodes; drag on and off
    for drag in (True, False):
        m = eelsim.paper_model(drag=drag, leg_length=None)
        t = m.fluid_terms
        V = rng.standard_normal((m.n_bodies, 6))
        S, W, R = m.bodies.quadrature(40)
        ref = np.zeros((m.n_bodies, 6))
        for k in range(m.n_bodies):
            c = m.fluid.line_coefficients(m.semi_y[k], m.semi_z[k])
            v, w = V[k, :3], V[k, 3:]
            for s, wt, r in zip(S[k], W[k], R[k], strict=True):
                ma = np.array([0.0, c["C_lm2"] * r**2, c["C_lm3"] * r**2])
                f = ma * np.cross(w, np.cross(w, [s, 0.0, 0.0]))
                if drag:
                    vs = v + np.cross(w, [s, 0.0, 0.0])
                    vn = np.hypot(vs[1], vs[2])
                    f = f + np.array([c["C_ld1"] * r * abs(vs[0]) * vs[0], c["C_ld2"] * r * vn * vs[1],
                                      c["C_ld3"] * r * vn * vs[2]])
                mom = np.cross([s, 0.0, 0.0], f) + ([c["C_ad1"] * r**4 * abs(w[0]) * w[0], 0, 0] if drag else 0.0)
                ref[k] += wt * np.r_[f, mom]
        got = t.velocity_wrench(V)
        if drag:  # the drag is quadrature on N = 10 nodes, not 40: compare its part on the same nodes
            got_am = got - t.drag_wrench(V)
            ref_am = ref - np.array([_drag_on(m, k, V[k], 40) for k in range(m.n_bodies)])
            assert rel(got_am, ref_am) < 1e-12
            assert rel(t.drag_wrench(V), np.array([_drag_on(m, k, V[k], 10) for k in range(m.n_bodies)])) < 1e-12
        else:
            assert rel(got, ref) < 1e-12
    # the batched form (time axis first) equals the per-sample calls
    Vb = rng.standard_normal((5, m.n_bodies, 6))
    for name in NAMES:
        tb = eelsim.paper_model(fluid=name, leg_length=None).fluid_terms
        np.testing.assert_allclose(tb.velocity_wrench(Vb), np.array([tb.velocity_wrench(v) for v in Vb]),
                                   rtol=0, atol=1e-13)


def _drag_on(m, k, Vk, points):
    """The drag wrench of body k by direct slice sums of eq. (31)–(32) on ``points`` Gauss–Legendre nodes."""
    S, W, R = m.bodies.quadrature(points)
    c = m.fluid.line_coefficients(m.semi_y[k], m.semi_z[k])
    v, w = Vk[:3], Vk[3:]
    out = np.zeros(6)
    for s, wt, r in zip(S[k], W[k], R[k], strict=True):
        vs = v + np.cross(w, [s, 0.0, 0.0])
        vn = np.hypot(vs[1], vs[2])
        f = np.array([c["C_ld1"] * r * abs(vs[0]) * vs[0], c["C_ld2"] * r * vn * vs[1], c["C_ld3"] * r * vn * vs[2]])
        out += wt * np.r_[f, np.cross([s, 0.0, 0.0], f) + [c["C_ad1"] * r**4 * abs(w[0]) * w[0], 0, 0]]
    return out


# --- Kirchhoff: slices, whole body, impulse ------------------------------------------------------

def _slice_nodes(model, k, points=8):
    """Gauss–Legendre nodes s, weights w, scale r(s) of body k (the head: nose cap + cylinder)."""
    ell, c = float(model.lengths[k]), (model.nose_length if k == 0 else 0.0)
    x, w = np.polynomial.legendre.leggauss(points)
    S, W, R = [], [], []
    for s0, s1, cap in ([(0.0, c, True), (c, ell, False)] if c > 0 else [(0.0, ell, False)]):
        s = s0 + (s1 - s0) * (x + 1) / 2
        S.append(s)
        W.append(w * (s1 - s0) / 2)
        R.append(np.sqrt(s * (2 * c - s)) / c if cap else np.ones_like(s))
    return np.concatenate(S), np.concatenate(W), np.concatenate(R)


def _coefficients(model):
    a, b, rho = float(model.semi_y[0]), float(model.semi_z[0]), model.fluid.density
    return rho * np.pi * b**2, rho * np.pi * a**2, rho * np.pi * (b**2 - a**2) ** 2 / 8  # C_lm2, C_lm3, C_am1


def _slice_kirchhoff(model, k, V, Vdot):
    """∫ [f; s e1 × f + m] ds with f = m_a V′ + ω × (m_a V), m = π′ + ω × π + V × (m_a V) per slice."""
    lm2, lm3, am1 = _coefficients(model)
    s, w, r = _slice_nodes(model, k)
    v, om = V[:3], V[3:]
    vp, omp = Vdot[:3] - np.cross(om, v), Vdot[3:]  # derivatives of the Σ_k components
    out = np.zeros(6)
    for sq, wq, rq in zip(s, w, r, strict=True):
        x = np.array([sq, 0.0, 0.0])
        ma = np.diag([0.0, lm2 * rq**2, lm3 * rq**2])
        ia = np.diag([am1 * rq**4, 0.0, 0.0])
        Vs, Vsp = v + np.cross(om, x), vp + np.cross(omp, x)
        P, pi = ma @ Vs, ia @ om
        f = ma @ Vsp + np.cross(om, P)
        m = ia @ omp + np.cross(om, pi) + np.cross(Vs, P)
        out += wq * np.concatenate([f, np.cross(x, f) + m])
    return out


def _slice_morison_excess_power(model, k, V):
    """∫ (m_a V(s))·(ω × V(s)) ds: the power of Morison's slice wrench minus Kirchhoff's."""
    lm2, lm3, _ = _coefficients(model)
    s, w, r = _slice_nodes(model, k)
    out = 0.0
    for sq, wq, rq in zip(s, w, r, strict=True):
        Vs = V[:3] + np.cross(V[3:], [sq, 0.0, 0.0])
        out += wq * (np.diag([0.0, lm2 * rq**2, lm3 * rq**2]) @ Vs) @ np.cross(V[3:], Vs)
    return out


def test_kirchhoff_slices_integrate_to_the_whole_body_wrench(rng):
    # per slice f = m_a V′ + ω × (m_a V), m = π′ + ω × π + V × (m_a V); summed over 8-point
    # Gauss–Legendre slices (exact: polynomial integrands) it must equal J^a V̇ + β_K, and β_K must be
    # the standard V ×* (J^a V) − J^a [ω × v; 0]. Tolerance 1e-12 relative.
    model = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    t = model.fluid_terms
    V, Vd = rng.standard_normal((model.n_bodies, 6)), rng.standard_normal((model.n_bodies, 6))
    ours = np.einsum("kij,kj->ki", t.added_inertia, Vd) + t.velocity_wrench(V)
    slices = np.array([_slice_kirchhoff(model, k, V[k], Vd[k]) for k in range(model.n_bodies)])
    assert rel(ours, slices) < 1e-12
    for k in (0, 5):
        Ja, Vk = t.added_inertia[k], V[k]
        std = dual_cross(Vk, Ja @ Vk) - Ja[:, :3] @ np.cross(Vk[3:], Vk[:3])
        assert rel(F.kirchhoff_bias(t, V)[k], std) < 1e-13


def test_kirchhoff_power_is_the_rate_of_fluid_energy_and_morison_excess(rng):
    # V·(J^a V̇ + β_K) = d/dt ½ Vᵀ J^a V exactly, since V·(V ×* h) = 0; Morison's β_am gives in
    # addition Σ ∫ (m_a V)·(ω × V) ds (docs/fluid_models.md §4). Tolerance 1e-12 relative.
    mk = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    mm = eelsim.paper_model(fluid="morison", drag=False, leg_length=None)
    V = rng.standard_normal((mk.n_bodies, 6))
    Ja = mk.fluid_terms.added_inertia
    assert np.max(np.abs(np.einsum("ka,ka->k", V, F.kirchhoff_bias(mk.fluid_terms, V)
                                   + np.einsum("kij,kj->ki", Ja[:, :, :3], np.cross(V[:, 3:], V[:, :3]))))) < 1e-12
    excess = np.einsum("ka,ka->k", V, mm.fluid_terms.velocity_wrench(V) - mk.fluid_terms.velocity_wrench(V))
    brute = np.array([_slice_morison_excess_power(mm, k, V[k]) for k in range(mm.n_bodies)])
    assert rel(excess, brute) < 1e-12 and np.max(np.abs(brute)) > 1.0


def _pose(t, coef):
    """A smooth 3-D rigid motion: R = Rz(α) Ry(β) Rx(γ), p, all polynomial in t (complex t allowed)."""
    a, b, g = (c0 + c1 * t + c2 * t * t for c0, c1, c2 in coef[:3])
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    Rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rx = np.array([[1, 0, 0], [0, cg, -sg], [0, sg, cg]])
    p = np.array([c0 + c1 * t + c2 * t * t for c0, c1, c2 in coef[3:]])
    return Rz @ Ry @ Rx, p


def _twist(t, coef):
    """Body twist [Rᵀ ṗ; vee(Rᵀ Ṙ)] by complex step."""
    R, p = _pose(t, coef)
    Rc, pc = _pose(t + 1j * CS, coef)
    return np.concatenate([R.T @ (pc.imag / CS), vee(R.T @ (Rc.imag / CS))]).real


def _d5(f, t, h):
    """Five-point central difference (error h⁴ f⁽⁵⁾/30)."""
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


@pytest.mark.parametrize("k", [0, 7])
def test_kirchhoff_wrench_is_the_rate_of_the_world_fluid_impulse(rng, k):
    # the wrench by body k on the fluid (J^a V̇ + β_K, moment about O_k, Σ_k) must equal the time
    # derivative of the fluid impulse in the world frame: F = d/dt(R p), M_O = d/dt(R L + x × R p) − x × F,
    # with [p; L] = J^a V (this is Kirchhoff's theorem). Finite differences, 5-point, h = 1e-3:
    # tolerance 1e-8 relative.
    model = eelsim.paper_model(fluid="kirchhoff", drag=False, leg_length=None)
    t = model.fluid_terms
    Ja = t.added_inertia[k]
    coef = rng.standard_normal((6, 3))

    def impulse_world(tt):
        R, p = _pose(tt, coef)
        h = Ja @ _twist(tt, coef)
        P = R.real @ h[:3]
        return np.concatenate([P, R.real @ h[3:] + np.cross(p.real, P)])

    t0, h = 0.3, 1e-3
    dI = _d5(impulse_world, t0, h)
    R, p = (a.real for a in _pose(t0, coef))
    F_w = dI[:3]
    M_O = dI[3:] - np.cross(p, F_w)
    # classical acceleration in Σ_k: [Rᵀ p̈; ω′], ω′ = Rᵀ d/dt(R ω)
    pdot = lambda tt: _pose(tt + 1j * CS, coef)[1].imag / CS  # noqa: E731
    wworld = lambda tt: _pose(tt, coef)[0].real @ _twist(tt, coef)[3:]  # noqa: E731
    V = _twist(t0, coef)
    Vdot = np.concatenate([R.T @ _d5(pdot, t0, h), R.T @ _d5(wworld, t0, h)])
    Vb = np.zeros((model.n_bodies, 6))
    Vb[k] = V
    ours = Ja @ Vdot + F.kirchhoff_bias(t, Vb)[k]
    assert rel(ours, np.concatenate([R.T @ F_w, R.T @ M_O])) < 1e-8


# --- independent model: dense Euler–Poincaré solve with J^a in the kinetic energy ------------------

class DenseEel:
    """Lagrangian L = ½ Σ V_kᵀ (J_k + J^a_k) V_k with J^a_k from slice integrals of the cross-flow energy
    ½ V(s)ᵀ m_a V(s) + ½ ωᵀ i_a ω, drag (and Lighthill's tail force) as external forces."""

    def __init__(self, model, tail=False):
        self.model, self.d, self.tail = model, np.asarray(model.joint_offsets), tail
        lm2, lm3, am1 = _coefficients(model)
        self.J = []
        for k in range(model.n_bodies):
            J = np.zeros((6, 6))
            J[:3, :3] = model.mass[k] * np.eye(3)
            J[:3, 3:] = -hat(model.first_moment[k])
            J[3:, :3] = hat(model.first_moment[k])
            J[3:, 3:] = model.inertia[k]
            for sq, wq, rq in zip(*_slice_nodes(model, k), strict=True):
                B = np.hstack([np.eye(3), -hat([sq, 0.0, 0.0])])  # V(s) = B V
                J += wq * B.T @ np.diag([0.0, lm2 * rq**2, lm3 * rq**2]) @ B
                J[3, 3] += wq * am1 * rq**4
            self.J.append(J)
        self.J = np.array(self.J)
        self.nodes = [self._drag_nodes(k) for k in range(model.n_bodies)]

    def _drag_nodes(self, k):
        f = self.model.fluid
        return _slice_nodes(self.model, k, points=f.points) if f.drag else None

    def _drag(self, k, V):
        if self.nodes[k] is None:
            return np.zeros(6)
        f = self.model.fluid
        a, b, rho = float(self.model.semi_y[0]), float(self.model.semi_z[0]), f.density
        ld = np.array([0.5 * rho * f.C1 * np.pi * (a + b) / 2, 0.5 * rho * f.C2 * 2 * b, 0.5 * rho * f.C3 * 2 * a])
        ad1 = 0.5 * rho * f.C4 * (b**2 - a**2) ** 2
        out = np.zeros(6)
        for sq, wq, rq in zip(*self.nodes[k], strict=True):
            x = np.array([sq, 0.0, 0.0])
            Vs = V[:3] + np.cross(V[3:], x)
            vn = np.hypot(Vs[1], Vs[2])
            fs = ld * rq * np.array([abs(Vs[0]) * Vs[0], vn * Vs[1], vn * Vs[2]])
            ms = np.array([ad1 * rq**4 * abs(V[3]) * V[3], 0.0, 0.0])
            out += wq * np.concatenate([fs, np.cross(x, fs) + ms])
        return out

    def _tail(self, V):
        """Lighthill's tail wrench by the tail on the fluid: at the tip (Σ_n) the force K e1 − u P and the
        roll flux −u π e1, with P = m_a V_T, π = C_am1 ω_x and K = ½ (V_T·P + ω_x π), moved to O_n."""
        lm2, lm3, am1 = _coefficients(self.model)
        ell = float(self.model.lengths[-1])
        x, e1 = np.array([ell, 0.0, 0.0]), np.eye(3)[0]
        VT = V[:3] + np.cross(V[3:], x)
        P, pi = np.array([0.0, lm2, lm3]) * VT, am1 * V[3]
        on_fluid = 0.5 * (VT @ P + V[3] * pi) * e1 - VT[0] * P
        return np.concatenate([on_fluid, np.cross(x, on_fluid) - VT[0] * pi * e1])

    def momentum(self, theta, x):
        Jac = jacobians(self.d, theta)  # complex Θ allowed
        return np.einsum("kai,kab,kbj,j->i", Jac, self.J, Jac, x)

    def head_acceleration(self, nu, theta, theta_dot, theta_ddot):
        n = len(theta)
        x = np.concatenate([nu, theta_dot.reshape(-1)])
        Jac = jacobians(self.d, theta)
        M = np.einsum("kai,kab,kbj->ij", Jac, self.J, Jac)
        mu = M[:6] @ x
        # d/dτ of μ(Θ + τΘ̇ + ½τ²Θ̈, ν, Θ̇ + τΘ̈) at fixed ν: the ν̇-free part of μ′
        def mu_path(tau):
            th = theta + tau * theta_dot + 0.5 * tau**2 * theta_ddot
            return self.momentum(th, np.concatenate([nu, (theta_dot + tau * theta_ddot).reshape(-1)]))[:6]
        c = mu_path(1j * CS).imag / CS  # complex step through the geometric Jacobians
        V = np.einsum("kai,i->ka", Jac, x)
        Q = np.zeros(6)
        for k in range(n + 1):
            fe = self._drag(k, V[k]) + (self._tail(V[k]) if self.tail and k == n else 0.0)
            Q -= Jac[k, :, :6].T @ fe  # the fluid acts on body k with −f_ek
        # Euler–Poincaré of the free head: μ′ + ν ×* μ = Q_ν
        nu_p = np.linalg.solve(M[:6, :6], Q - dual_cross(nu, mu) - c)
        return np.concatenate([nu_p[:3] + np.cross(nu[3:], nu[:3]), nu_p[3:]])  # → classical


@pytest.mark.parametrize("name, drag", [("kirchhoff", False), ("kirchhoff", True), ("lighthill", True)])
def test_head_acceleration_matches_dense_lagrangian(rng, name, drag):
    # docs/model.md §15.5 brute force with the inertia J_k + J^a_k in the kinetic energy: for "kirchhoff"
    # the velocity term β_K must be exactly the Lagrangian's; drag (and for "lighthill" the tail force)
    # enter as external forces. Random 3-D states; tolerance 1e-8 relative (brief), measured ~1e-13.
    model = eelsim.paper_model(fluid=name, drag=drag, leg_length=None)
    dense = DenseEel(model, tail=name == "lighthill")
    n = model.n_modules
    worst = 0.0
    for _ in range(3):
        nu = 0.5 * rng.standard_normal(6)
        th = rng.uniform(-0.4, 0.4, (n, 3))
        thd, thdd = rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
        ours = inverse_dynamics(model, nu, th, thd, thdd).head_acceleration
        worst = max(worst, rel(ours, dense.head_acceleration(nu, th, thd, thdd)))
    print(f"\nMEASURED {name} drag={drag} head acceleration vs dense Lagrangian: {worst:.3g}")
    assert worst < 1e-8
    # guard: the velocity term matters at these states (Morison gives another answer)
    other = eelsim.paper_model(fluid="morison", drag=drag, leg_length=None)
    assert rel(inverse_dynamics(other, nu, th, thd, thdd).head_acceleration, ours) > 1e-3


@pytest.mark.parametrize("name", ["kirchhoff", "lighthill"])
def test_trajectory_does_not_depend_on_density(rng, name):
    # everything fluid scales with ρ = ρ_b: the head acceleration is the same for ρ = 1 and 1000 (1e-12)
    nu, th = 0.5 * rng.standard_normal(6), rng.uniform(-0.4, 0.4, (12, 3))
    thd, thdd = rng.standard_normal((12, 3)), rng.standard_normal((12, 3))
    a = [inverse_dynamics(eelsim.paper_model(fluid=name, density=rho, leg_length=None), nu, th, thd,
                          thdd).head_acceleration for rho in (1.0, 1000.0)]
    assert rel(a[0], a[1]) < 1e-12


# --- Lighthill's tail term -------------------------------------------------------------------------

def test_tail_term_power_is_the_wake_energy_flux(rng):
    # V_n·f_tail = −½ u (V_Tᵀ m_a V_T + i_a ω_x²): with the tail moving head-first (u < 0) the fluid gains
    # energy; the roll part (i_a = C_am1 r⁴ at the tail tip) is a moment −u i_a ω_x about x_n
    model = eelsim.paper_model(fluid="lighthill", drag=False, leg_length=None)
    t = model.fluid_terms
    assert t.tail_added_inertia == pytest.approx(_coefficients(model)[2], rel=1e-15) and t.tail_added_inertia > 0
    for _ in range(5):
        V = rng.standard_normal((model.n_bodies, 6))
        ft = F.tail_wrench(t, V)
        assert np.all(ft[:-1] == 0)
        VT = V[-1, :3] + np.cross(V[-1, 3:], [t.tail_length, 0, 0])
        wake = -0.5 * VT[0] * (VT @ (t.tail_added_mass * VT) + t.tail_added_inertia * V[-1, 3] ** 2)
        assert abs(ft[-1] @ V[-1] - wake) < 1e-12 * max(1.0, abs(wake))
        assert ft[-1, 3] == pytest.approx(-VT[0] * (t.tail_added_inertia * V[-1, 3]), rel=1e-15)
        # without roll (ω_x = 0, as in any planar swim) the roll parts are exact zeros
        Vp = V.copy()
        Vp[-1, 3] = 0.0
        P = t.tail_added_mass * (Vp[-1, :3] + np.cross(Vp[-1, 3:], [t.tail_length, 0, 0]))
        assert F.tail_wrench(t, Vp)[-1, 3] == 0 and F.tail_wrench(t, Vp)[-1, 1] == -VT[0] * P[1]
        # a pure axial motion sheds nothing
        Va = np.zeros_like(V)
        Va[-1, 0] = V[-1, 0]
        assert np.all(F.tail_wrench(t, Va) == 0)


def _mean_tail_thrust(amplitude, U, samples=64):
    """Time-mean thrust (along −x_w, the swimming direction) of the tail term and Lighthill's
    ½ m [⟨h_t²⟩ − U²⟨h_x²⟩] at the tail tip, for the head held straight and towed at −U."""
    model = eelsim.paper_model(fluid="lighthill", drag=False, leg_length=None)
    gait = eelsim.TravellingWave(amplitude=amplitude, ramp_time=0.0)
    t = model.fluid_terms
    m = t.tail_added_mass[1]  # lateral (y) added mass of the tail section
    nu = np.array([-U, 0, 0, 0, 0, 0.0])
    thrust, formula = [], []
    for tt in np.arange(samples) * gait.period / samples:
        mo = gait.evaluate(tt, model)
        r = inverse_dynamics(model, nu, mo.theta, mo.theta_dot, mo.theta_ddot)
        V = r.body_twists
        R = np.eye(3)
        for th in mo.theta:  # yaw only: the tail's world orientation
            R = R @ rot(2, th[2])
        thrust.append((R @ F.tail_wrench(t, V)[-1, :3])[0])  # force on the fluid along +x_w = thrust along −x_w
        VT_w = R @ (V[-1, :3] + np.cross(V[-1, 3:], [t.tail_length, 0, 0]))  # tail-tip velocity, world
        h_t = VT_w[1]  # lateral velocity seen from the frame towed with the head
        h_x = R[1, 0] / R[0, 0]  # slope of the tail
        formula.append(0.5 * m * (h_t**2 - U**2 * h_x**2))
    return float(np.mean(thrust)), float(np.mean(formula))


@pytest.mark.parametrize("U", [0.0, 0.3])
def test_tail_term_gives_lighthill_small_amplitude_thrust(U):
    # Lighthill (1960/1971): mean thrust T = ½ m(ℓ) [⟨h_t²⟩ − U² ⟨h_x²⟩] at the tail, to leading order
    # O(A²); the tail term is exact for large amplitude, so the relative difference must be O(A²).
    # A = 0.01 rad (tail yaw ≈ 0.06 rad relative to the head): measured 5.5e-4 relative held (U = 0) and
    # 3.1e-3 towed at U = 0.3 m/s; halving A divides the difference by 4.
    errs = []
    for A in (0.01, 0.005):
        T, TL = _mean_tail_thrust(A, U)
        assert T > 0 and TL > 0
        errs.append(abs(T - TL) / TL)
    print(f"\nMEASURED Lighthill thrust rel. difference, U = {U}: A=0.01 {errs[0]:.3g}, A=0.005 {errs[1]:.3g}")
    assert errs[0] < 5e-3
    assert 3.0 < errs[0] / errs[1] < 5.0  # second order in A
