"""The chunked run of a compiled loop and its second thread: one driver for both loops.

A compiled loop (prescribed, :mod:`.prescribed`; torque-driven, :mod:`.torque`) runs in chunks of
steps so that the progress bar moves and, when :func:`eelsim.fast.runtime.threads.pipelined`, a
second thread completes the samples of one chunk (world poses, motor terms) while the loop computes
the next. Chunk boundaries change nothing in the numbers: a chunk continues its predecessor's state
exactly.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

__all__ = ["CHUNK_STEPS", "chunk_steps", "run_chunks"]

CHUNK_STEPS = 500  # pipelined: the samples the second thread completes trail the loop by one chunk


def chunk_steps(steps: int, pipeline: bool, tick) -> int:
    """Steps per chunk: all at once, a hundredth with a progress bar, at most :data:`CHUNK_STEPS`
    with a second thread (which finishes the last chunk after the loop, so it must be small)."""
    chunk = max(1, steps)
    if tick is not None:
        chunk = max(1, steps // 100)
    return min(chunk, CHUNK_STEPS) if pipeline else chunk


def run_chunks(steps: int, dt: float, tick, advance, complete=None, prefault=None) -> tuple[int, int]:
    """Steps 0…``steps`` of a compiled loop, chunk by chunk.

    advance(a, b, last) -> (status, samples)  runs steps a ≤ i < b (and, when ``last``, the sample at
        step b); returns the loop's status and how many samples are written so far
    complete(r0, r1) -> status or None        completes samples r0 ≤ r < r1 on the second thread;
        None: no second thread
    prefault()                                first job of the second thread (fault in fresh memory)
    tick(seconds), optional                   after each chunk that succeeded

    Returns (the loop's status, the first non-zero status of ``complete``, else 0). Every job of the
    second thread has finished when it returns, also on an exception.
    """
    pipeline = complete is not None
    chunk = chunk_steps(steps, pipeline, tick)
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="eelsim-samples") if pipeline else None
    jobs = [pool.submit(prefault)] if pipeline and prefault is not None else []
    a, done, st = 0, 0, 0
    try:
        while True:
            b = min(a + chunk, steps)
            last = b == steps
            st, written = advance(a, b, last)
            if pipeline and written > done:  # also the samples before a failure: they may explain it
                jobs.append(pool.submit(complete, done, written))
                done = written
            if st != 0:
                break
            if tick is not None and b > a:
                tick(dt * (b - a))
            if last:
                break
            a = b
    finally:
        codes = [job.result() for job in jobs]
        if pool is not None:
            pool.shutdown()
    return st, next((c for c in codes if c), 0)
