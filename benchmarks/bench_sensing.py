"""Sensing bias: measured minus true slowdown of every (non-blocked) measured obstacle (its last,
refined, measurement), per simulator and
learner (the learner chooses its meter's options: ``explore`` asks for the same-type fallback and a
0.5 s window), over the built-in scenarios and generated belt fields (40 m x 30 m, density 9,
three belts), seeds 0 and 1.

    python benchmarks/bench_sensing.py [--sims pybullet,kinematic] [--learners paper,explore] [--fields 4]
                                       [--pybullet-option contact_hz=120 ...]

For the figures before the simulator's drag servo and the meter's same-type fallback, run it on an
older checkout with ``--learners paper`` (a vegplan without learners runs the paper's loop).
"""

from __future__ import annotations

import argparse
import statistics

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

from vegplan.generate import generate_scenario
from vegplan.mission import MissionConfig, run_mission
from vegplan.scenario import load_scenario
from vegplan.cli.common import UsageError, parse_options
from vegplan.errors import PluginOptionError
from vegplan.registry import check_options

BUILTINS = ("field", "resistance_zone", "boxed_in", "strips")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sims", default="pybullet,kinematic")
    ap.add_argument("--learners", default="paper,explore")
    ap.add_argument("--fields", type=int, default=4)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--pybullet-option", action="append", default=[], metavar="KEY=VALUE",
                    help="PyBullet simulator option, repeatable (e.g. contact_hz=60, drag_servo_s=0)")
    a = ap.parse_args()
    try:
        pb_options = parse_options(a.pybullet_option)
        check_options("simulator", "pybullet", pb_options)  # its option table: one line, before any mission
    except (UsageError, PluginOptionError) as e:
        ap.error(f"--pybullet-option: {e}")
    worlds = [(n, load_scenario(n)) for n in BUILTINS] + [
        (f"random-{s}", generate_scenario(s, size_m=(40.0, 30.0), density=9.0, belts=3)) for s in range(a.fields)]
    print("| simulator | learner | worlds | measurements | mean bias | median | min | max | mean abs |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for sim in a.sims.split(","):
        for learner in a.learners.split(","):
            errs: dict[str, list[float]] = {"built-ins": [], "generated": []}
            for name, sc in worlds:
                for seed in range(a.seeds):
                    opts = {"simulator_options": pb_options} if sim == "pybullet" and pb_options else {}
                    try:
                        cfg = MissionConfig(sc, simulator=sim, learner=learner, seed=seed, **opts)
                    except TypeError:  # a vegplan before learners (for a before/after): its loop is paper's
                        if learner != "paper":
                            raise
                        cfg = MissionConfig(sc, simulator=sim, seed=seed, **opts)
                    r = run_mission(cfg)
                    group = "built-ins" if name in BUILTINS else "generated"
                    final = {m["obstacle"]: m for m in r.measurements}  # a refinement replaces the earlier one
                    errs[group] += [m["measured_slowdown"] - m["true_slowdown"] for m in final.values()
                                    if not m["blocked"]]
            for group, e in (*errs.items(), ("all", errs["built-ins"] + errs["generated"])):
                print(f"| {sim} | {learner} | {group} | {len(e)} | {statistics.fmean(e):+.4f} | "
                      f"{statistics.median(e):+.4f} | {min(e):+.4f} | {max(e):+.4f} | "
                      f"{statistics.fmean(abs(x) for x in e):.4f} |")


if __name__ == "__main__":
    with _results.recorded("bench_sensing", markdown=True):
        main()
