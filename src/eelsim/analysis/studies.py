"""Studies built on the core: the default gait swum with each fluid model (docs/fluid_models.md §6).

:func:`compare_fluids` swims one gait with several fluid models and returns a
:class:`FluidComparison`: one row of swimming metrics per model (:func:`swim_metrics`) and the series
a figure needs. :func:`eelsim.runs.comparison.write_comparison` writes the table (CSV, JSON) and one
PNG figure atomically.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..api import simulate
from ..robot.gait import TravellingWave
from ..robot.paper import paper_model
from .energy import energy_budget

__all__ = ["FluidComparison", "compare_fluids", "swim_metrics", "centre_of_mass", "COLUMNS"]

log = logging.getLogger(__name__)

# columns of the table, with their units
COLUMNS = {
    "model": "", "drag": "", "settled_speed": "m/s", "speed_change": "", "lateral_amplitude": "m",
    "mean_motor_power": "W", "net_cost_of_transport": "J/(kg m)", "energy_per_metre": "J/m", "drag_power": "W",
    "wake_power": "W", "imbalance_power": "W", "kinetic_rate": "W",
}


def centre_of_mass(model, result) -> np.ndarray:
    """World position of the robot's centre of mass (N, 3)."""
    MS_w = np.einsum("nkij,kj->nki", result.body_rotations, model.first_moment)
    return (model.mass[None, :, None] * result.body_positions + MS_w).sum(axis=1) / model.total_mass


def swim_metrics(model, result, gait, budget=None) -> dict:
    """Swimming metrics of a swim whose gait has a period (``gait.period``).

    Returns a dict: ``period_end`` (K,) end times of the whole periods from t_0 and ``period_speed``
    (K,) the horizontal displacement of the centre of mass over each period / T [m/s];
    ``settled_speed`` (last period), ``speed_change`` (relative change from the previous period);
    ``lateral_amplitude``: half the peak-to-peak excursion of the nose O_0 across the last period's
    mean direction [m]; over the last period, the means of the motor power (Γ·q̇, or τ_Θ·Θ̇ without
    legs), drag, wake and imbalance powers and of d(KE_body + KE_fluid)/dt [W];
    ``net_cost_of_transport`` = mean net motor power / (total mass × settled speed) [J/(kg m)] and
    ``energy_per_metre`` = mean motor power / settled speed [J/m]; per-period mean motor and drag
    powers ``period_motor_power``, ``period_drag_power`` (K,).
    """
    T = float(gait.period)
    b = budget if budget is not None else energy_budget(model, result, gait=gait)
    t = result.time
    K = int(math.floor((t[-1] - t[0]) / T + 1e-9))
    if K < 2:
        raise ValueError(f"duration: expected at least two gait periods ({2 * T} s) of samples, got {t[-1] - t[0]} s")
    ends = t[0] + T * np.arange(K + 1)
    idx = np.array([int(np.argmin(np.abs(t - e))) for e in ends])
    com = centre_of_mass(model, result)[:, :2]
    disp = com[idx[1:]] - com[idx[:-1]]
    speed = np.linalg.norm(disp, axis=1) / T
    work = b.motor_work if b.motor_work is not None else b.joint_work
    per = lambda W: (W[idx[1:]] - W[idx[:-1]]) / T  # noqa: E731
    i0, i1 = idx[-2], idx[-1]
    direction = disp[-1] / max(np.linalg.norm(disp[-1]), 1e-300)
    normal = np.array([-direction[1], direction[0]])
    lateral = result.head_position[i0:i1 + 1, :2] @ normal
    P = float(per(work)[-1])
    U = float(speed[-1])
    E = b.kinetic
    return {
        "period_end": ends[1:], "period_speed": speed, "period_motor_power": per(work),
        "period_drag_power": per(b.drag_work), "settled_speed": U,
        "speed_change": float(abs(speed[-1] - speed[-2]) / max(speed[-1], 1e-300)),
        "lateral_amplitude": float(0.5 * (lateral.max() - lateral.min())), "mean_motor_power": P,
        "net_cost_of_transport": P / (model.total_mass * U) if U > 0 else math.nan,
        "energy_per_metre": P / U if U > 0 else math.nan, "drag_power": float(per(b.drag_work)[-1]),
        "wake_power": float(per(b.wake_work)[-1]), "imbalance_power": float(per(b.imbalance_work)[-1]),
        "kinetic_rate": float((E[i1] - E[i0]) / T),
    }


