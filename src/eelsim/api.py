"""One name per algorithm, fast by default: the backend switch (layer 7, above both backends).

:func:`inverse_dynamics`, :func:`head_acceleration` and :func:`simulate` take one ``backend``
argument — ``"auto"`` (the compiled fast path when the model allows, else the reference with one
:class:`~eelsim.errors.EelsimWarning` per model), ``"fast"`` (required) or ``"reference"`` (the
readable code of :mod:`eelsim.dynamics` and :mod:`eelsim.sim`) — and otherwise the signature,
validation, results and errors of both variants (a test compares the signatures).
"""

from __future__ import annotations

import warnings

import numpy as np

from .core.derived import PerObject
from .core.validation import finite_array
from .dynamics import forward as _ref_forward
from .dynamics import mass_matrix as _ref_mass
from .dynamics import passes as _ref_dynamics
from .dynamics.results import ForwardDynamicsResult, InverseDynamicsResult
from .errors import EelsimWarning
from .sim import reference as _ref_sim
from .sim.options import check_model
from .sim.results import SimulationResult
from .sim.tail import check_tail_speed

__all__ = ["BACKENDS", "inverse_dynamics", "head_acceleration", "forward_dynamics", "mass_matrix", "simulate",
           "simulate_batch", "backend_for",
           "check_gait"]

BACKENDS = ("auto", "fast", "reference")
_fast = None  # eelsim.fast.entry, imported on first use (importing numba costs ≈0.4 s)
_WARNED = PerObject()  # models whose reference-path warning was given


def _fast_entry():
    global _fast
    if _fast is None:
        from .fast import entry

        _fast = entry
    return _fast


