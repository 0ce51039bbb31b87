"""Compilation options of the fast path and its on-disk cache, keyed on a hash of its sources.

numba caches each compiled function on disk and reuses it while the function's own source file is
unchanged. That is not enough here: :mod:`eelsim.fast.loop` has the kernels of
:mod:`eelsim.fast.kernels` compiled into it, and every kernel has the constants it reads from other
modules (the state layout, the singular tolerance) frozen in. So the fast path installs its own
cache locators, whose source stamp is the SHA-256 of every file in :data:`SOURCES`: an edit to any
of them recompiles every entry point, and stale machine code cannot run.

The cache lives where numba would put it: ``NUMBA_CACHE_DIR`` when set, else ``__pycache__`` next
to these files, else numba's per-user cache directory. An entry that cannot be read (a truncated or
overwritten .nbi/.nbc file) is removed, with a warning on the "eelsim" logger naming the file, and
recompiled: numba alone fails every later run with its UnpicklingError.
"""

from __future__ import annotations

import glob
import hashlib
import logging
from pathlib import Path

from numba.core import caching
from numba.core import event as ev

__all__ = ["JIT", "INLINE", "KERNEL", "SOURCES", "SOURCE_HASH", "source_hash", "compile_notice"]

log = logging.getLogger("eelsim")
_HERE = Path(__file__).resolve().parent
_PKG = _HERE.parent
# every file whose code or constants are compiled into the fast path (tests check the imports of
# the kernel modules are all here)
SOURCES: tuple[Path, ...] = tuple(sorted(_HERE.glob("*.py"))) + (
    _PKG / "sim" / "state.py", _PKG / "mechanism" / "geometry.py", _PKG / "mechanism" / "friction.py",
    _PKG / "mechanism" / "workspace.py")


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


def _entry_files(cache_file) -> list[Path]:
    """The index and data files of one function's cache entry (a numba IndexDataCacheFile)."""
    index = Path(cache_file._index_path)
    base = glob.escape(index.name[: -len(".nbi")])
    return [index, *sorted(index.parent.glob(f"{base}.*.nbc"))]


def _culprit(cache, sig, target_context) -> Path:
    """The file whose load failed: the index if it cannot be read, else the data file it names."""
    cf = cache._cache_file
    try:
        name = cf._load_index().get(cache._index_key(sig, target_context.codegen()))
    except Exception:  # noqa: BLE001 - any failure to read the index makes it the culprit
        return Path(cf._index_path)
    return Path(cf._data_path(name)) if name else Path(cf._index_path)


def _load_or_rebuild(self, sig, target_context):
    """numba's ``Cache.load_overload``; for eelsim.fast, an entry that cannot be read (a truncated or
    overwritten .nbi/.nbc file raises UnpicklingError, EOFError, …) is removed with a warning on the
    "eelsim" logger, and None makes numba recompile and save a fresh entry."""
    load = caching.Cache._eelsim_numba_load
    if type(getattr(self._impl, "locator", None)).__module__ != __name__:
        return load(self, sig, target_context)  # another library's cache: untouched
    try:
        return load(self, sig, target_context)
    except Exception as exc:  # noqa: BLE001 - whatever the damage, recompiling repairs it
        bad = _culprit(self, sig, target_context)
        kept = []
        for f in _entry_files(self._cache_file):
            try:
                f.unlink(missing_ok=True)
            except OSError:
                kept.append(f)
        if kept:  # cannot remove (read-only cache): compile in memory, never read or write the entry again
            self.disable()
        first = bad.parent not in _REPORTED  # one warning per directory: a damaged cache has many entries
        _REPORTED.add(bad.parent)
        log.log(logging.WARNING if first else logging.DEBUG,
                "corrupted numba cache file %s (%s: %s); %s and recompiling %s (cache directory: %s%s)", bad,
                type(exc).__name__, " ".join(str(exc).split())[:120],
                "removed its entry" if not kept else "cannot remove it, so not caching", self._py_func.__name__,
                bad.parent, "; other damaged entries there are rebuilt alike" if first else "")
        return None


_REPORTED: set = set()  # cache directories whose first corrupted entry was reported


def _install():
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if not any(getattr(c, "__module__", "") == __name__ for c in impl._locator_classes):
        impl._locator_classes[:0] = _locators()
    if not hasattr(caching.Cache, "_eelsim_numba_load"):  # once per process, reloads included
        caching.Cache._eelsim_numba_load = caching.Cache.load_overload
        caching.Cache.load_overload = _load_or_rebuild


_install()

class _CompileListener(ev.Listener):
    """Calls ``callback(cache_dir)`` once, at the first compilation of a function of eelsim.fast
    (numba raises the "numba:compile" event only when the disk cache had no valid entry)."""

    def __init__(self, callback):
        self.callback, self.fired = callback, False

    def on_start(self, event):
        disp = (event.data or {}).get("dispatcher")
        py = getattr(disp, "py_func", None)
        if self.fired or py is None or not getattr(py, "__module__", "").startswith(__package__ + "."):
            return
        self.fired = True
        cache = getattr(getattr(disp, "_cache", None), "_cache_path", None)
        self.callback(str(cache) if cache else "numba's cache directory")

    def on_end(self, event):
        pass


def compile_notice(callback):
    """Context manager: ``callback(cache_dir)`` once if the fast path compiles inside it."""
    return ev.install_listener("numba:compile", _CompileListener(callback))


# fused multiply-adds and reordered sums only: NaN and inf keep their IEEE meaning (the checks rely on it)
JIT = dict(cache=True, nogil=True, fastmath={"contract", "reassoc"}, error_model="numpy")
INLINE = dict(JIT, inline="always")  # numba-level inlining: calls between compiled functions are not free


def _kernel_options():
    """JIT without the runtime's reference counting (numba's ``_nrt`` flag off), for kernels that neither
    allocate nor return an array: every array they touch is the caller's, so the atomic incref/decref
    calls numba emits around each array they unpack from a tuple or pass on are dead weight (≈1 µs of a
    ≈5 µs torque-loop stage, measured). JIT itself when this numba has no such option. numba compiles a
    kernel's callees under its flags: they must not allocate either (numba refuses to compile them)."""
    from numba.core.cpu import CPUTargetOptions  # the table njit checks its options against

    return dict(JIT, _nrt=False) if hasattr(CPUTargetOptions, "_nrt") else JIT


KERNEL = _kernel_options()
