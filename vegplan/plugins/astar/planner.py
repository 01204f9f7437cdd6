"""Grid A* on the shared cost model, compiled with numba."""

from __future__ import annotations

import logging
import math
import time
from typing import Sequence

import numpy as np
from numba import njit

from vegplan.costs import GridCostField
from vegplan.plugins.planner import polyline_length, resolve_endpoints
from vegplan.plugins._gridkernels import INF, SQRT2, cell_sides, lazy_pop, lazy_push, move, octile
from vegplan.specs import check_heuristic_weight
from vegplan.types import PlanResult, PlanStatus, Pose

__all__ = ["AStarPlanner", "astar_search"]

log = logging.getLogger(__name__)


# Ties in f are broken towards smaller h (deeper nodes) by ranking on g + w * (1 + TIE) * h: the
# cost stays within a factor (1 + TIE) of the bound of w, far below any tolerance that matters.
TIE = 1e-12


@njit(cache=True)
def _astar(m, res, sr, sc, gr, gc, weight, node, lk, lc, touched, ntouched):
    """A* from (sr, sc) to (gr, gc) over multipliers ``m``, on the shared lazy heap keyed on f
    alone (a cell may sit in the heap more than once; stale entries are skipped when popped).

    ``node[cell] = (g, parent)``, side by side so that a neighbour costs one cache line; a closed
    cell's g is stored as ``-1 - g`` (its g is never needed again: a consistent heuristic never
    reopens). ``g`` is inf for every cell but the ``touched[:ntouched]`` of the previous search,
    which are reset first: a call costs what it expands, not the size of the grid. Returns (goal
    cost, expansions, cells touched); the cost is inf if the goal is unreachable, -1 if the heap
    (``lc.size`` entries) ran out of room.
    """
    ncols = m.shape[1]
    for i in range(ntouched):
        node[touched[i], 0] = INF
    s = sr * ncols + sc
    goal = gr * ncols + gc
    node[s, 0] = 0.0
    node[s, 1] = -1.0
    touched[0] = s
    nt = 1
    hw = weight * (1.0 + TIE)
    size = lazy_push(lk, lc, 0, s, hw * octile(sr, sc, gr, gc, res), 0.0, False)
    expansions = 0
    cap = lc.size
    half = 0.5 * res
    diag = SQRT2 * half
    while size > 0:
        u = lc[0]
        size = lazy_pop(lk, lc, size, False)
        gu = node[u, 0]
        if gu < 0.0:
            continue  # already closed: a stale entry
        node[u, 0] = -1.0 - gu
        expansions += 1
        if u == goal:
            return gu, expansions, nt
        ur = u // ncols
        uc = u - ur * ncols
        sides = cell_sides(m, ur, uc)
        for k in range(8):  # the shared moves: 8-connected, no corner cutting
            wc, v, vr, vc = move(m, u, ur, uc, k, sides, half, diag)
            if wc == INF:
                continue
            ng = gu + wc
            gv = node[v, 0]
            if ng < gv:  # a closed neighbour holds a negative g: never improved
                if gv == INF:  # first reached in this search
                    touched[nt] = v
                    nt += 1
                node[v, 0] = ng
                node[v, 1] = u
                if size >= cap:
                    return -1.0, expansions, nt
                size = lazy_push(lk, lc, size, v, ng + hw * octile(vr, vc, gr, gc, res), 0.0, False)
    return INF, expansions, nt


@njit(cache=True)
def _trace(node, goal, ncols):
    n = 1
    u = goal
    while node[u, 1] >= 0.0:
        u = int(node[u, 1])
        n += 1
    out = np.empty((n, 2), dtype=np.int64)
    u = goal
    for i in range(n - 1, -1, -1):
        out[i, 0] = u // ncols
        out[i, 1] = u % ncols
        u = int(node[u, 1])
    return out


