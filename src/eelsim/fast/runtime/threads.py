"""The numba threading layer of :func:`eelsim.simulate_batch`: one that survives ``fork``.

numba's default layer on Linux is GNU OpenMP when TBB is not installed, and GNU OpenMP is not
fork-safe: a child forked (``os.fork``, ``multiprocessing``'s default "fork" start method) from a
process that has run a parallel region is killed by numba ("fork() called from a process already
using GNU OpenMP") at its first parallel region, and a ``multiprocessing.Pool`` then waits forever
for the dead worker. So, unless the user chose a layer (``NUMBA_THREADING_LAYER``, a numba config
file, or ``numba.config.THREADING_LAYER`` before the first parallel region), importing this module
selects numba's ``"forksafe"`` layer: TBB when it is installed (thread- and fork-safe), else
``workqueue`` on Linux (fork-safe, not thread-safe) and OpenMP elsewhere (fork-safe there).

:func:`parallel_region` is the one way into the parallel kernel: it re-applies that choice if numba's
config reload reset it before the first launch, sets the number of threads, and lets one Python
thread at a time in when the layer is ``workqueue`` (which aborts the process on concurrent use). In
a forked child of a process that had launched GNU OpenMP (a layer the user forced) it raises
:class:`ForkedOpenMPError` instead of letting numba kill the process.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading

import numba
from numba import config, get_num_threads, set_num_threads

from ...errors import EelsimError
from . import compat

__all__ = ["LAYER", "ForkedOpenMPError", "layer", "parallel_region", "select_layer", "pipelined",
           "PIPELINE_MIN_RECORDS"]

LAYER = "forksafe"  # numba's name for: tbb, else workqueue on Linux / omp elsewhere
_USER = "NUMBA_THREADING_LAYER" in os.environ or str(config.THREADING_LAYER).lower() != "default"
_state = {"forked_omp": False}
_lock = threading.Lock()


class ForkedOpenMPError(EelsimError, RuntimeError):
    """A parallel batch in a process forked after its parent launched numba's GNU OpenMP layer."""


def layer() -> str | None:
    """The numba threading layer in use, or None before the first parallel region."""
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def select_layer() -> None:
    """Choose :data:`LAYER` unless the user chose a layer or numba already launched its threads."""
    if not _USER and layer() is None and str(config.THREADING_LAYER).lower() == "default":
        config.THREADING_LAYER = LAYER


@contextlib.contextmanager
def parallel_region(threads=None):
    """Around one call of a ``parallel=True`` kernel: yields the thread count it restores after."""
    if _state["forked_omp"]:
        raise ForkedOpenMPError(
            "simulate_batch: this process was forked after its parent launched numba's GNU OpenMP threading layer "
            f"(chosen by NUMBA_THREADING_LAYER or numba.config.THREADING_LAYER = {config.THREADING_LAYER!r}), which "
            "is not fork-safe: numba would kill this process. Use multiprocessing.get_context('spawn') or "
            "'forkserver', or a fork-safe layer (unset NUMBA_THREADING_LAYER and eelsim picks one, or set it to "
            "'forksafe', 'workqueue' or 'tbb')")
    select_layer()
    old = get_num_threads()  # launches numba's threads on first use
    guard = _lock if layer() == "workqueue" else contextlib.nullcontext()
    with guard:
        if threads is not None:
            set_num_threads(int(threads))
        try:
            yield old
        finally:
            set_num_threads(old)


def _gnu_omp() -> bool:
    return layer() == "omp" and sys.platform.startswith("linux") and compat.gnu_openmp()


def _after_fork_in_child() -> None:
    global _lock
    _lock = threading.Lock()  # a thread of the parent may have held it: it does not exist here
    # numba's GNU OpenMP layer kills a child whose parent had launched it (even without a parallel region)
    _state["forked_omp"] = _state["forked_omp"] or _gnu_omp()


select_layer()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


PIPELINE_MIN_RECORDS = 256
"""From this many samples (and with two numba threads) a compiled swim, prescribed or torque-driven,
completes its samples on a second thread, one chunk behind its loop."""


def pipelined(records: int) -> bool:
    """Whether a swim of ``records`` samples completes them on a second thread."""
    select_layer()  # before get_num_threads launches numba's threads
    return records >= PIPELINE_MIN_RECORDS and get_num_threads() > 1
