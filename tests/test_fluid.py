"""Mass properties and the Morison fluid (docs/model.md §10–§12, §15 check 8)."""

from __future__ import annotations

from decimal import Decimal

import brute_force as bf
import numpy as np

import eelsim
from eelsim import fluid as F

A, B, RHO, ELL, CAP = 0.065, 0.09, 1000.0, 0.16, 0.08


def printed(value, text, units=0.5):
    """|value − printed| ≤ ``units`` of the printed last digit (0.5: correctly rounded)."""
    unit = Decimal(10) ** Decimal(text).as_tuple().exponent
    return abs(Decimal(repr(float(value))) - Decimal(text)) <= unit * Decimal(units)


def test_mass_properties_match_the_table(fluid_model):
    # docs/model.md §12, to the printed digits (correctly rounded). One exception: the table's head
    # I_yy = 0.0293441 is the true 0.02934405 (independent quadrature) rounded up, so it gets one unit.
    m = fluid_model
    for k, (M, MS, I) in {1: ("2.940531", "0.2352425", ("0.00906051", "0.0310471", "0.0281985")),
                          0: ("2.450442", "0.2254407", ("0.00694639", "0.0293441", "0.0271601"))}.items():
        assert printed(m.mass[k], M) and printed(m.first_moment[k, 0], MS)
        assert all(printed(m.inertia[k, i, i], t, 1.0 if (k, i) == (0, 1) else 0.5) for i, t in enumerate(I))
        assert np.all(m.first_moment[k, 1:] == 0) and np.all(m.inertia[k] == np.diag(np.diag(m.inertia[k])))
    assert np.allclose(m.mass[1:], m.mass[1], rtol=1e-15)
    assert printed(m.total_mass, "37.7368")
    assert printed(m.first_moment[0, 0] / m.mass[0], "0.0920")  # head centre of mass from the nose (§10)
    coef = m.fluid.line_coefficients(A, B)
    for key, text in dict(C_ld1="1.217367", C_ld2="90", C_ld3="65", C_ad1="7.5078e-3", C_lm2="25.44690",
                          C_lm3="13.27323", C_am1="5.89662e-3").items():
        assert printed(coef[key], text), key


def test_mass_properties_match_slice_integrals_and_closed_forms(fluid_model):
    # cylinder: M = ρπabℓ, MS = Mℓ/2 e1, I = M diag((a²+b²)/4, b²/4 + ℓ²/3, a²/4 + ℓ²/3) (§10), 1e-14;
    # head: 20000 midpoint slices of μ(s) = ρπab r(s)², 1e-7 relative
    m = fluid_model
    M = RHO * np.pi * A * B * ELL
    assert np.isclose(m.mass[1], M, rtol=1e-14) and np.isclose(m.first_moment[1, 0], M * ELL / 2, rtol=1e-14)
    I = M * np.array([(A**2 + B**2) / 4, B**2 / 4 + ELL**2 / 3, A**2 / 4 + ELL**2 / 3])
    assert np.allclose(np.diag(m.inertia[1]), I, rtol=1e-14)
    s, w, r = bf.slices(ELL, CAP, 20000, rule="midpoint")
    mu = w * RHO * np.pi * A * B * r**2
    head = [mu.sum(), (mu * s).sum(), (mu * r**2 * (A**2 + B**2) / 4).sum(),
            (mu * (r**2 * B**2 / 4 + s**2)).sum(), (mu * (r**2 * A**2 / 4 + s**2)).sum()]
    core = [m.mass[0], m.first_moment[0, 0], *np.diag(m.inertia[0])]
    err = max(abs(x / y - 1) for x, y in zip(core, head, strict=True))
    bf.report("check 8 head mass properties vs 20000 midpoint slices, rel.", err)
    assert err < 1e-7
    assert np.isclose(m.mass[0], RHO * np.pi * A * B * (2 * CAP / 3 + ELL - CAP), rtol=1e-14)


def _eq39_40(model, V):
    """J^a (39) and β_am (40) of a uniform cylinder of length ℓ with the paper's closed forms."""
    c = model.fluid.line_coefficients(A, B)
    maG = np.diag([0.0, c["C_lm2"] * ELL, c["C_lm3"] * ELL])
    IaG = np.diag([c["C_am1"] * ELL, c["C_lm3"] * ELL**3 / 12, c["C_lm2"] * ELL**3 / 12])
    S = bf.hat([ELL / 2, 0.0, 0.0])
    Ja = np.block([[maG, -maG @ S], [S @ maG, IaG - S @ maG @ S]])
    W = bf.hat(V[3:])
    u = maG @ W @ W @ np.array([ELL / 2, 0.0, 0.0])
    beta = np.concatenate([u, 4.0 / 3.0 * S @ u])
    return Ja, beta