def backend_for(model, backend: str = "auto", *, method: str = "rk4") -> str:
    """"fast" or "reference": what ``backend`` runs for ``model`` (and the integrator ``method``).

    Raises ValueError for an unknown backend, or for ``"fast"`` on a case the fast path cannot run.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {list(BACKENDS)}, got {backend!r}")
    check_model(model)
    if backend == "reference":
        return "reference"
    if method != "rk4":
        why = f"method={method!r} (the fast path integrates with rk4 only)"
    else:
        why = _fast_reason(model)
    if why is None:
        return "fast"
    if backend == "fast":
        raise ValueError(f"backend: 'fast' cannot run this: {why}; use backend='auto' or 'reference'")
    if method == "rk4" and model not in _WARNED:
        _WARNED[model] = True
        warnings.warn(f"eelsim runs this model on the reference path (≈100× slower): {why}", EelsimWarning,
                      stacklevel=3)
    return "reference"


def _fast_reason(model):
    """None when the fast path can run ``model`` (and packs it), else why not."""
    if _fast is not None and model in _fast.PACKED:
        return None
    try:
        _fast_entry()
    except ImportError as exc:  # numba missing or incompatible
        return f"the fast path is not importable ({exc})"
    from .fast.pack.model import packed, unsupported_reason

    why = unsupported_reason(model)
    if why is None:
        packed(model)
    return why


def inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, *, time=None, check=True, motors=True,
                     head_orientation=None, backend: str = "auto") -> InverseDynamicsResult:
    """Head acceleration, joint wrenches and motor torques of a free-floating hybrid eel.

    Parameters
    ----------
    model : EelModel
    head_twist : (6,)    ^0V_0 = [v_0; ω_0] of the head in Σ_0 [m/s, rad/s].
    theta, theta_dot, theta_ddot : (n, 3)  Θ_k, Θ̇_k, Θ̈_k of every module (columns θ, φ, ψ; row k−1 = module k).
    time : float, optional  only used to name the instant in a workspace/singularity error.
    check : bool         validate finiteness (False: non-finite values propagate; shapes are always checked).
    motors : bool        compute the leg quantities (q, q̇, q̈, Γ) when the model has leg geometry.
    head_orientation : (4,), optional  the head's attitude Σ_w ← Σ_0, a quaternion (x, y, z, w)
                         (default: the identity); gravity needs it (docs/model.md §21). With ``check``
                         it must be finite with |‖q‖ − 1| ≤ 1e-6, and is then normalised.
    backend : "auto" | "fast" | "reference"  see :mod:`eelsim.api`.

    Returns
    -------
    InverseDynamicsResult  (``.head_acceleration`` (6,), ``.wrenches`` (n, 6), ``.motor_torques`` (n, 3), …)

    Raises
    ------
    ValueError   wrong shapes or non-finite values (a head_orientation off the unit sphere); an unknown backend.
    WorkspaceError, SingularityError   a leg cannot reach the pose, or a module is singular.

    References
    ----------
    Paper section IV.B, eq. (2)–(8), (17)–(26), (36)–(38); docs/model.md §7, §8, §21.
    """
    if backend == "auto" and _fast is not None and model in _fast.PACKED:
        return _fast.inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, time=time, check=check,
                                      motors=motors, head_orientation=head_orientation)
    impl = _fast_entry() if backend_for(model, backend) == "fast" else _ref_dynamics
    return impl.inverse_dynamics(model, head_twist, theta, theta_dot, theta_ddot, time=time, check=check,
                                 motors=motors, head_orientation=head_orientation)


def head_acceleration(model, head_twist, theta, theta_dot, theta_ddot, *, check=True, out=None,
                      head_orientation=None, backend: str = "auto") -> np.ndarray:
    """Head acceleration V̇_0 of eq. (26) alone (steps i–ii; no joint wrenches, no motor terms).

    Parameters: as :func:`inverse_dynamics`; ``out`` (6,) float64, written in place and returned.

    Returns
    -------
    (6,)  [v̇_0; ω̇_0], classical (absolute acceleration of O_0), in Σ_0; equal to
    ``inverse_dynamics(...).head_acceleration``.
    """
    if backend == "auto" and _fast is not None and head_orientation is None:
        pk = _fast.PACKED.get(model)
        if pk is not None:
            kernel = _fast.compiled_head_acceleration()
            if kernel is not None and out is None:  # the per-call path: straight to the compiled entry
                out = np.empty(6)
                try:
                    if kernel(pk.buf, pk.hdr, head_twist, theta, theta_dot, theta_ddot, out) == 0:
                        return out
                except TypeError:  # arrays of another type: converted (or refused) on the path below
                    pass
                out = None
            return _fast.head_acceleration_packed(pk, head_twist, theta, theta_dot, theta_ddot, bool(check), out)
    impl = _fast_entry() if backend_for(model, backend) == "fast" else _ref_dynamics
    return impl.head_acceleration(model, head_twist, theta, theta_dot, theta_ddot, check=check, out=out,
                                  head_orientation=head_orientation)


def forward_dynamics(model, head_twist, theta, theta_dot, tau=None, *, motor_torques=None, time=None,
                     check=True, head_orientation=None, backend: str = "auto") -> ForwardDynamicsResult:
    """Head acceleration and Θ̈ of a free-floating hybrid eel under joint or motor torques, in O(n).

    The articulated-body algorithm (Featherstone's ABA with 3-dof spherical joints) with the fluid's
    added inertia J^a_k in the articulated inertias and its velocity wrenches in the biases, for every
    fluid model (docs/model.md §15). It inverts :func:`inverse_dynamics`: with
    ``tau=inverse_dynamics(...).generalized_forces`` it returns that call's Θ̈ and head acceleration.

    Parameters
    ----------
    model : EelModel
    head_twist : (6,)    ^0V_0 = [v_0; ω_0] of the head in Σ_0 [m/s, rad/s].
    theta, theta_dot : (n, 3)  Θ_k, Θ̇_k (columns θ, φ, ψ; row k−1 = module k).
    tau : (n, 3), optional     τ_Θ, the generalized forces conjugate to Θ (as
                         ``InverseDynamicsResult.generalized_forces``), applied directly: no rotors, no friction.
    motor_torques : (n, 3), optional  the motors' Γ [N m], through each module's legs: rotor inertia
                         reflected into joint space, viscous and (regularised) Coulomb friction
                         (:mod:`eelsim.mechanism.actuation`). Needs leg geometry. At most one of
                         ``tau`` and ``motor_torques``; neither is zero torque.
    time : float, optional  only used to name the instant in an error.
    check : bool         validate shapes and finiteness.
    head_orientation : (4,), optional  the head quaternion (x, y, z, w), as :func:`inverse_dynamics`'s.
    backend : "auto" | "fast" | "reference"  see :mod:`eelsim.api`.

    Returns
    -------
    ForwardDynamicsResult  ``.head_acceleration`` (6,) classical [v̇_0; ω̇_0] in Σ_0, ``.theta_ddot``
    (n, 3), ``.wrenches`` (n, 6) the joint wrenches f_k, ``.body_accelerations``, ``.fluid_wrenches``,
    and with ``motor_torques`` the motors' q, q̇, q̈.

    Raises
    ------
    ValueError   wrong shapes, non-finite values, both torques given, motor torques without legs.
    SingularityError   a module at |cos φ| < 1e-3 (Θ̈ undetermined), or a leg singularity.
    WorkspaceError   with ``motor_torques``, a leg that cannot reach the pose.
    """
    if backend == "auto" and _fast is not None and model in _fast.PACKED:
        kernel = _fast.compiled_forward_kernel()
        if kernel is not None and motor_torques is None and tau is not None and head_orientation is None:
            pk = _fast.PACKED.get(model)  # the per-call path: straight to the compiled entry (as head_acceleration)
            flat = np.empty(pk.forward_size)
            try:
                st = kernel(pk.buf, pk.hdr, head_twist, theta, theta_dot, tau, pk.zero_rows, 2 if check else 0, flat)
            except TypeError:  # arrays of another type: converted (or refused) on the path below
                st = None
            if st == 0:
                return ForwardDynamicsResult(flat, pk.n, tau.copy(), None, "fast")
        return _fast.forward_dynamics(model, head_twist, theta, theta_dot, tau, motor_torques=motor_torques, time=time,
                                      check=check, head_orientation=head_orientation)
    check_model(model)
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {list(BACKENDS)}, got {backend!r}")
    impl = _ref_forward
    if backend != "reference" and _fast_forward(model, backend):
        impl = _fast_entry()
    return impl.forward_dynamics(model, head_twist, theta, theta_dot, tau, motor_torques=motor_torques, time=time,
                                 check=check, head_orientation=head_orientation)


def mass_matrix(model, theta) -> np.ndarray:
    """The joint-space mass matrix M(Θ) of the free-floating eel, with the fluid's added inertia.

    In the generalized velocity u = [ν; Θ̇_1; …; Θ̇_n], ν = ^0V_0 = [v_0; ω_0] of the head in Σ_0 and
    Θ̇ flattened row by row (θ̇_1, φ̇_1, ψ̇_1, θ̇_2, …), ½ uᵀ M u = ½ Σ_k V_kᵀ (J_k + J^a_k) V_k is the
    kinetic energy of the bodies and, when ``model.fluid`` is not None, of the fluid's added mass
    (the J^a_k of :func:`inverse_dynamics` and :func:`forward_dynamics`; eq. 18, 38;
    docs/model.md §19). No rotor inertia. The composite-rigid-body algorithm, O(n²), on the reference
    path (:mod:`eelsim.dynamics.mass_matrix`); it depends on Θ only.

    Parameters
    ----------
    model : EelModel
    theta : (n, 3)  Θ_k of every module (columns θ, φ, ψ; row k−1 = module k) [rad].

    Returns
    -------
    (6 + 3n, 6 + 3n)  symmetric; positive definite except at an RPY singularity cos φ_k = 0, where
    ^kΩ (eq. 12) and so M lose rank. At zero velocity M [V̇_0; Θ̈] = [0; τ_Θ] (the head is free).

    Raises
    ------
    TypeError    ``model`` is not an EelModel.
    ValueError   ``theta`` of the wrong shape or with non-finite values.
    """
    check_model(model)
    theta = finite_array("theta", theta, (model.n_modules, 3), " (columns θ, φ, ψ; row k−1 = module k)")
    return _ref_mass.mass_matrix(model, theta)


def _fast_forward(model, backend) -> bool:
    """Whether the compiled forward dynamics runs ``model`` (``backend="fast"`` raises when it cannot)."""
    return backend_for(model, backend) == "fast" and hasattr(_fast_entry(), "forward_dynamics")


def simulate(model, driver, duration: float = 20.0, dt: float = 5e-3, *, method: str = "rk4",
             record_every: int = 1, initial_state=None, t0: float = 0.0, rtol: float = 1e-9,
             atol: float = 1e-12, progress=False, check_workspace: bool = True, start_step: int = 0,
             backend: str = "auto", actuators=None, initial_theta=None,
             initial_theta_dot=None) -> SimulationResult:
    """Swim: integrate the head state from rest under a prescribed gait (docs/model.md §14), or the
    head and the joints under a controller's torques (docs/control.md).

    Parameters
    ----------
    model : EelModel
    driver : a motion law with ``evaluate(t, model) -> JointMotion`` (e.g. :class:`TravellingWave`):
                        prescribed motion, the paper's problem; or an :class:`eelsim.control.Controller`
                        (PD, ComputedTorque, CPG, Heading, your own): torque-driven, by the forward
                        dynamics (:func:`forward_dynamics`); RK4 only.
    duration : float    simulated time [s].
    dt : float          RK4 step [s]; for the adaptive scipy methods, the output interval.
    method : "rk4" (fixed step, default) or a scipy ``solve_ivp`` method ("RK45", "DOP853", …).
    record_every : int  keep every k-th step (RK4) in the result.
    initial_state : (13,)  [p_0, q_0 (xyzw), v, ω]; default: at rest at the origin.
    t0 : float          time origin [s]; the run starts at t0 + start_step·dt.
    rtol, atol : tolerances of the adaptive methods.
    progress : bool or callable  show a tqdm bar (True), or call ``progress(dt_advanced)`` with the
                        simulated time advanced since the previous call (the increments sum to
                        ``duration``).
    check_workspace : bool  when the model has legs, first run the workspace pre-check of the gait
                        (:func:`eelsim.robot.gait_check.pre_check`) on [t0, t0 + duration] and refuse a
                        gait that leaves a module's workspace or crosses a leg singularity, which a
                        time step could otherwise jump over (after which the legs would silently
                        continue on the other assembly mode). False skips it.
    start_step : int    step i is at t0 + (start_step + i)·dt: a run continued this way (``t0``
                        unchanged, ``start_step`` = steps done, ``initial_state=result.final_state``)
                        is bit-identical to one long run.
    backend : "auto" | "fast" | "reference"  see :mod:`eelsim.api`; ``result.info["backend"]`` says
                        which ran. Both give the same result (≈1e-14 relative).
    actuators : eelsim.control.Actuators, optional  torque-driven only: torque and speed limits,
                        passive modules.
    initial_theta, initial_theta_dot : (n, 3), optional  torque-driven only: Θ, Θ̇ at the start
                        (default: the controller's reference there, else zero). ``initial_state`` may
                        also be the whole torque-driven state (``result.final_state`` of such a run).

    A torque-driven result also has ``joint_torques``, ``commanded_torques``, ``applied_torques``,
    ``tracking_error`` (when the controller has a reference) and ``controller_state``.

    Raises
    ------
    SimulationDivergedError  when the state becomes non-finite or explodes (time and quantity named).
    WorkspaceError, SingularityError  when the gait drives a module out of its workspace.

    Warns
    -----
    EelsimWarning  once, when the fluid has Lighthill's tail term and the tail moves tailwards
                        (u > 0) at a recorded sample (:func:`eelsim.sim.tail.check_tail_speed`).
    """
    gait = driver
    impl = _fast_entry() if backend_for(model, backend, method=method) == "fast" else _ref_sim
    result = impl.simulate(model, gait, duration, dt, method=method, record_every=record_every,
                           initial_state=initial_state, t0=t0, rtol=rtol, atol=atol, progress=progress,
                           check_workspace=check_workspace, start_step=start_step, actuators=actuators,
                           initial_theta=initial_theta, initial_theta_dot=initial_theta_dot)
    check_tail_speed(model, result.time, result.body_twists[:, -1, 0])
    return result


def simulate_batch(models, gaits, duration: float = 20.0, dt: float = 5e-3, *, record_every: int = 1,
                   initial_states=None, t0: float = 0.0, full: bool = False, errors: str = "raise",
                   threads: int | None = None, check_workspace: bool = True, actuators=None):
    """Many swims at once on the compiled fast path, on all cores: see :func:`eelsim.fast.simulate_batch`.

    Parameters
    ----------
    models : EelModel or sequence of B   (same number of modules; fluid with a compiled form).
    gaits : any built-in motion law or built-in controller (PD, ComputedTorque, CPG, Heading), or a
            sequence of B: all prescribed or all torque-driven.
    duration, dt, record_every, t0 : as :func:`simulate` (RK4).
    initial_states : (13,) or (B, 13), optional.
    full : bool   False: a compact :class:`~eelsim.fast.BatchResult` (head trajectories); True: a list
                  of B :class:`SimulationResult`.
    errors : "raise" | "nan"   what a failing member (divergence, or a gait that leaves the workspace) does.
    threads : int, optional    numba threads (default all).
    check_workspace : bool     the workspace pre-check of :func:`simulate`, once per distinct (model, gait).
    actuators : Actuators or a sequence of B, optional  torque-driven members: as :func:`simulate`.

    Processes and threads: numba's default threading layer on Linux without TBB is GNU OpenMP, which
    does not survive ``fork``. So, unless you chose one (``NUMBA_THREADING_LAYER`` or
    ``numba.config.THREADING_LAYER`` before the first parallel run), importing the fast path selects
    numba's ``"forksafe"`` layer: TBB when installed, else ``workqueue`` (as fast here). After a batch,
    ``os.fork`` and a ``multiprocessing`` Pool with the "fork" start method work, and give the same
    numbers. ``workqueue`` is not thread-safe: concurrent calls from several Python threads are run
    one at a time. With GNU OpenMP forced, a forked child raises
    :class:`~eelsim.fast.runtime.threads.ForkedOpenMPError` instead of dying; use the "spawn" or
    "forkserver" start method then.
    """
    from .fast import simulate_batch as batch

    return batch(models, gaits, duration, dt, record_every=record_every, initial_states=initial_states, t0=t0,
                 full=full, errors=errors, threads=threads, check_workspace=check_workspace, actuators=actuators)


def check_gait(model, gait, duration: float, dt: float = 0.01, *, t0: float = 0.0, quick: bool = False,
               backend: str = "auto", **search_options):
    """Workspace margins of every module along ``gait`` on [t0, t0 + duration]: a
    :class:`~eelsim.robot.gait_check.GaitWorkspaceReport` (docs/model.md §9).

    ``quick=False`` (default): sampled every ``dt`` with the margins up to ``s_max`` (10) —
    :func:`eelsim.robot.gait_check.check_gait`, whose ``s_max``, ``samples`` and ``iterations`` pass
    through. ``quick=True``: the pre-check :func:`simulate` runs before every swim (``ok`` and the
    first exit at the least cost, margins capped at 1.05; ``dt`` is then chosen from the gait).
    ``backend``: "auto" uses the compiled margin search when the fast path runs the model (the same
    margins as the reference's, :mod:`eelsim.fast.kernels.workspace`), "reference" the reference's.
    """
    from .robot.gait_check import check_gait as sampled
    from .robot.gait_check import pre_check

    search = None
    if getattr(model, "modules", ()) and backend_for(model, backend) == "fast":
        search = _fast_entry().workspace_search(model)
    if quick:
        if search_options:
            raise TypeError(f"check_gait: quick=True takes no {sorted(search_options)} (its search is fixed)")
        return pre_check(model, gait, duration, t0=t0, search=search)
    return sampled(model, gait, duration, dt=dt, t0=t0, search=search, **search_options)
