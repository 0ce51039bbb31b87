"""Layer 6, the fast path: numba-compiled three passes, strip-fluid terms, motor terms and RK4 loop.

The reference (:mod:`eelsim.dynamics`, :mod:`eelsim.sim`) stays the definition; this subpackage
computes the same numbers (agreement ≈1e-14 relative, tested to 1e-12) with the same signatures:

* :func:`head_acceleration` (model, head_twist, theta, theta_dot, theta_ddot) → (6,)
* :func:`inverse_dynamics` → the same :class:`~eelsim.InverseDynamicsResult` as the reference
* :func:`forward_dynamics` (model, head_twist, theta, theta_dot, tau | motor_torques=) → the same
  :class:`~eelsim.ForwardDynamicsResult` (articulated bodies)
* :func:`simulate` → the same :class:`~eelsim.SimulationResult` (RK4; a torque-driven swim under a
  built-in controller runs one compiled loop, under any other the compiled forward dynamics from a
  Python RK4 loop)
* :func:`simulate_batch` (models, gaits, duration, dt) → many swims at once on all cores

:func:`eelsim.inverse_dynamics`, :func:`eelsim.head_acceleration` and :func:`eelsim.simulate` use
it by default (``backend="auto"``) whenever the model's fluid has a compiled form.

Compilation. Kernels compile on first use (a few seconds per entry point) and are cached on disk
(:mod:`eelsim.fast.runtime.cache`): in ``__pycache__`` next to these files, or, where that is not
writable, in numba's per-user cache directory; ``NUMBA_CACHE_DIR`` chooses the place. The cache
is keyed on a hash of every source compiled into the kernels, so an edit recompiles. A later
process loads it in milliseconds. :func:`warmup` compiles every entry point ahead of time. While
compiling, the ``eelsim.compile`` logger says so once (WARNING) and then every 5 s (INFO):
:mod:`eelsim.fast.runtime.notice`.
"""

from __future__ import annotations

from .batch import BatchResult, simulate_batch
from .entry import forward_dynamics, head_acceleration, inverse_dynamics, simulate
from .pack.laws import law_supported
from .pack.model import unsupported_reason
from .runtime import notice as _notice

_notice.install()  # one WARNING, then INFO every 5 s, whenever the fast path compiles

__all__ = ["forward_dynamics", "head_acceleration", "inverse_dynamics", "simulate", "simulate_batch", "BatchResult",
           "unsupported_reason", "law_supported", "warmup"]


def warmup() -> None:
    """Compile (or load from the disk cache) every entry point, on a small model."""
    import numpy as np

    from ..robot.gait import FunctionGait, TravellingWave
    from ..robot.paper import paper_model

    m = paper_model(2)
    z = np.zeros((2, 3))
    head_acceleration(m, np.zeros(6), z, z, z)
    inverse_dynamics(m, np.zeros(6), z, z, z)
    forward_dynamics(m, np.zeros(6), z, z, z)
    forward_dynamics(m, np.zeros(6), z, z, motor_torques=z)
    q = np.array([0.0, 0.0, 0.0, 1.0])  # the head-attitude entries (gravity)
    head_acceleration(m, np.zeros(6), z, z, z, head_orientation=q)
    inverse_dynamics(m, np.zeros(6), z, z, z, head_orientation=q)
    forward_dynamics(m, np.zeros(6), z, z, z, head_orientation=q)
    simulate(m, TravellingWave(), 0.3, 1e-3)  # enough samples to use the second thread
    simulate(m, FunctionGait(lambda t: (z, z, z)), 0.02, 0.01)
    simulate_batch(m, [TravellingWave()] * 2, 0.02, 0.01)
