"""eelsim optimize: the file checks, CMA-ES within constraints, the ready-to-run best config, and an
interrupted optimisation resumed by replay to the same history (issue 11)."""

from __future__ import annotations

import csv
import warnings

import pytest

from eelsim import config as C
from eelsim.errors import ConfigError, EelsimWarning
from eelsim.sweep import optimize as O
from eelsim.sweep.spec import run_id

pytest.importorskip("cma")
pytest.importorskip("tomli_w")

RAW = {"duration": 3.0, "dt": 0.01, "objective": "speed", "budget": 12, "popsize": 6, "sigma0": 0.3, "seed": 2,
       "parameters": [{"key": "gait.wavelength", "bounds": [1.0, 2.5]}, {"key": "gait.period", "bounds": [1.5, 4.0]}],
       "constraints": [{"key": "peak_motor_torque", "op": "<=", "value": 2.0}]}


def _run(out, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        return O.run_optimize(O.parse_optimization(RAW), out, workers=1, progress=False, **kw)


W = {"key": "gait.wavelength", "bounds": [1.0, 2.5]}


def _strip(history):
    return [{k: v for k, v in h.items() if k != "wall_time"} for h in history]


@pytest.mark.parametrize("change, words", [
    ({"objective": "fastest"}, ["objective", "speed"]),
    ({"budget": 0}, ["budget"]),
    ({"sigma0": 1.5}, ["sigma0"]),
    ({"parameters": [{"key": "gait.period", "bounds": [4.0, 1.5]}, W]}, ["gait.period", "bounds", "reversed"]),
    ({"parameters": [{"key": "gait.perod", "bounds": [1.0, 2.0]}, W]}, ["parameters[0].key", "gait.period"]),
    ({"parameters": [{"key": "robot.n_modules", "bounds": [4, 12]}, W]}, ["robot.n_modules", "integer"]),
    ({"parameters": [{"key": "gait.period", "bounds": [-1.0, 2.0]}, W]}, ["gait.period", "-1.0"]),
    ({"constraints": [{"key": "peak_torque", "op": "<=", "value": 3.0}]}, ["constraints[0].key", "peak_motor_torque"]),
    ({"constraints": [{"key": "peak_motor_torque", "op": "<", "value": 3.0}]}, ["constraints[0].op"]),
    ({"constraints": [{"key": "peak_motor_torque", "op": "<=", "value": "3"}]}, ["constraints[0].value"]),
    ({"popsize": 1}, ["popsize"]),
    ({"constraints": 5}, ["constraints", "[[constraints]]"]),
    ({"constraints": [{"key": "peak_motor_torque", "op": "<=", "value": 3.0, "units": "N m"}]},
     ["constraints[0].units", "unknown key"]),
    ({"constraints": [{"key": "peak_motor_torque", "op": "<="}]}, ["constraints[0].value", "missing"]),
    ({"parameters": [{"key": "gait.period", "bounds": [1.5, 4.0]}]}, ["parameters", "at least two"]),
    ({"budjet": 3}, ["budjet", "budget"]),
])
def test_bad_optimisation_file_is_refused_in_one_line(change, words):
    with pytest.raises(ConfigError) as exc:
        O.parse_optimization({**RAW, **change})
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_fitness_ranks_every_feasible_run_above_every_infeasible_one():
    spec = O.parse_optimization(RAW)
    fast_but_strong = {"status": "ok", "speed": 10.0, "peak_motor_torque": 2.0001}
    slow_feasible = {"status": "ok", "speed": 0.01, "peak_motor_torque": 2.0}
    failed = {"status": "failed", "speed": None, "peak_motor_torque": None}
    assert O.fitness(slow_feasible, spec) == -0.01
    assert O.fitness(slow_feasible, spec) < O.fitness(fast_but_strong, spec) < O.fitness(failed, spec)
    worse = {**fast_but_strong, "peak_motor_torque": 4.0}
    assert O.fitness(fast_but_strong, spec) < O.fitness(worse, spec)  # the penalty grows with the violation
    cot = O.parse_optimization({**RAW, "objective": "cost_of_transport"})
    costly = {"status": "ok", "cost_of_transport": 150.0, "peak_motor_torque": 1.0, "speed": 0.1}
    cheap_but_strong = {"status": "ok", "cost_of_transport": 10.0, "peak_motor_torque": 2.5, "speed": 0.1}
    assert O.fitness(costly, cot) == 150.0 < O.fitness(cheap_but_strong, cot)  # feasibility first
    assert O.violation(costly, cot) == 0 and O.violation(cheap_but_strong, cot) == pytest.approx(0.25)


@pytest.fixture(scope="module")
def optimised(tmp_path_factory):
    out = tmp_path_factory.mktemp("opt")
    return out, _run(out)


def test_the_best_run_is_feasible_and_best_toml_reproduces_it(optimised):
    out, res = optimised
    assert res.evaluations == 12 == res.ran
    feasible = [h for h in res.history if h["status"] == "ok" and h["peak_motor_torque"] <= 2.0]
    assert [h["feasible"] for h in res.history] == [h in feasible for h in res.history]
    assert res.best["speed"] == max(h["speed"] for h in feasible)
    cfg = C.load_config(out / "best.toml")
    assert run_id(cfg) == res.best["run_id"]  # the file resolves to exactly the best run's config
    with open(out / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["evaluation"]) for r in rows] == list(range(1, 13))
    assert [float(r["fitness"]) for r in rows] == [h["fitness"] for h in res.history]
    assert (out / "convergence.png").stat().st_size > 5_000


def test_resume_replays_without_running_again(optimised):
    out, res = optimised
    again = _run(out, resume=True)
    assert again.ran == 0 and again.history == res.history


def test_interrupted_optimisation_resumes_to_the_same_history(tmp_path, optimised, monkeypatch):
    _, ref = optimised
    real, calls = O.run_tasks, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 2:  # Ctrl-C during the second generation
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(O, "run_tasks", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path)
    monkeypatch.setattr(O, "run_tasks", real)
    res = _run(tmp_path, resume=True)
    assert res.ran == 6 and _strip(res.history) == _strip(ref.history)  # wall times differ, nothing else


@pytest.mark.parametrize("objective, warned", [("speed", False), ("cost_of_transport", True)])
def test_the_morison_cost_of_transport_warning_comes_only_when_it_is_optimised(tmp_path, objective, warned):
    raw = {**RAW, "objective": objective, "duration": 0.5, "budget": 2, "popsize": 2}
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        O.run_optimize(O.parse_optimization(raw), tmp_path, workers=1, progress=False)
    assert any("cost of transport optimised under the Morison" in str(w.message) for w in seen) == warned