@dataclass
class FluidComparison:
    """Result of :func:`compare_fluids`.

    rows : list of dict   one per model: the scalar metrics of :func:`swim_metrics` (keys of ``COLUMNS``)
                          plus ``period_speed`` (list).
    series : dict         per model name: ``period_end``, ``period_speed``, ``period_motor_power``,
                          ``period_drag_power`` (K,), ``time`` (M,) and ``head_xy`` (M, 2), subsampled.
    settings : dict       duration, dt, drag and the gait's parameters.
    """

    rows: list
    series: dict
    settings: dict = field(default_factory=dict)

    def table(self) -> str:
        """The rows as an aligned text table (one line per model)."""
        cols = [c for c in COLUMNS if c != "speed_change"] + ["speed_change"]
        head = [f"{c}" + (f" [{COLUMNS[c]}]" if COLUMNS[c] else "") for c in cols]
        cells = [[_fmt(r[c]) for c in cols] for r in self.rows]
        width = [max(len(h), *(len(row[i]) for row in cells)) for i, h in enumerate(head)]
        lines = ["  ".join(h.rjust(w) for h, w in zip(head, width, strict=True))]
        lines += ["  ".join(c.rjust(w) for c, w in zip(row, width, strict=True)) for row in cells]
        return "\n".join(lines)


def _fmt(v):
    if isinstance(v, (bool, np.bool_)):
        return "on" if v else "off"
    if isinstance(v, str):
        return v
    return f"{v:.4g}"


def _swim_one(name, drag, duration, dt, gait, model_options, model=None):
    model = paper_model(fluid=name, drag=drag, **model_options) if model is None else model
    log.info("swimming %.3g s with the %s fluid (drag %s)", duration, name, "on" if drag else "off")
    result = simulate(model, gait, duration, dt)
    return model, result


def compare_fluids(names=("morison", "kirchhoff", "lighthill"), *, duration: float = 60.0, dt: float = 5e-3,
                   gait=None, drag: bool = True, workers: int = 1, path_samples: int = 400, models=None,
                   **model_options):
    """Swim ``gait`` (default: the paper's :class:`TravellingWave`) with each fluid model.

    Parameters
    ----------
    names : sequence of str   fluid models (keys of :data:`eelsim.FLUID_MODELS`).
    duration, dt : float      swim length and RK4 step [s] (every step is recorded for the works).
    drag : bool               keep the resistive drag (all models).
    workers : int             processes to swim the models in parallel.
    path_samples : int        samples of the nose path kept per model for the figure.
    models : dict, optional   name → EelModel to swim instead of ``paper_model(fluid=name, drag=drag,
                              **model_options)`` (e.g. one robot of a config with each fluid model).
    **model_options           passed to :func:`eelsim.paper_model` (e.g. ``leg_length=None``, ``points=20``).

    Returns
    -------
    FluidComparison
    """
    gait = TravellingWave() if gait is None else gait
    if not hasattr(gait, "period"):
        raise ValueError(f"gait: expected a periodic motion law with a 'period', got {type(gait).__name__}")
    args = [(n, drag, duration, dt, gait, model_options, (models or {}).get(n)) for n in names]
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            swims = list(ex.map(_swim_one, *zip(*args, strict=True)))
    else:
        swims = [_swim_one(*a) for a in args]
    rows, series = [], {}
    for name, (model, result) in zip(names, swims, strict=True):
        met = swim_metrics(model, result, gait)
        rows.append({"model": name, "drag": bool(drag)} | {k: met[k] for k in COLUMNS if k in met}
                    | {"period_speed": met["period_speed"].tolist()})
        step = max(1, len(result.time) // path_samples)
        series[name] = {k: met[k] for k in ("period_end", "period_speed", "period_motor_power", "period_drag_power")}
        series[name] |= {"time": result.time[::step], "head_xy": result.head_position[::step, :2]}
    settings = {"duration": duration, "dt": dt, "drag": bool(drag), "gait": type(gait).__name__,
                "gait_parameters": dataclasses.asdict(gait) if dataclasses.is_dataclass(gait) else {}}
    return FluidComparison(rows, series, settings)