def test_closed_forms_39_40_equal_the_tables(fluid_model, rng):
    # cylinder bodies: model.fluid_terms.added_inertia = (39) and added_mass_bias = (40) with the 4/3,
    # tolerance 1e-13 relative; the 4/3 matters (1 instead is 25 % off in the moment)
    m = fluid_model
    tables = m.fluid_terms
    V = np.zeros((m.n_bodies, 6))
    V[:] = rng.normal(size=6)
    Ja, beta = _eq39_40(m, V[1])
    for k in range(1, m.n_bodies):
        assert np.allclose(tables.added_inertia[k], Ja, rtol=0, atol=1e-13 * np.abs(Ja).max())
    bam = F.added_mass_bias(tables, V)
    err39 = np.abs(tables.added_inertia[1:] - Ja).max() / np.abs(Ja).max()
    bf.report("check 8 closed forms (39) vs tables, rel.", err39)
    bf.report("check 8 closed forms (40) vs added_mass_bias, rel.", np.abs(bam[1:] - beta).max() / np.abs(beta).max())
    assert np.allclose(bam[1:], beta, rtol=0, atol=1e-13 * np.abs(beta).max())
    assert np.allclose(tables.added_inertia, np.swapaxes(tables.added_inertia, 1, 2), atol=0)  # symmetric
    beta_one = beta.copy()
    beta_one[3:] *= 3.0 / 4.0
    assert np.max(np.abs(bam[1] - beta_one)) > 0.2 * np.abs(beta[3:]).max()


def test_added_mass_equals_brute_slice_sum(fluid_model, rng):
    # (33)–(34) summed over 20000 midpoint slices per body, head (nose cap) included: J^a_k and
    # β_amk agree to 1e-7 relative (docs/model.md §15.8)
    m = fluid_model
    brute = bf.FluidBrute(m.lengths[:2], CAP, A, B, RHO, points=20000, drag=False, rule="midpoint")
    V = np.tile(rng.normal(size=6), (m.n_bodies, 1))
    bam = F.added_mass_bias(m.fluid_terms, V)
    worst = 0.0
    for k in (0, 1):
        Ja, beta = brute.split(k, V[k])
        worst = max(worst, np.abs(Ja - m.fluid_terms.added_inertia[k]).max() / np.abs(Ja).max(),
                    np.abs(beta - bam[k]).max() / np.abs(beta).max())
    bf.report("check 8 added mass (J^a, beta_am) vs 20000-slice sum, rel.", worst)
    assert worst < 1e-7


def test_velocity_wrench_matches_slice_formula(fluid_model, rng):
    # f'_ek = f_drag + β_am (37) against the brute slice formula on the same Gauss–Legendre rule
    # (N = 10 per segment); tolerance 1e-13 relative
    m = fluid_model
    brute = bf.Robot.from_model(m).fluid
    V = rng.normal(size=(m.n_bodies, 6))
    core = m.fluid_terms.velocity_wrench(V)
    ref = np.array([brute.wrench(k, V[k], np.zeros(6)) for k in range(m.n_bodies)])
    assert np.abs(core - ref).max() < 1e-13 * np.abs(ref).max()
    # drag off leaves the added-mass velocity term only
    nodrag = eelsim.paper_model(drag=False, leg_length=None)
    assert np.allclose(nodrag.fluid_terms.velocity_wrench(V), F.added_mass_bias(nodrag.fluid_terms, V),
                       rtol=0, atol=0)


def test_drag_quadrature_converges(fluid_model):
    # a bad case: V_n2 = v_y + s ω_z changes sign inside each body (a kink in |V_n| V_n), so the
    # Gauss–Legendre error is only algebraic. Error vs N = 200 must decrease with N; docs/model.md §11.3
    # allows 2e-3 at N = 10 and 3e-4 at N = 20 for bad cases.
    m = fluid_model
    V = np.zeros((m.n_bodies, 6))
    V[:] = [0.05, 0.3, 0.1, 0.4, 0.5, -3.75]  # zero crossing at s = 0.08 m
    def drag(N):
        return F.drag_wrench(eelsim.Morison(points=N).bind(m.bodies), V)

    ref = drag(200)
    errs = {N: float(np.abs(drag(N) - ref).max() / np.abs(ref).max()) for N in (5, 10, 20, 40)}
    rates = [np.log2(errs[N] / errs[2 * N]) for N in (5, 10, 20)]
    for N, e in errs.items():
        bf.report(f"check 8 drag quadrature rel. error N={N}", e)
    bf.report("check 8 drag quadrature observed order (5→10)", rates[0])
    bf.report("check 8 drag quadrature observed order (10→20)", rates[1])
    bf.report("check 8 drag quadrature observed order (20→40)", rates[2])
    assert errs[5] > errs[10] > errs[20] > errs[40]
    assert errs[10] < 2e-3 and errs[20] < 3e-4


def test_swim_is_insensitive_to_drag_points():
    # head position after a 2 s swim (dt = 10 ms): N = 10 against N = 20 differ < 1e-4 m
    gait = eelsim.TravellingWave()
    p = [eelsim.simulate(eelsim.paper_model(leg_length=None, points=N), gait, 2.0, 0.01).head_position[-1]
         for N in (10, 20)]
    diff = float(np.linalg.norm(p[0] - p[1]))
    bf.report("check 8 head position at 2 s, N=10 vs N=20 [m]", diff)
    assert diff < 1e-4
