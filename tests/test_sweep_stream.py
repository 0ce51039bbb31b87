"""Sweeps of any size start at once in bounded memory (issue 22, item 4): the runs are resolved in
windows, the executors pull tasks as they have room, the exports and figures read a cursor.

The 10⁶-run sweep is started for real and interrupted after its first task is committed: what is
measured is how much was resolved and allocated before that (no wall-clock assertion).
"""

from __future__ import annotations

import contextlib
import csv
import json
import sqlite3
import tracemalloc
import warnings

import pytest

from eelsim.errors import ConfigError, EelsimWarning
from eelsim.sweep import driver as D
from eelsim.sweep import expand, parse_sweep, run_sweep
from eelsim.sweep import spec as S
from eelsim.sweep import store as T
from eelsim.sweep.execute import InProcess, LocalPool
from eelsim.sweep.spec import RunStream, count_runs, spec_identity

SHORT = {"duration": 3.0, "dt": 0.01}
GRID = {**SHORT, "parameters": [{"key": "gait.wavelength", "range": [1.5, 2.5], "num": 3},
                                {"key": "gait.period", "values": [2.0, 3.0]}]}


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        return fn(*a, **k)


def _count(path) -> int:
    with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)) as db:
        return db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --- a million runs --------------------------------------------------------------------------

