"""Layer 11, the runs that write files: ``eelsim simulate`` (:mod:`.swim`: a config to a run folder),
run folders and their manifest (:mod:`.rundir`), long runs in chunks with a checkpoint after each
and resume (:mod:`.chunked`), and the fluid comparison study (:mod:`.comparison`).

Public: :func:`run_in_chunks`, :func:`simulate_in_chunks`.
"""

from .chunked import run_in_chunks, simulate_in_chunks

__all__ = ["run_in_chunks", "simulate_in_chunks"]
