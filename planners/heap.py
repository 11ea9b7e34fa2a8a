"""The binary min-heap every search's frontier is, compiled with numba.

The heap is an array of entry ids; each entry's sort key is its row of a
2-D float64 array ``key``, and rows compare lexicographically: the first
column first, then the second where the first ties, and so on. A search
numbers its entries itself and writes each one's key once (A*: f, then the
later time step, a random tie-breaker, the cell; prioritised planning: the
rank alone), so every frontier of the planners is this one heap, and the
order is the caller's to state in its columns. Integers up to 2**53 are
exact in the columns.

>>> import numpy as np
>>> key = np.array([[2.0, 1.0], [1.0, 5.0], [2.0, 0.0]])  # entry 1 first, then 2, then 0
>>> heap, size = np.empty(3, np.int64), 0
>>> for e in range(3):
...     size = push(heap, size, e, key)
>>> out = []
>>> while size:
...     out.append(int(pop(heap, size, key)))
...     size -= 1
>>> out
[1, 2, 0]
"""

from __future__ import annotations

import numba

from fleet.planners import kernel_cache

__all__ = ["pop", "push"]


@numba.njit(cache=True)
def _before(a, b, key):
    """Entry ``a`` comes out before entry ``b``: its row of ``key`` is less."""
    for c in range(key.shape[1]):
        x, y = key[a, c], key[b, c]
        if x != y:
            return x < y
    return False


@numba.njit(cache=True)
def push(heap, size, e, key):
    """Add entry ``e`` to the heap of ``size`` entries; returns the new size."""
    i = size
    heap[i] = e
    while i > 0:
        p = (i - 1) >> 1
        if not _before(heap[i], heap[p], key):
            break
        heap[i], heap[p] = heap[p], heap[i]
        i = p
    return size + 1


@numba.njit(cache=True)
def pop(heap, size, key):
    """Remove the first entry of the heap of ``size`` entries and return it
    (the heap then has ``size - 1``: the caller keeps the count)."""
    top = heap[0]
    size -= 1
    heap[0] = heap[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and _before(heap[c + 1], heap[c], key):
            c += 1
        if not _before(heap[c], heap[i], key):
            break
        heap[i], heap[c] = heap[c], heap[i]
        i = c
    return top


kernel_cache.refresh(__name__, globals(), [])
