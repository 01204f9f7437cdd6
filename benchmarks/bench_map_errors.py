"""Learning when the map is wrong: regret against the oracle on generated fields whose map is not the world.

Fields come from :func:`vegplan.generate.generate_scenario` (40 m x 30 m, density 9 per 100 m^2,
no belts and three belts across the way) with wrong priors (``swapped``, ``pessimistic``,
``optimistic``, ``random``), seeds from 9000 on: no learner was tuned on them. Each field is run
with its map right and with map errors (``vegplan generate --map-errors``) of each kind alone and
together: ``mislabel`` (20 % of the grass and bush patches mapped as the other type), ``unmapped``
(10 % left out of the map; ``--unmapped F`` leaves out another fraction, in every row that has
unmapped patches, to drive through more of them), ``offset`` (the map shifted 1 m),
``mislabel+unmapped`` (the first two at once: the issue's target, a median at most 0.03 from the
right map's), ``all`` (the three). The world is the same in each (the same seed), so the oracle,
which plans on the world, is one run. ``--methods explore`` runs explore (and the oracle) alone,
for the unmapped patches' figures in a simulator that takes long (PyBullet).

Regret = time driven / the oracle's on the same world (inf when the goal was not reached), for
``explore`` (vegplan's default learner), ``paper`` (the seed paper's loop) and ``prior-only``.

- ``wrong - right``: explore's median regret on a wrong map minus its median on the same layouts
  with the map right.
- Map shift estimated: in how many of explore's missions the mission estimated a shift of its map
  (``MissionReport.map_offset``), and how many of those lie within 0.5 m of the map's true shift
  (on a map that is not shifted every estimate is a false one).
- Unmapped patches: how many were driven through (the robot's box overlapped them for at least
  a second of steady driving), how many of those were learnt (a learnt resistance cell on the
  patch), and the mean absolute error (costmap units) of the learnt cells on those patches against
  the patch's true cost; then how many of those driven through were driven for a second with the
  robot's box clear of every obstacle of its map (only such samples go to resistance cells; the
  others are the mapped obstacle's measurements), and how many of these were learnt.

``--campaign`` runs campaigns with a jump instead: the fields of one site (same types and true
costs, new layouts), four missions before the jump and four after, in which every passable type's
true slowdown is multiplied by 1.8 (grass almost twice as costly after rain); the beliefs are
carried. It reports each mission's median regret over the sites, and from which mission on the
missions after the jump stay within 0.01 of the pre-jump median (the target: at most two missions
after the jump mission).

    python benchmarks/bench_map_errors.py [--fields 4] [--first 10] [--sim kinematic] [--errors all,mislabel,...]
                                          [--belts 0,3] [--unmapped 0.1] [--methods explore,paper,prior-only]
                                          [-o key=value]
    python benchmarks/bench_map_errors.py --campaign [--sites 6] [--sim kinematic]

The unmapped patches in PyBullet, beside kinematic on the same fields (three belts across the
way and 30 % of the patches unmapped, so that the robot drives through some; a few minutes):

    python benchmarks/bench_map_errors.py --sim pybullet --fields 3 --first 10 --belts 3 --unmapped 0.3 \\
        --errors unmapped,mislabel+unmapped --methods explore
    python benchmarks/bench_map_errors.py --fields 3 --first 10 --belts 3 --unmapped 0.3 \\
        --errors unmapped,mislabel+unmapped --methods explore
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan.generate import MapErrors, generate_scenario
from vegplan.mission import MissionConfig, run_mission

WRONG_PRIORS = ("swapped", "pessimistic", "optimistic", "random")
BELTS = (0, 3)
ERRORS = {
    "right": None,
    "mislabel": MapErrors(mislabel=0.2),
    "unmapped": MapErrors(unmapped=0.1),
    "offset": MapErrors(offset=1.0),
    "mislabel+unmapped": MapErrors(mislabel=0.2, unmapped=0.1),
    "all": MapErrors(mislabel=0.2, unmapped=0.1, offset=1.0),
}
METHODS = ("explore", "paper", "prior-only")


def field(prior: str, belts: int, k: int, errors: str, unmapped: float | None = None):
    """A field of the benchmark; ``unmapped`` (a fraction) replaces its map errors' when they leave
    patches out."""
    e = ERRORS[errors]
    if e is not None and e.unmapped and unmapped is not None:
        e = dataclasses.replace(e, unmapped=unmapped)
    return generate_scenario(9000 + 97 * k + 13 * belts + WRONG_PRIORS.index(prior), size_m=(40.0, 30.0),
                             density=9.0, priors=prior, belts=belts, map_errors=e)


OPTIONS: dict = {}  # explore's options (-o), set in main before the workers start


def one(job):
    world, method, sim, beliefs = job[:4]
    opts = job[4] if len(job) > 4 else OPTIONS
    base = method if method in ("prior-only", "oracle") else "learning"
    cfg = MissionConfig(world, simulator=sim, baseline=base, learner=method if base == "learning" else "paper",
                        learner_options=opts if method == "explore" else {}, beliefs=beliefs, seed=0,
                        time_limit_s=400.0)
    r = run_mission(cfg)
    out = {"reached": r.reached, "time": r.time_driven_s, "beliefs": r.beliefs}
    if method == "explore":
        out["unmapped"] = unmapped_learnt(world, r)
        out["shift"] = (r.map_offset, world.map_offset)
    return out


def unmapped_learnt(world, report) -> list[tuple[bool, bool, float, bool]]:
    """For each unmapped passable patch: driven through, learnt, the mean absolute cost error
    (costmap units) of the learnt resistance cells on it (NaN when none), and driven through clear
    of the map (for a second or more, the robot's box overlapped no obstacle of the robot's map
    as given: only then do its samples go to resistance cells)."""
    from shapely import STRtree
    from shapely.geometry import Point, Polygon

    from vegplan.geometry.footprint import HUSKY
    from vegplan.learners.resistance import ResistanceCells

    traj = report.trajectory
    section = report.beliefs.site.get("resistance")
    cells = ResistanceCells.from_json(section) if section is not None else None
    mapped = STRtree([o.polygon for o in world.map_view().obstacles])
    dt = np.diff(traj[:, 0], prepend=traj[0, 0]) if len(traj) else np.zeros(0)
    out = []
    for o in world.obstacles:
        if o.mapped or world.types[o.type].solid:
            continue
        poly = o.polygon
        inside = poly.buffer(HUSKY.inradius)
        near = np.array([inside.contains(Point(x, y)) for x, y in traj[:, 1:3]]) if len(traj) else np.zeros(0, bool)
        driven = bool(dt[near].sum() >= 1.0)
        clear = np.array([bool(n) and not len(mapped.query(Polygon(HUSKY.corners(x, y, yaw)), "intersects"))
                          for n, (x, y, yaw) in zip(near, traj[:, 1:4])], dtype=bool)
        true_cost = 254.0 * world.types[o.type].true_slowdown_mean
        errs = []
        if cells is not None:
            for (cx, cy), cost in cells.centres_and_costs():
                if poly.buffer(0.5).contains(Point(cx, cy)) and cost > 0:
                    errs.append(abs(cost - true_cost))
        out.append((driven, bool(errs), float(np.mean(errs)) if errs else math.nan, bool(dt[clear].sum() >= 1.0)))
    return out


def first_missions(a) -> None:
    worlds = [(p, b, k) for p in WRONG_PRIORS for b in a.belts for k in range(a.first, a.first + a.fields)]
    kinds = ["right"] + [e for e in a.errors if e != "right"]
    jobs, keys = [], []
    for w in worlds:
        jobs.append((field(*w, "right"), "oracle", a.sim, None, a.opts))
        keys.append((w, "right", "oracle"))
        for e in kinds:
            s = field(*w, e, a.unmapped)
            for m in a.methods:
                jobs.append((s, m, a.sim, None, a.opts))
                keys.append((w, e, m))
    with ProcessPoolExecutor(a.jobs) as ex:
        res = dict(zip(keys, ex.map(one, jobs, chunksize=1)))

    def regret(w, e, m):
        o, r = res[(w, "right", "oracle")], res[(w, e, m)]
        return r["time"] / o["time"] if r["reached"] else math.inf

    print("| map | method | fields | median regret | p90 | worst |")
    print("| --- | --- | --- | --- | --- | --- |")
    med = {}
    for e in kinds:
        for m in a.methods:
            reg = sorted(regret(w, e, m) for w in worlds)
            med[(e, m)] = statistics.median(reg)
            p90 = reg[min(len(reg) - 1, int(0.9 * (len(reg) - 1) + 0.5))]
            print(f"| {e} | {m} | {len(reg)} | {med[(e, m)]:.3f} | {p90:.3f} | {reg[-1]:.3f} |")
    print()
    for e in kinds[1:]:
        print(f"explore, {e} map - right map, median regret: {med[(e, 'explore')] - med[('right', 'explore')]:+.3f}")
    for e in kinds:
        rows = [u for w in worlds for u in res[(w, e, "explore")].get("unmapped", [])]
        if not rows:
            continue
        driven = [u for u in rows if u[0]]
        learnt = [u for u in driven if u[1]]
        errs = [u[2] for u in learnt]
        print(f"unmapped patches ({e} map): {len(rows)}, driven through {len(driven)}, learnt {len(learnt)}, "
              f"cost error of their cells {statistics.mean(errs) if errs else math.nan:.1f} costmap units (mean)")
        clear = [u for u in driven if u[3]]
        print(f"  of those driven through, clear of the map's obstacles for a second: {len(clear)}, learnt "
              f"{sum(u[1] for u in clear)}")
    for e in kinds:
        shifts = [res[(w, e, "explore")]["shift"] for w in worlds]
        found = [math.hypot(est[0] - true[0], est[1] - true[1]) for est, true in shifts if est is not None]
        close = sum(d < 0.5 for d in found)
        print(f"map shift estimated ({e} map): {len(found)} of {len(shifts)} missions, {close} within 0.5 m of the "
              f"map's true shift, {len(found) - close} farther")
    if "paper" not in a.methods:
        return
    worse = [(w, regret(w, "right", "explore") - regret(w, "right", "paper")) for w in worlds]
    worse = [(w, d) for w, d in worse if d > 0.05]
    print(f"right maps, explore slower than paper by more than 0.05: {len(worse)} of {len(worlds)} fields"
          + "".join(f"; {w[0]} belts {w[1]} field {w[2]} ({d:+.3f})" for w, d in worse))


def jumped(world, factor: float):
    """``world`` with every passable type's true slowdown multiplied by ``factor`` (capped below 1)."""
    types = {n: (t if t.solid else dataclasses.replace(t, true_slowdown_mean=min(0.95, t.true_slowdown_mean * factor)))
             for n, t in world.types.items()}
    return dataclasses.replace(world, types=types)


