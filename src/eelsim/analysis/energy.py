"""Energy and impulse bookkeeping of a swim (docs/fluid_models.md §5).

:func:`energy_budget` turns a :class:`~eelsim.SimulationResult` and its model into the
kinetic energies, the powers and the works of a swim. Power signs: the actuators give
``joint_power`` to the mechanism; the bodies give ``drag_power`` and ``reactive_power`` to the
fluid. At every sample, exactly (docs/model.md §15.7),

    joint_power = d KE_body/dt + drag_power + reactive_power,
    reactive_power = d KE_fluid/dt + wake_power + imbalance_power,

with KE_fluid = ½ Σ V_kᵀ J^a_k V_k. ``wake_power`` is the energy Lighthill's tail term sheds into
the wake (zero for the other models) and ``imbalance_power`` what a reactive model creates or
destroys on its own: zero for "kirchhoff" and "lighthill", Σ_k ∫ (m_a V)·(ω × V) ds for "morison".

Works are cumulative integrals of the sampled powers by a quintic spline (error O(dt⁶)), split at
the times where the gait is not smooth (the end t_f of the ramp: Θ⃛ jumps there, so the powers have
a kink); see :func:`cumulative_integral`.

Joint stops (a torque-driven swim's, docs/control.md §5) are booked from the swim's state, not by
quadrature: their power has a kink at every contact (Θ⃛ jumps by k ṗ / I there), which no spline of the
samples integrates to better than ~1 % (measured), so their work is −ΔU − ΔE_d, the stored energy
U = Σ ½ k p² from Θ and the dissipated energy E_d the swim integrated as a state. Per sample,

    stop_power = −dU/dt − stop_dissipation_rate,   dU/dt = Σ k p ṗ,   stop_dissipation_rate = Σ c(p) ṗ².
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np

from ..core.rotations import omega_rpy_child
from ..core.spatial import cross
from ..dynamics.kinematics import accelerations, bias_accelerations, joint_terms
from ..errors import EelsimWarning

__all__ = ["EnergyBudget", "energy_budget", "cumulative_integral", "gait_breakpoints", "body_accelerations",
           "total_impulse"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EnergyBudget:
    """Energies [J], powers [W] and works [J] of a swim, each (N,) unless stated.

    Attributes
    ----------
    time : (N,)
    body_kinetic : ½ Σ V_kᵀ J_k V_k.          fluid_kinetic : ½ Σ V_kᵀ J^a_k V_k.
    body_kinetic_rate, fluid_kinetic_rate : their exact time derivatives, Σ V_kᵀ J (V̇_k − [ω_k × v_k; 0]).
    module_power : (N, n)  n_k·w_k = τ_Θk·Θ̇_k, power of the actuators of module k.
    joint_power : Σ_k module_power (equals the motor power for massless frictionless legs).
    motor_power : (N, n, 3) or None  Γ·q̇ of every motor;  motor_power_total : (N,) or None.
    drag_power : Σ f_dragk·V_k ≥ 0, dissipated by the drag (31)–(32).
    reactive_power : Σ (f_ek − f_dragk)·V_k, given to the fluid by the reactive (added-mass) wrench.
    wake_power : power of Lighthill's tail term (0 for the other models).
    imbalance_power : reactive_power − fluid_kinetic_rate − wake_power.
    joint_work, motor_work, drag_work, reactive_work, wake_work, imbalance_work : cumulative ∫ P dt from t_0.
    breakpoints : times where the quadrature was split.
    gravity_power, gravity_work : Σ F_gk·V_k, the power the weight and buoyancy give the bodies (the rate
        at which their potential energy falls, docs/model.md §21), and its work; zero at g = 0.
    stop_power : Σ τ_stop·Θ̇, the power the joint stops give the joints (part of joint_power); zero without stops.
    stop_energy : U = Σ ½ k p², the energy the stops hold;  stop_energy_rate : its exact rate Σ k p ṗ.
    stop_dissipation : E_d − E_d(t_0), the energy the stops' dampers dissipated (the swim's state);
    stop_dissipation_rate : Σ c(p) ṗ² ≥ 0.   stop_work : −ΔU − ΔE_d, the stops' work on the joints.
    """

    time: np.ndarray
    body_kinetic: np.ndarray
    fluid_kinetic: np.ndarray
    body_kinetic_rate: np.ndarray
    fluid_kinetic_rate: np.ndarray
    module_power: np.ndarray
    joint_power: np.ndarray
    motor_power: np.ndarray | None
    motor_power_total: np.ndarray | None
    drag_power: np.ndarray
    reactive_power: np.ndarray
    wake_power: np.ndarray
    imbalance_power: np.ndarray
    joint_work: np.ndarray
    motor_work: np.ndarray | None
    drag_work: np.ndarray
    reactive_work: np.ndarray
    wake_work: np.ndarray
    imbalance_work: np.ndarray
    breakpoints: tuple = ()
    gravity_power: np.ndarray | None = None  # energy_budget always fills both (zeros at g = 0)
    gravity_work: np.ndarray | None = None
    stop_power: np.ndarray | None = None  # energy_budget fills the stops' books (zeros without stops)
    stop_energy: np.ndarray | None = None
    stop_energy_rate: np.ndarray | None = None
    stop_dissipation: np.ndarray | None = None
    stop_dissipation_rate: np.ndarray | None = None
    stop_work: np.ndarray | None = None

    @property
    def stop_power_residual(self) -> np.ndarray:
        """stop_power + stop_energy_rate + stop_dissipation_rate (N,): zero to round-off at every sample."""
        return self.stop_power + self.stop_energy_rate + self.stop_dissipation_rate

    @property
    def kinetic(self) -> np.ndarray:
        """Body + fluid kinetic energy (N,)."""
        return self.body_kinetic + self.fluid_kinetic

    @property
    def fluid_power(self) -> np.ndarray:
        """Total power given to the fluid, drag + reactive (N,)."""
        return self.drag_power + self.reactive_power

    @property
    def power_residual(self) -> np.ndarray:
        """joint_power + gravity_power − d KE_body/dt − fluid_power (N,): zero to round-off at every sample."""
        gravity = 0.0 if self.gravity_power is None else self.gravity_power
        return self.joint_power + gravity - self.body_kinetic_rate - self.fluid_power

    @property
    def work_residual(self) -> np.ndarray:
        """joint_work + gravity_work − [Δ(KE_body + KE_fluid) + drag, wake and imbalance works] (N,):
        quadrature error."""
        dke = self.kinetic - self.kinetic[0]
        gravity = 0.0 if self.gravity_work is None else self.gravity_work
        return self.joint_work + gravity - (dke + self.drag_work + self.wake_work + self.imbalance_work)

    def mean(self, name: str, t_start: float, t_end: float | None = None) -> float:
        """Mean of the power ``name`` ("joint", "motor", "drag", "reactive", "wake", "imbalance") over
        [t_start, t_end] (sample times), from the cumulative works."""
        W = getattr(self, f"{name}_work")
        if W is None:
            raise ValueError(f"name: the swim has no {name} power (the model has no legs)")
        t = self.time
        t_end = t[-1] if t_end is None else t_end
        i, j = (int(np.argmin(np.abs(t - x))) for x in (t_start, t_end))
        if j <= i:
            raise ValueError(f"t_start, t_end: expected an interval inside [{t[0]}, {t[-1]}], got [{t_start}, {t_end}]")
        return float((W[j] - W[i]) / (t[j] - t[i]))


def gait_breakpoints(gait) -> tuple:
    """Times where a gait's Θ⃛ may jump: the ends of the ramps of :class:`TravellingWave` laws."""
    out = set()
    for law in getattr(gait, "laws", (gait,)):
        tf = getattr(law, "ramp_time", 0.0)
        if tf and tf > 0:
            out.add(float(tf))
    return tuple(sorted(out))


