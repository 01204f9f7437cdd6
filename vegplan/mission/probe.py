"""The route probe: what a route from the start to the goal would cost on given obstacle costs.

A learner's optional ``consider(state, route_cost)`` (:mod:`vegplan.learners`) weighs, once
before a mission's first plan, what trying a type would gain: it asks ``route_cost(costs)``, the
cost of A*'s route from the scenario's start to its goal if the obstacles cost ``costs`` (costmap
units, one per obstacle), ``inf`` when there is none. :class:`RouteProbe` answers it on a costmap
of its own, built at the first question (a learner may ask none).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from ..costmap import ScenarioCostmap, costmap_for
from ..costs import LETHAL
from ..plugins import make_planner
from ..registry import checked_plan_result
from ..scenario import Scenario

__all__ = ["RouteProbe", "route_probe", "PROBE_CELLS"]

PROBE_CELLS = 250_000
"""The routes are planned on at most this many cells."""


class RouteProbe:
    """``route_cost(costs)`` for a learner's ``consider`` (see the module notes).

    A map of more cells than :data:`PROBE_CELLS` is weighed on coarser cells (700 x 700 m at
    0.1 m: 1.4 m cells), with the obstacles grown by half a cell's diagonal more, so that a trunk
    smaller than a cell still covers one (and no gap opens that is not there): enough to tell
    whether a type lies across the way, at a small cost in start-up. An end on a lethal cell is
    moved to the nearest passable one (:meth:`ScenarioCostmap.nearest_free`).

    Parameters
    ----------
    scenario : Scenario
    costs : array_like
        Obstacle costs (costmap units) the probe's costmap is first built with.

    Attributes
    ----------
    costmap_s, planner_s : float
        Wall time (s) spent building the probe's costmap and its A* (0 until the first call).
    """

    def __init__(self, scenario: Scenario, costs: np.ndarray) -> None:
        self.scenario = scenario
        self._costs = costs
        self._built: tuple[ScenarioCostmap, Any] | None = None
        self.costmap_s = 0.0
        self.planner_s = 0.0

    def _build(self) -> tuple[ScenarioCostmap, Any]:
        scenario = self.scenario
        rows, cols = scenario.grid_shape
        sc = scenario
        if rows * cols > PROBE_CELLS:
            cell = scenario.resolution * math.sqrt(rows * cols / PROBE_CELLS)
            sc = dataclasses.replace(scenario, resolution=cell,
                                     footprint_radius=scenario.footprint_radius + cell / math.sqrt(2.0))
        t0 = time.perf_counter()
        cm = costmap_for(sc, self._costs)
        t1 = time.perf_counter()
        planner = make_planner("astar")
        self.costmap_s, self.planner_s = t1 - t0, time.perf_counter() - t1
        return cm, planner

    def __call__(self, costs: np.ndarray) -> float:
        """The route's cost (seconds at 1 m/s) on obstacle costs ``costs``; ``inf`` without one."""
        if self._built is None:
            self._built = self._build()
        cm, planner = self._built
        cm.update(costs)
        f = cm.field
        ends = []
        for x, y in (self.scenario.start.xy, self.scenario.goal.xy):
            r, k = f.world_to_cell(x, y)
            ok = f.in_bounds(r, k) and f.costs[r, k] < LETHAL
            ends.append((x, y) if ok else cm.nearest_free(x, y, max(1.5, 2.0 * f.resolution)))
        start, goal = ends
        if start is None or goal is None:
            return math.inf
        res = checked_plan_result(planner.plan(f, start, goal), "astar")
        return float(res.cost) if res.ok else math.inf


def route_probe(scenario: Scenario, costs: np.ndarray) -> RouteProbe:
    """A :class:`RouteProbe` of ``scenario`` (its costmap first built with ``costs``)."""
    return RouteProbe(scenario, costs)
