"""Learning quality: how much time the learning loop saves against planning on the priors.

For ``field``, ``resistance_zone`` and random fields (``vegplan.generate.random_scenario``), with
the scenario's own priors and with deliberately wrong ones (grass believed near-lethal, bush
believed cheap, grass and bush priors swapped), run the same seeds with the learning loop and
the baselines on one simulator, and report the median regret (time driven / the oracle's time
driven, on the same hidden world) of ``learning`` and ``prior-only`` and the success rate of each
(``obstacle-layer`` included).

    python benchmarks/bench_learning.py [--fields 10] [--seeds 3] [--sim kinematic] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from vegplan import BeliefDB, load_scenario
from vegplan.beliefs import Belief
from vegplan.generate import random_scenario
from vegplan.mission import MissionConfig, run_mission

PRIORS = {
    "right": {},
    "grass-near-lethal": {"grass": Belief(230.0, 15.0)},
    "bush-cheap": {"bush": Belief(10.0, 10.0)},
    "swapped": {"grass": Belief(140.0, 40.0), "bush": Belief(20.0, 15.0)},
}
BASELINES = ("learning", "prior-only", "oracle", "obstacle-layer")


def worlds(n_fields: int):
    yield "field", load_scenario("field")
    yield "resistance_zone", load_scenario("resistance_zone")
    for k in range(n_fields):
        # 40 m x 30 m: obstacles anywhere, dense enough that every way crosses vegetation; and three
    # belts across the way (hedgerows, strips), where what one belt teaches pays at the next
        yield f"random-{k}", random_scenario(1000 + k, (40.0, 30.0), 110, 0.2, patch_radius_m=2.2)
        yield f"belts-{k}", random_scenario(2000 + k, (40.0, 30.0), 120, 0.2, patch_radius_m=2.0, belts=3)


def _group(name: str) -> str:
    return name.split("-")[0] if name.startswith(("random-", "belts-")) else "builtin"


def one(args):
    name, scenario, prior, seed, baseline, sim = args
    beliefs = scenario.prior_beliefs().merged({t: b for t, b in PRIORS[prior].items() if t in scenario.types})
    r = run_mission(MissionConfig(scenario, simulator=sim, baseline=baseline, seed=seed, beliefs=BeliefDB(beliefs),
                                  time_limit_s=400.0))
    return (name, prior, seed, baseline), (r.reached, r.time_driven_s, len(r.measurements), r.wall_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--sim", default="kinematic")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    jobs = [(name, s, prior, seed, b, a.sim) for name, s in worlds(a.fields) for prior in PRIORS
            for seed in range(a.seeds) for b in BASELINES]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.jobs) as ex:
        res = dict(ex.map(one, jobs, chunksize=4))
    rows = []
    for prior in PRIORS:
        for group in ("builtin", "random", "belts"):
            keys = {(n, sd) for (n, p, sd, b) in res if p == prior and _group(n) == group}
            regret: dict[str, list[float]] = {"learning": [], "prior-only": []}
            success = {b: 0 for b in BASELINES}
            wins = 0
            for n, sd in sorted(keys):
                o = res[(n, prior, sd, "oracle")]
                for b in BASELINES:
                    success[b] += res[(n, prior, sd, b)][0]
                if not o[0]:
                    continue
                for b in regret:
                    r = res[(n, prior, sd, b)]
                    regret[b].append(r[1] / o[1] if r[0] else float("inf"))
                wins += regret["learning"][-1] <= regret["prior-only"][-1] + 1e-9
            rows.append({"priors": prior, "worlds": group, "missions": len(keys),
                         "regret_learning": statistics.median(regret["learning"]),
                         "regret_prior_only": statistics.median(regret["prior-only"]),
                         "learning_no_worse": wins / max(1, len(regret["learning"])),
                         **{f"success_{b}": success[b] / len(keys) for b in BASELINES}})
    print(f"{a.sim} simulator, {len(jobs)} missions in {time.perf_counter() - t0:.0f} s\n")
    print("| priors | worlds | missions | median regret learning | median regret prior-only | learning <= prior-only |"
          " success learning | prior-only | oracle | obstacle-layer |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['priors']} | {r['worlds']} | {r['missions']} | {r['regret_learning']:.3f} | "
              f"{r['regret_prior_only']:.3f} | {r['learning_no_worse']:.0%} | {r['success_learning']:.0%} | "
              f"{r['success_prior-only']:.0%} | {r['success_oracle']:.0%} | {r['success_obstacle-layer']:.0%} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