def test_a_million_run_sweep_starts_writing_at_once_in_bounded_memory(tmp_path, monkeypatch, capsys):
    raw = {"duration": 0.05, "dt": 0.01,
           "parameters": [{"key": "gait.wavelength", "range": [1.0, 3.0], "num": 1000},
                          {"key": "gait.period", "range": [1.5, 3.5], "num": 1000}]}
    spec = parse_sweep(raw)
    assert count_runs(spec) == 10**6
    resolved = []
    real_resolve, real_add = S._resolve, T.RunStore.add

    def counted(*a, **k):
        resolved.append(1)
        return real_resolve(*a, **k)

    def add_then_stop(self, rows):
        real_add(self, rows)
        raise KeyboardInterrupt  # as Ctrl-C right after the first task's commit

    # a one-run sweep first, so what is measured below is the sweep's, not the first imports'
    _quiet(run_sweep, parse_sweep({**raw, "parameters": [{"key": "gait.period", "values": [2.0]}]}),
           tmp_path / "warm", workers=1, progress=False, figures=False)
    monkeypatch.setattr(S, "_resolve", counted)
    monkeypatch.setattr(T.RunStore, "add", add_then_stop)
    tracemalloc.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _quiet(run_sweep, spec, tmp_path / "big", workers=1, progress=True, figures=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # one window resolved (4096 of 10⁶ configs); before the windows, every config was resolved up front
    # (10⁵ runs: 36 s and 0.5 GB before the first line)
    assert len(resolved) == S.WINDOW
    # measured 20 MB: one window of resolved configs (≈3 kB each) and its tasks; 10⁶ configs were ≈3 GB
    assert peak < 40e6, peak
    assert _count(tmp_path / "big" / T.DATABASE) == D.MAX_TASK  # the first task, committed
    err = capsys.readouterr().err
    assert f"sweep: 1000000 runs into {tmp_path / 'big'}" in err
    assert "0/1000000" in err  # the bar, shown before the first run


def test_run_stream_resolves_window_by_window_and_keeps_every_id():
    spec = parse_sweep(GRID)
    stream = RunStream(spec, window=4)
    sizes = [len(w) for w in stream.windows()]
    assert sizes == [4, 2] and stream.total == 6
    assert [f"{i:016x}" for i in stream.ids] == [r.run_id for r in expand(spec)]


# --- refusals mid-stream -----------------------------------------------------------------------

def test_a_combination_refused_in_a_later_window_keeps_the_runs_before_it(tmp_path, monkeypatch):
    # dt 0.5 s > duration 0.1 s: each value alone is fine, the third run is not
    raw = {"parameters": [{"key": "simulation.dt", "values": [0.02, 0.5]},
                          {"key": "simulation.duration", "values": [0.1, 1.0]}]}
    monkeypatch.setattr(S, "WINDOW", 2)
    with pytest.raises(ConfigError) as exc:
        _quiet(run_sweep, parse_sweep(raw), tmp_path, workers=1, progress=False, figures=False)
    msg = str(exc.value)
    assert "\n" not in msg and "simulation.dt = 0.5, simulation.duration = 0.1" in msg
    assert "the 2 runs finished before it are recorded" in msg
    assert _count(tmp_path / T.DATABASE) == 2


def test_a_small_sweep_is_refused_whole_before_anything_is_written(tmp_path):
    raw = {"parameters": [{"key": "simulation.dt", "values": [0.02, 0.5]},
                          {"key": "simulation.duration", "values": [0.1, 1.0]}]}
    with pytest.raises(ConfigError, match="simulation.dt = 0.5, simulation.duration = 0.1"):
        run_sweep(parse_sweep(raw), tmp_path / "o", workers=1, progress=False)
    assert not (tmp_path / "o").exists()


def test_two_runs_of_one_config_in_different_windows_are_refused_naming_both(monkeypatch):
    real = S.run_id
    # a config that ignores gait.period (as if it were inactive): runs 1 and 3 of the grid collide
    monkeypatch.setattr(S, "run_id", lambda cfg: real({**cfg, "gait": {**cfg["gait"], "period": 0.0}}))
    spec = parse_sweep({**SHORT, "parameters": [{"key": "gait.wavelength", "values": [1.5, 2.5]},
                                                {"key": "gait.period", "values": [2.0, 3.0]}]})
    stream = RunStream(spec, window=1)
    windows = stream.windows()
    assert len(next(windows)) == 1  # run 1 alone: nothing to collide with yet
    with pytest.raises(ConfigError) as exc:
        next(windows)
    assert str(exc.value).endswith("runs {'gait.wavelength': 1.5, 'gait.period': 2.0} and "
                                   "{'gait.wavelength': 1.5, 'gait.period': 3.0} resolve to the same config "
                                   "(every run must differ)")


# --- the study's identity ----------------------------------------------------------------------

def test_the_study_is_its_canonical_spec_not_the_files_spelling(tmp_path):
    a = parse_sweep(GRID)
    b = parse_sweep({**SHORT, "parameters": [{"key": "gait.wavelength", "values": [2.5, 1.5, 2]},
                                             {"key": "gait.period", "values": [3, 2]}]})
    assert spec_identity(a) == spec_identity(b)  # a range written as values, reordered, ints for floats
    _quiet(run_sweep, a, tmp_path, workers=1, progress=False, figures=False)
    res = _quiet(run_sweep, b, tmp_path, resume=True, workers=1, progress=False, figures=False)
    assert res.ran == 0 and len(res.rows) == 6
    other = parse_sweep({**GRID, "record_every": 2})
    assert spec_identity(other) != spec_identity(a)
    with pytest.raises(ConfigError, match="changed since it started"):
        run_sweep(other, tmp_path, resume=True, workers=1, progress=False)


def test_an_export_after_resume_force_holds_only_the_new_studys_rows(tmp_path):
    _quiet(run_sweep, parse_sweep(GRID), tmp_path, workers=1, progress=False, figures=False)
    new = parse_sweep({**SHORT, "parameters": [GRID["parameters"][0], {"key": "gait.period", "values": [2.0, 4.0]}]})
    res = _quiet(run_sweep, new, tmp_path, resume=True, force=True, workers=1, progress=False, figures=True)
    assert res.ran == 3 and _count(tmp_path / T.DATABASE) == 9  # the earlier study's rows are kept
    rows = _csv(tmp_path / T.CSV)
    assert len(res.rows) == len(rows) == 6
    assert sorted({r["gait.period"] for r in rows}) == ["2.0", "4.0"]
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in res.rows]


# --- the rows, read from a cursor --------------------------------------------------------------

def _python_order(v):
    """The sort of the in-memory table before the cursor: numbers by value, then text."""
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, str(v))


def test_study_rows_are_sorted_as_the_in_memory_table_was(tmp_path):
    keys = ["a", "flag"]
    store = T.RunStore(tmp_path, keys, booleans=["flag"])
    values = [3, 2.5, -1, 1e-300, 7, json.dumps([1, 2]), json.dumps([0.5]), "é", "Z", 2, -0.0]
    rows = [{"run_id": f"{i:016x}", "a": v, "flag": bool(i % 2), "status": "ok", "settled": i % 3 == 0}
            for i, v in enumerate(values * 2)]
    store.add(rows[::-1])
    got = list(T.StudyRows(store.path, keys, store.booleans))
    store.close()
    want = sorted(rows, key=lambda r: (_python_order(r["a"]), _python_order(r["flag"]), r["run_id"]))
    assert [(r["run_id"], r["a"], r["flag"], r["settled"]) for r in got] == \
        [(r["run_id"], r["a"], r["flag"], r["settled"]) for r in want]
    assert all(type(r["flag"]) is bool for r in got)
    subset = T.StudyRows(tmp_path / T.DATABASE, keys, ["flag"], ids=[r["run_id"] for r in rows[::3]])
    assert len(subset) == len(rows[::3]) and [r["run_id"] for r in subset] == \
        [r["run_id"] for r in want if r in rows[::3]]
    assert subset[0] == list(subset)[0] and subset[-1] == list(subset)[-1]
    with pytest.raises(IndexError):
        subset[len(subset)]


