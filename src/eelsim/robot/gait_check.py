"""Workspace check of a gait before it is run: which module leaves, when, by which leg.

:func:`check_gait` samples a motion law on [t0, t0 + duration] and computes, for every module k
and sample time t, the workspace margin m_k(t): the largest s such that s'Θ_k(t) is reachable and
non-singular for every s' ≤ s (the search of :mod:`eelsim.mechanism.workspace`, run over all N × n rays at once). The
gait is inside when every margin is ≥ 1, i.e. when the straight path from home to every sampled
pose stays in the workspace. This is stricter than checking the poses alone, and it is what the
robot needs: a yaw wave that overshoots the leg singularity at ψ = π/2 reaches poses that are
reachable again, but it cannot get there without crossing the singularity.

The largest amplitude scale of the gait is S = min_{k, t} m_k(t). For the travelling wave
(41)–(42), Θ_k(t) = f(t) A (…) is linear in the amplitude A (and so is any sum of such waves
when all amplitudes are scaled together), so the gait with amplitudes sA has the poses sΘ_k(t) at
the same sample times, and its margins are m_k(t)/s. It is therefore inside exactly when s ≤ S.

References: paper appendix (43)–(45); docs/model.md §9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.validation import integer, real_number
from ..errors import SingularityError, WorkspaceError
from ..mechanism import legs
from ..mechanism.geometry import SINGULAR_TOL, geometry_arrays
from ..mechanism.workspace import POSE_STEP, ray_margins
from .gait import sample_angles

__all__ = ["GaitWorkspaceReport", "ModuleExit", "check_gait", "pose_jump", "pre_check", "require_inside"]


@dataclass(frozen=True)
class ModuleExit:
    """The first sample at which one module leaves the workspace.

    Attributes
    ----------
    module : int    k, 1-based.
    leg : int       motor label (1, 2: cranks; 3: roll shaft / pitch singularity), robot frames.
    reason : str    "workspace" (a leg cannot reach) or "singularity" (|cos φ| or |u_i·B_i'| too small).
    time : float    the sample time t [s].
    pose : (3,)     Θ_k(t) = [θ, φ, ψ] [rad], the gait's pose at that time.
    scale : float   m_k(t) < 1: the fraction of Θ_k(t) at which the path from home first fails.
    failing_pose : (3,)  the pose where it fails: Θ_k(t) itself if it is out, else a point just past
                    m_k(t) Θ_k(t) (the pose is reachable again beyond a boundary that was crossed).
    message : str   human description, naming module, leg, pose and time.
    """

    module: int
    leg: int
    reason: str
    time: float
    pose: tuple
    scale: float
    failing_pose: tuple
    message: str

    @property
    def error_class(self) -> type:
        """WorkspaceError or SingularityError, as :func:`eelsim.simulate` would raise."""
        return WorkspaceError if self.reason == "workspace" else SingularityError


@dataclass(frozen=True, eq=False)
class GaitWorkspaceReport:
    """Result of :func:`check_gait`. N samples, n modules.

    Attributes
    ----------
    time : (N,)            sample times [s].
    margin : (N, n)        m_k(t), capped at ``s_max`` (= no failure up to s_max).
    inside : (N, n)        the pose Θ_k(t) itself is reachable and non-singular (what the simulator checks).
    min_margin : (n,)      min over time of m_k(t).
    min_margin_time : (n,) a time where it is reached [s].
    first_exit : tuple of n ModuleExit | None  first sample with m_k(t) < 1, per module.
    ok : bool              every margin ≥ 1.
    max_amplitude_scale : float  S = min over time and modules of m_k(t) (≥ s_max means "at least").
    s_max : float          the cap of the margins.
    """

    time: np.ndarray
    margin: np.ndarray
    inside: np.ndarray
    min_margin: np.ndarray
    min_margin_time: np.ndarray
    first_exit: tuple
    ok: bool
    max_amplitude_scale: float
    s_max: float

    @property
    def first(self) -> ModuleExit | None:
        """The earliest exit over all modules (ties: the one the simulator reports first)."""
        exits = [e for e in self.first_exit if e is not None]
        if not exits:
            return None
        t = min(e.time for e in exits)
        at_t = [e for e in exits if e.time == t]
        # the simulator checks the pitch singularity of every module, then reachability, then legs
        rank = lambda e: (0 if e.leg == 3 and e.reason == "singularity" else 1 if e.reason == "workspace" else 2)  # noqa: E731
        return min(at_t, key=lambda e: (rank(e), e.module))

    def summary(self) -> str:
        """A few human-readable lines (no printing)."""
        n = self.margin.shape[1]
        k = int(np.argmin(self.min_margin))
        cap = "≥ " if self.max_amplitude_scale >= self.s_max else ""
        scale = (f"max amplitude scale {cap}{self.max_amplitude_scale:.6g} (module {k + 1} at "
                 f"t = {self.min_margin_time[k]:.6g} s)")
        span = f"t ∈ [{self.time[0]:.6g}, {self.time[-1]:.6g}] s, {len(self.time)} samples"
        if self.ok:
            lines = [f"gait inside the workspace of all {n} modules ({span}); {scale}"]
        else:
            bad = sorted((e for e in self.first_exit if e is not None), key=lambda e: (e.time, e.module))
            more = f", … ({len(bad) - 6} more)" if len(bad) > 6 else ""
            lines = [f"gait LEAVES the workspace: {len(bad)} of {n} modules ({span}); {scale}",
                     f"first: {self.first.message}",
                     "exits (module: time, leg, reason): " + "; ".join(
                         f"{e.module}: {e.time:.6g} s, leg {e.leg}, {e.reason}" for e in bad[:6]) + more]
        lines.append("min margin per module: " + " ".join(f"{m:.4g}" for m in self.min_margin))
        return "\n".join(lines)


def check_gait(model, gait, duration: float, dt: float = 0.01, *, t0: float = 0.0, s_max: float = 10.0,
               samples: int = 101, iterations: int = 50, search=None) -> GaitWorkspaceReport:
    """Workspace margins of every module along a gait, sampled every ``dt`` on [t0, t0 + duration].

    Parameters
    ----------
    model : EelModel     with leg geometry (``model.modules``, one ModuleGeometry per module).
    gait : motion law    ``evaluate(t, model) -> JointMotion`` (only Θ is used).
    duration, dt : float [s]; the last sample is at t0 + duration.
    t0 : float           first sample time [s].
    s_max, samples, iterations : the margin search (as :func:`eelsim.mechanism.workspace_margin`).
    search : callable, optional  another implementation of that search, ``search(rays (M, 3),
        modules (M,), s_max, samples, iterations) -> (lo, hi, inside)`` (the compiled one of
        :mod:`eelsim.fast.kernels.workspace`); default the reference.

    Returns
    -------
    GaitWorkspaceReport

    Notes
    -----
    Between samples the gait is not checked; a boundary crossed and recrossed within one ``dt`` is
    missed. The exit times are sample times, so they lag the true crossing by less than ``dt``.

    References
    ----------
    Paper appendix (43)–(45); docs/model.md §9.
    """
    if not getattr(model, "modules", ()):
        raise ValueError("model.modules: the model has no leg geometry, so there is no workspace to check; "
                         "build it with paper_model(leg_length=0.06) or build_model(..., modules=module_geometries(n))")
    duration = real_number("duration", duration, low=0.0, strict=True, unit="s")
    dt = real_number("dt", dt, low=0.0, strict=True, unit="s")
    if dt > duration:
        raise ValueError(f"dt: the sampling step {dt} s is longer than the duration {duration} s")
    t0 = real_number("t0", t0, unit="s")
    s_max = real_number("s_max", s_max, low=1.0, strict=True)  # margins are compared with 1
    samples, iterations = integer("samples", samples, low=3), integer("iterations", iterations, low=1)
    if not callable(getattr(gait, "evaluate", None)):
        raise TypeError(f"gait: expected a motion law with evaluate(t, model), got {type(gait).__name__}")
    k = int(math.floor(duration / dt + 1e-9))
    time = t0 + dt * np.arange(k + 1)
    if t0 + duration - time[-1] > 1e-9 * dt:
        time = np.append(time, t0 + duration)
    theta = np.asarray(sample_angles(gait, time, model), dtype=float)  # (N, n, 3)
    n = model.n_modules
    if theta.shape != (len(time), n, 3) or not np.all(np.isfinite(theta)):
        raise ValueError(f"gait: expected finite angles of shape ({n}, 3) at every sample time")
    geos = tuple(model.modules)
    rays, modules = theta.reshape(-1, 3), np.tile(np.arange(n), len(time))
    if search is None:
        Gr = geometry_arrays(geos, n).take(modules)
        lo, hi = ray_margins(Gr, rays, s_max, samples, iterations)
        inside = legs.feasibility(Gr, rays) >= SINGULAR_TOL
    else:
        lo, hi, inside = search(rays, modules, s_max, samples, iterations)
    margin, hi, inside = lo.reshape(len(time), n), hi.reshape(len(time), n), inside.reshape(len(time), n)
    imin = np.argmin(margin, axis=0)
    min_margin = margin[imin, np.arange(n)]
    exits = tuple(_first_exit(geos, j, time, theta[:, j], margin[:, j], hi[:, j], inside[:, j]) for j in range(n))
    return GaitWorkspaceReport(time=time, margin=margin, inside=inside, min_margin=min_margin,
                               min_margin_time=time[imin], first_exit=exits, ok=bool(np.all(margin >= 1.0)),
                               max_amplitude_scale=float(margin.min()), s_max=s_max)


PRE_CHECK_SAMPLES = 200_000  # the fine re-check before a coarse failure samples at most this many instants


def pose_jump(model, gait, duration: float, *, t0: float = 0.0) -> tuple[float, float]:
    """(step, jump): the coarse step min(0.02 s, duration) of :func:`pre_check`, and the largest change of
    any module's angle between consecutive samples at that step [rad] (from the vectorised angles)."""
    step = min(0.02, duration)
    th = sample_angles(gait, t0 + np.arange(0.0, duration + step, step), model)
    return step, float(np.max(np.abs(np.diff(th, axis=0)))) if len(th) > 1 else 0.0


def pre_check(model, gait, duration: float, *, t0: float = 0.0, pose_step: float = POSE_STEP,
              search=None) -> GaitWorkspaceReport:
    """The check :func:`eelsim.simulate` runs before integrating: ``ok`` and ``first`` as
    :func:`check_gait`, at the least cost.

    Margins are only compared with 1, so the search stops at 1.05; the sampling step is the largest
    (≤ 0.02 s) at which no module's pose moves more than ``pose_step`` (0.05 rad, the ray grid's own
    spacing) between samples, found from the vectorised angles (the paper's gait: 0.02 s).
    """
    step, jump = pose_jump(model, gait, duration, t0=t0)
    if not jump <= pose_step:
        # the coarse grid first: if a sampled pose is already outside, only the span before it needs the
        # fine step (a gait whose poses jump by radians between samples would otherwise need millions
        # of samples to be refused)
        coarse = check_gait(model, gait, duration, dt=step, t0=t0, s_max=1.05, samples=11, search=search)
        fine = step * pose_step / jump if math.isfinite(jump) else 0.0
        span = duration if coarse.ok else coarse.first.time - t0
        if not coarse.ok and (span <= 0 or span / max(fine, 1e-300) > PRE_CHECK_SAMPLES):
            return coarse
        if not coarse.ok:
            before = check_gait(model, gait, span, dt=min(fine, span), t0=t0, s_max=1.05, samples=11, search=search)
            return before if not before.ok else coarse
        step = fine
    return check_gait(model, gait, duration, dt=min(step, duration), t0=t0, s_max=1.05, samples=11, search=search)


def require_inside(report: GaitWorkspaceReport) -> None:
    """Raise for the first module that leaves the workspace in ``report``; return None if it is ok.

    Raises
    ------
    WorkspaceError or SingularityError
        As :func:`eelsim.simulate` would at that instant, with ``module``, ``leg``, ``pose`` (Θ_k(t))
        and ``time`` set, and a message naming them.
    """
    e = report.first
    if e is not None:
        raise e.error_class(e.message, module=e.module, leg=e.leg, pose=e.pose, time=e.time)


# --- internals ---------------------------------------------------------------------------------

def _first_exit(geos, j, time, theta, margin, hi, inside):
    """ModuleExit of module j+1 from its (N,) series, or None."""
    bad = np.flatnonzero(margin < 1.0)
    if not len(bad):
        return None
    i = int(bad[0])
    pose = theta[i]
    # the failing pose: the gait's own, or a point just past the crossing on the path from home
    # (a little deeper than the bisection's end, so that the reference sees it fail too)
    tries = [pose] if not inside[i] else [(hi[i] * (1 + eps)) * pose for eps in (1e-12, 1e-9, 1e-6, 1e-3)]
    err, failing = _reference_error(geos, j, tries, float(time[i]))
    fmt = lambda x: "[" + ", ".join(f"{v:.6g}" for v in x) + "]"  # noqa: E731
    msg = str(err)
    if inside[i]:
        msg += (f" (on the way from home to the gait's pose Θ_{j + 1} = {fmt(pose)} rad, reached at "
                f"{margin[i]:.4g} of it)")
    reason = "workspace" if isinstance(err, WorkspaceError) else "singularity"
    return ModuleExit(module=j + 1, leg=int(err.leg), reason=reason,
                      time=float(time[i]), pose=tuple(map(float, pose)), scale=float(margin[i]),
                      failing_pose=tuple(map(float, failing)), message=msg)


def _reference_error(geos, j, poses, time):
    """(exception, pose): what the leg models raise for module j+1 at the first failing pose of
    ``poses`` (the other modules at home)."""
    theta = np.zeros((len(geos), 3))
    for pose in poses:
        theta[j] = pose
        try:
            mm = legs.motor_motion(geos, theta, np.zeros_like(theta), np.zeros_like(theta), time=time)
            legs.motor_torques(geos, theta, mm.q, mm.q_dot, mm.q_ddot, np.zeros_like(theta), time=time)
        except (WorkspaceError, SingularityError) as e:
            return e, pose
    # only reached if the feasibility measure and the leg models disagree by rounding at the threshold
    pose = tuple(map(float, poses[0]))
    err = SingularityError(f"module {j + 1}: at the workspace threshold (measure ≈ 1e-3) at pose Θ_{j + 1} = "
                           f"{list(pose)} rad at t = {time:.6g} s", module=j + 1, leg=1, pose=pose, time=time)
    return err, poses[0]
