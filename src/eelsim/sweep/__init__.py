"""Layer 10: gait studies at scale, sweeps and optimisation (docs/sweeps.md).

Public: :func:`run_sweep` (``eelsim sweep``), :func:`run_optimize` (``eelsim optimize``),
:func:`load_sweep`, :func:`load_optimization`, the metric columns :data:`METRIC_COLUMNS`. Every run is
a config resolved by :mod:`eelsim.config`; rows go to a SQLite database, one transaction per
finished task; executors are this process, a local process pool, or a Dask cluster.
"""

from .driver import SweepOutcome, run_sweep
from .metrics import METRIC_COLUMNS
from .spec import SweepSpec, expand, load_sweep, parse_sweep

__all__ = ["run_sweep", "SweepOutcome", "METRIC_COLUMNS", "SweepSpec", "expand", "load_sweep", "parse_sweep"]