# --- executors pull tasks as they have room ----------------------------------------------------

def _task(period):
    spec = parse_sweep({"duration": 0.1, "dt": 0.01, "parameters": [{"key": "gait.period", "values": [period]}]})
    r = expand(spec)[0]
    return [(r.run_id, r.values, r.config)]


@pytest.mark.parametrize("make", [InProcess, lambda: LocalPool(2)])
def test_executors_pull_a_task_only_when_they_have_room(make):
    pulled = []
    tasks = [_task(1.0 + 0.1 * i) for i in range(6)]

    def source():
        for t in tasks:
            pulled.append(t)
            yield t

    ex = make()
    try:
        seen = []
        for task, rows in ex.map(source()):
            if not seen:  # the first finished task: no more pulled than lanes
                assert len(pulled) <= ex.workers
            seen.append((task[0][0], [r["run_id"] for r in rows]))
            assert len(pulled) <= len(seen) + ex.workers
    finally:
        ex.close()
    assert sorted(seen) == sorted((t[0][0], [t[0][0]]) for t in tasks)


# --- swept keys no run reads ---------------------------------------------------------------------

@pytest.mark.parametrize("raw, key, why", [
    ({"parameters": [{"key": "control.kp", "values": [10.0, 20.0]}]}, "control.kp",
     'control.type is "none" in every run: the swims are prescribed'),
    ({"parameters": [{"key": "control.type", "values": ["none"]}, {"key": "control.passive.stiffness",
                                                                    "values": [0.1, 0.2]}]},
     "control.passive.stiffness", 'control.type is "none" in every run'),
    ({"parameters": [{"key": "control.type", "values": ["pd", "computed_torque"]},
                     {"key": "control.coupling", "values": [1.0, 2.0]}]}, "control.coupling",
     'control.type is "cpg" in no run'),
    ({"parameters": [{"key": "control.type", "values": ["pd"]}, {"key": "control.heading_kp", "values": [1.0, 2.0]}]},
     "control.heading_kp", 'control.steer is "none" in every run'),
    ({"parameters": [{"key": "control.type", "values": ["pd"]}, {"key": "control.steer", "values": ["heading"]},
                     {"key": "control.waypoint", "values": [[1.0, 2.0], [3.0, 4.0]]}]}, "control.waypoint",
     'control.steer is "waypoint" in no run'),
    ({"parameters": [{"key": "control.type", "values": ["pd"]}, {"key": "control.passive.damping",
                                                                  "values": [0.1, 0.2]}]},
     "control.passive.damping", "control.passive.modules is empty in every run"),
])
def test_a_swept_key_no_run_reads_is_refused_in_one_line(raw, key, why):
    with pytest.raises(ConfigError) as exc:
        parse_sweep(raw)
    msg = str(exc.value)
    assert "\n" not in msg and exc.value.key == key
    assert f"({key}): no run reads it ({why}" in msg and "drop the parameter" in msg


@pytest.mark.parametrize("raw", [
    {"parameters": [{"key": "control.type", "values": ["none", "pd"]}, {"key": "control.kp", "values": [1.0, 2.0]}]},
    {"parameters": [{"key": "control.type", "values": ["cpg", "pd"]},
                    {"key": "control.coupling", "values": [1.0, 2.0]}]},
    {"parameters": [{"key": "control.type", "values": ["pd"]}, {"key": "control.steer", "values": ["none", "heading"]},
                    {"key": "control.heading_kp", "values": [1.0, 2.0]}]},
    {"parameters": [{"key": "control.type", "values": ["pd"]}, {"key": "control.passive.modules", "values": [[], [3]]},
                    {"key": "control.passive.damping", "values": [0.1, 0.2]}]},
    {"parameters": [{"key": "gait.period", "values": [2.0, 3.0]}]},
])
def test_a_key_some_run_reads_is_accepted(raw):
    assert parse_sweep(raw).parameters
