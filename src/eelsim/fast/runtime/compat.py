"""Every use of numba's internals by eelsim, in one module, behind a version check.

eelsim leans on four things numba does not document as API:

* the cache locator table (``numba.core.caching``'s ``_CacheImpl._locator_classes``) and the index
  and data paths of a cache entry, to stamp every cached function of the fast path with one hash of
  all its sources (:mod:`.cache`) and to name and remove a damaged entry;
* ``Cache.load_overload``, wrapped so that a damaged entry is rebuilt instead of failing every run;
* the ``_nrt`` target option (no reference counting in kernels that never own an array);
* ``numba.np.ufunc.omppool.openmp_vendor`` (whether the OpenMP layer is GNU's, which dies in a
  forked child).

Each is probed here, and only here. :data:`INTERNALS` is True when numba is no newer than
:data:`NEWEST_TESTED` and every probe finds what it needs; otherwise (a newer numba, or
``EELSIM_NUMBA_INTERNALS=0``) the fast path runs on public numba only: no disk cache (a stamp on one
file cannot see an edit of a kernel compiled into another, so numba's own ``cache=True`` could run
stale machine code), reference counting on, and the OpenMP vendor assumed GNU. Results are the
same; only the start-up is slower (every process compiles). pyproject caps numba at the newest
version tested (``numba<0.69``), so pip does not install a newer one unasked; raise both together
after running the test suite on the new numba.
"""

from __future__ import annotations

import glob
import logging
import os
from pathlib import Path

import numba

__all__ = ["NEWEST_TESTED", "VERSION", "INTERNALS", "reason", "install_cache", "no_refcount_option", "gnu_openmp",
           "compile_listener", "register_compile_listener", "cache_directory"]

log = logging.getLogger("eelsim")

NEWEST_TESTED = (0, 68)  # the newest numba (major, minor) the test suite ran against
VERSION = tuple(int(p) for p in numba.__version__.split(".")[:2] if p.isdigit())


def _probe() -> str | None:
    """Why numba's internals cannot be used here, or None if they can."""
    if os.environ.get("EELSIM_NUMBA_INTERNALS", "1").strip() == "0":
        return "EELSIM_NUMBA_INTERNALS=0"
    if VERSION > NEWEST_TESTED:
        newest = ".".join(map(str, NEWEST_TESTED))
        return f"numba {numba.__version__} is newer than {newest}, the newest eelsim was tested with"
    try:
        from numba.core import caching
        from numba.core.cpu import CPUTargetOptions
    except ImportError as exc:
        return f"numba has no {exc.name}"
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    needs = {"the cache locator table": isinstance(getattr(impl, "_locator_classes", None), list),
             "Cache.load_overload": callable(getattr(getattr(caching, "Cache", None), "load_overload", None)),
             "the _nrt option": hasattr(CPUTargetOptions, "_nrt")}
    missing = [k for k, ok in needs.items() if not ok]
    return f"numba {numba.__version__} has no {', '.join(missing)}" if missing else None


_REASON = _probe()
INTERNALS = _REASON is None
if not INTERNALS:
    log.warning("eelsim.fast runs on public numba only (%s): no disk cache, so every process compiles the fast "
                "path again; results are unchanged", _REASON)


def reason() -> str | None:
    """Why :data:`INTERNALS` is False (None when it is True)."""
    return _REASON


# --- the disk cache ---------------------------------------------------------------------------------------------


def install_cache(stamp: str, root: Path) -> bool:
    """Make every cached function defined under ``root`` keyed on ``stamp`` (its own file's stamp is
    ignored), and rebuild, with a warning, an entry that cannot be read. False when the internals
    are unavailable: the caller must then not ask numba to cache (see the module docstring)."""
    if not INTERNALS:
        return False
    from numba.core import caching

    class Stamped:
        """Locator mixin: functions under ``root`` only, stamped with ``stamp``."""

        def get_source_stamp(self):
            return stamp

        @classmethod
        def from_function(cls, py_func, py_file):
            if root not in Path(py_file).resolve().parents:
                return None
            return super().from_function(py_func, py_file)

    names = (("UserProvidedCacheLocator", "_UserProvidedCacheLocator"),
             ("InTreeCacheLocator", "_InTreeCacheLocator"), ("UserWideCacheLocator", "_UserWideCacheLocator"))
    bases = [next(getattr(caching, n) for n in pair if hasattr(caching, n)) for pair in names]
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if not any(getattr(c, "__module__", "") == __name__ for c in impl._locator_classes):
        impl._locator_classes[:0] = [type(f"EelsimFast{b.__name__.lstrip('_')}", (Stamped, b), {"__module__": __name__})
                                     for b in bases]
    if not hasattr(caching.Cache, "_eelsim_numba_load"):  # once per process, reloads included
        caching.Cache._eelsim_numba_load = caching.Cache.load_overload
        caching.Cache.load_overload = _load_or_rebuild
    return True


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
    from numba.core import caching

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


def has_entries(dispatcher) -> bool:
    """Whether a cached function has an entry for the current source stamp in its disk cache (numba's
    index file, which numba itself empties when the stamp changes); False when that cannot be told."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - an internals change: say "no", the run compiles as before
        return False


def cache_directory(dispatcher) -> str | None:
    """The directory a compiled function's disk cache lives in, if numba says."""
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    return str(path) if path else None


# --- compile events (numba's documented event API) ---------------------------------------------------------------


def _listener(on_start, on_end=None):
    """A numba:compile listener calling ``on_start(dispatcher)`` (and ``on_end(dispatcher)``)."""
    from numba.core import event as ev

    class Listener(ev.Listener):
        def on_start(self, event):
            disp = (event.data or {}).get("dispatcher")
            if disp is not None:
                on_start(disp)

        def on_end(self, event):
            disp = (event.data or {}).get("dispatcher")
            if disp is not None and on_end is not None:
                on_end(disp)

    return Listener()


def compile_listener(on_start):
    """A context manager calling ``on_start(dispatcher)`` at each compilation start (numba raises
    "numba:compile" only when the disk cache had no valid entry)."""
    from numba.core import event as ev

    return ev.install_listener("numba:compile", _listener(on_start))


def register_compile_listener(on_start, on_end) -> None:
    """Call ``on_start(dispatcher)`` and ``on_end(dispatcher)`` around every compilation, for the rest of
    the process."""
    from numba.core import event as ev

    ev.register("numba:compile", _listener(on_start, on_end))


# --- compile options and threads ----------------------------------------------------------------------------------


def no_refcount_option() -> dict:
    """``{"_nrt": False}`` (numba compiles the function without the runtime's reference counting), or
    ``{}`` on public numba only."""
    return {"_nrt": False} if INTERNALS else {}


def gnu_openmp() -> bool:
    """Whether numba's OpenMP threading layer is GNU's (True when numba does not say: the safe guess,
    since GNU OpenMP kills a forked child)."""
    if not INTERNALS:
        return True
    try:
        from numba.np.ufunc import omppool
    except ImportError:
        return True
    return getattr(omppool, "openmp_vendor", "GNU") == "GNU"
