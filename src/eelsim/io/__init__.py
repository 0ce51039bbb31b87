"""Layer 9, the file formats: results files (.npz), checkpoints, atomic writes.

Public: :func:`load_results`, :func:`save_results`, :func:`load_arrays`, :data:`RESULT_KEYS`,
:func:`load_checkpoint`, :func:`write_atomic`. The config schema is :mod:`eelsim.config`, the
figures :mod:`eelsim.viz`, the runs that write these files :mod:`eelsim.runs`. The core never
imports this package.
"""

from .atomic import write_atomic
from .checkpoints import Checkpoint, load_checkpoint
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

__all__ = ["write_atomic", "Checkpoint", "load_checkpoint", "FORMAT_VERSION",
           "RESULT_KEYS", "TORQUE_KEYS", "ResultKey", "load_arrays", "load_results", "result_arrays", "results_table",
           "save_results"]
