"""simulate_batch survives fork and threads (eelsim.fast.runtime.threads): a fork-safe numba threading layer.

Each scenario runs in a fresh interpreter (the threading layer is chosen once per process, and a
forked pytest process is fragile) without NUMBA_THREADING_LAYER unless the test sets it: the parent
runs a tiny batch, then a forked child, a 'fork' Pool or two threads run it again and must return
the parent's numbers bit for bit. A hang fails through the timeouts instead of hanging the suite.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not hasattr(os, "fork") or "fork" not in multiprocessing.get_all_start_methods(),
                                reason="needs os.fork and the 'fork' start method")

SCRIPT = r"""
import multiprocessing, os, sys, threading
import numba  # numba first: eelsim must still choose the layer before the first parallel region
import numpy as np
import eelsim

MODEL = eelsim.paper_model(3, leg_length=None)
GAITS = [eelsim.TravellingWave(ramp_time=0.05), eelsim.TravellingWave(amplitude=0.3, period=1.0, ramp_time=0.05)]


def run(_=None):
    r = eelsim.simulate_batch(MODEL, GAITS, 0.1, 5e-3)
    return np.concatenate([r.head_position, r.head_orientation, r.head_twist, r.head_acceleration], axis=-1)


ref = run()
print("layer", numba.threading_layer())
case = sys.argv[1]
if case == "fork":
    pid = os.fork()
    if pid == 0:
        try:
            os._exit(0 if np.array_equal(run(), ref) else 3)
        except BaseException as exc:
            print("child:", type(exc).__name__, exc, flush=True)
            os._exit(4)
    print("child", os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
elif case == "pool":
    with multiprocessing.get_context("fork").Pool(2) as pool:
        try:
            out = pool.map_async(run, range(4)).get(timeout=120)
            print("pool", "same" if all(np.array_equal(o, ref) for o in out) else "different")
        except multiprocessing.TimeoutError:
            print("pool hangs")
            pool.terminate()
        except Exception as exc:
            print("pool:", type(exc).__name__, exc)
elif case == "threads":
    out, start = [], threading.Barrier(2)

    def work():
        start.wait()
        out.extend(run() for _ in range(5))

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("threads", len(out), "same" if all(np.array_equal(o, ref) for o in out) else "different")
"""


def _scenario(case, layer=None):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    if layer is not None:
        env["NUMBA_THREADING_LAYER"] = layer
    p = subprocess.run([sys.executable, "-c", SCRIPT, case], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    lines = dict(line.split(" ", 1) for line in p.stdout.splitlines() if " " in line)
    return lines, p.stdout + p.stderr


def _check_layer(lines):
    if sys.platform.startswith("linux"):  # numba's "forksafe": tbb when installed, else workqueue
        assert lines["layer"] in ("tbb", "workqueue")


def test_forked_child_computes_the_parents_batch():
    lines, log = _scenario("fork")
    _check_layer(lines)
    assert lines["child"] == "0", log


def test_fork_pool_returns_the_parents_batch():
    lines, log = _scenario("pool")
    _check_layer(lines)
    assert lines["pool"] == "same", log


def test_two_threads_run_batches_concurrently():
    lines, log = _scenario("threads")
    _check_layer(lines)
    assert lines["threads"] == "10 same", log


def _omp_available():
    try:
        from numba.np.ufunc import omppool
    except ImportError:
        return False
    return getattr(omppool, "openmp_vendor", "") == "GNU"


@pytest.mark.skipif(not (sys.platform.startswith("linux") and _omp_available()), reason="needs GNU OpenMP")
def test_forced_gnu_openmp_gives_a_clear_error_in_a_fork_pool():
    """The user's NUMBA_THREADING_LAYER is kept; a Pool worker then fails with a message, not a hang."""
    lines, log = _scenario("pool", layer="omp")
    assert lines["layer"] == "omp"
    assert lines["pool:"].startswith("ForkedOpenMPError"), log
    assert "'spawn'" in lines["pool:"]
