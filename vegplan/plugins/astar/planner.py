"""Grid A* on the shared cost model, compiled with numba."""

from __future__ import annotations

import logging
import math
import time
from typing import Sequence

import numpy as np
from numba import njit

from vegplan.costs import GridCostField
from vegplan.planner import polyline_length, resolve_endpoints
from vegplan.plugins._gridkernels import DR, DC, edge_cost, octile, pop, push, update
from vegplan.types import PlanResult, PlanStatus, Pose

__all__ = ["AStarPlanner", "astar_search"]

log = logging.getLogger(__name__)


@njit(cache=True)
def _astar(m, res, sr, sc, gr, gc, weight, g, parent, pos, heap, k1, k2):
    """A* from (sr, sc) to (gr, gc). Work arrays are flat, one entry per cell, and are
    initialised here. Returns (goal cost, expansions); the goal cost is inf if unreachable.
    ``pos[cell]`` is -1 (not yet reached), its heap slot (open), or -2 (closed)."""
    nrows, ncols = m.shape
    n = nrows * ncols
    for i in range(n):
        g[i] = math.inf
        pos[i] = -1
    s = sr * ncols + sc
    goal = gr * ncols + gc
    g[s] = 0.0
    parent[s] = -1
    h0 = weight * octile(sr, sc, gr, gc, res)
    k1[s] = h0
    k2[s] = h0
    size = push(heap, pos, k1, k2, 0, s)
    expansions = 0
    while size > 0:
        u, size = pop(heap, pos, k1, k2, size)
        pos[u] = -2
        expansions += 1
        if u == goal:
            return g[u], expansions
        ur = u // ncols
        uc = u - ur * ncols
        gu = g[u]
        for k in range(8):
            w = edge_cost(m, nrows, ncols, ur, uc, k, res)
            if w == math.inf:
                continue
            vr = ur + DR[k]
            vc = uc + DC[k]
            v = vr * ncols + vc
            if pos[v] == -2:
                continue
            ng = gu + w
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                h = weight * octile(vr, vc, gr, gc, res)
                k1[v] = ng + h
                k2[v] = h  # ties: nearer the goal first
                if pos[v] == -1:
                    size = push(heap, pos, k1, k2, size, v)
                else:
                    update(heap, pos, k1, k2, size, v)
    return math.inf, expansions


@njit(cache=True)
def _trace(parent, goal, ncols):
    n = 1
    u = goal
    while parent[u] != -1:
        u = parent[u]
        n += 1
    out = np.empty((n, 2), dtype=np.int64)
    u = goal
    for i in range(n - 1, -1, -1):
        out[i, 0] = u // ncols
        out[i, 1] = u % ncols
        u = parent[u]
    return out


def astar_search(multipliers: np.ndarray, resolution: float, start: tuple[int, int], goal: tuple[int, int],
                 heuristic_weight: float = 1.0) -> tuple[np.ndarray | None, float, int]:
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

    Returns
    -------
    (cells, cost, expansions)
        ``cells`` is ``(N, 2)`` ``(row, col)`` from start to goal, or ``None`` if unreachable;
        ``cost`` in seconds at 1 m/s.
    """
    m = np.ascontiguousarray(multipliers, dtype=np.float64)
    n = m.size
    g = np.empty(n)
    parent = np.empty(n, dtype=np.int32)
    pos = np.empty(n, dtype=np.int32)
    heap = np.empty(n, dtype=np.int32)
    k1 = np.empty(n)
    k2 = np.empty(n)
    cost, exp = _astar(m, float(resolution), start[0], start[1], goal[0], goal[1], float(heuristic_weight),
                       g, parent, pos, heap, k1, k2)
    if cost == math.inf:
        return None, math.inf, int(exp)
    return _trace(parent, goal[0] * m.shape[1] + goal[1], m.shape[1]), float(cost), int(exp)


class AStarPlanner:
    """Grid A*: 8-connected, no corner cutting, octile heuristic times ``heuristic_weight``.

    Parameters
    ----------
    heuristic_weight : float
        epsilon in ``f = g + epsilon * h`` (>= 1). 1 is optimal; larger expands fewer cells and
        returns a cost at most epsilon times the optimum.

    Notes
    -----
    Work memory: 36 bytes per cell (g 8, parent 4, heap slot 4, heap 4, two keys 16), allocated
    per call. Ties in f are broken by smaller h, then by cell index: deterministic.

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
        w = float(heuristic_weight)
        if not math.isfinite(w) or w < 1.0:
            raise ValueError(f"heuristic_weight must be a finite number >= 1, got {heuristic_weight!r}")
        self.heuristic_weight = w

    def plan(self, field: GridCostField, start: Pose | Sequence[float], goal: Pose | Sequence[float]) -> PlanResult:
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        s, g = ends
        cells, cost, exp = astar_search(field.multipliers, field.resolution, s, g, self.heuristic_weight)
        dt = time.perf_counter() - t0
        if cells is None:
            return PlanResult.failure(PlanStatus.NO_PATH, expansions=exp, time_s=dt)
        path = field.cell_centers(cells[:, 0], cells[:, 1])
        log.debug("astar: cost %.3f, %d expansions, %.1f ms", cost, exp, dt * 1e3)
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), exp, dt,
                          {"heuristic_weight": self.heuristic_weight, "cells": len(cells)})
