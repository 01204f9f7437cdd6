"""OMPL RRT* quality and speed against the A* optimum on the same field, and its fixed cost per solve.

Quality: for the built-in ``field`` scenario (SE2, Husky footprint) and a random-cost map (R^2
and SE2), the cost after 1 s and after 5 s as a ratio to A*'s optimum on the same field (a
continuous path may beat the 8-connected grid: ratios below 1 happen), the time to the first
solution, and motionCost calls per second (of solve time). Several seeds; medians reported.

Overhead (what a mission pays at every replan besides the search itself): on ``field`` (and with
``--large`` a 200 m x 200 m random field at 0.2 m, 1M cells and 4,000 obstacles), the wall time of
a solve with ``iterations=1`` minus the time inside OMPL's ``solve()`` -- the first call on a new
planner, then best and median of ``--repeats`` calls on one planner with the field unchanged --
and 10 consecutive replans on one planner, one obstacle re-priced through
``ScenarioCostmap.update`` before each (as a measurement does), with ``iterations=1`` and 300, or
an obstacle made lethal and back in turn (the FCL world of lethal polygons changes).

    python benchmarks/bench_ompl.py [--seeds 3] [--json FILE]
    python benchmarks/bench_ompl.py --overhead-only [--repeats 15] [--large]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan import GridCostField, InstanceCosts, costmap_for, load_scenario, make_planner
from vegplan.plugins.astar.planner import AStarPlanner


def random_cost_field() -> tuple[GridCostField, tuple, tuple]:
    """40 m x 40 m at 0.25 m: vegetation-like patches of 2 m with random costs in [0, 220]."""
    rng = np.random.default_rng(11)
    costs = np.kron(rng.uniform(0, 220, (20, 20)), np.ones((8, 8)))
    f = GridCostField(costs, 0.25)
    return f, f.cell_center(2, 2), f.cell_center(157, 157)


def iid_cost_field() -> tuple[GridCostField, tuple, tuple]:
    """40 m x 40 m at 0.25 m, every cell's cost drawn independently in [0, 220]: the hardest
    case for a continuous planner, which cannot weave through single cheap cells as A* does."""
    f = GridCostField(np.random.default_rng(12).uniform(0, 220, (160, 160)), 0.25)
    return f, f.cell_center(2, 2), f.cell_center(157, 157)


def run_case(label, field, start, goal, space, seeds, algorithm="RRTstar"):
    opt = AStarPlanner().plan(field, start, goal)
    rows = []
    for seed in seeds:
        out = {}
        for t in (1.0, 5.0):
            r = make_planner("ompl_rrtstar", time_limit=t, seed=seed, space=space, algorithm=algorithm).plan(field, start, goal)
            out[t] = r
        r5 = out[5.0]
        calls_per_s = r5.extras["motion_cost_calls"] / r5.extras["solve_time_s"]
        rows.append({"seed": seed, "ratio_1s": out[1.0].cost / opt.cost, "ratio_5s": r5.cost / opt.cost,
                     "first_solution_s": r5.extras["first_solution_s"], "iterations_5s": r5.extras["iterations"],
                     "motion_cost_calls_per_s": calls_per_s})
    med = {k: statistics.median(r[k] for r in rows if r[k] is not None)
           for k in ("ratio_1s", "ratio_5s", "first_solution_s", "iterations_5s", "motion_cost_calls_per_s")}
    print(f"{label:34s} A* {opt.cost:8.3f} | RRT*/A* 1 s {med['ratio_1s']:.3f}, 5 s {med['ratio_5s']:.3f} | "
          f"first solution {med['first_solution_s']:.3f} s | {med['iterations_5s']:.0f} iterations in 5 s | "
          f"motionCost {med['motion_cost_calls_per_s'] / 1e3:.0f}k calls/s")
    return {"case": label, "astar_cost": opt.cost, "median": med, "runs": rows}


def _overhead_ms(r) -> float:
    return 1e3 * (r.time_s - r.extras.get("solve_time_s", 0.0))


def overhead_case(label, scenario, seed_draw, repeats):
    """Fixed cost of a solve: ``iterations=1``, wall time minus the time inside ``solve()``."""
    state = InstanceCosts.draw(scenario.prior_beliefs(), scenario.obstacle_types(), np.random.default_rng(seed_draw))
    cm = costmap_for(scenario, state)
    f, start, goal = cm.field, scenario.start, scenario.goal
    lethal = int(sum(c >= 254 for c in cm.obstacle_costs))
    planner = make_planner("ompl_rrtstar", iterations=1, seed=1, time_limit=60)
    planner.warm_up()
    t0 = time.perf_counter()
    first = planner.plan(f, start, goal)
    first_ms = 1e3 * (time.perf_counter() - t0) - 1e3 * first.extras.get("solve_time_s", 0.0)
    same = [_overhead_ms(planner.plan(f, start, goal)) for _ in range(repeats)]
    rows = {"case": label, "cells": f.shape[0] * f.shape[1], "obstacles": len(cm.obstacle_costs),
            "lethal": lethal, "first_call_ms": first_ms, "same_field_best_ms": min(same),
            "same_field_median_ms": statistics.median(same)}
    # 10 replans, one obstacle re-priced before each (cells change: the field's version moves)
    rng = np.random.default_rng(5)
    soft = np.flatnonzero(cm.obstacle_costs < 200)
    for iterations in (1, 300):
        best_total, best_over = float("inf"), float("inf")
        for _ in range(max(1, repeats // 5)):
            p = make_planner("ompl_rrtstar", iterations=iterations, seed=1, time_limit=60)
            p.plan(f, start, goal)  # the mission's first plan starts the worker
            total, over = 0.0, 0.0
            for _ in range(10):
                costs = cm.obstacle_costs
                k = rng.choice(soft)
                costs[k] = rng.uniform(0, 200)
                t0 = time.perf_counter()
                cm.update(costs, changed=[k])
                r = p.plan(f, start, goal)
                total += time.perf_counter() - t0
                over += _overhead_ms(r)
            best_total, best_over = min(best_total, total), min(best_over, over)
        rows[f"replans10_iter{iterations}_s"] = best_total
        rows[f"replans10_iter{iterations}_overhead_ms_per_replan"] = best_over / 10
    # 10 replans, an obstacle made lethal and back in turn: the lethal polygon set changes
    best_over = float("inf")
    for _ in range(max(1, repeats // 5)):
        p = make_planner("ompl_rrtstar", iterations=1, seed=1, time_limit=60)
        p.plan(f, start, goal)
        over = 0.0
        base = cm.obstacle_costs
        for i in range(10):
            costs = base.copy()
            costs[soft[i % len(soft)]] = 254.0 if i % 2 == 0 else costs[soft[i % len(soft)]]
            cm.update(costs)
            over += _overhead_ms(p.plan(f, start, goal))
        cm.update(base)
        best_over = min(best_over, over)
    rows["lethal_toggle_overhead_ms_per_replan"] = best_over / 10
    print(f"{label:34s} {rows['cells']:>8d} cells, {rows['lethal']:4d} lethal of {rows['obstacles']:5d} | "
          f"overhead ms: first call {first_ms:6.1f}, same field best {rows['same_field_best_ms']:5.1f} "
          f"median {rows['same_field_median_ms']:5.1f} | 10 replans (obstacle re-priced): "
          f"iterations=1 {rows['replans10_iter1_s'] * 1e3:6.0f} ms ({rows['replans10_iter1_overhead_ms_per_replan']:.1f}"
          f" ms/replan overhead), iterations=300 {rows['replans10_iter300_s'] * 1e3:6.0f} ms | "
          f"lethal set toggled {rows['lethal_toggle_overhead_ms_per_replan']:.1f} ms/replan overhead")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=15, help="solves per overhead measurement (best and median)")
    ap.add_argument("--overhead-only", action="store_true", help="only the fixed-overhead measurements")
    ap.add_argument("--large", action="store_true", help="also a 1M-cell, 4,000-obstacle random field")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    seeds = list(range(1, args.seeds + 1))
    s = load_scenario("field")
    overhead = [overhead_case("field (SE2, iterations=1)", s, 1, args.repeats)]
    if args.large:
        from vegplan.generate import random_scenario

        big = random_scenario(3, size_m=(200.0, 200.0), n_obstacles=4000, resolution=0.2)
        overhead.append(overhead_case("random 200 m x 200 m (SE2)", big, 0, args.repeats))
    if args.overhead_only:
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"overhead": overhead}, fh, indent=2)
        return
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    ff = costmap_for(s, state).field
    rf, rs, rg = random_cost_field()
    results = [run_case("field (SE2, Husky footprint)", ff, s.start.xy, s.goal.xy, "se2", seeds),
               run_case("field (R^2)", ff, s.start.xy, s.goal.xy, "r2", seeds),
               run_case("random-cost patches (R^2)", rf, rs, rg, "r2", seeds),
               run_case("random-cost patches (SE2)", rf, rs, rg, "se2", seeds)]
    qf, qs, qg = iid_cost_field()
    results.append(run_case("random cost per cell (R^2)", qf, qs, qg, "r2", seeds))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"overhead": overhead, "quality": results}, fh, indent=2)


if __name__ == "__main__":
    with _results.recorded("bench_ompl", modes=("--overhead-only",)):
        main()
