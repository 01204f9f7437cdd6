"""Learning quality: regret against the oracle on generated fields with wrong priors of every kind.

Fields come from :func:`vegplan.generate.generate_scenario` (40 m x 30 m, density 9 per 100 m^2,
no belts and three belts across the way), with priors ``right``, ``swapped``, ``pessimistic``,
``optimistic`` and ``random``: nobody tuned a learner to them. Each field runs, on one seed and
the kinematic simulator (default), the learners asked for (``explore``, vegplan's; ``paper``, the
seed's loop), the baselines ``prior-only`` and ``oracle``, and the "perfect instant meter" upper
bound (``explore`` and ``paper`` with :class:`~vegplan.mission.proprioception.PerfectMeter`).
Regret = time driven / the oracle's on the same world (inf when the goal was not reached).

``--campaign`` runs campaigns instead: sites of :func:`vegplan.generate.generate_site` (same types,
true costs and priors, new layouts), four missions each with the learner's beliefs carried from
mission to mission, and reports regret by mission index.

    python benchmarks/bench_learning.py [--fields 6] [--learners explore,paper] [--sim kinematic]
                                        [--first K]
                                        [--campaign] [--sites 4] [--missions 4] [-o k=v ...] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan.generate import PRIORS as ALL_PRIORS
from vegplan.bench.campaign import run_campaign
from vegplan.bench.report import paired_comparison
from vegplan.generate import generate_scenario, generate_site
from vegplan.mission import MissionConfig, run_mission

BELTS = (0, 3)


def field(prior: str, belts: int, k: int):
    return generate_scenario(7000 + 97 * k + 13 * belts + ALL_PRIORS.index(prior), size_m=(40.0, 30.0), density=9.0,
                             priors=prior, belts=belts)


def one(args):
    scenario, method, sim, opts, beliefs = args[:5]
    planner = args[5] if len(args) > 5 else "dstar_lite"
    learner, _, meter = method.partition("+")
    base = learner if learner in ("prior-only", "oracle") else "learning"
    cfg = MissionConfig(scenario, planner=planner, simulator=sim, baseline=base, learner=learner if base == "learning" else "paper",
                        learner_options=opts if learner == "explore" else {}, meter="perfect" if meter else
                        "proprioception", beliefs=beliefs, seed=0, time_limit_s=400.0)
    r = run_mission(cfg)
    repaired = [x for x in r.plan_repaired[1:] if x is not None]
    return {"reached": r.reached, "time": r.time_driven_s, "measurements": len(r.measurements),
            "bounds": len(r.bounds), "gated": sum(bool(m.get("gated")) for m in r.measurements),
            "replans": r.replans, "repaired": sum(repaired), "replan_median_s": r.replan_median_s,
            "beliefs": r.beliefs}


def _q(v: list[float], q: float) -> float:
    v = sorted(v)
    return v[min(len(v) - 1, int(q * (len(v) - 1) + 0.5))] if v else math.nan


def first_missions(a, methods, opts) -> list[dict]:
    worlds = [(p, b, k) for p in a.kinds for b in BELTS for k in range(a.first, a.first + a.fields)]
    jobs = [(field(p, b, k), m, a.sim, opts, None, a.planner) for (p, b, k) in worlds for m in methods + ["oracle"]]
    with ProcessPoolExecutor(a.jobs) as ex:
        out = list(ex.map(one, jobs, chunksize=2))
    res = {(w, m): out[i * (len(methods) + 1) + j] for i, w in enumerate(worlds)
           for j, m in enumerate(methods + ["oracle"])}
    rows = []
    regret = {(w, m): (res[(w, m)]["time"] / res[(w, "oracle")]["time"] if res[(w, m)]["reached"] else math.inf)
              for w in worlds for m in methods if res[(w, "oracle")]["reached"]}
    for group in ("all",) + a.kinds:
        ws = [w for w in worlds if group in ("all", w[0])]
        for m in methods:
            reg = [regret[(w, m)] for w in ws if (w, m) in regret]
            n = len(ws)
            rows.append({"priors": group, "method": m, "fields": n, "median": statistics.median(reg),
                         "worst": max(reg), "p90": _q(reg, 0.9),
                         "measurements": sum(res[(w, m)]["measurements"] for w in ws) / n,
                         "bounds": sum(res[(w, m)]["bounds"] for w in ws) / n,
                         "gated": sum(res[(w, m)]["gated"] for w in ws) / n,
                         "replans": sum(res[(w, m)]["replans"] for w in ws) / n,
                         "repaired": sum(res[(w, m)]["repaired"] for w in ws) / max(1, sum(res[(w, m)]["replans"]
                                                                                           for w in ws)),
                         "replan_median_ms": 1e3 * statistics.median(
                             [res[(w, m)]["replan_median_s"] for w in ws if res[(w, m)]["replan_median_s"]] or
                             [math.nan])})
    pairs = _pairs(methods, [("first", g, [w for w in worlds if g in ("all", w[0])]) for g in ("all",) + a.kinds],
                   regret)
    return rows, pairs


def _pairs(methods, groups, regret) -> list[dict]:
    """Each learner against ``paper`` (and each learner's ``+perfect`` against ``paper+perfect``),
    world by world over the worlds of each group: :func:`vegplan.bench.report.paired_comparison`,
    one seeded generator."""
    rng = np.random.default_rng(0)
    vs = [(m, "paper") for m in methods if m not in ("paper", "prior-only") and "+" not in m and "paper" in methods]
    vs += [(m, "paper+perfect") for m in methods if m.endswith("+perfect") and m != "paper+perfect"
           and "paper+perfect" in methods]
    rows = []
    for m, ref in vs:
        for what, group, keys in groups:
            ks = [k for k in keys if (k, m) in regret and (k, ref) in regret]
            r = paired_comparison([regret[(k, m)] for k in ks], [regret[(k, ref)] for k in ks], rng=rng)
            rows.append({"method": m, "against": ref, "mission": what, "priors": group, **r})
    return rows


def _print_pairs(pairs) -> None:
    if not pairs:
        return
    print("\nPaired by world (a - b; interval: 90 % bootstrap of the median difference; p: two-sided sign test)\n")
    print("| a | b | mission | priors | pairs | median a | median b | median a - b | interval | a better | b better |"
          " p |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in pairs:
        print(f"| {r['method']} | {r['against']} | {r['mission']} | {r['priors']} | {r['n']} | {r['median_a']:.3f} | "
              f"{r['median_b']:.3f} | {r['diff_median']:+.4f} | [{r['diff_lo']:+.4f}, {r['diff_hi']:+.4f}] | "
              f"{r['wins']} | {r['losses']} | {r['sign_p']:.3f} |")


def campaigns(a, methods, opts) -> list[dict]:
    sites = [(p, s) for p in a.kinds for s in range(a.first, a.first + a.sites)]
    per_site = {(p, s): generate_site(100 * ALL_PRIORS.index(p) + s, a.missions, size_m=(40.0, 30.0), density=9.0,
                                      priors=p, belts=3 if s % 2 else 0) for p, s in sites}
    plain = [m for m in methods if "+" not in m]
    perfect = [m.partition("+")[0] for m in methods if m.endswith("+perfect")]
    with ProcessPoolExecutor(a.jobs) as ex:  # the oracle of every mission, and each learner's chain, in parallel
        runs = {site: run_campaign(per_site[site], plain, simulator=a.sim, time_limit_s=400.0, executor=ex,
                                   learner_options={"explore": opts}) for site in sites}
        for site in sites if perfect else ():  # the perfect instant meter: the upper bound
            rows = run_campaign(per_site[site], perfect, simulator=a.sim, time_limit_s=400.0, executor=ex,
                                learner_options={"explore": opts}, meter="perfect")
            runs[site] += [{**r, "learner": r["learner"] + "+perfect"} for r in rows]
    regret = {((site, r["mission"]), r["learner"]): r["regret"] for site in sites for r in runs[site]
              if not math.isnan(r["regret"])}
    groups = [(k, g, [(site, k) for site in sites if g in ("all", site[0])])
              for k in range(1, a.missions + 1) for g in ("all",) + a.kinds]
    rows = []
    for m in methods:
        for k, group, keys in groups:
            reg = [regret[(key, m)] for key in keys if (key, m) in regret]
            rows.append({"method": m, "mission": k, "priors": group, "median": statistics.median(reg),
                         "worst": max(reg), "sites": len(reg)})
    pairs = _pairs(methods, groups, regret)
    return rows, pairs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=6, help="fields per kind of prior and belt setting")
    ap.add_argument("--learners", default="explore,paper")
    ap.add_argument("--no-perfect", action="store_true", help="leave out the perfect-meter upper bound")
    ap.add_argument("--sim", default="kinematic")
    ap.add_argument("--planner", default="dstar_lite", help="first missions: the planner (default dstar_lite)")
    ap.add_argument("--first", type=int, default=0, help="index of the first field (or site) of each kind: "
                    "fields 0-5 and sites 0-3 were the ones the learner's options were chosen on, so a held-out "
                    "measurement starts beyond them (for example --first 50; sites must stay below 100)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--campaign", action="store_true")
    ap.add_argument("--sites", type=int, default=4, help="campaign: sites per kind of prior")
    ap.add_argument("--missions", type=int, default=4)
    ap.add_argument("-o", action="append", default=[], metavar="KEY=VALUE", help="explore learner option")
    ap.add_argument("--priors", default=",".join(ALL_PRIORS), help="kinds of prior to run (default all)")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    a.kinds = tuple(p for p in a.priors.split(",") if p)
    opts = {k: json.loads(v) for k, _, v in (o.partition("=") for o in a.o)}
    learners = [m.strip() for m in a.learners.split(",") if m.strip()]
    t0 = time.perf_counter()
    if a.campaign:
        rows, pairs = campaigns(a, learners + ([] if a.no_perfect else [f"{m}+perfect" for m in learners]), opts)
        print(f"{a.sim}, campaigns of {a.missions} missions, {a.sites} sites per prior kind, "
              f"{time.perf_counter() - t0:.0f} s, explore options {opts}\n")
        print("| learner | mission | priors | sites | median regret | worst |")
        print("| --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(f"| {r['method']} | {r['mission']} | {r['priors']} | {r['sites']} | {r['median']:.3f} | "
                  f"{r['worst']:.3f} |")
    else:
        methods = learners + ["prior-only"] + ([] if a.no_perfect else [f"{m}+perfect" for m in learners])
        rows, pairs = first_missions(a, methods, opts)
        print(f"{a.sim}, {a.planner}, first missions, {a.fields} fields per prior kind and belt setting, "
              f"{time.perf_counter() - t0:.0f} s, explore options {opts}\n")
        print("| priors | method | fields | median regret | p90 | worst | measurements | bounds | gated | replans |"
              " D* Lite repaired | replan median ms |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(f"| {r['priors']} | {r['method']} | {r['fields']} | {r['median']:.3f} | {r['p90']:.3f} | "
                  f"{r['worst']:.3f} | {r['measurements']:.1f} | {r['bounds']:.1f} | {r['gated']:.1f} | "
                  f"{r['replans']:.1f} | {r['repaired']:.0%} | {r['replan_median_ms']:.2f} |")
    _print_pairs(pairs)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"rows": rows, "paired": pairs}, fh, indent=2, default=str)


if __name__ == "__main__":
    with _results.recorded("bench_learning", modes=("--campaign",), markdown=True):
        main()
