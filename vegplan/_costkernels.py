"""The line integral of the cost model, compiled (numba, cached on disk): the one implementation.

:func:`segment_integral` is the integral of the time multiplier along a straight segment: the
cells crossed in order, each for its length inside it; the worse side of a cell edge the segment
runs along; infinite when a lethal cell sits at a corner the segment passes through, or when the
segment leaves the grid. :meth:`vegplan.costs.GridCostField.segment_cost` and ``path_cost`` call
it, and so do the OMPL planner's motion costs and validity checks (``vegplan.plugins.ompl_rrtstar``),
so that every planner's cost is the same number. Its independent numpy oracle is
``tests/oracles/segment.py``.

numba is imported with this module, which the cost model imports only when a segment is priced.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

INF = math.inf
_T_EPS = 1e-9


@njit(cache=True, inline="always")
def _lethal(m: np.ndarray, r: int, c: int) -> Any:
    nr, nc = m.shape
    return r < 0 or r >= nr or c < 0 or c >= nc or m[r, c] == INF


@njit(cache=True, inline="always")
def _first_line(u0: float, du: float) -> tuple[float, float, float]:
    """The first grid line ``k`` a coordinate starting at ``u0`` crosses moving by ``du``, the
    step to the next one, and the segment parameter ``t`` of the crossing (``inf`` if none)."""
    if du > 0.0:
        k = math.floor(u0) + 1.0
        return k, 1.0, (k - u0) / du
    if du < 0.0:
        k = math.ceil(u0) - 1.0
        return k, -1.0, (k - u0) / du
    return 0.0, 0.0, INF


@njit(cache=True)
def segment_integral(m: np.ndarray, res: float, ox: float, oy: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """Cost (s at 1 m/s) of the straight motion (x0, y0) -> (x1, y1) in metres over the time
    multipliers ``m`` (rows along y) of a grid with cell side ``res`` and origin ``(ox, oy)``."""
    nr, nc = m.shape
    u0 = (x0 - ox) / res
    v0 = (y0 - oy) / res
    u1 = (x1 - ox) / res
    v1 = (y1 - oy) / res
    du = u1 - u0
    dv = v1 - v0
    length = math.hypot(x1 - x0, y1 - y0)
    if length == 0.0:
        r = int(math.floor(v0))
        c = int(math.floor(u0))
        return INF if _lethal(m, r, c) else 0.0
    # next column / row line crossings, walked in order of t
    kc, sc, tc = _first_line(u0, du)
    kr, sr, tr = _first_line(v0, dv)
    total = 0.0
    t_prev = 0.0
    while True:
        t_next = min(tc, tr, 1.0)
        if t_next - t_prev > _T_EPS:
            tm = 0.5 * (t_prev + t_next)
            um = u0 + tm * du
            vm = v0 + tm * dv
            c = int(math.floor(um))
            r = int(math.floor(vm))
            if r < 0 or r >= nr or c < 0 or c >= nc:
                return INF
            mm = m[r, c]
            if dv == 0.0 and abs(vm - round(vm)) < 1e-12:  # along a row line: the worse side
                r2 = int(round(vm)) - 1
                mm = max(mm, m[r2, c]) if 0 <= r2 < nr else INF
            if du == 0.0 and abs(um - round(um)) < 1e-12:
                c2 = int(round(um)) - 1
                mm = max(mm, m[r, c2]) if 0 <= c2 < nc else INF
            if mm == INF:
                return INF
            total += (t_next - t_prev) * length * mm
            t_prev = t_next
        if t_next >= 1.0:
            break
        corner = abs(tc - tr) <= _T_EPS
        if corner:
            # passing through a cell corner: no squeezing past a lethal cell (a corner at either
            # end, within rounding, is not passed through: the cost stays symmetric)
            if _T_EPS < t_next < 1.0 - _T_EPS:
                kcc = int(kc)
                krr = int(kr)
                if (_lethal(m, krr - 1, kcc - 1) or _lethal(m, krr - 1, kcc) or _lethal(m, krr, kcc - 1)
                        or _lethal(m, krr, kcc)):
                    return INF
            kc += sc
            tc = (kc - u0) / du
            kr += sr
            tr = (kr - v0) / dv
        elif tc < tr:
            kc += sc
            tc = (kc - u0) / du
        else:
            kr += sr
            tr = (kr - v0) / dv
    return total


@njit(cache=True)
def path_integral(m: np.ndarray, res: float, ox: float, oy: float, xy: np.ndarray) -> float:
    """Sum of :func:`segment_integral` over the segments of an ``(N, 2)`` polyline."""
    total = 0.0
    for i in range(xy.shape[0] - 1):
        total += segment_integral(m, res, ox, oy, xy[i, 0], xy[i, 1], xy[i + 1, 0], xy[i + 1, 1])
        if total == INF:
            break
    return total


def warm_up() -> None:
    """Compile (or load from the disk cache) the kernels, for the read-only multipliers of a
    field."""
    m = np.ones((2, 2))
    m.setflags(write=False)  # as the field's multipliers: numba compiles read-only arrays apart
    segment_integral(m, 1.0, 0.0, 0.0, 0.5, 0.5, 1.5, 1.5)
    path_integral(m, 1.0, 0.0, 0.0, np.array([[0.5, 0.5], [1.5, 0.5]]))
