"""Compilation options of the fast path and its on-disk cache, keyed on a hash of its sources.

numba caches each compiled function on disk and reuses it while the function's own source file is
unchanged. That is not enough here: :mod:`eelsim.fast.loop` has the kernels of
:mod:`eelsim.fast.kernels` compiled into it, and every kernel has the constants it reads from other
modules (the state layout, the singular tolerance) frozen in. So the fast path installs its own
cache locators, whose source stamp is the SHA-256 of every file in :data:`SOURCES`: an edit to any
of them recompiles every entry point, and stale machine code cannot run.

The cache lives where numba would put it: ``NUMBA_CACHE_DIR`` when set, else ``__pycache__`` next
to these files, else numba's per-user cache directory.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba.core import caching

__all__ = ["JIT", "INLINE", "SOURCES", "SOURCE_HASH", "source_hash"]

_HERE = Path(__file__).resolve().parent
_PKG = _HERE.parent
# every file whose code or constants are compiled into the fast path (tests check the imports of
# the kernel modules are all here)
SOURCES: tuple[Path, ...] = tuple(sorted(_HERE.glob("*.py"))) + (
    _PKG / "sim" / "state.py", _PKG / "mechanism" / "geometry.py")


def source_hash(paths=SOURCES) -> str:
    """SHA-256 of the contents of ``paths`` (with their names), hex."""
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode() + b"\0" + Path(p).read_bytes() + b"\0")
    return h.hexdigest()


SOURCE_HASH = source_hash()


class _Stamped:
    """Locator mixin: functions of eelsim.fast only, stamped with :data:`SOURCE_HASH`."""

    def get_source_stamp(self):
        return SOURCE_HASH

    @classmethod
    def from_function(cls, py_func, py_file):
        if Path(py_file).resolve().parent != _HERE:
            return None
        return super().from_function(py_func, py_file)


def _locators():
    names = (("UserProvidedCacheLocator", "_UserProvidedCacheLocator"), ("InTreeCacheLocator", "_InTreeCacheLocator"),
             ("UserWideCacheLocator", "_UserWideCacheLocator"))
    bases = [next(getattr(caching, n) for n in pair if hasattr(caching, n)) for pair in names]
    return [type(f"EelsimFast{b.__name__.lstrip('_')}", (_Stamped, b), {"__module__": __name__}) for b in bases]


def _install():
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if not any(getattr(c, "__module__", "") == __name__ for c in impl._locator_classes):
        impl._locator_classes[:0] = _locators()


_install()

# fused multiply-adds and reordered sums only: NaN and inf keep their IEEE meaning (the checks rely on it)
JIT = dict(cache=True, nogil=True, fastmath={"contract", "reassoc"}, error_model="numpy")
INLINE = dict(JIT, inline="always")  # numba-level inlining: calls between compiled functions are not free
