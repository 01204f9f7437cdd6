"""A plain reference Dijkstra over the 8-connected cell graph, written independently of vegplan's
planners (it prices moves with ``GridCostField.move_cost`` only).

It serves as the oracle for the grid planners' tests and, copied into a temporary distribution,
as the "third-party" planner that proves entry-point discovery.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np

from vegplan.planner import polyline_length, resolve_endpoints
from vegplan.types import PlanResult, PlanStatus

_MOVES = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def dijkstra_costs(field, goal_cell):
    """Cost-to-go of every cell to ``goal_cell`` (a dict), by plain Dijkstra (moves are symmetric)."""
    dist = {goal_cell: 0.0}
    heap = [(0.0, goal_cell)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for dr, dc in _MOVES:
            v = (u[0] + dr, u[1] + dc)
            if not field.in_bounds(*v):
                continue
            w = field.move_cost(u, v)
            if w == math.inf:
                continue
            nd = d + w
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


class ReferenceDijkstra:
    """Optimal, slow and obviously correct."""

    name = "refdijkstra"

    def plan(self, field, start, goal):
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        s, g = ends
        dist = {s: 0.0}
        parent = {s: None}
        heap = [(0.0, s)]
        done = set()
        while heap:
            d, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            if u == g:
                break
            for dr, dc in _MOVES:
                v = (u[0] + dr, u[1] + dc)
                if not field.in_bounds(*v) or v in done:
                    continue
                w = field.move_cost(u, v)
                if w == math.inf:
                    continue
                if d + w < dist.get(v, math.inf):
                    dist[v] = d + w
                    parent[v] = u
                    heapq.heappush(heap, (d + w, v))
        if g not in done:
            return PlanResult.failure(PlanStatus.NO_PATH, expansions=len(done), time_s=time.perf_counter() - t0)
        cells = []
        u = g
        while u is not None:
            cells.append(u)
            u = parent[u]
        cells.reverse()
        rows, cols = np.array(cells).T
        path = field.cell_centers(rows, cols)
        cost = field.path_cost(path)
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), len(done),
                          time.perf_counter() - t0)
