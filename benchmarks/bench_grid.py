"""Grid planner benchmarks: A* against scipy's C Dijkstra, D* Lite repair against A* from scratch,
the restart threshold of D* Lite, JIT warm-up and memory per cell.

Every speed figure is a ratio against a reference run in the same process, each timing the best
of several interleaved repeats (the machines are shared and noisy).

    python benchmarks/bench_grid.py            # full run (~1 to 2 minutes)
    python benchmarks/bench_grid.py --quick    # smaller grids, for a smoke test
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np
from scipy.sparse.csgraph import dijkstra

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan import GridCostField
from vegplan.costs import LETHAL
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner
from vegplan.testing import grid_graph

PAPER_EXPANSIONS, PAPER_SECONDS = 148_523, 10.123


def best_of(fn, repeats):
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def warm_up() -> None:
    f = GridCostField(np.zeros((4, 4)))
    AStarPlanner().plan(f, (0.5, 0.5), (3.5, 3.5))
    d = DStarLitePlanner()
    d.plan(f, (0.5, 0.5), (3.5, 3.5))
    f.set_costs([1], [1], 10.0)
    d.plan(f, (0.5, 0.5), (3.5, 3.5))


def bench_astar_vs_scipy(n: int, repeats: int) -> dict:
    f = GridCostField(np.random.default_rng(0).uniform(0, 250, (n, n)))
    graph = grid_graph(f)  # graph build excluded
    s, g = f.cell_center(0, 0), f.cell_center(n - 1, n - 1)
    ta = tb = math.inf
    planner = AStarPlanner()  # keeps its work arrays between calls, as a planner in a mission does
    for _ in range(repeats):  # interleaved, so both see the same machine
        t, ra = best_of(lambda: planner.plan(f, s, g), 1)
        ta = min(ta, t)
        t, dist = best_of(lambda: dijkstra(graph, indices=0), 1)
        tb = min(tb, t)
    assert math.isclose(ra.cost, dist[-1], rel_tol=1e-9), (ra.cost, dist[-1])
    rate = ra.expansions / ta
    return {"grid": f"{n}x{n}", "astar_s": ta, "scipy_dijkstra_s": tb, "ratio_astar_over_scipy": ta / tb,
            "astar_expansions": ra.expansions, "astar_expansions_per_s": rate, "cost": ra.cost,
            "paper_148523_expansions_s": PAPER_EXPANSIONS / rate,
            "paper_speedup": PAPER_SECONDS / (PAPER_EXPANSIONS / rate)}


def bench_dstar_first(n: int, repeats: int) -> dict:
    """The first (fresh) D* Lite search against A* on the same field: lazy (the default, stopping at
    the start) and eager (settling the whole map)."""
    f = GridCostField(np.random.default_rng(1).uniform(0, 200, (n, n)))
    s, g = f.cell_center(0, 0), f.cell_center(n - 1, n - 1)
    ta = math.inf
    td = {"lazy": math.inf, "eager": math.inf}
    rd = {}
    astar = AStarPlanner()
    for _ in range(repeats):
        for mode in td:
            t, rd[mode] = best_of(lambda: DStarLitePlanner(settle=mode).plan(f, s, g), 1)
            td[mode] = min(td[mode], t)
        t, ra = best_of(lambda: astar.plan(f, s, g), 1)
        ta = min(ta, t)
    out = {"astar_s": ta, "astar_expansions": ra.expansions}
    for mode in td:
        out[mode] = {"dstar_first_s": td[mode], "dstar_first_expansions": rd[mode].expansions,
                     "ratio_dstar_over_astar": td[mode] / ta, "dstar_expansions_per_s": rd[mode].expansions / td[mode]}
    return out


def disk_cells(n: int, centre: tuple[int, int], area_fraction: float):
    radius = math.sqrt(area_fraction * n * n / math.pi)
    rr, cc = np.mgrid[0:n, 0:n]
    inside = (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= radius**2
    return rr[inside], cc[inside]


def bench_dstar_repair(n: int, repeats: int, settle: str = "lazy") -> list[dict]:
    """One obstacle (a disk covering 1 % of the map) on the robot's path changes cost after the
    robot has moved along its path; D* Lite repairs, A* plans from scratch on the same field.
    Two placements: the robot has just driven into the obstacle (the mission's case: contact is
    what triggers the measurement), and the obstacle lies a little ahead (its edge 0.02 n cells
    away). ``settle``: how D* Lite's first search settled the map (lazy: as far as the start)."""
    out = []
    base = np.random.default_rng(1).uniform(0, 200, (n, n))
    radius = math.sqrt(0.01 * n * n / math.pi)
    cases = (("cost up by 40", lambda c: np.minimum(c + 40.0, 253.0)),
             ("cost up to 240", lambda c: np.full_like(c, 240.0)),
             ("cost down by 40", lambda c: np.maximum(c - 40.0, 0.0)),
             ("cost down to 0", lambda c: np.zeros_like(c)),
             ("becomes lethal", lambda c: np.full_like(c, LETHAL)))
    astar = AStarPlanner()
    for where, ahead in (("robot in contact", radius - 1.5), ("just ahead", radius + 0.02 * n)):
        for label, change in cases:
            if label == "becomes lethal" and where == "robot in contact":
                continue  # the robot would stand inside a wall
            td = ta = math.inf
            for _ in range(repeats):
                f = GridCostField(base)
                goal = f.cell_center(n - 1, n - 1)
                d = DStarLitePlanner(settle=settle)
                first = d.plan(f, f.cell_center(0, 0), goal)
                k = max(2, n // 50)
                robot = first.path[k]
                # the first path point at least `ahead` cells (euclidean) beyond the robot
                dist = np.hypot(*(first.path[k:] - robot).T) / f.resolution
                centre = f.world_to_cell(*first.path[k + int(np.argmax(dist >= ahead))])
                rows, cols = disk_cells(n, centre, 0.01)
                f.set_costs(rows, cols, change(f.costs[rows, cols]))
                t, rd = best_of(lambda: d.plan(f, robot, goal), 1)
                td = min(td, t)
                t, ra = best_of(lambda: astar.plan(f, robot, goal), 1)
                ta = min(ta, t)
                assert math.isclose(rd.cost, ra.cost, rel_tol=1e-9) and rd.extras["repaired"]
            out.append({"settle": settle, "placement": where, "case": label, "changed_cells": int(rows.size),
                        "dstar_repair_s": td,
                        "astar_scratch_s": ta, "speedup": ta / td, "dstar_expansions": rd.expansions,
                        "astar_expansions": ra.expansions, "dstar_initial_expansions": first.expansions})
    return out


def _changes(rng, n: int, frac: float, kind: str):
    if kind == "scattered":
        k = int(frac * n * n)
        flat = rng.choice(n * n - 2, k, replace=False) + 1
        return flat // n, flat % n
    # obstacles: disks of 0.25 % of the map each, at random places, until frac is covered
    mask = np.zeros((n, n), bool)
    rr, cc = np.mgrid[0:n, 0:n]
    radius = math.sqrt(0.0025 * n * n / math.pi)
    while mask.mean() < frac:
        r0, c0 = rng.integers(0, n, 2)
        mask |= (rr - r0) ** 2 + (cc - c0) ** 2 <= radius**2
    mask[0, 0] = mask[-1, -1] = False
    return np.nonzero(mask)


def bench_restart_threshold(n: int, repeats: int, settle: str = "lazy") -> list[dict]:
    """Repair time against a fresh D* Lite search, for a growing fraction of changed cells, both
    scattered (the worst case for repair) and as obstacles (what a belief update does), after a
    first search that settled the map as ``settle`` says."""
    base = np.random.default_rng(2).uniform(0, 200, (n, n))
    rows_out = []
    for kind in ("obstacles", "scattered"):
        for frac in (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4):
            tr = tf = math.inf
            for rep in range(repeats):
                f = GridCostField(base)
                d = DStarLitePlanner(restart_fraction=1.0, settle=settle)
                s, g = f.cell_center(0, 0), f.cell_center(n - 1, n - 1)
                d.plan(f, s, g)
                rng = np.random.default_rng(rep)
                rows, cols = _changes(rng, n, frac, kind)
                f.set_costs(rows, cols, rng.uniform(0, 200, rows.size))
                t, _ = best_of(lambda: d.plan(f, s, g), 1)
                tr = min(tr, t)
                # what 'auto' would restart with: a goal-directed search (lazy), not settling the map
                t, fresh = best_of(lambda: DStarLitePlanner(settle="lazy").plan(f, s, g), 1)
                tf = min(tf, t)
            ratio = tr / tf
            rows_out.append({"settle": settle, "kind": kind, "changed_fraction": frac, "changed_cells": int(rows.size),
                             "repair_s": tr, "fresh_s": tf, "repair_over_fresh": ratio,
                             "fresh_expansions": fresh.expansions,
                             # a repair costs about this many fresh-search expansions per changed cell
                             "expansions_per_changed_cell": ratio * fresh.expansions / rows.size})
    return rows_out


def bench_jit() -> dict:
    """First-call cost in a fresh process: with the on-disk cache, and compiling from nothing."""
    code = ("import time; t=time.perf_counter(); import numpy as np; from vegplan import GridCostField; "
            "from vegplan.plugins.astar.planner import AStarPlanner; "
            "from vegplan.plugins.dstar_lite.planner import DStarLitePlanner; f=GridCostField(np.zeros((4,4))); "
            "AStarPlanner().plan(f,(0.5,0.5),(3.5,3.5)); d=DStarLitePlanner(); d.plan(f,(0.5,0.5),(3.5,3.5)); "
            "f.set_costs([1],[1],10.0); d.plan(f,(0.5,0.5),(3.5,3.5)); print(time.perf_counter()-t)")
    cached = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        cold = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                    env=env).stdout)
    return {"first_call_with_disk_cache_s": cached, "first_call_compiling_s": cold}


