"""The cost model's line integral in numpy: the oracle of ``vegplan._costkernels``.

This was ``GridCostField.segment_cost`` before the compiled kernel became the one implementation.
It finds every crossing of the segment with a grid line at once, sorts them, and prices the piece
between two crossings by the cell under its midpoint.
"""

from __future__ import annotations

import math

import numpy as np

_T_EPS = 1e-9  # crossings closer than this (a fraction of the segment) are one


def _lethal(m: np.ndarray, r: int, c: int) -> bool:
    return not (0 <= r < m.shape[0] and 0 <= c < m.shape[1]) or m[r, c] == math.inf


def _crossings(a: float, b: float, d: float) -> np.ndarray:
    """Segment parameters ``t`` at which a coordinate going from ``a`` to ``b`` crosses a grid line."""
    if d == 0.0:
        return np.empty(0)
    k = np.arange(math.floor(min(a, b)) + 1, math.ceil(max(a, b)))
    return (k - a) / d


def _piece(m: np.ndarray, um: float, vm: float, du: float, dv: float) -> float:
    """Multiplier of the piece whose midpoint is ``(um, vm)`` (cells): the worse side of an edge
    it runs along; ``inf`` off the grid."""
    rows, cols = m.shape
    c, r = int(math.floor(um)), int(math.floor(vm))
    if not (0 <= r < rows and 0 <= c < cols):
        return math.inf
    mm = m[r, c]
    if dv == 0.0 and abs(vm - round(vm)) < 1e-12:
        r2 = int(round(vm)) - 1
        mm = max(mm, m[r2, c]) if 0 <= r2 < rows else math.inf
    if du == 0.0 and abs(um - round(um)) < 1e-12:
        c2 = int(round(um)) - 1
        mm = max(mm, m[r, c2]) if 0 <= c2 < cols else math.inf
    return float(mm)


def _corner_blocked(m: np.ndarray, col_t: np.ndarray, row_t: np.ndarray, u0: float, v0: float, du: float,
                    dv: float) -> bool:
    """Whether the segment passes through a cell corner with a lethal cell at it."""
    if not (col_t.size and row_t.size):
        return False
    d = np.abs(col_t[:, None] - row_t[None, :])
    for i in np.nonzero(d <= _T_EPS)[0]:
        tc = col_t[i]
        if tc <= _T_EPS or tc >= 1.0 - _T_EPS:
            continue
        kc = int(round(u0 + tc * du))
        kr = int(round(v0 + tc * dv))
        if any(_lethal(m, rr, cc) for rr in (kr - 1, kr) for cc in (kc - 1, kc)):
            return True
    return False


def segment_cost(m: np.ndarray, res: float, origin: tuple[float, float], p, q) -> float:
    """Line integral of the multipliers ``m`` (rows along y; cell side ``res`` m, grid origin
    ``origin`` m) along the segment ``p -> q`` (m), in seconds at 1 m/s."""
    ox, oy = origin
    u0, v0 = (p[0] - ox) / res, (p[1] - oy) / res
    u1, v1 = (q[0] - ox) / res, (q[1] - oy) / res
    du, dv = u1 - u0, v1 - v0
    length = math.hypot(q[0] - p[0], q[1] - p[1])
    if length == 0.0:
        return math.inf if _lethal(m, int(math.floor(v0)), int(math.floor(u0))) else 0.0
    col_t, row_t = _crossings(u0, u1, du), _crossings(v0, v1, dv)
    t = np.unique(np.concatenate([np.array([0.0, 1.0]), col_t, row_t]))
    t = t[(t >= 0.0) & (t <= 1.0)]
    t = t[np.concatenate([[True], np.diff(t) > _T_EPS])]
    t[-1] = 1.0
    total = 0.0
    for a, b in zip(t[:-1], t[1:]):
        tm = 0.5 * (a + b)
        mm = _piece(m, u0 + tm * du, v0 + tm * dv, du, dv)
        if mm == math.inf:
            return math.inf
        total += (b - a) * length * mm
    return math.inf if _corner_blocked(m, col_t, row_t, u0, v0, du, dv) else float(total)


def path_cost(m: np.ndarray, res: float, origin: tuple[float, float], path) -> float:
    """Sum of :func:`segment_cost` over a polyline ``(N, 2)``; ``inf`` for an empty one."""
    pts = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return math.inf
    if len(pts) == 1:
        return segment_cost(m, res, origin, pts[0], pts[0])
    total = 0.0
    for p, q in zip(pts[:-1], pts[1:]):
        total += segment_cost(m, res, origin, p, q)
        if total == math.inf:
            break
    return total
