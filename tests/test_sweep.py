"""Sweeps: the file checks, the table's metrics, the executors' agreement and nothing lost (issue 11).

Runs are short (2–4 s of swim at dt = 10 ms) so that a sweep of a dozen takes a second or two.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import sqlite3
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

import eelsim
from eelsim import config as C
from eelsim.errors import ConfigError, EelsimWarning
from eelsim.sweep import expand, parse_sweep, run_sweep
from eelsim.sweep.metrics import METRIC_COLUMNS
from eelsim.sweep.spec import PAPER_TOTAL_LENGTH
from eelsim.sweep.store import DATABASE

SHORT = {"duration": 3.0, "dt": 0.01}
GRID = {**SHORT, "parameters": [{"key": "gait.wavelength", "range": [1.5, 2.5], "num": 3},
                                {"key": "gait.period", "values": [2.0, 3.0]}]}


def _count(path) -> int:
    """Rows in the runs table, read-only (a plain connect would create an empty database)."""
    with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)) as db:
        return db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        return fn(*a, **k)


def _table(rows):
    """The rows without wall_time (the only column that differs between executors)."""
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


# --- the sweep file --------------------------------------------------------------------------

@pytest.mark.parametrize("raw, words", [
    ({"parameters": [{"key": "gait.wavelenght", "values": [1.0]}]}, ["parameters[0].key", "gait.wavelength"]),
    ({"parameters": [{"key": "robot.colour", "values": [1.0]}]}, ["parameters[0].key", "robot.colour"]),
    ({"parameters": [{"key": "gait.period", "range": [2.0, 2.0], "num": 3}]}, ["gait.period", "empty range"]),
    ({"parameters": [{"key": "gait.period", "range": [3.0, 2.0], "num": 3}]}, ["gait.period", "reversed"]),
    ({"parameters": [{"key": "gait.period", "range": [1.0, 2.0], "num": 0}]}, ["gait.period", "num", "got 0"]),
    ({"parameters": [{"key": "gait.period", "values": [-1.0]}]}, ["gait.period", "-1.0"]),
    ({"parameters": [{"key": "gait.period", "values": ["fast"]}]}, ["gait.period", '"fast"', "finite number"]),
    ({"parameters": [{"key": "gait.period", "range": ["a", 2.0], "num": 2}]}, ["gait.period", "range"]),
    ({"parameters": [{"key": "gait.period", "values": []}]}, ["gait.period", "non-empty"]),
    ({"parameters": [{"key": "gait.period", "values": [2.0, 2.0]}]}, ["gait.period", "twice"]),
    ({"parameters": [{"key": "gait.period", "values": [2.0], "range": [1.0, 2.0]}]}, ["gait.period", "both"]),
    ({"parameters": []}, ["parameters"]),
    ({"duration": -1.0, "parameters": [{"key": "gait.period", "values": [2.0]}]}, ["simulation.duration"]),
    ({"duraton": 1.0, "parameters": [{"key": "gait.period", "values": [2.0]}]}, ["duraton", "duration"]),
    ({"parameters": [{"key": "gait.period", "range": [1.0, 2.0]}], "sample": {"n": 0}}, ["sample.n"]),
    ({"parameters": [{"key": "robot.n_modules", "range": [1, 2], "num": 3}]}, ["robot.n_modules", "integer"]),
    ({"parameters": [{"key": "gait.amplitude", "values": [0.2]}], "plot": {"x": "gait.period"}}, ["plot.x"]),
])
def test_bad_sweep_file_is_refused_in_one_line_naming_the_key(raw, words):
    with pytest.raises(ConfigError) as exc:
        expand(parse_sweep(raw))
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_bad_sweep_file_from_the_cli_exits_2_before_any_warning(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[[parameters]]\nkey = "gait.period"\nrange = [3.0, 1.0]\nnum = 4\n')
    r = subprocess.run([sys.executable, "-m", "eelsim", "sweep", str(f), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("eelsim: error: ") and "gait.period" in r.stderr
    assert "warning" not in r.stderr and not (tmp_path / "o").exists()


def test_grid_is_the_product_with_linspace_ends():
    runs = expand(parse_sweep(GRID))
    assert [tuple(r.values.values()) for r in runs] == [(a, b) for a in (1.5, 2.0, 2.5) for b in (2.0, 3.0)]
    assert all(r.config["simulation"]["duration"] == 3.0 and r.config["simulation"]["dt"] == 0.01 for r in runs)
    assert len({r.run_id for r in runs}) == 6


def test_n_modules_keeps_the_paper_total_length():
    runs = expand(parse_sweep({"parameters": [{"key": "robot.n_modules", "values": [4, 12]}]}))
    for r in runs:
        n = r.config["robot"]["n_modules"]
        assert C.model_from_config(r.config).total_length == pytest.approx(PAPER_TOTAL_LENGTH, rel=1e-15)
        assert r.config["robot"]["length"] == PAPER_TOTAL_LENGTH / (n + 1)


def test_samples_are_seeded_and_inside_the_ranges():
    raw = {"parameters": [{"key": "gait.wavelength", "range": [1.0, 2.0]}, {"key": "gait.period", "range": [2.0, 3.0]},
                          {"key": "fluid.model", "values": ["morison", "kirchhoff"]}],
           "sample": {"method": "lhs", "n": 10, "seed": 3}}
    a, b = expand(parse_sweep(raw)), expand(parse_sweep(raw))
    assert [r.values for r in a] == [r.values for r in b] and len(a) == 20
    lam = np.array([r.values["gait.wavelength"] for r in a[:10]])
    assert np.all((lam >= 1.0) & (lam <= 2.0))
    # Latin hypercube: one sample in each of the 10 strata of each range
    assert sorted(np.floor((lam - 1.0) * 10).astype(int)) == list(range(10))
    c = expand(parse_sweep({**raw, "sample": {"method": "random", "n": 10, "seed": 4}}))
    assert [r.values for r in c] != [r.values for r in a]


# --- the table -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    res = _quiet(run_sweep, parse_sweep(GRID), out, workers=1, progress=False)
    return out, res


def test_metrics_agree_with_an_independent_swim(grid_sweep):
    _, res = grid_sweep
    row = res.rows[3]
    cfg = C.load_config(None, {"simulation": SHORT, "gait": {"wavelength": row["gait.wavelength"],
                                                           "period": row["gait.period"]}})
    model, gait = C.model_from_config(cfg), C.gait_from_config(cfg)
    r = eelsim.simulate(model, gait, 3.0, 0.01)
    T = row["gait.period"]
    assert row["speed"] == eelsim.swim_summary(r, T)["mean_speed"]  # the same swim, bit for bit
    sel = r.time >= r.time[-1] - T - 1e-9
    t, P = r.time[sel], np.einsum("nki,nki->nki", r.motor_torques[sel], r.motor_rates[sel])
    net = np.trapezoid(P.sum(axis=(1, 2)), t)
    pos = np.trapezoid(np.maximum(P, 0).sum(axis=(1, 2)), t)
    dist = np.linalg.norm(r.head_position[-1] - r.head_position[sel][0])
    assert row["net_motor_work"] == pytest.approx(net, rel=1e-12)
    assert row["positive_motor_work"] == pytest.approx(pos, rel=1e-12)
    assert row["cost_of_transport"] == pytest.approx(pos / (model.total_mass * dist), rel=1e-12)
    assert row["peak_motor_torque"] == np.abs(r.motor_torques).max()
    assert row["positive_motor_work"] >= row["net_motor_work"]
    assert 1.0 <= row["min_workspace_margin"] <= 2.0
    assert row["status"] == "ok" and row["error"] is None and row["settled"] is False  # 3 s: not settled


def test_database_and_csv_hold_the_same_exact_rows(grid_sweep):
    out, res = grid_sweep
    db = sqlite3.connect(out / DATABASE)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    cols = [r[1] for r in db.execute("PRAGMA table_info(runs)")]
    assert cols == ["run_id", "gait.wavelength", "gait.period", "status", "error", *METRIC_COLUMNS]
    assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 6
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in res.rows]
    for text, row in zip(rows, res.rows, strict=True):
        for c in ("speed", "cost_of_transport", "net_motor_work"):
            assert float(text[c]) == row[c]  # repr-exact
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert _table(table) == _table(res.rows)
    assert (out / "maps.png").stat().st_size > 10_000 and (out / "parameters.png").exists()


def test_a_failing_run_is_recorded_and_does_not_stop_the_sweep(tmp_path):
    spec = parse_sweep({**SHORT, "parameters": [{"key": "gait.amplitude", "values": [0.2, 1.0]}]})
    res = _quiet(run_sweep, spec, tmp_path, workers=1, progress=False, figures=False)
    ok, bad = res.rows
    assert ok["status"] == "ok" and bad["status"] == "failed" and res.failed == 1
    assert bad["error"].startswith(("WorkspaceError", "SingularityError")) and "\n" not in bad["error"]
    assert bad["min_workspace_margin"] < 1 and bad["speed"] is None


def test_morison_warns_about_the_cost_of_transport(tmp_path):
    spec = parse_sweep({**SHORT, "parameters": [{"key": "fluid.model", "values": ["kirchhoff"]}]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run_sweep(spec, tmp_path / "k", workers=1, progress=False, figures=False)  # no warning
    with pytest.warns(EelsimWarning, match="net motor work can be negative"):
        run_sweep(parse_sweep(GRID), tmp_path / "m", workers=1, progress=False, figures=False)


# --- directories, resume ---------------------------------------------------------------------

def test_no_overwrite_and_changed_file_refused_on_resume(tmp_path, grid_sweep):
    out, _ = grid_sweep
    with pytest.raises(ConfigError, match="holds another study"):
        run_sweep(parse_sweep(GRID), out, workers=1, progress=False)
    changed = parse_sweep({**GRID, "duration": 2.0})
    with pytest.raises(ConfigError, match="changed since"):
        run_sweep(changed, out, resume=True, workers=1, progress=False)
    res = _quiet(run_sweep, parse_sweep(GRID), out, resume=True, workers=1, progress=False, figures=False)
    assert res.ran == 0 and len(res.rows) == 6  # nothing missing: nothing run


def test_local_pool_equals_in_process(tmp_path, grid_sweep):
    _, ref = grid_sweep
    res = _quiet(run_sweep, parse_sweep(GRID), tmp_path, workers=2, progress=False, figures=False)
    assert res.executor == "local pool"
    assert _table(res.rows) == _table(ref.rows)


def test_a_lost_pool_worker_is_retried(tmp_path, grid_sweep, monkeypatch):
    """A worker that dies mid-task (os._exit, as the OOM killer would) breaks the pool; the task runs again."""
    _, ref = grid_sweep
    import eelsim.sweep.execute as X

    marker = tmp_path / "killed"
    real, parent = X.evaluate_runs, os.getpid()

    def dying(task):
        if os.getpid() != parent and not marker.exists():  # in a worker (the driver warms up with a run)
            marker.write_text("x")
            os._exit(9)
        return real(task)

    monkeypatch.setattr(X, "evaluate_runs", dying)
    import eelsim.fast.loops.prescribed  # noqa: F401 — loaded, so the pool forks and the patch reaches the workers

    res = _quiet(run_sweep, parse_sweep(GRID), tmp_path / "o", workers=2, progress=False, figures=False)
    assert marker.exists() and _table(res.rows) == _table(ref.rows)


def _sweep_file(tmp_path, n=24):
    f = tmp_path / "big.toml"
    f.write_text(f"duration = 3.0\ndt = 0.01\n[[parameters]]\nkey = \"gait.wavelength\"\nrange = [1.5, 2.5]\n"
                 f"num = {n // 2}\n[[parameters]]\nkey = \"gait.period\"\nvalues = [2.0, 3.0]\n")
    return f


def _children(pid):
    """The pids of the processes whose parent is ``pid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_the_driver_then_resume_loses_nothing(tmp_path):
    f = _sweep_file(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "eelsim", "sweep", str(f), "--out", str(out), "--workers", "2", "--quiet"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    seen = 0
    while time.time() < deadline and p.poll() is None:
        try:
            seen = _count(out / DATABASE)
        except sqlite3.Error:
            seen = 0
        if seen >= 4:
            break
        time.sleep(0.02)
    workers = _children(p.pid)
    os.kill(p.pid, 9)
    p.wait()
    assert workers, "the pool's workers were not found"
    deadline = time.time() + 5  # they die with the driver (the kernel's parent-death signal: at once)
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "pool workers outlived the killed driver"
    done = sqlite3.connect(out / DATABASE).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert 4 <= done <= 24
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ids = [x[0] for x in sqlite3.connect(out / DATABASE).execute("SELECT run_id FROM runs")]
    assert len(ids) == len(set(ids)) == 24
    full = _quiet(run_sweep, parse_sweep({**SHORT, "parameters": [
        {"key": "gait.wavelength", "range": [1.5, 2.5], "num": 12}, {"key": "gait.period", "values": [2.0, 3.0]}]}),
        tmp_path / "ref", workers=1, progress=False, figures=False)
    with open(out / "results.csv", newline="") as fh:
        resumed = list(csv.DictReader(fh))
    with open(tmp_path / "ref" / "results.csv", newline="") as fh:
        ref = list(csv.DictReader(fh))
    assert _table(resumed) == _table(ref) and len(full.rows) == 24


def test_cli_sweep_prints_the_fastest_and_writes_the_files(tmp_path):
    f = _sweep_file(tmp_path, n=4)
    r = subprocess.run([sys.executable, "-m", "eelsim", "sweep", str(f), "--out", str(tmp_path / "o"),
                        "--workers", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "4 runs" in r.stdout and "fastest:" in r.stdout and "results.csv" in r.stdout
    assert "eelsim: warning: cost of transport reported under the Morison fluid" in r.stderr
    with open(tmp_path / "o" / "results.csv", newline="") as fh:
        assert math.isfinite(float(next(csv.DictReader(fh))["speed"]))


def test_a_sweep_that_would_not_fit_in_memory_is_refused_before_anything_runs(tmp_path):
    spec = parse_sweep({"duration": 3000.0, "dt": 0.001, "record_every": 1,
                        "parameters": [{"key": "gait.period", "values": [2.0, 3.0]}]})
    with pytest.raises(ConfigError, match="simulation.record_every: .* more than the .* use fewer --workers"):
        run_sweep(spec, tmp_path / "o", workers=2, progress=False)
    assert not (tmp_path / "o").exists()


def test_a_run_that_kills_its_worker_fails_alone_and_is_retried_on_resume(tmp_path, grid_sweep, monkeypatch):
    """A run whose worker dies on every try (a segfault, the OOM killer) is recorded as WorkerLost; the
    other runs of its task and of the sweep are not touched, and --resume runs it again."""
    _, ref = grid_sweep
    import eelsim.sweep.execute as X

    bad = ref.rows[2]["run_id"]
    real, parent = X.evaluate_runs, os.getpid()

    def dying(task):
        if os.getpid() != parent and any(rid == bad for rid, _, _ in task):
            os._exit(9)
        return real(task)

    monkeypatch.setattr(X, "evaluate_runs", dying)
    import eelsim.fast.loops.prescribed  # noqa: F401 — loaded, so the lanes fork and the patch reaches the workers

    res = _quiet(run_sweep, parse_sweep(GRID), tmp_path, workers=2, progress=False, figures=False)
    lost = [r for r in res.rows if r["status"] == "failed"]
    assert [r["run_id"] for r in lost] == [bad] and lost[0]["error"].startswith("WorkerLost: ")
    good = [r for r in res.rows if r["run_id"] != bad]
    assert _table(good) == _table([r for r in ref.rows if r["run_id"] != bad])
    monkeypatch.setattr(X, "evaluate_runs", real)
    again = _quiet(run_sweep, parse_sweep(GRID), tmp_path, resume=True, workers=1, progress=False, figures=False)
    assert again.ran == 1 and _table(again.rows) == _table(ref.rows)


def test_an_unexpected_exception_in_one_run_is_its_row(tmp_path, monkeypatch):
    import eelsim.sweep.evaluate as E

    real = E.run_metrics

    def broken(result, model, period, margin, wall):
        if period == 3.0:
            raise ZeroDivisionError("a bug in one run")
        return real(result, model, period, margin, wall)

    monkeypatch.setattr(E, "run_metrics", broken)
    res = _quiet(run_sweep, parse_sweep(GRID), tmp_path, workers=1, progress=False, figures=False)
    assert [r["status"] for r in res.rows] == ["ok", "failed"] * 3
    assert res.rows[1]["error"] == "ZeroDivisionError: a bug in one run"


def test_vector_keys_are_swept_and_stored_as_json(tmp_path):
    spec = parse_sweep({**SHORT, "parameters": [{"key": "modules.rotor_inertia",
                                                 "values": [[1e-6, 1e-6, 2e-6], 0.0]}]})
    res = _quiet(run_sweep, spec, tmp_path, workers=1, progress=False, figures=False)
    assert [r["modules.rotor_inertia"] for r in res.rows] == [0.0, "[1e-06, 1e-06, 2e-06]"]  # numbers first
    assert all(r["status"] == "ok" for r in res.rows)


def test_the_work_window_is_one_period_whatever_the_record_rate(tmp_path):
    """T = 2.0 s, dt = 0.01: with record_every = 7 the last period starts between samples."""
    rows = []
    for every in (1, 7):
        spec = parse_sweep({**SHORT, "duration": 4.0, "record_every": every,
                            "parameters": [{"key": "gait.period", "values": [2.0]}]})
        rows.append(_quiet(run_sweep, spec, tmp_path / str(every), workers=1, progress=False, figures=False).rows[0])
    # trapezoids over 7 × coarser samples, and the position interpolated linearly between samples 0.07 s
    # apart: they agree to that quadrature error (measured 2.9e-5 and 2.1e-4), no more. Integrating from
    # the first sample of the window instead lost up to 31 % of a period's work (record_every = 33)
    assert rows[1]["positive_motor_work"] == pytest.approx(rows[0]["positive_motor_work"], rel=1e-4)
    assert rows[1]["speed"] == pytest.approx(rows[0]["speed"], rel=1e-3)


def test_equal_values_written_differently_are_one_sweep(tmp_path):
    a = parse_sweep({**SHORT, "parameters": [{"key": "gait.period", "values": [2, 3]}]})
    b = parse_sweep({**SHORT, "parameters": [{"key": "gait.period", "values": [2.0, 3.0]}]})
    assert [r.run_id for r in expand(a)] == [r.run_id for r in expand(b)]
    _quiet(run_sweep, a, tmp_path, workers=1, progress=False, figures=False)
    res = _quiet(run_sweep, b, tmp_path, resume=True, workers=1, progress=False, figures=False)
    assert res.ran == 0 and all(isinstance(r["gait.period"], float) for r in res.rows)


def test_reordered_parameters_resume_the_same_sweep(tmp_path):
    _quiet(run_sweep, parse_sweep(GRID), tmp_path, workers=1, progress=False, figures=False)
    flipped = {**GRID, "parameters": GRID["parameters"][::-1]}
    with pytest.raises(ConfigError, match="changed since it started"):  # other keys order: other columns order
        run_sweep(parse_sweep(flipped), tmp_path, resume=True, workers=1, progress=False)
    res = _quiet(run_sweep, parse_sweep(flipped), tmp_path, resume=True, force=True, workers=1, progress=False,
                 figures=False)
    assert res.ran == 0 and len(res.rows) == 6


def test_an_unreachable_scheduler_is_refused_before_anything_is_written(tmp_path):
    pytest.importorskip("dask.distributed")
    with pytest.raises(ConfigError, match="--scheduler: cannot reach a Dask scheduler at 'tcp://127.0.0.1:1'"):
        run_sweep(parse_sweep(GRID), tmp_path / "o", scheduler="tcp://127.0.0.1:1", progress=False)
    assert not (tmp_path / "o").exists()


def _holder(path, seconds, ready):
    """Another process's connection that holds the study database's write lock for ``seconds``."""
    db = sqlite3.connect(path, isolation_level=None)
    db.execute("BEGIN IMMEDIATE")
    ready.set()
    time.sleep(seconds)
    db.execute("ROLLBACK")
    db.close()


@pytest.mark.parametrize("held", [0.5, 5.0])
def test_a_locked_study_database_waits_as_documented_then_fails_naming_it(tmp_path, monkeypatch, held):
    """Every statement, the open included, waits LOCK_TRIES × LOCK_TIMEOUT (here 3 × 0.25 s) for a lock:
    a shorter hold is waited out, a longer one is one error naming the file."""
    import threading

    from eelsim.sweep import store as S

    monkeypatch.setattr(S, "LOCK_TIMEOUT", 0.25)
    monkeypatch.setattr(S, "LOCK_TRIES", 3)
    S.RunStore(tmp_path, ["robot.n_modules"]).close()
    ready = threading.Event()
    holder = threading.Thread(target=_holder, args=(tmp_path / DATABASE, held, ready))
    holder.start()
    ready.wait()
    start = time.monotonic()
    try:
        store = S.RunStore(tmp_path, ["robot.n_modules"])
        row = {"run_id": "a" * 16, "robot.n_modules": 3, "status": "ok"}
        if held < 1.0:
            store.set_meta(digest="d")
            store.add([row])
            assert store.done() == {"a" * 16} and store.meta("digest") == "d"
            assert time.monotonic() - start >= held - 0.1  # it waited, it did not fail
        else:
            with pytest.raises(OSError, match=rf"{tmp_path / DATABASE}: the database stayed locked by another "
                                              r"process for 1 s \(recording the study's metadata\)"):
                store.set_meta(digest="d")
            assert 0.7 <= time.monotonic() - start < held
        store.close()
    finally:
        holder.join()
