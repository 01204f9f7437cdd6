"""D* Lite's first plan and its repair, each against a fresh A*: lazy (the default), lazy then
``settle_now()`` between the plans (as while the robot drives), and ``settle="eager"``.

Two maps of n x n cells: random per-cell costs, and polygons (disks and rectangles of three types,
each type one cost, on open ground: many equal costs and ties). The robot drives a few cells along
its first path, then the costs change: one obstacle (1 % of the map) on the path at the robot goes
up (the mission's case: contact triggers the measurement), or every polygon of one type is redrawn
with a new cost (a belief update). Each figure is the median over the repeats of the per-repeat
ratio to A* on the same field in the same repeat; ``settle_now`` is timed on its own (it runs
between the plans, not in either).

    python benchmarks/bench_dstar_settle.py [--n 1000] [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

import _results

from vegplan import GridCostField
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner

MODES = ("lazy", "lazy + settle_now", "eager")


def random_map(n: int, rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray], list[int]]:
    return rng.uniform(0, 200, (n, n)), [], []


def polygon_map(n: int, rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray], list[int]]:
    """Open ground with disks and rectangles of 3 types (costs 20, 50, 120), and their masks."""
    rr, cc = np.mgrid[0:n, 0:n]
    c = np.zeros((n, n))
    masks, types = [], []
    for _ in range(60):
        r0, c0, k = rng.integers(0, n), rng.integers(0, n), int(rng.integers(n // 60, n // 15))
        m = (rr - r0) ** 2 + (cc - c0) ** 2 <= k * k if rng.random() < 0.5 else \
            (abs(rr - r0) <= k) & (abs(cc - c0) <= int(rng.integers(n // 60, n // 10)))
        t = int(rng.integers(3))
        c[m] = np.maximum(c[m], (20.0, 50.0, 120.0)[t])
        masks.append(m)
        types.append(t)
    c[0, 0] = c[n - 1, n - 1] = 0.0
    return c, masks, types


def _disk_on_path(f: GridCostField, path: np.ndarray, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    radius = math.sqrt(0.01 * n * n / math.pi)
    dist = np.hypot(*(path[k:] - path[k]).T) / f.resolution
    centre = f.world_to_cell(*path[k + int(np.argmax(dist >= radius - 1.5))])
    rr, cc = np.mgrid[0:n, 0:n]
    inside = (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= radius**2
    return rr[inside], cc[inside]


def _timed(plan, *args):
    """``plan(*args)`` and its wall time (s)."""
    t = time.perf_counter()
    out = plan(*args)
    return out, time.perf_counter() - t


def one(base: np.ndarray, masks: list[np.ndarray], types: list[int], case: str, mode: str) -> dict[str, float]:
    """One repeat of one case in one mode: the times and A*'s on the same fields."""
    n = base.shape[0]
    f = GridCostField(base.copy())
    start, goal = f.cell_center(0, 0), f.cell_center(n - 1, n - 1)
    d = DStarLitePlanner(settle="eager" if mode == "eager" else "lazy")
    astar = AStarPlanner()
    first, t_first = _timed(d.plan, f, start, goal)
    a_first, t_astar_first = _timed(astar.plan, f, start, goal)
    t_settle = d.settle_now()["time_s"] if mode == "lazy + settle_now" else 0.0
    k = max(2, n // 50)
    robot = first.path[k]
    if case == "obstacle at the robot up by 40":
        rows, cols = _disk_on_path(f, first.path, k, n)
        f.set_costs(rows, cols, np.minimum(f.costs[rows, cols] + 40.0, 253.0))
    else:  # every polygon of type 1 redrawn at 150
        m = np.zeros_like(base, dtype=bool)
        for mask, ty in zip(masks, types):
            if ty == 1:
                m |= mask
        rows, cols = np.nonzero(m)
        f.set_costs(rows, cols, np.maximum(f.costs[rows, cols], 150.0))
    rep, t_rep = _timed(d.plan, f, robot, goal)
    a_rep, t_astar = _timed(astar.plan, f, robot, goal)
    assert math.isclose(first.cost, a_first.cost, rel_tol=1e-9) and math.isclose(rep.cost, a_rep.cost, rel_tol=1e-9)
    return {"first_over_astar": t_first / t_astar_first, "settle_over_astar": t_settle / t_astar_first,
            "repair_speedup": t_astar / t_rep, "first_s": t_first, "settle_s": t_settle, "repair_s": t_rep,
            "astar_s": t_astar, "changed": float(rows.size), "repaired": float(rep.extras["repaired"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="a smoke test: 200 x 200, one repeat (not recorded)")
    a = ap.parse_args()
    if a.quick:
        a.n, a.repeats = 200, 1
    small = GridCostField(np.random.default_rng(0).uniform(0, 200, (30, 30)))
    for mode in MODES:  # compiled (or loaded from numba's cache) before anything is timed
        one(small.costs, [], [], "obstacle at the robot up by 40", mode)
    load0 = os.getloadavg()[0]
    maps = {"random costs": random_map(a.n, np.random.default_rng(1)),
            "polygons": polygon_map(a.n, np.random.default_rng(2))}
    cases = {"random costs": ("obstacle at the robot up by 40",),
             "polygons": ("obstacle at the robot up by 40", "type redrawn at 150")}
    print(f"{a.n} x {a.n} cells, median of {a.repeats} repeats; {len(os.sched_getaffinity(0))} CPUs, "
          f"load average {load0:.1f} before\n")
    print("| map | change | mode | first plan / A* | settle_now / A* | repair speed-up over A* | cells changed "
          "| repaired |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    lines = []
    for name, (base, masks, types) in maps.items():
        for case in cases[name]:
            got: dict[str, list[dict[str, float]]] = {m: [] for m in MODES}
            for _ in range(a.repeats):
                for mode in MODES:  # interleaved: each mode sees the same machine
                    got[mode].append(one(base, masks, types, case, mode))
            for mode in MODES:
                med = {k: statistics.median(r[k] for r in got[mode]) for k in got[mode][0]}
                lines.append(f"| {name} | {case} | {mode} | {med['first_over_astar']:.2f}x | "
                             f"{med['settle_over_astar']:.2f}x | {med['repair_speedup']:.1f}x | {med['changed']:.0f} | "
                             f"{'yes' if med['repaired'] else 'no (searched afresh)'} |")
    print("\n".join(lines))
    print(f"\nload average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    with _results.recorded("bench_dstar_settle", markdown=True):
        main()