def bench_memory(n: int) -> dict:
    f = GridCostField(np.random.default_rng(3).uniform(0, 200, (n, n)))
    s, g = f.cell_center(0, 0), f.cell_center(n - 1, n - 1)
    tracemalloc.start()
    AStarPlanner().plan(f, s, g)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    d = DStarLitePlanner()
    d.plan(f, s, g)
    f.set_costs([n // 2], [n // 2], 250.0)
    d.plan(f, s, g)  # a repair allocates its scratch
    arrays = [d._gr, d._hk1, d._hk2, d._pos, d._hc, d._tl] + [getattr(d, k) for k in ("_lk", "_lc") if hasattr(d, k)]
    held = sum(a.nbytes for a in arrays)  # mapped; resident only as far as the search reached
    scratch = d._mark.nbytes + d._buf.nbytes
    cells = n * n
    return {"grid": f"{n}x{n}", "astar_peak_bytes_per_cell": peak / cells,
            "dstar_lite_state_bytes_per_cell": held / cells,
            "dstar_lite_repair_scratch_bytes_per_cell": scratch / cells,
            "field_bytes_per_cell": (f.costs.nbytes + f.multipliers.nbytes) / cells}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grids, one repeat")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    n, rep, mem_n = (200, 1, 400) if args.quick else (1000, 5, 2000)
    warm_up()
    results = {"astar_vs_scipy": bench_astar_vs_scipy(n, rep),
               "dstar_first": bench_dstar_first(n, rep),
               "dstar_repair": bench_dstar_repair(n, rep) + bench_dstar_repair(n, rep, "eager"),
               "dstar_restart_threshold": [r for mode in ("lazy", "eager") for r in
                                           bench_restart_threshold(n // 2 if not args.quick else n, max(1, rep // 2),
                                                                   mode)],
               "jit": bench_jit(), "memory": bench_memory(mem_n)}
    a = results["astar_vs_scipy"]
    print(f"A* vs scipy Dijkstra, {a['grid']} random costs, corner to corner:")
    print(f"  A* {a['astar_s'] * 1e3:.1f} ms ({a['astar_expansions']} expansions, "
          f"{a['astar_expansions_per_s'] / 1e6:.2f} M/s), scipy {a['scipy_dijkstra_s'] * 1e3:.1f} ms: "
          f"ratio {a['ratio_astar_over_scipy']:.2f}x")
    print(f"  the paper's 148,523 expansions (10.1 s there): {a['paper_148523_expansions_s'] * 1e3:.1f} ms here "
          f"({a['paper_speedup']:.0f}x faster)")
    df = results["dstar_first"]
    for mode, what in (("lazy", "stopping at the start (default)"), ("eager", "settling the map")):
        r = df[mode]
        print(f"D* Lite first search, {what}: {r['dstar_first_s'] * 1e3:.1f} ms ({r['dstar_first_expansions']} "
              f"expansions, {r['dstar_expansions_per_s'] / 1e6:.2f} M/s), {r['ratio_dstar_over_astar']:.2f}x A*'s "
              f"{df['astar_s'] * 1e3:.1f} ms ({df['astar_expansions']} expansions)")
    print("D* Lite repair after one obstacle (1 % of the map) near the robot changed, vs A* from scratch:")
    for r in results["dstar_repair"]:
        print(f"  {r['settle']:5s} {r['placement']:16s} {r['case']:16s} {r['changed_cells']} cells: repair "
              f"{r['dstar_repair_s'] * 1e3:.1f} ms ({r['dstar_expansions']} exp) vs A* "
              f"{r['astar_scratch_s'] * 1e3:.1f} ms ({r['astar_expansions']} exp): {r['speedup']:.1f}x")
    print("D* Lite restart threshold: repair time / fresh search time, by kind and amount of change")
    for r in results["dstar_restart_threshold"]:
        print(f"  {r['settle']:5s} {r['kind']:9s} {r['changed_fraction']:6.1%} changed: {r['repair_over_fresh']:.2f} "
              f"of a goal-directed fresh search, {r['expansions_per_changed_cell']:.1f} fresh expansions per "
              "changed cell")
    j = results["jit"]
    print(f"JIT: first call in a new process {j['first_call_with_disk_cache_s']:.2f} s with the disk cache, "
          f"{j['first_call_compiling_s']:.2f} s compiling")
    mm = results["memory"]
    print(f"Memory on {mm['grid']}: A* peak {mm['astar_peak_bytes_per_cell']:.1f} B/cell, D* Lite state "
          f"{mm['dstar_lite_state_bytes_per_cell']:.1f} B/cell + {mm['dstar_lite_repair_scratch_bytes_per_cell']:.1f} B/cell repair scratch; the field itself "
          f"{mm['field_bytes_per_cell']:.0f} B/cell")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    with _results.recorded("bench_grid"):
        main()
