"""The ``vegplan`` command line.

Exit status: 0 on success, 1 when planning found no path, 2 for a user error (bad file, unknown
planner or option), which is reported on one line without a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import VegplanError

log = logging.getLogger("vegplan")

EXIT_OK, EXIT_NO_PATH, EXIT_USAGE = 0, 1, 2


class UsageError(VegplanError):
    """A command-line mistake."""


def parse_options(pairs: Sequence[str]) -> dict[str, Any]:
    """``["key=value", ...]`` to a dict; values are JSON literals where they parse (``3``,
    ``0.5``, ``true``, ``"text"``), else plain strings."""
    out: dict[str, Any] = {}
    for item in pairs:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise UsageError(f"option {item!r} must look like key=value")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def _check_png(path: str | None) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise UsageError(f"--plot {path}: the picture is written as PNG; give a file name ending in .png")
    if not (p.parent if str(p.parent) else Path(".")).is_dir():
        raise UsageError(f"--plot {path}: folder {p.parent} does not exist")
    return p


def _print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2) + "\n")


def cmd_plugins(args: argparse.Namespace) -> int:
    from .registry import get_registry

    reg = get_registry()
    entries = [r.to_dict() for r in reg.planners() + reg.simulators()]
    if args.json:
        _print_json(entries)
        return EXIT_OK
    if not entries:
        print("no planner or simulator plugins are installed")
    for e in entries:
        caps = ", ".join(e["capabilities"]) or "-"
        print(f"{e['kind']:9s} {e['name']:16s} [{caps}] from {e['distribution']}: {e['summary']}")
    return EXIT_OK


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenario import builtin_scenarios, load_scenario

    entries: list[dict[str, Any]] = []
    for name in builtin_scenarios():
        s = load_scenario(name)
        xmin, ymin, xmax, ymax = s.bounds
        entries.append({"name": name, "description": s.description, "size_m": [xmax - xmin, ymax - ymin],
                        "resolution_m": s.resolution, "obstacles": len(s.obstacles),
                        "types": sorted(s.types), "start": [s.start.x, s.start.y, s.start.yaw],
                        "goal": [s.goal.x, s.goal.y, s.goal.yaw]})
    if args.json:
        _print_json(entries)
        return EXIT_OK
    for e in entries:
        w, h = e["size_m"]
        print(f"{e['name']:16s} {w:g} m x {h:g} m, {e['obstacles']} obstacles: {e['description']}")
    return EXIT_OK


def cmd_plan(args: argparse.Namespace) -> int:
    from .beliefs import BeliefDB, InstanceCosts
    from .costmap import costmap_for
    from .planner import warm_up
    from .registry import get_registry, make_planner
    from .scenario import load_scenario

    plot = _check_png(args.plot)
    options = parse_options(args.option)
    scenario = load_scenario(args.scenario)
    beliefs = scenario.prior_beliefs()
    if args.beliefs:
        beliefs = beliefs.merged(BeliefDB.load(args.beliefs))
    if "seeded" in get_registry().planner(args.planner).spec.capabilities:
        options.setdefault("seed", args.seed)  # one seed for the whole run
    planner = make_planner(args.planner, **options)
    warm_s = warm_up(planner)
    rng = np.random.default_rng(args.seed)
    state = InstanceCosts.draw(beliefs, scenario.obstacle_types(), rng)
    cm = costmap_for(scenario, state)
    result = planner.plan(cm.field, scenario.start, scenario.goal)
    if plot is not None:
        from .plot import plot_plan

        title = (f"{scenario.name}: {args.planner}, {result.status.value}, "
                 f"cost {result.cost:.2f}, length {result.length:.2f} m")
        plot_plan(plot, scenario, cm.field, [(args.planner, result.path)], title=title)
    if args.json:
        _print_json({**result.to_dict(), "warm_up_s": warm_s})
    else:
        cost = f"{result.cost:.4f}" if math.isfinite(result.cost) else "inf"
        print(f"scenario   {scenario.name}\nplanner    {args.planner}\nstatus     {result.status.value}\n"
              f"cost       {cost}\nlength     {result.length:.3f} m\nexpansions {result.expansions}\n"
              f"time       {result.time_s * 1000:.2f} ms (JIT warm-up apart: {warm_s * 1000:.0f} ms)")
        if plot is not None:
            print(f"picture    {plot}")
    return EXIT_OK if result.ok else EXIT_NO_PATH


def _progress(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def cmd_run(args: argparse.Namespace) -> int:
    from .mission import Ended, Measured, MissionConfig, Planned, Progress, iter_mission, load_beliefs_or_none
    from .registry import get_registry
    from .scenario import load_scenario

    plot = None if args.no_plot else _check_png(args.plot)
    options = parse_options(args.option)
    sim_options = parse_options(args.sim_option)
    reg = get_registry()
    reg.simulator(args.sim)  # unknown names fail before anything runs
    if "seeded" in reg.planner(args.planner).spec.capabilities:
        options.setdefault("seed", args.seed)
    scenario = load_scenario(args.scenario)
    beliefs = load_beliefs_or_none(args.beliefs)
    try:
        config = MissionConfig(scenario, planner=args.planner, planner_options=options, simulator=args.sim,
                               simulator_options=sim_options, baseline=args.baseline, seed=args.seed,
                               beliefs=beliefs, time_limit_s=args.time_limit)
    except ValueError as e:
        raise UsageError(str(e).replace("mission time_limit_s", "--time-limit").replace("mission seed", "--seed")) from None
    quiet = args.quiet or args.json
    if not quiet:
        _progress(f"vegplan run: {scenario.name} with {args.planner} on {args.sim} ({args.baseline}), seed {args.seed}")
    report = None
    final = None
    for ev in iter_mission(config):
        if isinstance(ev, Ended):
            report, final = ev.report, ev.costmap
        elif quiet:
            continue
        elif isinstance(ev, Planned):
            r = ev.result
            how = " (repaired)" if r.extras.get("repaired") else ""
            cost = f"cost {r.cost:.2f}" if r.ok else r.status.value
            _progress(f"  t {ev.t_s:6.1f} s  plan ({ev.reason}): {cost}, {r.expansions} expansions, "
                      f"{r.time_s * 1e3:.1f} ms{how}")
        elif isinstance(ev, Measured):
            m = ev.measurement
            _progress(f"  t {ev.t_s:6.1f} s  measured {scenario.obstacles[m.obstacle].id} ({ev.type}): slowdown "
                      f"{m.slowdown:.3f} (true {ev.true_slowdown:.3f}){' blocked' if m.blocked else ''}; belief "
                      f"N({ev.belief_before.mean:.1f}, {ev.belief_before.std:.1f}) -> "
                      f"N({ev.belief_after.mean:.1f}, {ev.belief_after.std:.1f})")
        elif isinstance(ev, Progress) and int(round(ev.t_s)) % 5 == 0:
            _progress(f"  t {ev.t_s:6.1f} s  at ({ev.pose.x:.1f}, {ev.pose.y:.1f}), {ev.distance_m:.1f} m driven, "
                      f"{ev.to_goal_m:.1f} m to the goal")
    assert report is not None
    if args.beliefs and config.baseline == "learning":
        report.beliefs.save(args.beliefs)
    if plot is not None and final is not None:
        from .plot import plot_mission

        title = (f"{scenario.name}: {args.planner} on {args.sim}, {args.baseline}, seed {args.seed}: {report.end.value}"
                 f" after {report.time_driven_s:.1f} s, {report.distance_m:.1f} m, {len(report.measurements)} "
                 f"measurements, {report.replans} replans")
        plot_mission(plot, scenario, final.field, report, title=title)
    if args.json:
        _print_json(report.to_dict())
    else:
        d = report.to_dict()
        med = d["planning"]["replan_median_s"]
        print(f"scenario      {scenario.name}\nplanner       {args.planner} on {args.sim} ({args.baseline})\n"
              f"end           {report.end.value}{' (goal reached)' if report.reached else ''}\n"
              f"time driven   {report.time_driven_s:.1f} s\ndistance      {report.distance_m:.1f} m\n"
              f"measurements  {len(report.measurements)}\nreplans       {report.replans}"
              + (f" (median {med * 1e3:.1f} ms, max {d['planning']['replan_max_s'] * 1e3:.1f} ms)" if med is not None
                 else "") + f"\nwall time     {report.wall_s:.1f} s")
        for name, b in report.beliefs.items():
            if name in scenario.types:
                print(f"belief        {name:8s} N({b.mean:.1f}, {b.std:.1f})  true {report.true_costs[name]:.1f}"
                      f"  ({b.observations} observations)")
        if plot is not None:
            print(f"picture       {plot}")
        if args.beliefs and config.baseline == "learning":
            print(f"beliefs       {args.beliefs}")
    return EXIT_OK if report.reached else EXIT_NO_PATH


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vegplan", description="Plan a ground robot's path through vegetation.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = p.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("plugins", help="list installed planner and simulator plugins")
    sp.add_argument("--json", action="store_true", help="print a JSON list")
    sp.set_defaults(func=cmd_plugins)

    ss = sub.add_parser("scenarios", help="list the built-in scenarios")
    ss.add_argument("--json", action="store_true", help="print a JSON list")
    ss.set_defaults(func=cmd_scenarios)

    pl = sub.add_parser("plan", help="plan once on a scenario's initial costmap")
    pl.add_argument("scenario", help="a built-in scenario name or a scenario .toml file")
    pl.add_argument("--planner", default="astar", help="planner name (see `vegplan plugins`); default astar")
    pl.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="planner option, repeatable (values are JSON literals or strings)")
    pl.add_argument("--seed", type=int, default=0,
                    help="seed of the initial cost draws, and of a seeded planner unless -o seed= is given (default 0)")
    pl.add_argument("--beliefs", metavar="FILE", help="a belief database (JSON) to start from instead of the priors")
    pl.add_argument("--json", action="store_true", help="print the result as one JSON object")
    pl.add_argument("--plot", metavar="FILE.png", help="save a picture of the costmap and path")
    pl.set_defaults(func=cmd_plan)

    from .baselines import BASELINES
    from .scenario import DEFAULT_SCENARIO

    rn = sub.add_parser("run", help="run a whole learning mission in a simulator")
    rn.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                    help=f"built-in scenario name or .toml file (default {DEFAULT_SCENARIO})")
    rn.add_argument("--planner", default="dstar_lite", help="planner name (default dstar_lite)")
    rn.add_argument("--sim", default="pybullet", help="simulator: pybullet (default) or kinematic")
    rn.add_argument("--baseline", default="learning",
                    help=f"learning (default), or a baseline: {', '.join(b for b in BASELINES if b != 'learning')}")
    rn.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="planner option, repeatable (values are JSON literals or strings)")
    rn.add_argument("--sim-option", action="append", default=[], metavar="KEY=VALUE",
                    help="simulator option, repeatable")
    rn.add_argument("--seed", type=int, default=0, help="seed of the world, the draws and the noise (default 0)")
    rn.add_argument("--beliefs", metavar="FILE",
                    help="belief database (JSON) to start from if it exists; the learned beliefs are written back")
    rn.add_argument("--time-limit", type=float, default=600.0, metavar="S",
                    help="simulated seconds before the mission gives up (default 600)")
    rn.add_argument("--json", action="store_true", help="print the report as one JSON object")
    rn.add_argument("--plot", metavar="FILE.png", default="mission.png",
                    help="picture of the mission (default mission.png)")
    rn.add_argument("--no-plot", action="store_true", help="write no picture")
    rn.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    rn.set_defaults(func=cmd_run)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    warnings.simplefilter("default")
    try:
        return int(args.func(args))
    except VegplanError as e:
        print(f"vegplan: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        print(f"vegplan: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
