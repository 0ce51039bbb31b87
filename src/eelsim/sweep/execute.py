"""Where a sweep's tasks run: this process, a local pool of processes, or a Dask cluster.

Every executor takes an iterable of tasks (lists of runs) and yields ``(task, rows)`` as tasks
finish, in any order; the driver commits each task's rows as they arrive. Tasks are pulled from the
iterable only as the executor has room (a free lane; a few futures per Dask worker), so a sweep
streams its runs: nothing holds every task at once. The rows are the same whichever executor
ran them (:mod:`eelsim.sweep.evaluate` is deterministic and independent of the grouping).

* ``InProcess``: one worker, no pool (``--workers 1``).
* ``LocalPool``: a ``concurrent.futures`` process pool over the cores, each worker on one numba
  thread. Workers are forked on Linux once the parent has loaded the compiled fast path (numba's
  fork-safe threading layer is selected on import, see :func:`eelsim.simulate_batch`), so they start
  in milliseconds; elsewhere they are spawned. Workers ignore SIGINT: Ctrl-C reaches the driver,
  which stops them; they die with the driver (SIGKILL included). A worker that dies (killed, out of
  memory) is replaced; its task is split into single runs and retried, and a run that kills its worker
  more than :data:`RETRIES` times is recorded as failed (WorkerLost), retried again on ``--resume``.
* ``DaskExecutor``: ``dask.distributed`` (extra ``dask``), at a scheduler address or on a
  ``LocalCluster`` it starts (``"local"``). The scheduler reschedules the tasks of a lost worker;
  ``retries`` covers the rest.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ..errors import ConfigError
from .evaluate import WorkerLost, evaluate_runs, row_of_error

__all__ = ["InProcess", "LocalPool", "DaskExecutor", "make_executor", "RETRIES"]

RETRIES = 2
CONNECT_TIMEOUT = 10  # [s] to reach a Dask scheduler


def _die_with(parent: int):
    """Workers die with the driver: at once on Linux (the kernel's parent-death signal), else within
    a second (a thread watching the parent's pid)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the driver died before the signal was armed
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="eelsim-driver-watch").start()


def _worker_init(parent: int):
    from ..io.folderlock import close_inherited

    close_inherited()  # a forked worker must not keep the driver's study folder locked
    _die_with(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and stops the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked worker inherits the CLI's handler: stop quietly
    try:
        import numba

        numba.set_num_threads(1)  # the pool is the parallelism
    except (ImportError, ValueError):
        pass


def _run_task(task):
    return evaluate_runs(task)  # looked up when called: a forked worker sees the parent's module as it was


class InProcess:
    """Run the tasks here, one after the other."""

    workers = 1
    name = "in-process"

    def map(self, tasks):
        for task in tasks:
            yield task, evaluate_runs(task)

    def close(self):
        pass


class LocalPool:
    """``workers`` lanes, each a one-process pool (see the module docstring).

    One process per lane, so a worker that dies names exactly the task it was running: that task is
    split into single runs and retried, and a run that kills its worker more than :data:`RETRIES`
    times is recorded as failed (:class:`WorkerLost`), without touching the other runs.
    """

    name = "local pool"

    def __init__(self, workers: int):
        self.workers = workers
        self.lanes: list = []
        self.warmed = False

    def _context(self):
        if sys.platform.startswith("linux") and "eelsim.fast.loops.prescribed" in sys.modules:
            return mp.get_context("fork")
        return mp.get_context("spawn")

    def _pool(self):
        return ProcessPoolExecutor(1, mp_context=self._context(), initializer=_worker_init, initargs=(os.getpid(),))

    def _warm_up(self, task):
        """Load (or compile) the fast path here before the workers fork: a few steps of one run."""
        if self.warmed:
            return
        self.warmed = True
        run_id, values, cfg = task[0]
        sim = cfg["simulation"]
        short = {**cfg, "simulation": {**sim, "duration": min(sim["duration"], 20 * sim["dt"])}}
        try:
            evaluate_runs([(run_id, values, short)])
        except Exception:  # noqa: BLE001 — the real run reports it
            pass

    def map(self, tasks):
        tasks = iter(tasks)
        head = next(tasks, None)
        if head is None:
            return
        self._warm_up(head)
        tasks = itertools.chain([head], tasks)
        # work items: (task number, positions of its runs, tries), retries and split tasks ahead of new
        # tasks; a task's rows are yielded once all are in
        todo: deque = deque()
        held: dict[int, tuple[list, dict]] = {}  # task number → (task, {position: row})
        busy: dict = {}  # future → (lane, item)
        count, more = 0, True
        while True:
            free = [lane for lane in range(self.workers) if lane not in {v[0] for v in busy.values()}]
            for lane in free:
                if not todo and more:  # pull a new task only for a free lane: bounded in flight
                    task = next(tasks, None)
                    if task is None:
                        more = False
                    else:
                        held[count] = (task, {})
                        todo.append((count, tuple(range(len(task))), 0))
                        count += 1
                if not todo:
                    break
                if lane == len(self.lanes):
                    self.lanes.append(self._pool())
                item = todo.popleft()
                runs = [held[item[0]][0][k] for k in item[1]]
                busy[self.lanes[lane].submit(_run_task, runs)] = (lane, item)
            if not busy:
                break
            done, _ = wait(busy, return_when=FIRST_COMPLETED)
            for f in done:
                lane, (i, pos, tries) = busy.pop(f)
                task, rows = held[i]
                try:
                    got = f.result()
                except BrokenProcessPool:  # this lane's worker died running this item
                    self.lanes[lane].shutdown(wait=False, cancel_futures=True)
                    self.lanes[lane] = self._pool()
                    got = self._retry(todo, task, i, pos, tries)
                    if got is None:
                        continue
                rows.update(zip(pos, got, strict=True))
                if len(rows) == len(task):
                    del held[i]
                    yield task, [rows[k] for k in range(len(task))]
        self.close()

    @staticmethod
    def _retry(todo, task, i, pos, tries):
        """After a lost worker: queue the item again (split into single runs, to find which run it was),
        or, for a single run past its retries, return its WorkerLost row."""
        if len(pos) > 1:
            todo.extendleft((i, (k,), tries) for k in reversed(pos))
            return None
        if tries < RETRIES:
            todo.appendleft((i, pos, tries + 1))
            return None
        rid, values, _ = task[pos[0]]
        return [row_of_error(rid, values, WorkerLost(f"worker lost (killed or out of memory) on {RETRIES + 1} tries"))]

    def close(self):
        for pool in self.lanes:
            _terminate(pool)
            pool.shutdown(wait=False, cancel_futures=True)
        self.lanes = []


def _terminate(pool):
    """Stop the workers now (an interrupted sweep does not wait for their runs)."""
    for p in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            os.kill(p.pid, signal.SIGTERM)
        except (OSError, AttributeError):
            pass


class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster: ``address`` "tcp://HOST:PORT", or "local" for a LocalCluster."""

    name = "dask"

    def __init__(self, address: str, workers: int):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ImportError("--scheduler needs dask.distributed: pip install 'eelsim[dask]'") from None
        self.cluster = None
        try:
            if address == "local":
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, host="127.0.0.1")
                self.client = Client(self.cluster)
            else:
                self.client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, ValueError, TimeoutError) as exc:
            if self.cluster is not None:
                self.cluster.close()
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise ConfigError(f"--scheduler: cannot reach a Dask scheduler at {address!r}: {text}"[:400],
                              key="--scheduler", value=address) from None
        self.workers = max(1, sum(w["nthreads"] for w in self.client.scheduler_info()["workers"].values()))
        self.name = f"dask at {self.client.scheduler.address}"

    def map(self, tasks):
        from dask.distributed import as_completed

        tasks = iter(tasks)
        futures = {}  # future → task: at most 2 per worker, plus 2, in flight

        def submit(ac) -> None:
            task = next(tasks, None)
            if task is not None:
                f = self.client.submit(_dask_task, task, pure=False, retries=RETRIES)
                futures[f] = task
                ac.add(f)

        ac = as_completed()
        for _ in range(2 * self.workers + 2):
            submit(ac)
        for f in ac:
            task = futures.pop(f)
            try:
                got = f.result()
            except Exception:  # noqa: BLE001 — a task that kept failing (e.g. workers killed past the retries)
                got = None
            f.release()
            submit(ac)  # before the driver commits: the cluster stays busy
            yield task, got

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def _dask_task(task):
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass
    return evaluate_runs(task)


def make_executor(workers: int | None, scheduler: str | None):
    """The executor of ``--workers`` / ``--scheduler`` (default: a local pool over every core)."""
    if scheduler is not None:
        return DaskExecutor(scheduler, workers or os.cpu_count() or 1)
    workers = workers or os.cpu_count() or 1
    return InProcess() if workers == 1 else LocalPool(workers)
