"""Layer 9, the edges that touch files: results files, checkpoints and chunked runs, atomic writes,
configs, figures.

Public: :func:`load_results`, :func:`save_results`, :func:`load_arrays`, :data:`RESULT_KEYS`,
:func:`simulate_in_chunks`, :func:`load_checkpoint`, :func:`write_atomic`. The core never imports
this package.
"""

from .atomic import write_atomic
from .checkpoints import Checkpoint, load_checkpoint, run_in_chunks, simulate_in_chunks
from .results import (
    FORMAT_VERSION,
    RESULT_KEYS,
    TORQUE_KEYS,
    ResultKey,
    load_arrays,
    load_results,
    result_arrays,
    results_table,
    save_results,
)

__all__ = ["write_atomic", "Checkpoint", "load_checkpoint", "run_in_chunks", "simulate_in_chunks", "FORMAT_VERSION",
           "RESULT_KEYS", "TORQUE_KEYS", "ResultKey", "load_arrays", "load_results", "result_arrays", "results_table",
           "save_results"]
