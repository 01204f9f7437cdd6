"""Missions as the world grows: generated belt fields from 40 m x 30 m to 700 m x 700 m, kinematic and PyBullet.

Each row is one learning mission (D* Lite, seed 0) on a field from
:func:`vegplan.generate.generate_scenario` (density 9 obstacles per 100 m^2, as ``field``; 3 belts
across the way, so that every path crosses vegetation and trees), run in its own subprocess so
that its peak RSS is its own. It reports, in wall-clock seconds:

- start-up by part: ``generate`` (the field), ``load`` (the field written as TOML and read back
  with ``load_scenario``: the TOML parse and the checks, as a user's file; the writing is not
  counted), ``costmap`` (``costmap_for``, raster included), ``planner`` (made and warmed up),
  ``sim_reset`` (PyBullet: the ground and the Husky ``load``, the solids' bodies ``solids``, the
  drag calibration ``calibrate``, done before and not counted in the reset), ``sensor`` (the
  contact sensor the simulator builds in its first reset, included in ``sim_reset``; the mission
  builds none of its own: it reads the simulator's ``Proprioception.overlaps``), ``voi`` (the
  learner's value of information before the first plan: an A* per type weighed; its route
  probe's coarse raster and planner are in ``costmap`` and ``planner``); ``startup`` is load +
  costmap + planner + sim_reset + voi;
- in the loop: ``sim_step`` (``Simulator.step``, its contact queries included), ``contact``
  (every ``ContactSensor`` query: the simulator's, one per control step, PyBullet's drag checks
  at ``contact_hz`` and the kinematic simulator's solid bisections included; ``contact_pct`` its
  share of the loop), ``follower`` (``PurePursuit.command``), ``planning`` (every plan),
  ``updates`` (the learner's ``observe`` and ``ScenarioCostmap.update``);
- the real-time factor (simulated time driven / wall time of the loop, and / the whole mission
  with its start-up), and peak RSS.

A third table, ``--worker``, runs ``field`` missions (kinematic, D* Lite) one after another in
this process, as a bench worker does (the contact world shared), for the learners ``explore`` and
``paper``: the wall time per mission (min and median of 7 after a warm-up), the shares of contact
sensing and of the follower, and the median over that of a fixed pure-Python reference loop timed
between the missions (a ratio that the shared machine's load moves less).

The mission's parts are read from the timings its events carry (``Ended.timings``, a
:class:`vegplan.mission.MissionTimings`; ``Measured.fuse_s``): nothing in the mission is patched.
Contact sensing happens inside the simulator plugin, where no mission event can see it: the
``contact`` and ``sensor`` columns alone time the geometry's public ``ContactSensor`` (its
``__init__`` and ``overlaps_xyyaw``, where every query ends) by wrapping them (a wrapper's own
cost is small beside a query's).

A second table, ``--steps``, measures PyBullet's time per 240 Hz substep as the number of solid
obstacles grows, with the solids built as static triangle meshes (``solids="mesh"``, the default)
and as one static convex body per part (``solids="convex"``, the former world), as a ratio in one
process (the machine is shared and noisy)::

    .venv/bin/python benchmarks/bench_mission_scale.py --quick        # under a minute
    .venv/bin/python benchmarks/bench_mission_scale.py                # every row (many minutes)
    .venv/bin/python benchmarks/bench_mission_scale.py --rows 400x400:pybullet --json out.json
    .venv/bin/python benchmarks/bench_mission_scale.py --steps        # the substep table only
    .venv/bin/python benchmarks/bench_mission_scale.py --worker       # the field-mission table only
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import resource
import subprocess
import sys
import time
from typing import Any

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

SIZES = [(40.0, 30.0), (100.0, 100.0), (200.0, 200.0), (400.0, 400.0), (700.0, 700.0)]
SIMS = ("kinematic", "pybullet")
QUICK = ["40x30:kinematic", "40x30:pybullet", "100x100:kinematic", "100x100:pybullet"]
STEP_SIDES = [40.0, 100.0, 200.0, 300.0, 400.0]
QUICK_STEP_SIDES = [40.0, 100.0, 200.0]
DENSITY = 9.0
BELTS = 3


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB


class _Clock:
    """Accumulated wall time and call counts per part, of the functions wrapped."""

    def __init__(self) -> None:
        self.s: dict[str, float] = {}
        self.n: dict[str, int] = {}

    def wrap(self, owner: Any, attr: str, part: str) -> None:
        """Replace ``owner.attr`` (a function or method) with a timed copy."""
        fn = getattr(owner, attr)

        @functools.wraps(fn)
        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.s[part] = self.s.get(part, 0.0) + (time.perf_counter() - t0)
                self.n[part] = self.n.get(part, 0) + 1

        setattr(owner, attr, timed)


def run_row(width: float, height: float, sim_name: str, resolution: float, seed: int, solids: str = "mesh",
            sim_time_limit_s: float | None = None, sim_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One mission, timed by part (see the module); ``sim_options`` go to the simulator."""
    t_gen = time.perf_counter()
    from vegplan.generate import generate_scenario

    sc = generate_scenario(seed, size_m=(width, height), density=DENSITY, belts=BELTS, resolution=resolution)
    t_gen = time.perf_counter() - t_gen

    import tempfile
    from pathlib import Path

    from vegplan.generate import write_scenario
    from vegplan.geometry.contact import ContactSensor
    from vegplan.mission import Ended, MissionConfig, iter_mission
    from vegplan.sim.base import SimWorld
    from vegplan.scenario import load_scenario

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "field.toml"
        write_scenario(path, sc)
        t_load = time.perf_counter()
        sc = load_scenario(path)
        t_load = time.perf_counter() - t_load

    clock = _Clock()
    calibrate_s = 0.0
    if sim_name == "pybullet":
        from vegplan.sim.bullet import BulletSimulator

        calibrate_s = BulletSimulator().warm_up()  # once per process: not a part of any mission
    clock.wrap(ContactSensor, "__init__", "sensor")  # inside the simulator: no event sees them
    clock.wrap(ContactSensor, "overlaps_xyyaw", "contact")  # every query ends here

    options = {**({"solids": solids} if sim_name == "pybullet" else {}), **(sim_options or {})}
    cfg = MissionConfig(sc, planner="dstar_lite", simulator=sim_name, seed=seed, simulator_options=options,
                        time_limit_s=sim_time_limit_s or 3.0 * width + 120.0, stuck_after_s=20.0)
    t0 = time.perf_counter()
    end = None
    for ev in iter_mission(cfg):
        if isinstance(ev, Ended):
            end = ev
    wall = time.perf_counter() - t0
    assert end is not None and end.timings is not None
    report, t = end.report, end.timings
    loop = t.loop_s
    s = clock.s
    world = SimWorld.draw(sc, np.random.default_rng(0))
    row: dict[str, Any] = {
        "size": f"{width:g}x{height:g}", "sim": sim_name if sim_name != "pybullet" or solids == "mesh"
        else f"pb-{solids}", "sim_options": dict(sim_options or {}), "resolution_m": resolution,
        "obstacles": len(sc.obstacles), "solids": int(np.sum(world.true_slowdowns >= 1.0)),
        "cells": int(round(width / resolution) * round(height / resolution)),
        "end": report.end.value, "sim_time_s": report.time_driven_s, "distance_m": report.distance_m,
        "replans": report.replans, "measurements": len(report.measurements),
        "generate_s": t_gen, "load_s": t_load, "costmap_s": t.costmap_s, "planner_s": t.planner_s,
        "calibrate_s": calibrate_s, "sim_reset_s": t.sim_reset_s, "sensor_s": s.get("sensor", 0.0),
        "voi_s": t.voi_s,
        "startup_s": t_load + t.costmap_s + t.planner_s + t.sim_reset_s + t.voi_s,
        "sim_step_s": t.sim_step_s, "contact_s": s.get("contact", 0.0),
        "contact_pct": 100.0 * s.get("contact", 0.0) / max(loop, 1e-9),
        "follower_s": t.follower_s, "planning_s": t.planning_s,
        "updates_s": t.fuse_s, "loop_s": loop, "mission_wall_s": wall,
        "rtf_loop": report.time_driven_s / max(loop, 1e-9), "rtf_mission": report.time_driven_s / max(wall, 1e-9),
        "peak_rss_mb": _peak_rss_bytes() / 2**20,
    }
    return row


