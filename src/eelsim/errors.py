"""Exceptions raised by eelsim.

Input errors are ``ValueError``/``TypeError`` subclasses so that ordinary ``except ValueError``
code keeps working; physics failures have their own classes that carry the offending data.
"""

from __future__ import annotations

__all__ = [
    "EelsimError",
    "ConfigError",
    "WorkspaceError",
    "SingularityError",
    "SimulationDivergedError",
    "ResourceError",
    "FolderBusyError",
    "Interrupted",
    "EelsimWarning",
]


class EelsimError(Exception):
    """Base class of every error raised on purpose by eelsim."""


class ConfigError(EelsimError, ValueError):
    """A configuration value is missing, unknown or out of range.

    ``key`` is the dotted key path (``fluid.C2``), ``value`` the offending value.
    """

    def __init__(self, message: str, *, key: str | None = None, value=None):
        super().__init__(message)
        self.key = key
        self.value = value


class _PoseError(EelsimError, ValueError):
    def __init__(self, message: str, *, module=None, leg=None, pose=None, time=None):
        super().__init__(message)
        self.module = module
        self.leg = leg
        self.pose = pose
        self.time = time


class WorkspaceError(_PoseError):
    """A leg of a parallel module cannot reach the requested platform pose."""


class SingularityError(_PoseError):
    """A module is at (or too near) a singular configuration (cos φ → 0, D_i → 0)."""


class SimulationDivergedError(EelsimError, RuntimeError):
    """The integrated state became non-finite or exploded.

    ``time`` is the simulated time [s] and ``quantity`` names what diverged.
    """

    def __init__(self, message: str, *, time: float, quantity: str, value=None):
        super().__init__(message)
        self.time = time
        self.quantity = quantity
        self.value = value


class ResourceError(EelsimError, ValueError):
    """A run would need more steps, memory or disk than allowed or available; refused before it starts.

    ``key`` names the option (or config key) to change, ``needed`` and ``available`` the amounts.
    """

    def __init__(self, message: str, *, key: str | None = None, needed=None, available=None):
        super().__init__(message)
        self.key = key
        self.needed = needed
        self.available = available


class FolderBusyError(EelsimError, RuntimeError):
    """An output folder is being written by another live eelsim process (or cannot be locked at all).

    ``path`` is the folder, ``holder`` what the holder wrote in its lock (pid, host, command, start), or None.
    """

    def __init__(self, message: str, *, path=None, holder=None):
        super().__init__(message)
        self.path = path
        self.holder = holder


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT or SIGTERM) after its last checkpoint was written.

    ``signal`` is the signal's name; ``steps`` the steps done (in the checkpoint).
    """

    def __init__(self, signal: str, steps: int = 0):
        super().__init__(signal)
        self.signal = signal
        self.steps = steps


class EelsimWarning(UserWarning):
    """A warning issued by eelsim (e.g. a computation falling back to the slower reference path)."""