def cumulative_integral(t, y, breakpoints=()) -> np.ndarray:
    """∫_{t_0}^{t_i} y dt at every sample (N,) for a piecewise-smooth y sampled at t (N,).

    Integrates the quintic not-a-knot interpolating spline of each smooth piece (error O(dt⁶): at
    dt = 2.5 ms a 1/3 Hz gait's powers integrate to ~1e-13 relative); the pieces are split at the
    ``breakpoints`` that are sample times, where y may have a kink. Pieces of fewer than 6 samples
    fall back to a cubic or the trapezoid rule. ``y`` may have trailing axes (N, ...).
    """
    from scipy.interpolate import make_interp_spline

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    N = t.size
    cuts = [0]
    tol = 1e-6 * (t[-1] - t[0]) / max(N - 1, 1)
    for b in sorted(breakpoints):
        if t[0] < b < t[-1]:
            i = int(np.argmin(np.abs(t - b)))
            if abs(t[i] - b) <= tol:
                cuts.append(i)
            else:
                log.warning("breakpoint t = %g s is not a sample time: the quadrature is not split there", b)
    cuts.append(N - 1)
    out = np.zeros_like(y)
    acc = np.zeros(y.shape[1:])
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        tt, yy = t[a:b + 1], y[a:b + 1]
        m = b - a + 1
        k = 5 if m >= 6 else (3 if m >= 4 else 1)
        F = make_interp_spline(tt, yy, k=k).antiderivative()
        vals = F(tt)
        out[a:b + 1] = acc + vals - vals[0]
        acc = out[b]
    return out


