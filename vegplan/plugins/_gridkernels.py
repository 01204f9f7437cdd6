"""Compiled building blocks shared by the grid planners (numba, cached on disk).

The grid planners (A*, D* Lite) share three kernels, as networkx's searches share one Dijkstra:

- :func:`move` (with :func:`cell_sides`): the 8 moves out of a cell priced by the shared cost model
  (``vegplan.costs``): a move costs ``step * res * (m(a) + m(b)) / 2`` and is refused (``inf``)
  for a lethal end or a diagonal that cuts a lethal corner. A* and D* Lite's search from scratch
  relax the moves in its order (``MOVE_DR``, ``MOVE_DC``); :func:`neighbours` lists the passable
  ones for D* Lite's repairs and path extraction, in an order of its own (``NB_ORDER``).
- a binary min-heap with lazy deletion (:func:`lazy_push`, :func:`lazy_pop`,
  :func:`lazy_sift_down`): a cell may sit in it more than once, and a stale entry is skipped when
  it comes up. A* keys it on one number and leaves ties to the heap's order; D* Lite's search from
  scratch on two, ties going to the smaller cell.
- an indexed binary min-heap of cells with a two-part key (:func:`push`, :func:`pop`,
  :func:`remove`, :func:`rekey`), for D* Lite's repairs.

Indexed heap layout: slot ``i < size`` holds cell ``hc[i]`` with key ``(hk1[i], hk2[i])``;
``pos[cell]`` is the cell's slot, ``-1`` when not in the heap. Keys compare lexicographically
``(k1, k2, cell)``, a total order, so searches are deterministic.

Lazy heap layout: entry ``i < size`` is cell ``lc[i]`` with key ``lk[i]``, or with ``ties`` the key
``(lk[2 i], lk[2 i + 1])`` (side by side, for cache locality). The numpy
oracles of these kernels are in ``tests/oracles/``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

INF = math.inf
SQRT2 = math.sqrt(2.0)
# 8-neighbourhood, in a fixed order (deterministic expansion)
DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
# the moves of move_costs(), in its order: north, south, west, east (rows along y), then the
# diagonals north-west, north-east, south-west, south-east
MOVE_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
MOVE_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
# the order in which neighbours() lists the moves (indices into MOVE_DR / MOVE_DC): each side,
# then the diagonals it flanks
NB_ORDER = np.array([0, 4, 5, 1, 6, 7, 2, 3], dtype=np.int64)


@njit(cache=True, inline="always")
def _before(a1: float, a2: float, ac: int, b1: float, b2: float, bc: int) -> bool:
    if a1 != b1:
        return a1 < b1
    if a2 != b2:
        return a2 < b2
    return ac < bc


@njit(cache=True, inline="always")
def _put(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, i: int, c: int, k1: float, k2: float) -> None:
    """Place cell ``c`` with key ``(k1, k2)`` in slot ``i``."""
    hc[i] = c
    hk1[i] = k1
    hk2[i] = k2
    pos[c] = i


@njit(cache=True)
def _sift_up(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, i: int, c: int, k1: float, k2: float) -> int:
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
def _sift_down(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, i: int, size: int, c: int,
               k1: float, k2: float) -> None:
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
def push(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, size: int, cell: int, k1: float, k2: float) -> int:
    """Insert ``cell`` with key ``(k1, k2)``; returns the new size."""
    _sift_up(hc, hk1, hk2, pos, size, cell, k1, k2)
    return size + 1


@njit(cache=True)
def pop(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, size: int) -> tuple[int, int]:
    """Remove the minimum; returns ``(cell, new_size)``."""
    top = hc[0]
    pos[top] = -2
    size -= 1
    if size > 0:
        _sift_down(hc, hk1, hk2, pos, 0, size, hc[size], hk1[size], hk2[size])
    return top, size


@njit(cache=True)
def remove(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, size: int, cell: int) -> int:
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
def rekey(hc: np.ndarray, hk1: np.ndarray, hk2: np.ndarray, pos: np.ndarray, size: int, cell: int, k1: float,
          k2: float) -> None:
    """Give ``cell`` (in the heap) the key ``(k1, k2)`` and restore heap order."""
    i = pos[cell]
    if _before(k1, k2, cell, hk1[i], hk2[i], cell):  # the key fell: it can only move up
        _sift_up(hc, hk1, hk2, pos, i, cell, k1, k2)
    else:
        _sift_down(hc, hk1, hk2, pos, i, size, cell, k1, k2)


@njit(cache=True, inline="always")
def cell_sides(m: np.ndarray, r: int, c: int) -> tuple[float, float, float, float, float]:
    """Multipliers ``(m(r, c), north, south, west, east)`` of cell ``(r, c)`` and its four side
    neighbours (rows along y: north is row ``r - 1``), ``inf`` off the grid."""
    nrows, ncols = m.shape
    return (m[r, c], m[r - 1, c] if r > 0 else INF, m[r + 1, c] if r + 1 < nrows else INF,
            m[r, c - 1] if c > 0 else INF, m[r, c + 1] if c + 1 < ncols else INF)


@njit(cache=True, inline="always")
def _diagonal(m: np.ndarray, r: int, c: int, ma: float, ms1: float, ms2: float, diag: float) -> float:
    """Cost of the diagonal move to ``(r, c)`` whose two side cells have multipliers ``ms1`` and
    ``ms2``: ``inf`` when either is lethal (no corner cutting) or the target is."""
    if ms1 == INF or ms2 == INF:
        return INF
    mt = m[r, c]  # on the grid: both side cells are
    return INF if mt == INF else diag * (ma + mt)


@njit(cache=True, inline="always")
def move(m: np.ndarray, cell: int, r: int, c: int, k: int, sides: tuple[float, float, float, float, float],
         half: float, diag: float) -> tuple[float, int, int, int]:
    """Move ``k`` (0..7, the order of ``MOVE_DR``/``MOVE_DC``) out of ``cell``, priced by the shared
    cost model: ``(cost, target, target row, target column)``.

    The cost is ``half * (m(a) + m(b))`` for a side move, ``diag * (m(a) + m(b))`` for a diagonal,
    and ``inf`` for a move off the grid, onto a lethal cell or cutting a lethal corner (the target
    is then meaningless).

    Parameters
    ----------
    m : numpy.ndarray
        ``(rows, cols)`` time multipliers, ``inf`` lethal.
    cell, r, c : int
        The cell: its flat index, row and column; on the grid and passable.
    k : int
        The move.
    sides : tuple
        ``cell_sides(m, r, c)`` of the cell, read once for its 8 moves.
    half, diag : float
        ``res / 2`` and ``sqrt(2) res / 2`` (m).
    """
    ncols = m.shape[1]
    ma, mn, ms, mw, me = sides
    if k == 0:
        return (INF if mn == INF else half * (ma + mn)), cell - ncols, r - 1, c
    if k == 1:
        return (INF if ms == INF else half * (ma + ms)), cell + ncols, r + 1, c
    if k == 2:
        return (INF if mw == INF else half * (ma + mw)), cell - 1, r, c - 1
    if k == 3:
        return (INF if me == INF else half * (ma + me)), cell + 1, r, c + 1
    if k == 4:
        return _diagonal(m, r - 1, c - 1, ma, mn, mw, diag), cell - ncols - 1, r - 1, c - 1
    if k == 5:
        return _diagonal(m, r - 1, c + 1, ma, mn, me, diag), cell - ncols + 1, r - 1, c + 1
    if k == 6:
        return _diagonal(m, r + 1, c - 1, ma, ms, mw, diag), cell + ncols - 1, r + 1, c - 1
    return _diagonal(m, r + 1, c + 1, ma, ms, me, diag), cell + ncols + 1, r + 1, c + 1


@njit(cache=True, inline="always")
def neighbours(m: np.ndarray, cell: int, ncols: int, res: float, nb_c: np.ndarray, nb_w: np.ndarray) -> int:
    """Fill ``nb_c``/``nb_w`` with the passable 8-neighbours of ``cell`` and the costs of the moves
    to them (symmetric, no corner cutting, priced by :func:`move`), in the order of
    ``NB_ORDER``; returns how many there are."""
    r = cell // ncols
    c = cell - r * ncols
    if m[r, c] == INF:
        return 0
    half = 0.5 * res
    diag = SQRT2 * half
    sides = cell_sides(m, r, c)
    n = 0
    for j in range(8):
        w, v, _, _ = move(m, cell, r, c, NB_ORDER[j], sides, half, diag)
        if w != INF:
            nb_c[n] = v
            nb_w[n] = w
            n += 1
    return n


@njit(cache=True, inline="always")
def _lazy_before(lk: np.ndarray, lc: np.ndarray, i: int, k1: float, k2: float, c: int, ties: bool) -> Any:
    """Whether entry ``i`` of a lazy heap goes before the key ``(k1, k2, c)``: on ``k1`` alone
    (ties: no), or with ``ties`` lexicographically on ``(k1, k2, cell)``."""
    if not ties:
        return lk[i] < k1
    return _before(lk[2 * i], lk[2 * i + 1], lc[i], k1, k2, c)


@njit(cache=True, inline="always")
def _lazy_entries_before(lk: np.ndarray, lc: np.ndarray, i: int, j: int, ties: bool) -> Any:
    """Whether entry ``i`` of a lazy heap goes before entry ``j`` (see :func:`_lazy_before`)."""
    if not ties:
        return lk[i] < lk[j]
    return _before(lk[2 * i], lk[2 * i + 1], lc[i], lk[2 * j], lk[2 * j + 1], lc[j])


@njit(cache=True, inline="always")
def _lazy_key_before(lk: np.ndarray, lc: np.ndarray, i: int, k1: float, k2: float, c: int, ties: bool) -> Any:
    """Whether the key ``(k1, k2, c)`` goes before entry ``i`` (see :func:`_lazy_before`)."""
    if not ties:
        return k1 < lk[i]
    return _before(k1, k2, c, lk[2 * i], lk[2 * i + 1], lc[i])


@njit(cache=True, inline="always")
def lazy_key(lk: np.ndarray, i: int, ties: bool) -> tuple[float, float]:
    """The key ``(k1, k2)`` of entry ``i`` of a lazy heap (``k2`` 0 without ``ties``)."""
    if not ties:
        return lk[i], 0.0
    return lk[2 * i], lk[2 * i + 1]


@njit(cache=True, inline="always")
def lazy_set(lk: np.ndarray, lc: np.ndarray, i: int, c: int, k1: float, k2: float, ties: bool) -> None:
    """Write the entry ``(c, k1, k2)`` into slot ``i`` of a lazy heap."""
    lc[i] = c
    if not ties:
        lk[i] = k1
    else:
        lk[2 * i] = k1
        lk[2 * i + 1] = k2


@njit(cache=True, inline="always")
def _lazy_move(lk: np.ndarray, lc: np.ndarray, i: int, j: int, ties: bool) -> None:
    """Copy entry ``j`` into slot ``i``."""
    k1, k2 = lazy_key(lk, j, ties)
    lazy_set(lk, lc, i, lc[j], k1, k2, ties)


@njit(cache=True, inline="always")
def lazy_sift_down(lk: np.ndarray, lc: np.ndarray, i: int, size: int, c: int, k1: float, k2: float, ties: bool) -> None:
    """Place the entry ``(c, k1, k2)`` at slot ``i`` or below, restoring heap order under it."""
    while True:
        j = 2 * i + 1
        if j >= size:
            break
        if j + 1 < size and _lazy_entries_before(lk, lc, j + 1, j, ties):
            j += 1
        if _lazy_before(lk, lc, j, k1, k2, c, ties):
            _lazy_move(lk, lc, i, j, ties)
            i = j
        else:
            break
    lazy_set(lk, lc, i, c, k1, k2, ties)


@njit(cache=True, inline="always")
def lazy_push(lk: np.ndarray, lc: np.ndarray, size: int, c: int, k1: float, k2: float, ties: bool) -> int:
    """Push cell ``c`` with key ``k1`` (and ``k2`` with ``ties``) onto a lazy heap; returns the new
    size (the caller keeps ``size < lc.size``)."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if _lazy_key_before(lk, lc, p, k1, k2, c, ties):
            _lazy_move(lk, lc, i, p, ties)
            i = p
        else:
            break
    lazy_set(lk, lc, i, c, k1, k2, ties)
    return size + 1


@njit(cache=True, inline="always")
def lazy_pop(lk: np.ndarray, lc: np.ndarray, size: int, ties: bool) -> int:
    """Drop the minimum of a lazy heap (``lc[0]``, read it first); returns the new size."""
    size -= 1
    if size > 0:
        k1, k2 = lazy_key(lk, size, ties)
        lazy_sift_down(lk, lc, 0, size, lc[size], k1, k2, ties)
    return size


@njit(cache=True, inline="always")
def octile(r0: int, c0: int, r1: int, c1: int, res: float) -> float:
    """Octile distance (m) between two cells: admissible since every multiplier is >= 1."""
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    if dr > dc:
        return res * (dr + (SQRT2 - 1.0) * dc)
    return res * (dc + (SQRT2 - 1.0) * dr)