def step_table(sides: list[float], seed: int, max_convex_solids: int) -> list[dict[str, Any]]:
    """PyBullet's time per substep (ms) with the solids as meshes and as convex bodies, one process."""
    from vegplan.generate import generate_scenario
    from vegplan.sim.bullet import BulletSimulator
    from vegplan.sim.base import Command, SimWorld

    BulletSimulator().warm_up()
    rows = []
    for side in sides:
        h = 30.0 if side == 40.0 else side
        sc = generate_scenario(seed, size_m=(side, h), density=DENSITY, belts=BELTS)
        world = SimWorld.draw(sc, np.random.default_rng(0))
        n_solid = int(np.sum(world.true_slowdowns >= 1.0))
        row: dict[str, Any] = {"size": f"{side:g}x{h:g}", "solids": n_solid}
        for solids in ("mesh", "convex"):
            if solids == "convex" and n_solid > max_convex_solids:
                row[f"{solids}_ms"] = math.nan
                row[f"{solids}_bodies"] = None
                continue
            sim = BulletSimulator(odometry_noise_mps=0.0, solids=solids)
            try:
                t0 = time.perf_counter()
                sim.reset(world, sc.start, seed=0)
                row[f"{solids}_reset_s"] = time.perf_counter() - t0
                row[f"{solids}_bodies"] = sim._solid_bodies
                sim.step(Command(1.0, 0.0), 0.25)
                t0 = time.perf_counter()
                sim.step(Command(1.0, 0.0), 2.0)  # 480 substeps, driving off the start
                row[f"{solids}_ms"] = (time.perf_counter() - t0) / (2.0 * sim.physics_hz) * 1e3
            finally:
                sim.close()
        row["convex_over_mesh"] = row["convex_ms"] / row["mesh_ms"]
        rows.append(row)
        print(f"  {row['size']:>9} {n_solid:6d} solids: mesh {row['mesh_ms']:.3f} ms/substep "
              f"({row['mesh_bodies']} bodies), convex {row['convex_ms']:.3f} ms/substep: x{row['convex_over_mesh']:.1f}",
              file=sys.stderr, flush=True)
    return rows


