"""Sweeps on a Dask cluster (a real LocalCluster on loopback): the same table as the local pool, and a
worker killed mid-sweep loses no run (issue 11)."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import threading
import time
import warnings

import pytest

from eelsim.errors import EelsimWarning
from eelsim.sweep import parse_sweep, run_sweep
from eelsim.sweep.store import DATABASE

distributed = pytest.importorskip("dask.distributed")

SPEC = {"duration": 3.0, "dt": 0.01, "parameters": [{"key": "gait.wavelength", "range": [1.5, 2.5], "num": 6},
                                                     {"key": "gait.period", "values": [2.0, 3.0]}]}


def _count(path) -> int:
    """Rows in the runs table, read-only (a plain connect would create an empty database)."""
    with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)) as db:
        return db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]


def _table(rows):
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


@pytest.fixture(scope="module")
def cluster():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dask's own start-up chatter is not ours to police
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                     host="127.0.0.1")
    yield c
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EelsimWarning)
        return run_sweep(parse_sweep(SPEC), tmp_path_factory.mktemp("pool"), workers=2, progress=False,
                         figures=False)


def _sweep(out, address):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_sweep(parse_sweep(SPEC), out, scheduler=address, progress=False, figures=False)


def test_dask_cluster_and_local_pool_give_identical_tables(tmp_path, cluster, reference):
    res = _sweep(tmp_path, cluster.scheduler_address)
    assert res.executor.startswith("dask") and len(res.rows) == 12 and res.failed == 0
    assert _table(res.rows) == _table(reference.rows)


def test_scheduler_local_starts_its_own_cluster(tmp_path, reference):
    res = _sweep(tmp_path, "local")
    assert _table(res.rows) == _table(reference.rows)


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path, cluster, reference):
    with distributed.Client(cluster.scheduler_address) as client:
        pids = list(client.run(os.getpid).values())
    killed = []

    def killer():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            try:
                n = _count(tmp_path / DATABASE)
            except sqlite3.Error:
                n = 0
            if n >= 2:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(n)
            time.sleep(0.01)

    t = threading.Thread(target=killer)
    t.start()
    res = _sweep(tmp_path, cluster.scheduler_address)
    t.join()
    assert killed and killed[0] < 12, "the worker was not killed mid-sweep"
    assert len(res.rows) == 12 and res.failed == 0
    assert _table(res.rows) == _table(reference.rows)


def test_dask_keeps_a_bounded_number_of_tasks_in_flight(cluster):
    """Tasks are pulled as futures finish (≤ 2 per worker + 2 in flight), each yielded once."""
    from eelsim.sweep import expand
    from eelsim.sweep.execute import DaskExecutor

    runs = expand(parse_sweep({"duration": 0.1, "dt": 0.01,
                               "parameters": [{"key": "gait.period", "range": [1.0, 3.0], "num": 12}]}))
    pulled = []

    def source():
        for r in runs:
            pulled.append(r.run_id)
            yield [(r.run_id, r.values, r.config)]

    ex = DaskExecutor(cluster.scheduler_address, 2)
    limit = 2 * ex.workers + 2
    try:
        seen = []
        for task, rows in ex.map(source()):
            assert len(pulled) <= len(seen) + limit + 1  # the one submitted before this task is yielded
            seen.append(task[0][0])
            assert [r["run_id"] for r in rows] == [task[0][0]]
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ex.close()
    assert sorted(seen) == sorted(pulled) == sorted(r.run_id for r in runs)