def campaigns(a) -> None:
    from vegplan.generate import generate_site

    n = a.missions
    rows: dict[str, list[list[float]]] = {m: [] for m in ("explore", "paper")}
    for site in range(a.first, a.first + a.sites):
        fields = generate_site(500 + site, 2 * n, size_m=(40.0, 30.0), density=9.0, priors="right",
                               belts=3 if site % 2 else 0)
        fields = fields[:n] + [jumped(f, 1.8) for f in fields[n:]]
        with ProcessPoolExecutor(a.jobs) as ex:
            oracle = list(ex.map(one, [(f, "oracle", a.sim, None) for f in fields]))
        for m in rows:
            beliefs, reg = None, []
            for f, o in zip(fields, oracle):
                r = one((f, m, a.sim, beliefs, a.opts))
                beliefs = r["beliefs"]
                reg.append(r["time"] / o["time"] if r["reached"] else math.inf)
            rows[m].append(reg)
    print(f"| learner | {' | '.join(str(k + 1) for k in range(2 * n))} |")
    print(f"| --- | {' | '.join('---' for _ in range(2 * n))} |")
    for m, regs in rows.items():
        meds = [statistics.median(r[k] for r in regs) for k in range(2 * n)]
        print(f"| {m} (median) | {' | '.join(f'{v:.3f}' for v in meds)} |")
        print(f"| {m} (worst) | {' | '.join(f'{max(r[k] for r in regs):.3f}' for k in range(2 * n))} |")
    print(f"\nthe jump: true costs of grass and bush x1.8 from mission {n + 1} on")
    for m, regs in rows.items():
        meds = [statistics.median(r[k] for r in regs) for k in range(2 * n)]
        pre = statistics.median(meds[1:n])
        diffs = [meds[k] - pre for k in range(n, 2 * n)]
        settled = next((n + 1 + j for j in range(n) if all(d <= 0.01 for d in diffs[j:])), None)
        print(f"{m}: pre-jump median regret (median of missions 2-{n}) {pre:.3f}; missions {n + 1}-{2 * n} minus it: "
              + ", ".join(f"{d:+.3f}" for d in diffs) + "; within 0.01 "
              + (f"from mission {settled} on ({settled - n - 1} after the jump mission)" if settled
                 else "in none of the missions after it"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=4, help="fields per kind of wrong prior and belt setting")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--sim", default="kinematic")
    ap.add_argument("--errors", default="mislabel,unmapped,offset,mislabel+unmapped,all")
    ap.add_argument("--belts", default="0,3", help="belt settings of the fields (default 0,3)")
    ap.add_argument("--unmapped", type=float, default=None,
                    help="fraction of the passable patches left out of the map in the rows that leave some out (default 0.1)")
    ap.add_argument("--methods", default=",".join(METHODS), help="learners run on each map (default all three)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--campaign", action="store_true")
    ap.add_argument("--sites", type=int, default=6)
    ap.add_argument("--missions", type=int, default=4, help="campaign: missions before the jump (as many after)")
    ap.add_argument("--quick", action="store_true", help="a smoke test: one field per kind (nothing recorded)")
    ap.add_argument("-o", action="append", default=[], metavar="KEY=VALUE", help="explore learner option (JSON value)")
    a = ap.parse_args()
    a.opts = {k: json.loads(v) for k, _, v in (o.partition("=") for o in a.o)}
    a.errors = [e for e in a.errors.split(",") if e]
    a.belts = tuple(int(b) for b in a.belts.split(",") if b)
    a.methods = [m for m in a.methods.split(",") if m]
    if "explore" not in a.methods or set(a.methods) - set(METHODS):
        ap.error(f"--methods: a list of {', '.join(METHODS)} with explore in it, got {','.join(a.methods)}")
    if a.unmapped is not None and not 0.0 < a.unmapped <= 1.0:
        ap.error(f"--unmapped: a fraction in (0, 1], got {a.unmapped}")
    if a.quick:
        a.fields, a.sites, a.missions = 1, 1, 2
    t0 = time.perf_counter()
    if a.campaign:
        campaigns(a)
    else:
        first_missions(a)
    print(f"\n{a.sim}, {time.perf_counter() - t0:.0f} s" + (f", explore options {a.opts}" if a.opts else "")
          + (f", {a.unmapped:g} of the patches unmapped" if a.unmapped is not None else ""))


if __name__ == "__main__":
    with _results.recorded("bench_map_errors", modes=("--campaign", "--sim", "--unmapped", "--methods"), markdown=True):
        main()