class _Work:
    """Work arrays of one search, reusable for grids of the same size.

    ``node`` is set to inf once, here; each search then resets only the cells the previous one
    touched (listed in ``touched``), so a short query on a large map costs what it expands.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.node = np.empty((n, 2))  # (g, parent): parent as a float is exact below 2**53 cells
        self.node[:, 0] = INF
        # np.empty only maps memory: the pages of cells never touched stay unmapped
        self.touched = np.empty(n, dtype=np.int32 if n < 2**31 else np.int64)
        self.ntouched = 0
        self.grow(2 * n + 1)

    @staticmethod
    def for_size(work: "_Work | None", n: int) -> "_Work":
        """``work`` if it fits a grid of ``n`` cells, else new arrays."""
        return work if work is not None and work.n == n else _Work(n)

    def grow(self, room: int) -> None:
        # np.empty only maps memory: heap pages are touched as the heap grows
        self.lk = np.empty(room)  # the shared lazy heap, keyed on f alone
        self.lc = np.empty(room, dtype=np.int32)


def astar_search(multipliers: np.ndarray, resolution: float, start: tuple[int, int], goal: tuple[int, int],
                 heuristic_weight: float = 1.0, work: _Work | None = None) -> tuple[np.ndarray | None, float, int]:
    """A* over the cell graph of a multiplier grid: a pure function.

    Parameters
    ----------
    multipliers : numpy.ndarray
        ``(rows, cols)`` time multipliers (``inf`` = lethal), as ``GridCostField.multipliers``.
    resolution : float
        Cell side (m).
    start, goal : (int, int)
        ``(row, col)`` cells, passable.
    heuristic_weight : float
        Octile heuristic weight epsilon >= 1; the cost is within epsilon of the optimum.
    work : optional
        Scratch arrays from an earlier call on a grid of the same size (internal).

    Returns
    -------
    (cells, cost, expansions)
        ``cells`` is ``(N, 2)`` ``(row, col)`` from start to goal, or ``None`` if unreachable;
        ``cost`` in seconds at 1 m/s.
    """
    m = np.ascontiguousarray(multipliers, dtype=np.float64)
    n = m.size
    work = _Work.for_size(work, n)
    while True:
        cost, exp, work.ntouched = _astar(m, float(resolution), start[0], start[1], goal[0], goal[1],
                                          float(heuristic_weight), work.node, work.lk, work.lc, work.touched,
                                          work.ntouched)
        if cost != -1.0:
            break
        work.grow(8 * n + 1)  # at most 8 pushes per cell: each closed neighbour improves it once
    if cost == math.inf:
        return None, math.inf, int(exp)
    return _trace(work.node, goal[0] * m.shape[1] + goal[1], m.shape[1]), float(cost), int(exp)


class AStarPlanner:
    """Grid A*: 8-connected, no corner cutting, octile heuristic times ``heuristic_weight``.

    Parameters
    ----------
    heuristic_weight : float
        epsilon in ``f = g + epsilon * h``, in [1, 1e6] (bounded so that keys stay finite). 1 is optimal; larger expands fewer cells and
        returns a cost at most epsilon times the optimum.

    Notes
    -----
    Work memory, kept between calls on grids of one size: 16 bytes per cell (g and parent side by
    side), a list of the cells a search reached (4 bytes per cell reached) plus the heap, 12 bytes
    per entry with room for 2 entries per cell (at most 44 bytes per cell in all, of which only the
    pages a search reaches are resident; room for 8 entries per cell, the most possible, on the
    rare overflow). A call resets only the cells the previous call reached, so it costs what it
    expands whatever the size of the map. Ties in f go to the smaller h: deterministic.

    Examples
    --------
    >>> import numpy as np
    >>> from vegplan import GridCostField
    >>> f = GridCostField(np.zeros((5, 5)))
    >>> r = AStarPlanner().plan(f, (0.5, 0.5), (4.5, 0.5))
    >>> r.status.value, r.cost
    ('exact', 4.0)
    """

    name = "astar"

    def __init__(self, heuristic_weight: float = 1.0) -> None:
        w = check_heuristic_weight(heuristic_weight)
        self.heuristic_weight = w
        self._work: _Work | None = None

    def warm_up(self) -> float:
        """Compile the search (or load it from numba's disk cache); returns the seconds taken."""
        t0 = time.perf_counter()
        # a field's multipliers are read-only, and numba compiles read-only arrays apart
        astar_search(GridCostField(np.zeros((2, 2))).multipliers, 1.0, (0, 0), (1, 1))
        return time.perf_counter() - t0

    def plan(self, field: GridCostField, start: Pose | Sequence[float], goal: Pose | Sequence[float]) -> PlanResult:
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        s, g = ends
        self._work = _Work.for_size(self._work, field.shape[0] * field.shape[1])
        cells, cost, exp = astar_search(field.multipliers, field.resolution, s, g, self.heuristic_weight, self._work)
        dt = time.perf_counter() - t0
        if cells is None:
            return PlanResult.failure(PlanStatus.NO_PATH, expansions=exp, time_s=dt)
        path = field.cell_centers(cells[:, 0], cells[:, 1])
        log.debug("astar: cost %.3f, %d expansions, %.1f ms", cost, exp, dt * 1e3)
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), exp, dt,
                          {"heuristic_weight": self.heuristic_weight, "cells": len(cells)})