def worker_table(runs: int = 7) -> list[dict[str, Any]]:
    """``field`` missions one after another in this process, as in a bench worker (see the module)."""
    import statistics

    from vegplan.geometry.contact import ContactSensor
    from vegplan.mission import Ended, MissionConfig, iter_mission
    from vegplan.scenario import load_scenario

    clock = _Clock()
    clock.wrap(ContactSensor, "overlaps_xyyaw", "contact")  # inside the simulator: no event sees it

    def mission(cfg: Any) -> Any:
        """Run it; its Ended event."""
        end = None
        for ev in iter_mission(cfg):
            if isinstance(ev, Ended):
                end = ev
        assert end is not None and end.timings is not None
        return end

    def reference() -> float:
        t0 = time.perf_counter()
        x = 0
        for i in range(200_000):
            x += i * i
        return time.perf_counter() - t0

    sc = load_scenario("field")
    rows = []
    for learner in ("explore", "paper"):
        mission(MissionConfig(sc, simulator="kinematic", seed=0, learner=learner))  # warm-up
        walls, refs, contact, follower = [], [], [], []
        for i in range(runs):
            refs.append(reference())
            clock.s.clear()
            t0 = time.perf_counter()
            end = mission(MissionConfig(sc, simulator="kinematic", seed=i % 3, learner=learner))
            walls.append(time.perf_counter() - t0)
            contact.append(clock.s.get("contact", 0.0) / walls[-1])
            follower.append(end.timings.follower_s / walls[-1])
        med = statistics.median(walls)
        rows.append({"learner": learner, "min_ms": 1e3 * min(walls), "median_ms": 1e3 * med,
                     "contact_pct": 100.0 * statistics.median(contact), "follower_pct": 100.0 * statistics.median(follower),
                     "reference_ms": 1e3 * statistics.median(refs), "over_reference": med / statistics.median(refs)})
    return rows


_COLS = [("size", "{:>9}"), ("sim", "{:>9}"), ("obstacles", "{:6d}"), ("solids", "{:5d}"), ("end", "{:>10}"),
         ("sim_time_s", "{:7.1f}"), ("generate_s", "{:6.2f}"), ("load_s", "{:6.2f}"), ("costmap_s", "{:6.2f}"),
         ("planner_s", "{:6.2f}"), ("calibrate_s", "{:6.2f}"), ("sim_reset_s", "{:6.2f}"), ("sensor_s", "{:6.2f}"), ("voi_s", "{:6.2f}"),
         ("startup_s", "{:6.2f}"), ("sim_step_s", "{:7.2f}"), ("contact_s", "{:6.2f}"), ("contact_pct", "{:5.1f}"),
         ("follower_s", "{:6.2f}"),
         ("planning_s", "{:7.2f}"), ("updates_s", "{:7.2f}"), ("rtf_loop", "{:6.1f}"), ("rtf_mission", "{:6.1f}"),
         ("peak_rss_mb", "{:7.0f}")]


def _print_table(rows: list[dict[str, Any]]) -> None:
    print(" ".join(f"{c:>{max(len(c), len(f.format(rows[0][c]) if rows else c))}}" for c, f in _COLS))
    for r in rows:
        cells = []
        for c, f in _COLS:
            w = max(len(c), len(f.format(r[c])))
            cells.append(f"{f.format(r[c]):>{w}}")
        print(" ".join(cells))