def body_accelerations(model, result) -> np.ndarray:
    """Classical accelerations ^kV̇_k (N, n+1, 6) of every body, by eq. (5)–(8) from the recorded head
    acceleration, twists and joint motion (the recursions of :mod:`eelsim.dynamics.kinematics`,
    vectorized over time)."""
    _check_result(model, result, "body_accelerations", _ACC_FIELDS)
    R, w, wd = joint_terms(result.theta, result.theta_dot, result.theta_ddot)
    P = np.zeros(w.shape)
    P[..., 0] = model.joint_offsets
    gamma = bias_accelerations(R, P, result.body_twists, w, wd)
    return accelerations(R, P, gamma, result.head_acceleration)


def _check_result(model, result, where, fields):
    """Check that ``result`` is a swim of ``model``: each array in ``fields`` (name, shape after N, with
    "b" = n+1 bodies and "m" = n modules) has that shape; a result of another model would otherwise
    fail deep inside with an IndexError or broadcast silently."""
    n_mod = getattr(model, "n_modules", None)
    if not isinstance(n_mod, int):
        raise TypeError(f"{where}: model must be an EelModel, got {type(model).__name__}")
    t = getattr(result, "time", None)
    if t is None:
        raise TypeError(f"{where}: result must be a SimulationResult, got {type(result).__name__}")
    N = np.shape(t)[0] if np.ndim(t) == 1 else None
    if not N:
        raise ValueError(f"{where}: result.time must have shape (N,) with N ≥ 1, got {np.shape(t)}")
    size = {"b": n_mod + 1, "m": n_mod}
    for name, tail in fields:
        arr = getattr(result, name, None)
        if arr is None and name.startswith("motor_"):
            continue  # no legs modelled
        want = (N, *(size.get(d, d) for d in tail))
        if np.shape(arr) != want:
            raise ValueError(f"{where}: result.{name} must have shape {want} for this {n_mod}-module model "
                             f"(N = {N} samples), got {np.shape(arr)} (a result of another model?)")


_ACC_FIELDS = (("head_acceleration", (6,)), ("body_twists", ("b", 6)), ("theta", ("m", 3)),
               ("theta_dot", ("m", 3)), ("theta_ddot", ("m", 3)))
_BUDGET_FIELDS = _ACC_FIELDS + (("wrenches", ("m", 6)), ("fluid_wrenches", ("b", 6)),
                                ("motor_torques", ("m", 3)), ("motor_rates", ("m", 3)))
