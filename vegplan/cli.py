"""The ``vegplan`` command line.

Exit status: an :class:`ExitCode` (0 ok, 1 no path / goal not reached, 2 user error, 3 internal
error, 4 result computed but an output file not written). Every error is reported on one line on
stderr, without a traceback; ``--debug`` (or ``VEGPLAN_DEBUG=1``) adds the traceback of an
internal error. Subcommands are added by functions taking the subparsers object (see
:data:`COMMANDS`), and :func:`main` gives each of them the same error handling.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import os
import sys
import warnings
from pathlib import Path
from typing import Any, Callable, Sequence

from .cli_common import (DEBUG_ENV, EXIT_NO_PATH, EXIT_OK, ExitCode, Parser,
                         UsageError, add_command, check_png, common_options, debug_enabled, debug_traceback,
                         debug_wanted, err, one_line, parse_options, port_arg, print_json, report_outputs, seconds_arg,
                         seed_arg, set_debug, show_warning, write_output, interrupt_guard, check_interrupted)
from .errors import VegplanError

__all__ = ["main", "build_parser", "COMMANDS", "ExitCode", "UsageError", "parse_options"]

log = logging.getLogger("vegplan")


def cmd_plugins(args: argparse.Namespace) -> int:
    from .registry import get_registry

    reg = get_registry()
    entries = [r.to_dict() for r in reg.planners() + reg.simulators() + reg.learners()]
    problems: list[dict[str, Any]] = ([{"kind": "skipped", **s.to_dict()} for s in reg.skipped]
                                      + [{"kind": "conflict", "name": n, "reason": m} for n, m in reg.conflicts.items()])
    if args.json:
        print_json(entries + problems)
        return EXIT_OK
    if not entries:
        print("no planner, simulator or learner plugins are installed")
    for e in entries:
        caps = ", ".join(e["capabilities"]) or "-"
        print(f"{e['kind']:9s} {e['name']:16s} [{caps}] from {e['distribution']}: {one_line(e['summary'])}")
    for pr in problems:
        if pr["kind"] == "skipped":
            print(f"skipped   {pr['plugin']} from {pr['distribution']}: {one_line(pr['reason'])}")
        else:
            print(f"conflict  {pr['name']}: {one_line(pr['reason'])}")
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
        print_json(entries)
        return EXIT_OK
    for e in entries:
        w, h = e["size_m"]
        size = f"{w:g} m x {h:g} m"
        desc = e["description"].removeprefix(f"{size}: ")  # most descriptions start with the size
        print(f"{e['name']:16s} {size}, {e['obstacles']} obstacles: {desc}")
    return EXIT_OK


def cmd_plan(args: argparse.Namespace) -> int:
    from .beliefs import BeliefDB, InstanceCosts, warn_unknown_types
    from .costmap import costmap_for
    from .planner import warm_up
    from .registry import checked_plan_result, get_registry, make_planner
    from .scenario import load_scenario

    plot = check_png(args.plot)
    options = parse_options(args.option)
    scenario = load_scenario(args.scenario)
    beliefs = scenario.prior_beliefs()
    if args.beliefs:
        loaded = BeliefDB.load(args.beliefs)
        warn_unknown_types(loaded, scenario.types, args.beliefs)
        beliefs = beliefs.merged(loaded)
    entry = get_registry().planner(args.planner)
    if "seeded" in entry.spec.capabilities:
        options.setdefault("seed", args.seed)  # one seed for the whole run
    planner = make_planner(args.planner, **options)
    warm_s = warm_up(planner)
    import numpy as np

    rng = np.random.default_rng(args.seed)
    state = InstanceCosts.draw(beliefs, scenario.obstacle_types(), rng)
    cm = costmap_for(scenario, state)
    result = checked_plan_result(planner.plan(cm.field, scenario.start, scenario.goal), args.planner)
    failures: list[tuple[str, BaseException]] = []
    if plot is not None:
        from .plot.mission import plot_plan

        title = (f"{scenario.name}: {args.planner}, {result.status.value}, "
                 f"cost {result.cost:.2f}, length {result.length:.2f} m")
        failed_plot = write_output("--plot", lambda: plot_plan(plot, scenario, cm.field,
                                                                [(args.planner, result.path)], title=title))
        if failed_plot is not None:
            failures.append(("--plot", failed_plot))
    if args.json:
        print_json({**result.to_dict(), "warm_up_s": warm_s})
    else:
        cost = f"{result.cost:.4f}" if math.isfinite(result.cost) else "inf"
        print(f"scenario   {scenario.name}\nplanner    {args.planner}\nstatus     {result.status.value}\n"
              f"cost       {cost}\nlength     {result.length:.3f} m\nexpansions {result.expansions}\n"
              f"time       {result.time_s * 1000:.2f} ms (JIT warm-up apart: {warm_s * 1000:.0f} ms)")
        if plot is not None and not failures:
            print(f"picture    {plot}")
    sys.stdout.flush()
    return report_outputs(failures, EXIT_OK if result.ok else EXIT_NO_PATH)


def _progress(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _run_outputs(args: argparse.Namespace, plot: Path | None) -> dict[str, str]:
    """Check every output file of ``run`` before the mission starts (creatable, not a folder, a
    name the system takes) and that no two name one file (or one lies in the ``--record``
    folder); returns ``{option: path}``."""
    from ._io import check_output_path

    outputs: dict[str, str] = {}
    if args.beliefs is not None:
        outputs["--beliefs"] = args.beliefs
    if plot is not None:
        outputs["--plot"] = args.plot
    if args.record:
        outputs["--record"] = args.record
    if args.geojson is not None:
        outputs["--geojson"] = args.geojson
    for flag, path in outputs.items():
        if not path:
            raise UsageError(f"{flag} {path!r}: not a usable file name")
        folder = flag == "--record" and path.endswith(("/", os.sep))
        check_output_path(path, flag, folder=folder, error=UsageError)
        parent = Path(path).parent if not folder else Path(path.rstrip("/" + os.sep) or ".").parent
        if not parent.is_dir():
            raise UsageError(f"{flag} {path}: folder {parent} does not exist")
    keys = {flag: os.path.realpath(os.path.abspath(path)) for flag, path in outputs.items()}
    flags = list(keys)
    for i, a in enumerate(flags):
        for b in flags[i + 1:]:
            same = keys[a] == keys[b]
            if not same and os.path.exists(keys[a]) and os.path.exists(keys[b]):
                try:
                    same = os.path.samefile(keys[a], keys[b])
                except OSError:
                    same = False
            inside = [(f, g) for f, g in ((a, b), (b, a)) if f == "--record" and keys[g].startswith(keys[f] + os.sep)]
            if same:
                raise UsageError(f"{a} {outputs[a]} and {b} {outputs[b]} name one file: give each output its own")
            if inside:
                f, g = inside[0]
                raise UsageError(f"{g} {outputs[g]} lies inside the rosbag2 folder {f} {outputs[f]}: write it elsewhere")
    return outputs


_RESERVED_OPTIONS = frozenset({"self", "name"})  # make_planner(name, **options) cannot pass these


def _check_option_names(flag: str, kind: str, name: str, options: dict[str, Any]) -> None:
    bad = sorted(_RESERVED_OPTIONS & set(options))
    if bad:
        raise UsageError(f"{flag} {bad[0]}={options[bad[0]]!r}: {kind} {name} has no option {bad[0]!r}")


def cmd_run(args: argparse.Namespace) -> int:
    from .beliefs import BeliefDB
    from .mission import Ended, MissionConfig, iter_mission
    from .registry import get_registry
    from .scenario import load_scenario

    plot = None if args.no_plot else check_png(args.plot)
    _run_outputs(args, plot)
    options = parse_options(args.option)
    sim_options = parse_options(args.sim_option)
    learner_options = parse_options(args.learner_option)
    _check_option_names("-o", "planner", args.planner, options)
    _check_option_names("--sim-option", "simulator", args.sim, sim_options)
    _check_option_names("--learner-option", "learner", args.learner, learner_options)
    reg = get_registry()
    reg.simulator(args.sim)  # unknown names fail before anything runs
    reg.learner(args.learner)
    if "seeded" in reg.planner(args.planner).spec.capabilities:
        options.setdefault("seed", args.seed)
    scenario = load_scenario(args.scenario)
    frame = None
    if args.geojson is not None or args.record or args.live is not None:
        from .bridges.geojson import scenario_frame

        frame = scenario_frame(scenario if Path(args.scenario).is_file() else args.scenario)
        if args.geojson is not None and frame is None:
            raise UsageError(f"--geojson {args.geojson}: scenario {scenario.name} has no [frame], so there is no "
                             "longitude/latitude to write (add a [frame] to the scenario)")
    # the file a first mission will write: start from the priors while there is none
    beliefs = BeliefDB.load(args.beliefs) if args.beliefs is not None and Path(args.beliefs).exists() else None
    try:
        config = MissionConfig(scenario, planner=args.planner, planner_options=options, simulator=args.sim,
                               simulator_options=sim_options, baseline=args.baseline, seed=args.seed,
                               beliefs=beliefs, time_limit_s=args.time_limit, learner=args.learner,
                               learner_options=learner_options)
    except ValueError as e:
        raise UsageError(str(e).replace("mission time_limit_s", "--time-limit").replace("mission seed", "--seed")) from None
    if args.live is not None:  # the live view's poses at the control rate
        config = dataclasses.replace(config, progress_every_s=config.control_dt_s)
    ended: list[Ended] = []

    def tap(evs: Any) -> Any:  # keeps the Ended event, should an output downstream fail at the end
        for ev in evs:
            check_interrupted()
            if isinstance(ev, Ended):
                ended.append(ev)
            yield ev

    events = tap(iter_mission(config))
    live = None
    if args.live is not None:
        from .bridges.live import LiveView

        start_beliefs = scenario.prior_beliefs().merged(beliefs) if beliefs is not None else scenario.prior_beliefs()
        live = LiveView(args.live, args.live_host, scenario=scenario, frame=frame, beliefs=start_beliefs,
                        pace=args.live_pace)
        events = live.publish(events)
    if args.record:
        from .bridges.record import record_mission

        events = record_mission(events, args.record, frame=frame)  # a bad path fails here, before the robot moves
    try:
        return _drive(args, scenario, config, events, ended, plot, frame, live)
    finally:
        if live is not None:
            live.close()


def _drive(args: argparse.Namespace, scenario: Any, config: Any, events: Any, ended: list[Any], plot: Path | None,
           frame: Any, live: Any) -> int:
    from .bridges.record import RecordError
    from .mission import Progress

    quiet = args.quiet or args.json
    how_learns = f"learner {args.learner}" if args.baseline == "learning" else args.baseline
    if not quiet:
        _progress(f"vegplan run: {scenario.name} with {args.planner} on {args.sim} ({how_learns}), seed {args.seed}")
    if live is not None and not quiet:
        _progress(f"vegplan run: live view on {live.url} (Foxglove: Open connection, Foxglove WebSocket)")
    report = None
    final = None
    failures: list[tuple[str, BaseException]] = []
    last_said = -1
    try:
        for ev in events:
            _show(ev, scenario, quiet, last_said)
            if isinstance(ev, Progress):
                last_said = int(ev.t_s + 1e-6) // 5
    except RecordError as e:  # the mission ran to its end; only its recording is lost
        if not ended:
            raise
        failures.append(("--record", e))
    if ended:
        report, final = ended[-1].report, ended[-1].costmap
    if live is not None and args.live_hold > 0:
        if not quiet:
            _progress(f"vegplan run: serving the live view {args.live_hold:g} s more (Ctrl-C stops)")
        live.hold(args.live_hold)
    return _finish_run(args, scenario, config, report, final, failures, plot, frame)


def _show(ev: Any, scenario: Any, quiet: bool, last_said: int) -> None:
    """Print a progress line for ``ev`` (stderr), unless ``quiet``."""
    from .mission import Bounded, Measured, Planned, Progress

    if quiet:
        return
    if True:  # one branch per event type
        if isinstance(ev, Planned):
            r = ev.result
            how = " (repaired)" if r.extras.get("repaired") else ""
            cost = f"cost {r.cost:.2f}" if r.ok else r.status.value
            _progress(f"  t {ev.t_s:6.1f} s  plan ({ev.reason}): {cost}, {r.expansions} expansions, "
                      f"{r.time_s * 1e3:.1f} ms{how}")
        elif isinstance(ev, Measured):
            m = ev.measurement
            _progress(f"  t {ev.t_s:6.1f} s  {'refined' if m.refined else 'measured'} "
                      f"{scenario.obstacles[m.obstacle].id} ({ev.type}): slowdown "
                      f"{m.slowdown:.3f} (true {ev.true_slowdown:.3f}){' blocked' if m.blocked else ''}; belief "
                      f"N({ev.belief_before.mean:.1f}, {ev.belief_before.std:.1f}) -> "
                      f"N({ev.belief_after.mean:.1f}, {ev.belief_after.std:.1f})")
        elif isinstance(ev, Bounded):
            bd = ev.bound
            ids = ", ".join(f"{scenario.obstacles[j].id} ({t})" for j, t in zip(bd.obstacles, ev.types))
            _progress(f"  t {ev.t_s:6.1f} s  felt {ids} at once: each at most slowdown {bd.slowdown:.3f}"
                      f"{'' if ev.changed_cells else ' (nothing to learn)'}")
        elif isinstance(ev, Progress) and int(ev.t_s + 1e-6) % 5 == 0 and int(ev.t_s + 1e-6) // 5 != last_said:
            _progress(f"  t {ev.t_s:6.1f} s  at ({ev.pose.x:.1f}, {ev.pose.y:.1f}), {ev.distance_m:.1f} m driven, "
                      f"{ev.to_goal_m:.1f} m to the goal")


def _finish_run(args: argparse.Namespace, scenario: Any, config: Any, report: Any, final: Any,
                failures: list[tuple[str, BaseException]], plot: Path | None, frame: Any) -> int:
    """Write the outputs left (beliefs, picture, GeoJSON), print the report, give the exit code."""
    how_learns = f"learner {args.learner}" if args.baseline == "learning" else args.baseline
    if report is None:
        raise RuntimeError("the mission ended without an Ended event")
    if args.beliefs and config.baseline == "learning":
        failed_save = write_output("--beliefs", lambda: report.beliefs.save(args.beliefs))
        if failed_save is not None:
            failures.append(("--beliefs", failed_save))
    if plot is not None and final is not None:
        from .plot.mission import plot_mission

        title = (f"{scenario.name}: {args.planner} on {args.sim}, {how_learns}, seed {args.seed}: {report.end.value}"
                 f" after {report.time_driven_s:.1f} s, {report.distance_m:.1f} m, {len(report.measurements)} "
                 f"measurements, {report.replans} replans")
        field = final.field
        failed_plot = write_output("--plot", lambda: plot_mission(plot, scenario, field, report, title=title))
        if failed_plot is not None:
            failures.append(("--plot", failed_plot))
    if args.geojson is not None and frame is not None:
        from .bridges.geojson import write_mission_geojson

        costs = [final.obstacle_cost(j) for j in range(len(scenario.obstacles))] if final is not None else None
        failed_geo = write_output("--geojson", lambda: write_mission_geojson(args.geojson, report, scenario, frame,
                                                                              costs))
        if failed_geo is not None:
            failures.append(("--geojson", failed_geo))
    failed = {what for what, _ in failures}
    if args.json:
        print_json(report.to_dict())
    else:
        d = report.to_dict()
        med = d["planning"]["replan_median_s"]
        n_obs = len({m["obstacle"] for m in report.measurements})
        refined_note = (f" of {n_obs} obstacles (later ones refine a measurement)"
                        if n_obs != len(report.measurements) else "")
        print(f"scenario      {scenario.name}\nplanner       {args.planner} on {args.sim} ({how_learns})\n"
              f"end           {report.end.value} ({'goal reached' if report.reached else 'goal not reached'})\n"
              f"time driven   {report.time_driven_s:.1f} s\ndistance      {report.distance_m:.1f} m\n"
              f"measurements  {len(report.measurements)}{refined_note}\nreplans       {report.replans}"
              + (f" (median {med * 1e3:.1f} ms, max {d['planning']['replan_max_s'] * 1e3:.1f} ms)" if med is not None
                 else "") + f"\nwall time     {report.wall_s:.1f} s")
        for name, b in report.beliefs.items():
            if name in scenario.types:
                print(f"belief        {name:8s} N({b.mean:.1f}, {b.std:.1f})  true {report.true_costs[name]:.1f}"
                      f"  ({b.observations} observations)")
        if plot is not None and "--plot" not in failed:
            print(f"picture       {plot}")
        if args.beliefs and config.baseline == "learning" and "--beliefs" not in failed:
            print(f"beliefs       {args.beliefs}")
        if args.record and "--record" not in failed:
            print(f"recording     {args.record}")
        if args.geojson is not None and "--geojson" not in failed:
            print(f"geojson       {args.geojson}")
    sys.stdout.flush()
    return report_outputs(failures, EXIT_OK if report.reached else EXIT_NO_PATH)


def add_plugins_command(sub: Any) -> None:
    sp = add_command(sub, "plugins", cmd_plugins, "list installed planner, simulator and learner plugins (and skipped ones)")
    sp.add_argument("--json", action="store_true", help="print a JSON list")


def add_scenarios_command(sub: Any) -> None:
    ss = add_command(sub, "scenarios", cmd_scenarios, "list the built-in scenarios")
    ss.add_argument("--json", action="store_true", help="print a JSON list")


def add_plan_command(sub: Any) -> None:
    pl = add_command(sub, "plan", cmd_plan, "plan once on a scenario's initial costmap")
    pl.add_argument("scenario", help="a built-in scenario name or a scenario .toml file")
    pl.add_argument("--planner", default="astar", help="planner name (see `vegplan plugins`); default astar")
    pl.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="planner option, repeatable (values are JSON literals or strings)")
    pl.add_argument("--seed", type=seed_arg, default=0,
                    help="seed of the initial cost draws, and of a seeded planner unless -o seed= is given "
                         "(an integer in [0, 2**63), default 0)")
    pl.add_argument("--beliefs", metavar="FILE", help="a belief database (JSON) to start from instead of the priors")
    pl.add_argument("--json", action="store_true", help="print the result as one JSON object")
    pl.add_argument("--plot", metavar="FILE.png", help="save a picture of the costmap and path")


def add_run_command(sub: Any) -> None:
    from .mission.baselines import BASELINES
    from .mission.learners import DEFAULT_LEARNER
    from .scenario import DEFAULT_SCENARIO

    rn = add_command(sub, "run", cmd_run, "run a whole learning mission in a simulator")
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
    rn.add_argument("--learner", default=DEFAULT_LEARNER,
                    help=f"how the robot learns (see `vegplan plugins`): explore (vegplan's) or paper (the seed "
                         f"paper's loop); default {DEFAULT_LEARNER}")
    rn.add_argument("--learner-option", action="append", default=[], metavar="KEY=VALUE",
                    help="learner option, repeatable (explore: optimism, voi, voi_optimism, prior_weight, ...)")
    rn.add_argument("--seed", type=seed_arg, default=0,
                    help="seed of the world, the draws and the noise (an integer in [0, 2**63), default 0)")
    rn.add_argument("--beliefs", metavar="FILE",
                    help="belief database (JSON) to start from if it exists; the learned beliefs are written back")
    rn.add_argument("--time-limit", type=seconds_arg, default=600.0, metavar="S",
                    help="simulated seconds before the mission gives up (default 600)")
    rn.add_argument("--json", action="store_true", help="print the report as one JSON object")
    rn.add_argument("--plot", metavar="FILE.png", default="mission.png",
                    help="picture of the mission (default mission.png)")
    rn.add_argument("--no-plot", action="store_true", help="write no picture")
    rn.add_argument("--record", metavar="FILE.mcap|DIR/",
                    help="record the mission with ROS 2 messages: an MCAP file, or a rosbag2 folder (a name ending "
                         "in /) (/map, /plan, /tf, /odom, /robot_description, markers, beliefs, ...)")
    rn.add_argument("--geojson", metavar="FILE",
                    help="with a scenario [frame]: write the driven path, the plans and the obstacles with their "
                         "learned costs as GeoJSON in longitude/latitude")
    rn.add_argument("--live", nargs="?", type=port_arg, const=8765, default=None, metavar="PORT",
                    help="serve the mission as it runs over the Foxglove WebSocket protocol "
                         "(ws://localhost:PORT, default 8765; the same topics as --record)")
    rn.add_argument("--live-host", default="127.0.0.1", metavar="ADDRESS",
                    help="address the live view binds (default 127.0.0.1: this machine only)")
    rn.add_argument("--live-pace", type=seconds_arg, default=None, metavar="X",
                    help="hold the mission to X simulated seconds per second (1: real time) so it can be watched")
    rn.add_argument("--live-hold", type=float, default=0.0, metavar="S",
                    help="keep serving the live view S seconds after the mission ends")
    rn.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")


def add_bench_commands(sub: Any) -> None:
    from .bench.cli import add_parsers

    add_parsers(sub)
    for name in ("bench", "generate"):
        common_options(sub.choices[name], top=False)


def add_export_command(sub: Any) -> None:
    from .bridges.cli import add_parsers

    add_parsers(sub)
    common_options(sub.choices["export"], top=False)


COMMANDS: list[Callable[[Any], None]] = [add_plugins_command, add_scenarios_command, add_plan_command,
                                         add_run_command, add_bench_commands, add_export_command]
"""The functions adding each subcommand to the subparsers object, in ``--help`` order."""


_EPILOG = """\
exit status: 0 ok, 1 no path / goal not reached, 2 user error, 3 internal error,
4 result printed but an output file not written

