"""Compiled building blocks shared by the grid planners (numba, cached on disk).

An indexed binary min-heap over cell indices with a two-part key stored per cell, and the edge
cost of the shared cost model (``vegplan.costs``): ``step * res * (m(a) + m(b)) / 2``, infinite
for a lethal end or a diagonal that cuts a lethal corner.

Heap layout: ``heap[0:size]`` holds cell indices; ``pos[cell]`` is the cell's slot, ``-1`` when
not in the heap. Keys are compared lexicographically ``(k1, k2, cell)``, a total order, so
searches are deterministic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

INF = math.inf
SQRT2 = math.sqrt(2.0)
# 8-neighbourhood, in a fixed order (deterministic expansion)
DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)


@njit(cache=True, inline="always")
def less(k1, k2, a, b):
    if k1[a] != k1[b]:
        return k1[a] < k1[b]
    if k2[a] != k2[b]:
        return k2[a] < k2[b]
    return a < b


@njit(cache=True)
def sift_up(heap, pos, k1, k2, i):
    x = heap[i]
    while i > 0:
        p = (i - 1) >> 1
        y = heap[p]
        if less(k1, k2, x, y):
            heap[i] = y
            pos[y] = i
            i = p
        else:
            break
    heap[i] = x
    pos[x] = i


@njit(cache=True)
def sift_down(heap, pos, k1, k2, i, size):
    x = heap[i]
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and less(k1, k2, heap[c + 1], heap[c]):
            c += 1
        y = heap[c]
        if less(k1, k2, y, x):
            heap[i] = y
            pos[y] = i
            i = c
        else:
            break
    heap[i] = x
    pos[x] = i


@njit(cache=True)
def push(heap, pos, k1, k2, size, cell):
    """Insert ``cell`` (keys already in ``k1``/``k2``); returns the new size."""
    heap[size] = cell
    pos[cell] = size
    sift_up(heap, pos, k1, k2, size)
    return size + 1


@njit(cache=True)
def pop(heap, pos, k1, k2, size):
    """Remove and return the minimum; returns ``(cell, new_size)``."""
    top = heap[0]
    pos[top] = -1
    size -= 1
    if size > 0:
        last = heap[size]
        heap[0] = last
        pos[last] = 0
        sift_down(heap, pos, k1, k2, 0, size)
    return top, size


@njit(cache=True)
def remove(heap, pos, k1, k2, size, cell):
    """Remove ``cell`` from the heap; returns the new size."""
    i = pos[cell]
    pos[cell] = -1
    size -= 1
    if i == size:
        return size
    last = heap[size]
    heap[i] = last
    pos[last] = i
    sift_up(heap, pos, k1, k2, i)
    sift_down(heap, pos, k1, k2, pos[last], size)
    return size


@njit(cache=True)
def update(heap, pos, k1, k2, size, cell):
    """Restore heap order after the keys of ``cell`` (in the heap) changed."""
    i = pos[cell]
    sift_up(heap, pos, k1, k2, i)
    sift_down(heap, pos, k1, k2, pos[cell], size)


@njit(cache=True, inline="always")
def edge_cost(m, nrows, ncols, r, c, k, res):
    """Cost of the move from ``(r, c)`` in direction ``k`` (0..7); ``inf`` if impassable."""
    dr = DR[k]
    dc = DC[k]
    r2 = r + dr
    c2 = c + dc
    if r2 < 0 or r2 >= nrows or c2 < 0 or c2 >= ncols:
        return INF
    ma = m[r, c]
    mb = m[r2, c2]
    if ma == INF or mb == INF:
        return INF
    if dr != 0 and dc != 0:
        if m[r, c2] == INF or m[r2, c] == INF:
            return INF
        return SQRT2 * res * (ma + mb) / 2.0
    return res * (ma + mb) / 2.0


@njit(cache=True, inline="always")
def octile(r0, c0, r1, c1, res):
    """Octile distance (m) between two cells: admissible since every multiplier is >= 1."""
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    if dr > dc:
        return res * (dr + (SQRT2 - 1.0) * dc)
    return res * (dc + (SQRT2 - 1.0) * dr)
