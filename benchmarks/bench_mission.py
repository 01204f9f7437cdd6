"""Mission speed: the default ``vegplan run`` end to end, kinematic missions, and replanning
latency in the loop for A* and D* Lite.

- the README's main job (``vegplan run``: ``field``, PyBullet, D* Lite) in a fresh process, wall
  time with imports and JIT (numba's disk cache warm, as after the first run), and the simulated
  time over the wall time of the mission itself;
- a kinematic mission on ``field`` (wall time, in-process, after a warm-up mission);
- per replan (median and max, ms) for ``astar`` and ``dstar_lite`` in the loop on ``field``,
  ``resistance_zone`` and larger random fields, on the kinematic simulator.

    python benchmarks/bench_mission.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan.generate import random_scenario
from vegplan.mission import MissionConfig, run_mission


def default_run() -> dict:
    exe = os.path.join(os.path.dirname(sys.executable), "vegplan")
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([exe, "run", "--no-plot", "-q"], cwd=d, capture_output=True)  # warm numba's cache
        t = time.perf_counter()
        out = subprocess.run([exe, "run", "--json", "--plot", "m.png"], cwd=d, capture_output=True, text=True)
        wall = time.perf_counter() - t
    rep = json.loads(out.stdout)
    return {"wall_s": wall, "mission_wall_s": rep["wall_s"], "time_driven_s": rep["time_driven_s"],
            "sim_over_wall": rep["time_driven_s"] / rep["wall_s"], "reached": rep["reached"]}


def kinematic_field() -> dict:
    run_mission(MissionConfig("field", simulator="kinematic"))  # warm-up
    best = min((run_mission(MissionConfig("field", simulator="kinematic")).wall_s for _ in range(3)))
    return {"wall_s": best}


def latency(quick: bool) -> list[dict]:
    worlds = [("field", "field"), ("resistance_zone", "resistance_zone"),
              ("random 60x45 m @0.1", random_scenario(7, (60.0, 45.0), 270, 0.1))]
    if not quick:
        worlds.append(("random 100x100 m @0.1", random_scenario(8, (100.0, 100.0), 1000, 0.1)))
    rows = []
    for label, s in worlds:
        for planner in ("astar", "dstar_lite"):
            r = run_mission(MissionConfig(s, planner=planner, simulator="kinematic", seed=1))
            t = np.asarray(r.plan_times_s) * 1e3
            rows.append({"world": label, "planner": planner, "replans": r.replans, "first_ms": float(t[0]),
                         "median_ms": float(np.median(t[1:])) if len(t) > 1 else None,
                         "max_ms": float(t[1:].max()) if len(t) > 1 else None, "reached": r.reached})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    d = default_run()
    print(f"vegplan run (field, pybullet, dstar_lite): {d['wall_s']:.1f} s wall in a fresh process "
          f"(mission itself {d['mission_wall_s']:.1f} s), {d['time_driven_s']:.1f} s driven: "
          f"simulated / wall = {d['sim_over_wall']:.1f}, reached {d['reached']}")
    k = kinematic_field()
    print(f"kinematic mission on field: {k['wall_s']:.2f} s wall")
    rows = latency(a.quick)
    print("\n| world | planner | replans | first plan (ms) | replan median (ms) | replan max (ms) | reached |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        med = f"{r['median_ms']:.2f}" if r["median_ms"] is not None else "-"
        mx = f"{r['max_ms']:.2f}" if r["max_ms"] is not None else "-"
        print(f"| {r['world']} | {r['planner']} | {r['replans']} | {r['first_ms']:.1f} | {med} | {mx} | {r['reached']} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"default_run": d, "kinematic_field": k, "latency": rows}, fh, indent=2)


if __name__ == "__main__":
    with _results.recorded("bench_mission", markdown=True):
        main()
