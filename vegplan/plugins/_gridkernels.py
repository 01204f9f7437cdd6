"""Compiled building blocks shared by the grid planners (numba, cached on disk).

An indexed binary min-heap of cells with a two-part key, and the 8-neighbourhood of a cell priced
by the shared cost model (``vegplan.costs``): a move costs ``step * res * (m(a) + m(b)) / 2`` and
is left out for a lethal end or a diagonal that cuts a lethal corner.

Heap layout: slot ``i < size`` holds cell ``hc[i]`` with key ``(hk1[i], hk2[i])`` (keys live in the
slots, next to each other, for cache locality); ``pos[cell]`` is the cell's slot, ``-1`` when not
in the heap. Keys compare lexicographically ``(k1, k2, cell)``, a total order, so searches are
deterministic.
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
def _before(a1, a2, ac, b1, b2, bc):
    if a1 != b1:
        return a1 < b1
    if a2 != b2:
        return a2 < b2
    return ac < bc


@njit(cache=True, inline="always")
def _put(hc, hk1, hk2, pos, i, c, k1, k2):
    """Place cell ``c`` with key ``(k1, k2)`` in slot ``i``."""
    hc[i] = c
    hk1[i] = k1
    hk2[i] = k2
    pos[c] = i


@njit(cache=True)
def _sift_up(hc, hk1, hk2, pos, i, c, k1, k2):
    while i > 0:
        p = (i - 1) >> 1
        if _before(k1, k2, c, hk1[p], hk2[p], hc[p]):
            _put(hc, hk1, hk2, pos, i, hc[p], hk1[p], hk2[p])
            i = p
        else:
            break
    _put(hc, hk1, hk2, pos, i, c, k1, k2)
    return i


@njit(cache=True)
def _sift_down(hc, hk1, hk2, pos, i, size, c, k1, k2):
    while True:
        j = 2 * i + 1
        if j >= size:
            break
        if j + 1 < size and _before(hk1[j + 1], hk2[j + 1], hc[j + 1], hk1[j], hk2[j], hc[j]):
            j += 1
        if _before(hk1[j], hk2[j], hc[j], k1, k2, c):
            _put(hc, hk1, hk2, pos, i, hc[j], hk1[j], hk2[j])
            i = j
        else:
            break
    _put(hc, hk1, hk2, pos, i, c, k1, k2)


@njit(cache=True)
def push(hc, hk1, hk2, pos, size, cell, k1, k2):
    """Insert ``cell`` with key ``(k1, k2)``; returns the new size."""
    _sift_up(hc, hk1, hk2, pos, size, cell, k1, k2)
    return size + 1


@njit(cache=True)
def pop(hc, hk1, hk2, pos, size):
    """Remove the minimum; returns ``(cell, new_size)``."""
    top = hc[0]
    pos[top] = -2
    size -= 1
    if size > 0:
        _sift_down(hc, hk1, hk2, pos, 0, size, hc[size], hk1[size], hk2[size])
    return top, size


@njit(cache=True)
def remove(hc, hk1, hk2, pos, size, cell):
    """Remove ``cell`` (which must be in the heap); returns the new size."""
    i = pos[cell]
    pos[cell] = -2
    size -= 1
    if i == size:
        return size
    c, k1, k2 = hc[size], hk1[size], hk2[size]
    i = _sift_up(hc, hk1, hk2, pos, i, c, k1, k2)
    _sift_down(hc, hk1, hk2, pos, i, size, c, k1, k2)
    return size


@njit(cache=True)
def rekey(hc, hk1, hk2, pos, size, cell, k1, k2):
    """Give ``cell`` (in the heap) the key ``(k1, k2)`` and restore heap order."""
    i = pos[cell]
    if _before(k1, k2, cell, hk1[i], hk2[i], cell):  # the key fell: it can only move up
        _sift_up(hc, hk1, hk2, pos, i, cell, k1, k2)
    else:
        _sift_down(hc, hk1, hk2, pos, i, size, cell, k1, k2)


@njit(cache=True, inline="always")
def neighbours(m, cell, ncols, res, nb_c, nb_w):
    """Fill ``nb_c``/``nb_w`` with the passable 8-neighbours of ``cell`` and the costs of the moves
    to them (symmetric, no corner cutting); returns how many there are."""
    nrows = m.shape[0]
    r = cell // ncols
    c = cell - r * ncols
    ma = m[r, c]
    if ma == INF:
        return 0
    half = 0.5 * res
    diag = SQRT2 * half
    mn = m[r - 1, c] if r > 0 else INF
    ms = m[r + 1, c] if r + 1 < nrows else INF
    mw = m[r, c - 1] if c > 0 else INF
    me = m[r, c + 1] if c + 1 < ncols else INF
    n = 0
    if mn != INF:
        nb_c[n] = cell - ncols
        nb_w[n] = half * (ma + mn)
        n += 1
        if mw != INF and m[r - 1, c - 1] != INF:
            nb_c[n] = cell - ncols - 1
            nb_w[n] = diag * (ma + m[r - 1, c - 1])
            n += 1
        if me != INF and m[r - 1, c + 1] != INF:
            nb_c[n] = cell - ncols + 1
            nb_w[n] = diag * (ma + m[r - 1, c + 1])
            n += 1
    if ms != INF:
        nb_c[n] = cell + ncols
        nb_w[n] = half * (ma + ms)
        n += 1
        if mw != INF and m[r + 1, c - 1] != INF:
            nb_c[n] = cell + ncols - 1
            nb_w[n] = diag * (ma + m[r + 1, c - 1])
            n += 1
        if me != INF and m[r + 1, c + 1] != INF:
            nb_c[n] = cell + ncols + 1
            nb_w[n] = diag * (ma + m[r + 1, c + 1])
            n += 1
    if mw != INF:
        nb_c[n] = cell - 1
        nb_w[n] = half * (ma + mw)
        n += 1
    if me != INF:
        nb_c[n] = cell + 1
        nb_w[n] = half * (ma + me)
        n += 1
    return n


@njit(cache=True, inline="always")
def octile(r0, c0, r1, c1, res):
    """Octile distance (m) between two cells: admissible since every multiplier is >= 1."""
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    if dr > dc:
        return res * (dr + (SQRT2 - 1.0) * dc)
    return res * (dc + (SQRT2 - 1.0) * dr)