in Python: vegplan (cost model, scenarios, costmaps, make_planner), vegplan.mission
(run_mission, iter_mission), vegplan.bench, vegplan.bridges (Nav2, MCAP), vegplan.plot"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser: every function of :data:`COMMANDS` adds its subcommand."""
    p = Parser(prog="vegplan", description="Plan a ground robot's path through vegetation.",
               formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG)
    common_options(p, top=True)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns an :class:`ExitCode`.

    Whatever happens, the user sees at most one line per problem on stderr: user errors exit 2,
    anything unexpected exits 3 naming the exception (with the traceback under ``--debug`` or
    ``VEGPLAN_DEBUG=1``), an interrupt 130.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    set_debug(debug_wanted(argv))
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show_warning
        try:
            with interrupt_guard() as guard:
                code = int(_main(argv))
            if guard.interrupted:  # an interrupt swallowed on its way (see check_interrupted)
                raise KeyboardInterrupt
            return code
        except KeyboardInterrupt:
            err("interrupted")
            return ExitCode.INTERRUPTED
        except BrokenPipeError:  # the reader of stdout went away (`vegplan plugins | head -1`)
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            return ExitCode.OK
        except VegplanError as e:
            err(f"error: {e}")
            return ExitCode.USAGE_ERROR
        except BaseException as e:  # a bug (ours or a plugin's): one line, the traceback with --debug
            err(f"internal error: {type(e).__name__}: {e} (a bug in vegplan or a plugin"
                 + ("" if debug_enabled() else f"; --debug or {DEBUG_ENV}=1 shows the traceback") + ")")
            debug_traceback(e)
            return ExitCode.INTERNAL_ERROR


def _main(argv: list[str]) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version: argparse exits after printing
        return int(e.code or 0) if isinstance(e.code, int) or e.code is None else ExitCode.USAGE_ERROR
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose or 0, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
