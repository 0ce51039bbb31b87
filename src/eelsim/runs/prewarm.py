"""Compile on the second core: a helper process fills numba's disk cache while a run compiles its loop.

numba compiles one function at a time per process (a global compiler lock), so a cold first
``eelsim simulate`` used one core for its whole compile. When the cache is cold and a second core
is there, :func:`start` launches ``python -m eelsim.runs.prewarm JOB …``: a process that
compiles, with the types the run will use, kernels the run needs only after its loop — the
workspace search (``workspace``) and the legs' motor terms a sample's completion computes
(``motors``) — and writes them to the same cache. The run meanwhile compiles its loop; when it
reaches those kernels, numba finds them in the cache and loads them instead of compiling. Nothing
depends on the helper: a kernel it has not finished is compiled by the run as before, its failure
changes nothing, and it exits with the run (it reads its standard input until the run's end closes
it; numba writes a cache file under a temporary name and renames it, so no entry is left half
written).
The A/B of this shortcut is ``benchmarks/cold_start.py`` (docs/benchmarks.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading

__all__ = ["JOBS", "start", "stop", "cold"]

_HELPER: list = []  # the running helper (kept referenced: it outlives the call that started it)

ENV = "EELSIM_PREWARM"  # "0" switches the helper off


def _model_and_gait():
    from ..robot.gait import TravellingWave
    from ..robot.paper import paper_model

    return paper_model(3), TravellingWave()


def _motors():
    """complete_records (world poses and motor terms of a sample) on the packed model's types."""
    from ..fast.loops import prescribed as loop
    from ..fast.pack.model import packed

    model, _ = _model_and_gait()
    pk = packed(model)
    out = loop.allocate(model.n_modules, 1, True, True)
    out.state[0, 6] = 1.0  # a unit quaternion
    for a in (out.theta, out.theta_dot, out.theta_ddot, out.wrenches):
        a[...] = 0.0
    loop.complete_records(pk.buf, pk.hdr, 0, 1, out)


def _workspace():
    """The quick workspace check of a gait (eelsim.check_gait(quick=True)), as a run starts with."""
    from ..api import check_gait

    model, gait = _model_and_gait()
    check_gait(model, gait, 0.5, quick=True)


JOBS = {"motors": _motors, "workspace": _workspace}


def cold(torque: bool = False) -> bool:
    """Whether the loop a run will use (the torque-driven one with ``torque``, else the prescribed one)
    has no entry in the disk cache: a first run compiles."""
    try:
        from ..fast.loops import prescribed
        from ..fast.loops import torque as torque_loop
        from ..fast.runtime import compat
        from ..fast.runtime.cache import CACHED
    except ImportError:  # no numba: nothing compiles
        return False
    if not CACHED:
        return False
    return not compat.has_entries(torque_loop.run_torque if torque else prescribed.run)


def start(jobs, *, torque: bool = False) -> subprocess.Popen | None:
    """The helper compiling ``jobs`` (names of :data:`JOBS`), or None: one core only, the cache switched
    off or already filled for the run's loop (``torque`` as :func:`cold`), or ``EELSIM_PREWARM=0``."""
    if os.environ.get(ENV, "1") == "0" or (os.cpu_count() or 1) < 2 or not cold(torque):
        return None
    try:
        proc = subprocess.Popen([sys.executable, "-m", __name__, *jobs], stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=True,
                                env=dict(os.environ, **{ENV: "0"}))
    except OSError:
        return None
    _HELPER.append(proc)
    return proc


def stop(proc) -> None:
    """End the helper (None: nothing to do) once the run has compiled or loaded what it needs: closing
    its standard input makes it exit at once (numba renames a cache file into place only when it is
    whole); then it is reaped, or killed if it does not go within 5 s."""
    if proc is None:
        return
    try:
        proc.stdin.close()
        proc.wait(timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        proc.kill()
        proc.wait()
    if proc in _HELPER:
        _HELPER.remove(proc)


def _watch_parent():
    """Exit when the run that started us is gone (our standard input closes)."""
    def watch():  # the raw descriptor: a daemon thread blocked in sys.stdin's buffer aborts the shutdown
        try:
            while os.read(0, 4096):
                pass
        except OSError:
            pass
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def main(argv) -> int:
    _watch_parent()
    for job in argv:
        try:
            JOBS[job]()
        except Exception:  # noqa: BLE001 - the run compiles what the helper could not
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