def _parse_row(spec: str) -> tuple[float, float, str]:
    size, _, sim = spec.partition(":")
    w, _, h = size.partition("x")
    if sim not in SIMS:
        raise SystemExit(f"unknown simulator in row {spec!r}: use one of {', '.join(SIMS)}")
    return float(w), float(h), sim


def main(argv: list[str] | None = None) -> int:
    """Run the rows (one subprocess each, one at a time) and the substep table; print both."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 m x 30 m and 100 m x 100 m only (under a minute)")
    ap.add_argument("--rows", nargs="+", metavar="WxH:SIM", help="rows to run, e.g. 400x400:pybullet")
    ap.add_argument("--resolution", type=float, default=0.2, help="costmap resolution (m)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", action="store_true", help="only the substep table")
    ap.add_argument("--no-steps", action="store_true", help="skip the substep table")
    ap.add_argument("--worker", action="store_true", help="only the field-mission (bench worker) table")
    ap.add_argument("--max-convex-solids", type=int, default=4000,
                    help="largest solid count stepped with convex bodies (they get slow)")
    ap.add_argument("--solids", choices=("mesh", "convex"), default="mesh",
                    help="PyBullet's solids: meshes (default) or the former convex bodies, to measure before/after")
    ap.add_argument("--sim-time-limit", type=float, metavar="S",
                    help="end each mission after S s of simulated time (default 3 x the width + 120 s)")
    ap.add_argument("--sim-option", action="append", default=[], metavar="KEY=VALUE",
                    help="simulator option for every row, repeatable (e.g. contact_hz=120)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--row", nargs=3, metavar=("W", "H", "SIM"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    from vegplan.cli.common import UsageError, parse_options

    from vegplan.errors import PluginOptionError
    from vegplan.registry import check_options

    try:
        sim_options = parse_options(a.sim_option)
        for sim in SIMS:  # every row's simulator takes them: checked against each one's option table
            check_options("simulator", sim, sim_options)
    except (UsageError, PluginOptionError) as e:
        ap.error(f"--sim-option: {e}")
    if a.row:  # a child: one row, JSON on stdout
        print(json.dumps(run_row(float(a.row[0]), float(a.row[1]), a.row[2], a.resolution, a.seed, a.solids,
                                 a.sim_time_limit, sim_options)))
        return 0
    out: dict[str, Any] = {"resolution_m": a.resolution, "seed": a.seed, "density": DENSITY, "belts": BELTS}
    if not a.steps:
        out["worker"] = worker_table()
        print("field missions in one process (kinematic, D* Lite), ms per mission:")
        print("learner min_ms median_ms contact_% follower_% reference_ms median/reference")
        for r in out["worker"]:
            print(f"{r['learner']} {r['min_ms']:.1f} {r['median_ms']:.1f} {r['contact_pct']:.1f} "
                  f"{r['follower_pct']:.1f} {r['reference_ms']:.1f} {r['over_reference']:.2f}")
    if a.worker:
        a.steps = True
        a.no_steps = True
    if not a.steps:
        specs = a.rows or (QUICK if a.quick else [f"{w:g}x{h:g}:{s}" for w, h in SIZES for s in SIMS])
        rows = []
        for spec in specs:
            w, h, sim = _parse_row(spec)
            print(f"row {spec} ...", file=sys.stderr, flush=True)
            p = subprocess.run([sys.executable, __file__, "--row", str(w), str(h), sim, "--resolution",
                                str(a.resolution), "--seed", str(a.seed), "--solids", a.solids]
                               + [f"--sim-option={kv}" for kv in a.sim_option]
                               + (["--sim-time-limit", str(a.sim_time_limit)] if a.sim_time_limit else []),
                               capture_output=True, text=True)
            if p.returncode != 0:
                print(f"row {spec} failed:\n{p.stderr[-2000:]}", file=sys.stderr)
                continue
            rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
        out["rows"] = rows
        if rows:
            print(f"missions (D* Lite, seed {a.seed}, density {DENSITY:g}, {BELTS} belts, {a.resolution:g} m); "
                  "wall seconds by part, real-time factors, peak RSS (MB):")
            _print_table(rows)
    if not a.no_steps:
        sides = QUICK_STEP_SIDES if a.quick else STEP_SIDES
        print("PyBullet per substep, solids as meshes vs as convex bodies (one process):", file=sys.stderr)
        out["steps"] = step_table(sides, a.seed, a.max_convex_solids)
        print("size solids mesh_ms convex_ms convex/mesh")
        for r in out["steps"]:
            print(f"{r['size']} {r['solids']} {r['mesh_ms']:.3f} {r['convex_ms']:.3f} {r['convex_over_mesh']:.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    with _results.recorded("bench_mission_scale", modes=("--worker", "--steps")):
        sys.exit(main())
