"""A least-recently-used cache bounded by the bytes it holds, safe to share between threads.

Per-size scratch data (backgrounds resized to an output size, pixel-coordinate
grids) is worth keeping, but a stream of frames of ever new sizes must not grow
memory without bound: the oldest entries go once max_bytes is exceeded.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Callable, Hashable

import numpy as np


def nbytes_of(value: Any) -> int:
    """Bytes held by an array or a tuple / list of arrays (other objects count 0)."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, (tuple, list)):
        return sum(nbytes_of(v) for v in value)
    return 0


class SizeBoundedLRU:
    """get_or_create(key, factory): cached value, or factory() stored; evicts the least recently used."""

    def __init__(self, max_bytes: int, max_entries: int = 64):
        if max_bytes <= 0 or max_entries <= 0:
            raise ValueError("max_bytes and max_entries must be > 0")
        self.max_bytes, self.max_entries = int(max_bytes), int(max_entries)
        self._items: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    @property
    def nbytes(self) -> int:
        return self._bytes

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._bytes = 0

    def get_or_create(self, key: Hashable, factory: Callable[[], Any]) -> Any:
        with self._lock:
            hit = self._items.get(key)
            if hit is not None:
                self._items.move_to_end(key)
                return hit[0]
        value = factory()  # outside the lock: may be slow; a racing thread may build it twice
        size = nbytes_of(value)
        with self._lock:
            if key in self._items:
                return self._items[key][0]
            self._items[key] = (value, size)
            self._bytes += size
            while len(self._items) > 1 and (self._bytes > self.max_bytes or len(self._items) > self.max_entries):
                _, (_, old) = self._items.popitem(last=False)
                self._bytes -= old
            return value
