"""Compilation options of the fast path and its on-disk cache, keyed on a hash of its sources.

numba caches each compiled function on disk and reuses it while the function's own source file is
unchanged. That is not enough here: :mod:`eelsim.fast.loops.prescribed` has the kernels of
:mod:`eelsim.fast.kernels.passes` compiled into it, and every kernel has the constants it reads from other
modules (the state layout, the singular tolerance) frozen in. So the fast path installs its own
cache locators, whose source stamp is the SHA-256 of every file in :data:`SOURCES`: an edit to any
of them recompiles every entry point, and stale machine code cannot run.

The cache lives where numba would put it: ``NUMBA_CACHE_DIR`` when set, else ``__pycache__`` next
to these files, else numba's per-user cache directory. An entry that cannot be read (a truncated or
overwritten .nbi/.nbc file) is removed, with a warning on the "eelsim" logger naming the file, and
recompiled: numba alone fails every later run with its UnpicklingError. The locators and that
repair touch numba's internals, so they live in :mod:`.compat`, which falls back to no disk cache
when this numba is not one eelsim was tested with.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from . import compat

__all__ = ["JIT", "INLINE", "KERNEL", "ON", "OFF", "ZERO", "SOURCES", "SOURCE_HASH", "CACHED", "source_hash"]

_HERE = Path(__file__).resolve().parent.parent  # eelsim/fast
_PKG = _HERE.parent
# every file whose code or constants are compiled into the fast path, its subfolders included (tests
# check the imports of the kernel modules are all here)
SOURCES: tuple[Path, ...] = tuple(sorted(_HERE.rglob("*.py"))) + (
    _PKG / "sim" / "state.py", _PKG / "mechanism" / "geometry.py", _PKG / "mechanism" / "friction.py",
    _PKG / "mechanism" / "workspace.py")


def source_hash(paths=SOURCES) -> str:
    """SHA-256 of the contents of ``paths`` (with their folder and file names), hex."""
    h = hashlib.sha256()
    for p in paths:
        p = Path(p)
        h.update(f"{p.parent.name}/{p.name}".encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


SOURCE_HASH = source_hash()
CACHED = compat.install_cache(SOURCE_HASH, _HERE)
"""Whether the fast path caches its machine code on disk (False on public numba only: see
:mod:`.compat`)."""


# Flags and counts for calls between compiled functions. numba types a literal argument (True, 0) by
# its value and an omitted default as Omitted, and compiles the callee once more for each: the
# prescribed stage, called with a literal False, compiled twice (10 of a 46 s cold start). Globals of
# numpy scalar types are typed by their kind alone (bool, int64), so every call shares one compile.
ON, OFF, ZERO = np.bool_(True), np.bool_(False), np.int64(0)

# fused multiply-adds and reordered sums only: NaN and inf keep their IEEE meaning (the checks rely on it)
JIT = dict(cache=CACHED, nogil=True, fastmath={"contract", "reassoc"}, error_model="numpy")
INLINE = dict(JIT, inline="always")  # numba-level inlining: calls between compiled functions are not free


# JIT without the runtime's reference counting (numba's ``_nrt`` flag off), for kernels that neither
# allocate nor return an array: every array they touch is the caller's, so the atomic incref/decref
# calls numba emits around each array they unpack from a tuple or pass on are dead weight (≈1 µs of a
# ≈5 µs torque-loop stage, measured). numba compiles a kernel's callees under its flags: they must not
# allocate either (numba refuses to compile them). Plain JIT on public numba only.
KERNEL = dict(JIT, **compat.no_refcount_option())
