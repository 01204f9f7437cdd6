"""OMPL RRT* quality and speed against the A* optimum on the same field.

For the built-in ``field`` scenario (SE2, Husky footprint) and a random-cost map (R^2 and SE2),
the cost after 1 s and after 5 s as a ratio to A*'s optimum on the same field (a continuous path
may beat the 8-connected grid: ratios below 1 happen), the time to the first solution, and
motionCost calls per second (of solve time). Several seeds; medians reported.

    python benchmarks/bench_ompl.py [--seeds 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    seeds = list(range(1, args.seeds + 1))
    s = load_scenario("field")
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
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