_IMPULSE_FIELDS = (("body_twists", ("b", 6)), ("body_rotations", ("b", 3, 3)), ("body_positions", ("b", 3)))


def _kinetic(J, V):
    return 0.5 * np.einsum("nka,kab,nkb->n", V, J, V)


def _rate(J, V, acc):
    Vp = acc.copy()
    Vp[..., :3] -= cross(V[..., 3:], V[..., :3])  # classical → derivative of the Σ_k components
    return np.einsum("nka,kab,nkb->n", V, J, Vp)


def _stop_books(model, result, stops, t):
    """(power, U, dU/dt, E_d, D, work) of the joint stops (module docstring), zeros without them."""
    from ..control.actuators import stops_of

    zero = np.zeros(t.shape)
    if result.stop_torques is None:
        return zero, zero, zero, zero, zero, zero
    spec = stops
    if spec is None:
        spec = getattr(result, "info", {}).get("stop_ranges")
        spec = None if spec is None else np.array(spec, dtype=float)
    st = None if spec is None else stops_of(model, spec)
    if st is None:
        raise ValueError("stops: the result has stop torques but not the stops it was swum with (its "
                         "info['stop_ranges'], which eelsim.simulate and results.npz keep); pass stops=, as given "
                         "to Actuators(stops=…)")
    th, thd = result.theta, result.theta_dot
    p = st.penetration(th)
    power = np.einsum("nka,nka->n", result.stop_torques, thd)
    U = 0.5 * np.sum(st.k * p * p, axis=(1, 2))
    dU = np.einsum("ka,nka,nka->n", st.k, p, thd)
    D = np.einsum("nka,nka,nka->n", st.damping(p), thd, thd)
    E = result.stop_dissipation - result.stop_dissipation[0]
    return power, U, dU, E, D, -(U - U[0]) - E


