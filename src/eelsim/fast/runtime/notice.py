"""A sign of life while the fast path compiles: one WARNING, then an INFO line every 5 s.

The first compilation of the fast path in a process (its disk cache had no valid entry) logs one
WARNING on the ``eelsim.compile`` logger, naming the cache directory; while compiling goes on, an
INFO line at most 5 s apart (every :data:`EVERY` seconds) gives the time so far and the function
being compiled. The
messages come from numba's compile events, so they follow every entry point, from the command line
(which shows both) and from the Python API (where Python's default handling shows the WARNING; silence
it with ``logging.getLogger("eelsim.compile").setLevel(logging.ERROR)``).
"""

from __future__ import annotations

import logging
import threading
import time

from . import compat

__all__ = ["EVERY", "log", "install", "compile_notice"]

EVERY = 4.5  # seconds between two INFO lines while compiling (GIL delays of ≈0.5 s keep them ≤ 5 s apart)
_EARLY = 0.2  # woken this much before each EVERY
log = logging.getLogger("eelsim.compile")


def _fast_name(disp) -> str | None:
    """``folder.module.function`` of a compiled function of eelsim.fast, None for anyone else's."""
    py = getattr(disp, "py_func", None)
    module = getattr(py, "__module__", "") or ""
    return f"{module.removeprefix('eelsim.fast.')}.{py.__name__}" if module.startswith("eelsim.fast.") else None


def compile_notice(callback):
    """Context manager: ``callback(cache_dir)`` once, at the first compilation of a function of
    eelsim.fast inside it (none when every entry loads from the disk cache)."""
    fired = []

    def on_start(disp):
        if not fired and _fast_name(disp) is not None:
            fired.append(True)
            callback(compat.cache_directory(disp) or "numba's cache directory")

    return compat.compile_listener(on_start)


class _Progress:
    """Compile-event callbacks: the nesting depth of compilations of eelsim.fast, the function being
    compiled, and the heartbeat thread of the current burst."""

    def __init__(self):
        self.lock = threading.Lock()
        self.depth, self.current, self.warned = 0, "", False
        self.started = 0.0  # the first compilation of this process
        self.stop: threading.Event | None = None

    def on_start(self, disp):
        name = _fast_name(disp)
        if name is None:
            return
        with self.lock:
            self.depth += 1
            self.current = name
            if self.depth > 1:
                return
            if not self.warned:
                self.warned, self.started = True, time.monotonic()
                log.warning("compiling the fast path: once per machine and eelsim version, ≈30–60 s on 2 cores; the "
                            "machine code is cached in %s for later runs", compat.cache_directory(disp) or
                            "numba's cache directory")
            self.stop = threading.Event()
            threading.Thread(target=self._beat, args=(self.stop,), name="eelsim-compile-notice", daemon=True).start()

    def on_end(self, disp):
        if _fast_name(disp) is None:
            return
        with self.lock:
            self.depth -= 1
            if self.depth == 0 and self.stop is not None:
                self.stop.set()
                self.stop = None

    def _beat(self, stop):
        # on a schedule from the burst's start, woken a little early: a compiling thread holds the GIL
        # for up to ≈0.5 s at a time
        start, k = time.monotonic(), 1
        while not stop.wait(max(0.0, start + k * EVERY - _EARLY - time.monotonic())):
            with self.lock:
                current = self.current
            log.info("still compiling the fast path: %.0f s so far (now %s)", time.monotonic() - self.started, current)
            k += 1


_PROGRESS = _Progress()


def install() -> None:
    """Listen to numba's compile events for the rest of the process (once; idempotent)."""
    if not getattr(install, "done", False):
        compat.register_compile_listener(_PROGRESS.on_start, _PROGRESS.on_end)
        install.done = True
