"""Data derived from a frozen object and kept beside it, not in it.

A model is frozen; the layers above derive data from it (the fast path's packed arrays, a sweep's
workspace search, whether a warning was given) and keep it for the next call. Each layer keeps its
own :class:`PerObject` map, so the model carries no other layer's state and pickles as it is.
"""

from __future__ import annotations

import weakref

__all__ = ["PerObject"]


class PerObject:
    """A map ``object → value`` by identity (the objects need not be hashable: a model holds arrays);
    an entry goes when its object is garbage collected (a ``weakref.finalize`` removes it before the
    object's id can be reused)."""

    __slots__ = ("_items", "__weakref__")

    def __init__(self):
        self._items: dict[int, object] = {}

    def get(self, obj, default=None):
        return self._items.get(id(obj), default)

    def __contains__(self, obj) -> bool:
        return id(obj) in self._items

    def __setitem__(self, obj, value) -> None:
        key = id(obj)
        if key not in self._items:
            weakref.finalize(obj, self._items.pop, key, None)
        self._items[key] = value

    def __len__(self) -> int:
        return len(self._items)
