"""Scale benchmark: random polygon fields from 40 m x 30 m to 400 m x 400 m at 0.2 m and 0.1 m.

For each row (its own subprocess, so that peak RSS is the row's): scenario generation, the
costmap build (``costmap_for``, raster included), the raster alone, one ``InstanceCosts.observe``
plus ``ScenarioCostmap.update``, a fresh A* from start to goal, D* Lite's first search (the default,
lazy: goal-directed; and ``settle="eager"``, settling the whole map, where the tree has it), its replan
after an observe (the observed obstacle: the first obstacle on the current path, the robot standing
at its edge), its repair after a change to one obstacle's cells (the next obstacle on the path, cost
up by 40), and peak RSS per cell. Times are the best of interleaved repeats and are also given as
ratios to a fresh A* in the same process (the machines are shared and noisy): from start to goal
for the build, the update and D* Lite's first search; from the robot's position, on the same field,
for D* Lite's replan and repair (the same query).

Only public APIs are used, and those that older checkouts lack are guarded, so the same script
measures a "before" tree too::

    python benchmarks/bench_scale.py                      # all rows (~10 to 20 minutes)
    python benchmarks/bench_scale.py --quick              # two small rows, one repeat
    python benchmarks/bench_scale.py --json after.json
    python benchmarks/bench_scale.py --memory             # costmap + D* Lite only, RSS per cell
    git worktree add /tmp/vegplan-before 0a834ec
    PYTHONPATH=/tmp/vegplan-before python benchmarks/bench_scale.py --json before.json
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

ROWS = [  # (width m, height m, resolution m, obstacles): about 4,000 obstacles per 200 m x 200 m
    (40.0, 30.0, 0.2, 40), (40.0, 30.0, 0.1, 40),
    (100.0, 100.0, 0.2, 1000), (100.0, 100.0, 0.1, 1000),
    (200.0, 200.0, 0.2, 4000), (200.0, 200.0, 0.1, 4000),
    (400.0, 400.0, 0.2, 20000), (400.0, 400.0, 0.1, 20000),
]
QUICK_ROWS = [(40.0, 30.0, 0.2, 40), (100.0, 100.0, 0.2, 1000)]


def _random_scenario():
    """``vegplan.generate.random_scenario``, or this checkout's copy of it on trees that predate it
    (it only needs ``vegplan.scenario`` and ``vegplan.types``, which those have)."""
    try:
        from vegplan.generate import random_scenario
        return random_scenario
    except ImportError:
        path = Path(__file__).resolve().parents[1] / "vegplan" / "generate.py"
        spec = importlib.util.spec_from_file_location("vegplan.generate", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules["vegplan.generate"] = mod
        spec.loader.exec_module(mod)
        return mod.random_scenario


def _maxrss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _first_obstacle_on(path: np.ndarray, cm, scenario, field, skip=()) -> tuple[int, int] | None:
    """(obstacle, path index) of the first obstacle whose cells the path enters, lowest index on ties."""
    rows, cols = field.shape
    ncols = cols
    rc = np.array([field.world_to_cell(x, y) for x, y in path])
    flat = rc[:, 0] * ncols + rc[:, 1]
    r = scenario.footprint_radius
    b = np.array([o.polygon.bounds for o in scenario.obstacles]).reshape(-1, 4)
    for k, (x, y) in enumerate(path):
        cand = np.nonzero((b[:, 0] - r <= x) & (x <= b[:, 2] + r) & (b[:, 1] - r <= y) & (y <= b[:, 3] + r))[0]
        for i in cand:
            if int(i) in skip:
                continue
            cells = np.asarray(cm.cells[i])
            j = np.searchsorted(cells, flat[k])
            if j < cells.size and cells[j] == flat[k]:
                return int(i), k
    return None


def run_row(width: float, height: float, res: float, n_obs: int, repeats: int, seed: int, eager: bool = True) -> dict:
    from vegplan import costmap_for, make_planner
    from vegplan.beliefs import InstanceCosts
    from vegplan.geometry import obstacle_cells

    random_scenario = _random_scenario()

    def pipeline(scn, reps):
        """Everything timed below, once (also the JIT warm-up on a tiny field)."""
        out: dict = {}
        rng = np.random.default_rng(seed)
        state0 = InstanceCosts.draw(scn.prior_beliefs(), scn.obstacle_types(), rng)
        t_load, cm = _timed(lambda: costmap_for(scn, state0))
        out["load_s"] = t_load
        out["rss_costmap"] = _maxrss()
        field = cm.field
        astar = make_planner("astar")
        best = dict(astar_s=math.inf, update_s=math.inf, dstar_first_s=math.inf, dstar_first_eager_s=math.inf,
                    dstar_replan_s=math.inf, dstar_repair_s=math.inf, astar_after_s=math.inf, astar_repair_s=math.inf)
        notes: list[str] = []
        d = None
        for rep in range(reps):
            cm.update(state0)  # the same field for every repeat
            d = None  # (one D* Lite at a time: the peak RSS is one planner's)
            gc.collect()
            if eager:
                try:  # the first search settling the whole map, as D* Lite's before lazy settling
                    de = make_planner("dstar_lite", settle="eager")
                except Exception as e:  # a tree without the option
                    notes.append(f"dstar eager: {type(e).__name__}: {e}")
                else:
                    t, _ = _timed(lambda: de.plan(field, scn.start, scn.goal))
                    best["dstar_first_eager_s"] = min(best["dstar_first_eager_s"], t)
                    del de
                    gc.collect()
            t, ra = _timed(lambda: astar.plan(field, scn.start, scn.goal))
            best["astar_s"] = min(best["astar_s"], t)
            out["astar_cost"], out["astar_expansions"] = ra.cost, ra.expansions
            try:
                d = make_planner("dstar_lite")
                t, rd = _timed(lambda: d.plan(field, scn.start, scn.goal))
                best["dstar_first_s"] = min(best["dstar_first_s"], t)
                if not rd.ok:
                    notes.append(f"dstar first: {rd.status.value}")
                    continue
                path = rd.path
            except Exception as e:  # the lead rewrites D* Lite meanwhile: report, do not stop
                notes.append(f"dstar first: {type(e).__name__}: {e}")
                d, path = None, ra.path
            hit = _first_obstacle_on(path, cm, scn, field)
            if hit is None:
                notes.append("no obstacle on the path")
                continue
            i, k = hit
            robot = path[max(k - 1, 0)]  # at the obstacle's edge: the contact that measures it
            measured = float(np.clip(rng.normal(scn.prior_beliefs()[scn.obstacle_types()[i]].mean, 10.0), 0, 253))
            obs_rng = np.random.default_rng(seed + 100 + rep)

            def observe_update():
                st, changed = state0.observe(i, measured, obs_rng)
                cm.update(st, changed)
                return st
            t, st = _timed(observe_update)
            best["update_s"] = min(best["update_s"], t)
            out["update_changed_cells"] = int(field.changes_since(field.version - 1)[0].size)
            t, ra2 = _timed(lambda: astar.plan(field, robot, scn.goal))
            best["astar_after_s"] = min(best["astar_after_s"], t)
            if d is None:
                continue
            try:
                t, rd2 = _timed(lambda: d.plan(field, robot, scn.goal))
                best["dstar_replan_s"] = min(best["dstar_replan_s"], t)
                out["dstar_replan_rel_err"] = (rd2.cost - ra2.cost) / ra2.cost if ra2.ok else None
                hit2 = _first_obstacle_on(rd2.path, cm, scn, field, skip=(i,))
                if hit2 is None:
                    notes.append("no second obstacle on the path")
                    continue
                j = hit2[0]
                costs = st.costs.copy()
                costs[j] = min(costs[j] + 40.0, 253.0)
                cm.update(costs, [j])
                out["repair_changed_cells"] = int(field.changes_since(field.version - 1)[0].size)
                t, rd3 = _timed(lambda: d.plan(field, robot, scn.goal))
                best["dstar_repair_s"] = min(best["dstar_repair_s"], t)
                t, ra3 = _timed(lambda: astar.plan(field, robot, scn.goal))
                best["astar_repair_s"] = min(best["astar_repair_s"], t)
                out["dstar_repair_rel_err"] = (rd3.cost - ra3.cost) / ra3.cost if ra3.ok else None
            except Exception as e:
                notes.append(f"dstar replan/repair: {type(e).__name__}: {e}")
            d = None
            gc.collect()
        out.update({k: (v if math.isfinite(v) else None) for k, v in best.items()})
        out["notes"] = sorted(set(notes))
        return out, cm

    # JIT warm-up (numba disk cache or compile) on a tiny field, then the baseline
    for k in range(10):  # a tiny field whose path meets two obstacles, so that every step compiles
        warm = random_scenario(seed + k, (12.0, 10.0), 30, 0.2)
        if not pipeline(warm, 1)[0]["notes"]:
            break
    obstacle_cells([o.polygon for o in warm.obstacles], warm.grid_shape, warm.resolution, warm.origin,
                   warm.footprint_radius)
    gc.collect()
    base = _maxrss()

    t_gen, scn = _timed(lambda: random_scenario(seed, (width, height), n_obs, res))
    out, cm = pipeline(scn, repeats)
    rows, cols = scn.grid_shape
    cells = rows * cols
    peak = _maxrss()
    polys = [o.polygon for o in scn.obstacles]
    del cm
    gc.collect()
    t_raster, _ = _timed(lambda: obstacle_cells(polys, scn.grid_shape, scn.resolution, scn.origin,
                                                scn.footprint_radius))
    out.update({"size_m": f"{width:g} x {height:g}", "resolution_m": res, "cells": cells, "obstacles": n_obs,
                "repeats": repeats, "gen_s": t_gen, "raster_s": t_raster,
                "costmap_rss_bytes_per_cell": (out.pop("rss_costmap") - base) / cells,
                "peak_rss_bytes_per_cell": (peak - base) / cells, "baseline_rss_mb": base / 2**20})
    a = out["astar_s"]
    for k in ("load_s", "raster_s", "update_s", "dstar_first_s", "dstar_first_eager_s"):
        out[k.replace("_s", "_over_astar")] = out[k] / a if out.get(k) is not None else None
    # a replan and a repair against a fresh A* of the same query (from the robot, on the same field)
    for k, ref in (("dstar_replan_s", "astar_after_s"), ("dstar_repair_s", "astar_repair_s")):
        ok = out.get(k) is not None and out.get(ref)
        out[k.replace("_s", "_over_astar")] = out[k] / out[ref] if ok else None
    return out


def memory_row(width: float, height: float, res: float, n_obs: int, seed: int) -> dict:
    """Peak RSS growth (bytes per cell) of the costmap and D* Lite alone, in a fresh process: the
    costmap, D* Lite's first search, an observe + update, the replan, one obstacle's change and
    the repair (no A*, whose arrays the timing rows add to the peak)."""
    from vegplan import costmap_for, make_planner
    from vegplan.beliefs import InstanceCosts

    random_scenario = _random_scenario()
    warm = random_scenario(seed, (12.0, 10.0), 30, 0.2)  # compile / load every kernel first
    st = InstanceCosts.draw(warm.prior_beliefs(), warm.obstacle_types(), np.random.default_rng(seed))
    wcm = costmap_for(warm, st)
    wd = make_planner("dstar_lite")
    wd.plan(wcm.field, warm.start, warm.goal)
    wcm.update(st.observe(0, 10.0, np.random.default_rng(1))[0])
    wd.plan(wcm.field, warm.start, warm.goal)
    del wcm, wd
    scn = random_scenario(seed, (width, height), n_obs, res)
    gc.collect()
    base = _maxrss()
    rng = np.random.default_rng(seed)
    state = InstanceCosts.draw(scn.prior_beliefs(), scn.obstacle_types(), rng)
    cm = costmap_for(scn, state)
    after_costmap = _maxrss()
    d = make_planner("dstar_lite")
    r = d.plan(cm.field, scn.start, scn.goal)
    hit = _first_obstacle_on(r.path, cm, scn, cm.field) if r.ok else None
    notes = []
    if hit is not None:
        i, k = hit
        robot = r.path[max(k - 1, 0)]
        state, changed = state.observe(i, 50.0, rng)
        cm.update(state, changed)
        r2 = d.plan(cm.field, robot, scn.goal)
        hit2 = _first_obstacle_on(r2.path, cm, scn, cm.field, skip=(i,)) if r2.ok else None
        if hit2 is not None:
            costs = state.costs.copy()
            costs[hit2[0]] = min(costs[hit2[0]] + 40.0, 253.0)
            cm.update(costs, [hit2[0]])
            d.plan(cm.field, robot, scn.goal)
        else:
            notes.append("no second obstacle on the path")
    else:
        notes.append("no obstacle on the path")
    cells = scn.grid_shape[0] * scn.grid_shape[1]
    return {"size_m": f"{width:g} x {height:g}", "resolution_m": res, "cells": cells, "obstacles": n_obs,
            "costmap_bytes_per_cell": (after_costmap - base) / cells,
            "costmap_dstar_bytes_per_cell": (_maxrss() - base) / cells, "notes": notes}


def _fmt(v, spec=".3f"):
    return "-" if v is None else format(v, spec)


def table(results: list[dict]) -> str:
    head = ("| field | res (m) | cells | obstacles | gen (s) | load (s) | raster (s) | observe+update (s) | A* (s) "
            "| D* first (s) | D* first, eager (s) | D* replan (s) | D* repair (s) | costmap RSS (B/cell) "
            "| peak RSS (B/cell) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        if "error" in r:
            lines.append(f"| {r['size_m']} | {r['resolution_m']} | | {r['obstacles']} | error: {r['error']} |")
            continue

        def rt(k):
            ratio = r.get(k.replace("_s", "_over_astar"))
            return f"{_fmt(r.get(k))} ({_fmt(ratio, '.2f')}x)"
        lines.append(f"| {r['size_m']} m | {r['resolution_m']} | {r['cells'] / 1e6:.2f}M | {r['obstacles']} "
                     f"| {_fmt(r['gen_s'], '.2f')} | {rt('load_s')} | {rt('raster_s')} | {rt('update_s')} "
                     f"| {_fmt(r['astar_s'])} | {rt('dstar_first_s')} | {rt('dstar_first_eager_s')} "
                     f"| {rt('dstar_replan_s')} | {rt('dstar_repair_s')} "
                     f"| {_fmt(r['costmap_rss_bytes_per_cell'], '.1f')} | {_fmt(r['peak_rss_bytes_per_cell'], '.1f')} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small rows, one repeat")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--repeats", type=int, default=3, help="repeats per row (2 on the 16M-cell rows)")
    ap.add_argument("--max-cells", type=float, default=math.inf, help="skip rows with more cells than this")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-eager", action="store_true",
                    help="skip D* Lite's eager first search (settling the whole map: 2 to 9 s a repeat at 4M to "
                         "16M cells)")
    ap.add_argument("--memory", action="store_true",
                    help="measure peak RSS of the costmap and D* Lite alone, per row (no timings)")
    ap.add_argument("--row", nargs=4, type=float, metavar=("W", "H", "RES", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.row:
        w, h, res, n = args.row
        out = (memory_row(w, h, res, int(n), args.seed) if args.memory
               else run_row(w, h, res, int(n), args.repeats, args.seed, not args.no_eager))
        print(json.dumps(out))
        return
    rows = QUICK_ROWS if args.quick else ROWS
    if args.memory:
        print("| field | res (m) | cells | obstacles | costmap (B/cell) | costmap + D* Lite (B/cell) |")
        print("|---|---|---|---|---|---|")
        for w, h, res, n in rows:
            if round(w / res) * round(h / res) > args.max_cells:
                continue
            cmd = [sys.executable, __file__, "--memory", "--row", str(w), str(h), str(res), str(n),
                   "--seed", str(args.seed)]
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                print(f"| {w:g} x {h:g} m | {res} | | {n} | error: {(p.stderr.strip().splitlines() or ['?'])[-1]} |")
                continue
            r = json.loads(p.stdout.strip().splitlines()[-1])
            print(f"| {r['size_m']} m | {res} | {r['cells'] / 1e6:.2f}M | {n} | {r['costmap_bytes_per_cell']:.1f} "
                  f"| {r['costmap_dstar_bytes_per_cell']:.1f} |" + (f" {'; '.join(r['notes'])}" if r["notes"] else ""))
        return
    results = []
    for w, h, res, n in rows:
        cells = round(w / res) * round(h / res)
        if cells > args.max_cells:
            continue
        reps = 1 if args.quick else (min(args.repeats, 2) if cells > 8e6 else args.repeats)
        cmd = [sys.executable, __file__, "--row", str(w), str(h), str(res), str(n), "--repeats", str(reps),
               "--seed", str(args.seed)] + (["--no-eager"] if args.no_eager else [])
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            r = {"size_m": f"{w:g} x {h:g}", "resolution_m": res, "obstacles": n,
                 "error": (p.stderr.strip().splitlines() or ["?"])[-1]}
        else:
            r = json.loads(p.stdout.strip().splitlines()[-1])
        results.append(r)
        print(f"{r['size_m']} m at {res} m: done", file=sys.stderr, flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
    print(table(results))
    print()
    print("| field | res (m) | cells changed by the observe | by the one-obstacle change | D* replan cost vs A* | D* repair cost vs A* |")
    print("|---|---|---|---|---|---|")
    for r in results:
        if "error" in r:
            continue
        print(f"| {r['size_m']} m | {r['resolution_m']} | {r.get('update_changed_cells', '-')} "
              f"| {r.get('repair_changed_cells', '-')} | {_fmt(r.get('dstar_replan_rel_err'), '+.1e')} "
              f"| {_fmt(r.get('dstar_repair_rel_err'), '+.1e')} |")
    for r in results:
        if r.get("notes"):
            print(f"{r['size_m']} m at {r['resolution_m']} m: {'; '.join(r['notes'])}")


if __name__ == "__main__":
    with _results.recorded("bench_scale", modes=("--memory",), markdown=True):
        main()