def energy_budget(model, result, *, breakpoints=None, gait=None, stops=None) -> EnergyBudget:
    """Energy bookkeeping of a swim: kinetic energies, powers and works (see :class:`EnergyBudget`).

    Parameters
    ----------
    model : EelModel    the model that was swum (a result that carries another model's fingerprint is refused).
    result : SimulationResult  with every step recorded for accurate works (``record_every=1``).
    breakpoints : sequence of float, optional  times where the powers have kinks; default: those of
        ``gait`` (:func:`gait_breakpoints`), else none.
    gait : motion law, optional  only used for the default breakpoints.
    stops : the ``Actuators.stops`` the swim had, optional  default: the result's ``info["stop_ranges"]`` (what
        :func:`eelsim.simulate` records and results.npz keeps); only read when the result has ``stop_torques``.
    """
    _check_result(model, result, "energy_budget", _BUDGET_FIELDS)
    swum = getattr(result, "info", {}).get("model_fingerprint")
    if swum is not None and swum != model.fingerprint:
        raise ValueError(f"model: the result was swum by model {swum}, not by this model {model.fingerprint}: the "
                         "books would mix two robots; pass the model that was swum")
    if breakpoints is None:
        breakpoints = gait_breakpoints(gait) if gait is not None else ()
    t = result.time
    V = result.body_twists
    acc = body_accelerations(model, result)
    J = model.rigid_inertia
    ke_b, rate_b = _kinetic(J, V), _rate(J, V, acc)
    terms = model.fluid_terms
    zero = np.zeros(t.shape)
    if terms is None:
        ke_f = rate_f = drag = reactive = wake = zero
    else:
        Ja = terms.added_inertia
        ke_f, rate_f = _kinetic(Ja, V), _rate(Ja, V, acc)
        fdrag = terms.drag_wrench(V)
        drag = np.einsum("nka,nka->n", fdrag, V)
        reactive = np.einsum("nka,nka->n", result.fluid_wrenches - fdrag, V)
        wake = np.einsum("nka,nka->n", terms.wake_wrench(V), V)
    w = np.einsum("...ij,...j->...i", omega_rpy_child(result.theta), result.theta_dot)  # ^kw_k, eq. (12)
    module = np.einsum("nka,nka->nk", result.wrenches[..., 3:], w)
    joint = module.sum(axis=1)
    motor = motor_total = motor_work = None
    if result.motor_torques is not None:
        motor = result.motor_torques * result.motor_rates
        motor_total = motor.sum(axis=(1, 2))
        motor_work = cumulative_integral(t, motor_total, breakpoints)
    imbalance = reactive - rate_f - wake
    bp = tuple(breakpoints)
    sp, s_u, s_du, s_e, s_d, s_work = _stop_books(model, result, stops, t)  # joint_work: the stops' from the state
    gravity = gravity_work = zero
    if getattr(model, "gravity", 0.0):  # F_gk = [Δm_k g_k; ΔMS_k × g_k] with g_k = ^kR_w [0, 0, −g] (§21)
        g_k = -model.gravity * result.body_rotations[..., 2, :]  # row z of ^wR_k = ^kR_w [0, 0, 1]
        F = np.concatenate([model.net_mass[None, :, None] * g_k, np.cross(model.net_first_moment, g_k)], axis=-1)
        gravity = np.einsum("nka,nka->n", F, V)
        gravity_work = cumulative_integral(t, gravity, bp)
    budget = EnergyBudget(
        time=t, body_kinetic=ke_b, fluid_kinetic=ke_f, body_kinetic_rate=rate_b, fluid_kinetic_rate=rate_f,
        module_power=module, joint_power=joint, motor_power=motor, motor_power_total=motor_total, drag_power=drag,
        reactive_power=reactive, wake_power=wake, imbalance_power=imbalance,
        joint_work=cumulative_integral(t, joint - sp, bp) + s_work, motor_work=motor_work,
        drag_work=cumulative_integral(t, drag, bp), reactive_work=cumulative_integral(t, reactive, bp),
        wake_work=cumulative_integral(t, wake, bp), imbalance_work=cumulative_integral(t, imbalance, bp),
        breakpoints=bp, gravity_power=gravity, gravity_work=gravity_work, stop_power=sp, stop_energy=s_u,
        stop_energy_rate=s_du, stop_dissipation=s_e, stop_dissipation_rate=s_d, stop_work=s_work)
    _warn_decimated(budget, getattr(result, "info", {}).get("record_every"))
    return budget


def _warn_decimated(budget: EnergyBudget, record_every) -> None:
    """One EelsimWarning when the works are integrated from every k-th step only (record_every > 1),
    with the size of the work balance's residual that this leaves."""
    k = int(record_every or 1)
    if k <= 1:
        return
    res = float(np.max(np.abs(budget.work_residual)))
    scale = float(np.max(np.abs(budget.joint_work))) or 1.0
    warnings.warn(f"energy_budget: the result keeps every {k}-th step (record_every = {k}), so the works are "
                  f"integrated from those samples only: the work balance closes to {res:.2e} J ({res / scale:.1e} "
                  "of the joint work) instead of round-off; swim with record_every=1 for exact works",
                  EelsimWarning, stacklevel=3)


def total_impulse(model, result, *, fluid: bool = True) -> np.ndarray:
    """World-frame momentum of the bodies (plus the fluid impulse J^a_k V_k if ``fluid``), (N, 6):
    [linear; angular about the world origin], both in Σ_w.

    With drag off and the "kirchhoff" fluid (or in vacuum) it stays at its initial value.
    """
    _check_result(model, result, "total_impulse", _IMPULSE_FIELDS)
    J = model.rigid_inertia
    if fluid and model.fluid_terms is not None:
        J = model.inertia_total
    h = np.einsum("kab,nkb->nka", J, result.body_twists)
    R, p = result.body_rotations, result.body_positions
    lin = np.einsum("nkij,nkj->nki", R, h[..., :3])
    ang = np.einsum("nkij,nkj->nki", R, h[..., 3:]) + cross(p, lin)
    return np.concatenate([lin.sum(axis=1), ang.sum(axis=1)], axis=1)
