"""Reused memory for the output of long swims.

A 20 s swim at dt = 1 ms records ≈100 MB. Fresh memory costs the kernel a page fault and a
zero-fill per page on first write (≈20–40 ms here, a third of the swim), so the fast path carves
each run's output arrays out of one buffer and, once every array of that run has been garbage
collected, keeps the buffer for the next run (at most :data:`KEEP_BYTES` held while unused). A
process that keeps simulating — a sweep, a benchmark — then writes into memory it already has.

Correctness rests on numpy's base chain: every output array is a view of one per-run ``owner``
array whose base is a memoryview of the pooled buffer, so the owner (and its finaliser, which
returns the buffer) lives exactly as long as any output array.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

__all__ = ["carve", "KEEP_BYTES", "release"]

KEEP_BYTES = 256 << 20  # unused buffers kept for reuse, in all
_FREE: list[np.ndarray] = []  # unused buffers (uint8), smallest first
_RETURNED: list[np.ndarray] = []  # given back by finalisers, not yet sorted into _FREE
_LOCK = threading.Lock()


def _give_back(buf: np.ndarray) -> None:
    # a finaliser may run inside any allocation, the pool's own included: take no lock, allocate
    # nothing (list.append is atomic); _take sorts the returned buffers in under the lock
    _RETURNED.append(buf)


def _take(nbytes: int) -> tuple[np.ndarray, bool]:
    """(buffer of ≥ nbytes bytes and at most twice that, reused?)."""
    with _LOCK:
        while _RETURNED:
            _FREE.append(_RETURNED.pop())
        _FREE.sort(key=lambda b: b.nbytes)
        total = sum(b.nbytes for b in _FREE)
        while _FREE and total > KEEP_BYTES:  # keep the largest that fit the budget
            total -= _FREE.pop(0).nbytes
        for i, b in enumerate(_FREE):
            if nbytes <= b.nbytes <= 2 * nbytes:  # a small run must not pin a large buffer
                return _FREE.pop(i), True
    return np.empty(max(nbytes, 8), dtype=np.uint8), False


def release() -> None:
    """Drop every buffer kept for reuse (the memory goes back to the allocator)."""
    with _LOCK:
        _RETURNED.clear()
        _FREE.clear()


def carve(specs) -> tuple[list[np.ndarray], bool]:
    """Arrays of the given ``specs`` [(shape, dtype)] as views of one reused buffer, and whether the
    buffer was reused (so its pages are already mapped)."""
    sizes = [int(np.prod(shape)) * np.dtype(dt).itemsize for shape, dt in specs]
    offsets = np.cumsum([0] + [-(-s // 64) * 64 for s in sizes])  # 64-byte aligned fields
    buf, reused = _take(int(offsets[-1]))
    owner = np.frombuffer(memoryview(buf), dtype=np.uint8, count=int(offsets[-1]) or 1)
    weakref.finalize(owner, _give_back, buf)
    out = [owner[o:o + s].view(dt).reshape(shape) for (shape, dt), o, s in zip(specs, offsets[:-1], sizes, strict=True)]
    return out, reused
