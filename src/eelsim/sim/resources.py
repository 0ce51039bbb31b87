"""What a run will cost, estimated before it starts: steps, memory and disk.

A run records ``len(records)`` samples of every series of :class:`~eelsim.SimulationResult`, so its
memory is known from the model's size before anything is allocated; a request the machine cannot
hold is refused with the numbers instead of ending in a MemoryError (or the kernel's OOM killer)
after minutes. The available memory honours the process's address-space limit (``ulimit -v``), not
only the machine's free memory.
"""

from __future__ import annotations

import os
import resource

__all__ = ["MAX_STEPS", "sample_bytes", "file_sample_bytes", "available_memory", "free_disk", "gigabytes"]

MAX_STEPS = 10**9
"""Steps of one run at most: ≈ 1 h of computing at the fast path's few µs per step (an RK4 step
of 1e-300 s, or a duration of 1e300 s, is refused before any allocation)."""


def sample_bytes(n_modules: int, legs: bool) -> int:
    """Bytes of one recorded sample in memory (float64): the head (20 values), Θ, Θ̇, Θ̈ (9n), the
    joint wrenches (6n), the body twists, fluid wrenches, positions and rotations (24(n+1)) and,
    with legs, the four motor series (12n)."""
    n = int(n_modules)
    return 8 * (20 + 9 * n + 6 * n + 24 * (n + 1) + (12 * n if legs else 0))


def file_sample_bytes(n_modules: int, legs: bool) -> int:
    """Bytes of one sample in ``results.npz`` (the memory's, plus ``motor_power`` with legs)."""
    return sample_bytes(n_modules, legs) + (24 * int(n_modules) if legs else 0)


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _address_space_left() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return max(0, soft - used)


def _cgroup_left() -> int | None:
    """What the process's cgroup (v2: a container's or a batch job's memory.max) still allows."""
    try:
        with open("/proc/self/cgroup", encoding="ascii") as fh:
            rel = next(line.split(":", 2)[2].strip() for line in fh if line.startswith("0::"))
        base = f"/sys/fs/cgroup{rel}".rstrip("/")
        with open(f"{base}/memory.max", encoding="ascii") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open(f"{base}/memory.current", encoding="ascii") as fh:
            return max(0, int(limit) - int(fh.read().strip()))
    except (OSError, ValueError, StopIteration, IndexError):
        return None


def available_memory() -> int | None:
    """Bytes this process can still allocate: the smallest of the machine's available memory, what the
    cgroup's memory.max leaves and what the address-space limit leaves; None when none is known."""
    values = [v for v in (_meminfo_available(), _cgroup_left(), _address_space_left()) if v is not None]
    return min(values) if values else None


def free_disk(path) -> int | None:
    """Free bytes on the file system of ``path`` (or of its nearest existing parent)."""
    import shutil
    from pathlib import Path

    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def gigabytes(nbytes: float) -> str:
    return f"{nbytes / 1e9:.3g} GB"
