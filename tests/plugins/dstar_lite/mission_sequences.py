"""Replanning sequences as a mission produces them, for D* Lite's property tests.

Plan; drive a few metres along the path and replan with nothing changed; measure the first
unmeasured obstacle ahead (``InstanceCosts.observe`` fixes it and redraws the rest of its type);
update the costmap; replan; and so on. Every D* Lite answer is compared with a fresh A* on the
same field.
"""

from __future__ import annotations

import math

import numpy as np

from vegplan import costmap_for, load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.costs import LETHAL
from vegplan.generate import random_scenario
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


def scenario_for(kind: str, seed: int):
    if kind == "random":
        return random_scenario(seed, (20.0, 15.0), 25, 0.2)
    return load_scenario(kind)


def run_sequence(scenario, seed: int, steps: int, **options) -> tuple[int, list[tuple[float, float]]]:
    """Run one mission-like sequence; returns (replans checked, mismatches as (dstar, astar))."""
    rng = np.random.default_rng(seed)
    state = InstanceCosts.draw(scenario.prior_beliefs(), scenario.obstacle_types(), rng)
    cm = costmap_for(scenario, state)
    f = cm.field
    d = DStarLitePlanner(**options)
    a = AStarPlanner()
    start, goal = scenario.start.xy, scenario.goal.xy
    checked, bad = 0, []

    def check(res):
        nonlocal checked
        ref = a.plan(f, start, goal)
        checked += 1
        if res.status is not ref.status:
            bad.append((res.cost, ref.cost))
        elif ref.ok and not (math.isclose(res.cost, ref.cost, rel_tol=1e-9)
                             and math.isclose(f.path_cost(res.path), res.cost, rel_tol=1e-9)):
            bad.append((res.cost, ref.cost))
        return res

    res = check(d.plan(f, start, goal))
    cells = cm.cells
    for _ in range(steps):
        if not res.ok or len(res.path) < 2:
            break
        # drive 1 to 15 cells along the path, replan with nothing changed
        k = int(rng.integers(1, 16))
        start = tuple(res.path[min(k, len(res.path) - 1)])
        res = check(d.plan(f, start, goal))
        if not res.ok:
            break
        # the first unmeasured obstacle ahead on the path
        ncols = f.shape[1]
        path_cells = set()
        for x, y in res.path:
            r, c = f.world_to_cell(x, y)
            path_cells.add(r * ncols + c)
        ahead = [i for i in range(len(cells)) if not state.observed[i] and path_cells.intersection(cells[i].tolist())]
        if not ahead:
            continue
        i = ahead[0]
        u = rng.random()
        measured = LETHAL if u < 0.2 else float(rng.uniform(0, 250)) if u < 0.8 else float(state.costs[i])
        state, changed = state.observe(i, measured, rng)
        cm.update(state, changed)
        res = check(d.plan(f, start, goal))
    return checked, bad
