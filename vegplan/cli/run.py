"""``vegplan run``: a whole learning mission in a simulator, with its progress on stderr, its
report on stdout, and its outputs (picture, beliefs, recording, GeoJSON, live view)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Any, Iterator

from .common import (EXIT_NO_PATH, EXIT_OK, UsageError, add_command, check_interrupted, check_plugin_options,
                     check_png, map_learnt_lines, parse_options, port_arg, print_json, report_outputs, seconds_arg, seed_arg,
                     write_output)

__all__ = ["add_parser", "cmd_run"]

DEFAULT_PLOT = "mission.png"
"""The picture ``vegplan run`` writes without ``--plot`` or ``--no-plot``."""

Failures = list[tuple[str, BaseException]]
"""The outputs that could not be written: (option, the exception), reported after the result."""


def _progress(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _output_paths(args: argparse.Namespace, plot: Path | None) -> dict[str, str]:
    """``{option: path}`` of every output file ``run`` will write (an empty name included: it is
    refused, not ignored)."""
    outputs: dict[str, str] = {}
    if args.beliefs is not None:
        outputs["--beliefs"] = args.beliefs
    if plot is not None:
        outputs["--plot"] = args.plot if args.plot is not None else str(plot)
    if args.record is not None:
        outputs["--record"] = args.record
    if args.geojson is not None:
        outputs["--geojson"] = args.geojson
    return outputs


def _run_outputs(args: argparse.Namespace, plot: Path | None, inputs: Any = ()) -> dict[str, str]:
    """Check every output file of ``run`` before the mission starts (:func:`vegplan._io.check_outputs`:
    creatable, a regular file or new, no two naming one file, none inside the ``--record`` folder,
    none naming an input of the run but ``--beliefs`` its own); returns ``{option: path}``."""
    from .._io import check_outputs

    outputs = _output_paths(args, plot)
    record = outputs.get("--record")
    folders = {"--record": "rosbag2 folder"} if record and (record.endswith(("/", os.sep)) or os.path.isdir(record)) \
        else {}
    check_outputs(outputs, folders=folders, inputs=inputs, error=UsageError, rewrites={"--beliefs": "belief file"})
    for flag, path in outputs.items():
        parent = Path(path.rstrip("/" + os.sep) or ".").parent if flag in folders else Path(path).parent
        if not parent.is_dir():
            raise UsageError(f"{flag} {path}: folder {parent} does not exist")
    return outputs


def _how_learns(args: argparse.Namespace) -> str:
    return f"learner {args.learner}" if args.baseline == "learning" else args.baseline


def _options(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The planner's, the simulator's and the learner's options, checked against their option
    tables before anything runs (the learner's too when a baseline that does not learn is chosen)."""
    from ..registry import get_registry

    options = parse_options(args.option)
    sim_options = parse_options(args.sim_option)
    learner_options = parse_options(args.learner_option)
    reg = get_registry()
    if "seeded" in reg.planner(args.planner).spec.capabilities:
        options.setdefault("seed", args.seed)
    check_plugin_options("-o", "planner", args.planner, options)
    check_plugin_options("--sim-option", "simulator", args.sim, sim_options)
    check_plugin_options("--learner-option", "learner", args.learner, learner_options)
    return options, sim_options, learner_options


MAX_LIVE_HOLD_S = 86400.0
"""Longest ``--live-hold`` (a day)."""
LIVE_PACE_RANGE = (0.01, 1e6)
"""``--live-pace``'s range (simulated seconds per wall second): below, a mission of minutes
would take days; above, it is no pace at all."""


def hold_arg(text: str) -> float:
    """``--live-hold``: a finite number of seconds, 0 or more."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, got {text!r}")
    return v


def _check_live(args: argparse.Namespace) -> None:
    """The live options: only with ``--live``, each in its range."""
    if args.live is None:
        given = [f for f, v, unset in (("--live-host", args.live_host, None), ("--live-pace", args.live_pace, None),
                                       ("--live-hold", args.live_hold, None)) if v != unset]
        if given:
            raise UsageError(f"{given[0]} needs --live (the live view it sets is off)")
        return
    lo, hi = LIVE_PACE_RANGE
    if args.live_pace is not None and not lo <= args.live_pace <= hi:
        raise UsageError(f"--live-pace {args.live_pace:g}: must be in [{lo:g}, {hi:g}] simulated seconds per second")
    if args.live_hold is not None and not 0.0 <= args.live_hold <= MAX_LIVE_HOLD_S:
        raise UsageError(f"--live-hold {args.live_hold:g}: must be in [0, {MAX_LIVE_HOLD_S:g}] seconds")


def _config(args: argparse.Namespace, scenario: Any, beliefs: Any,
            options: tuple[dict[str, Any], dict[str, Any], dict[str, Any]]) -> Any:
    """The mission's :class:`~vegplan.mission.MissionConfig` (its mistakes named by option)."""
    from ..mission import MissionConfig

    planner_options, sim_options, learner_options = options
    try:
        config = MissionConfig(scenario, planner=args.planner, planner_options=planner_options, simulator=args.sim,
                               simulator_options=sim_options, baseline=args.baseline, seed=args.seed,
                               beliefs=beliefs, time_limit_s=args.time_limit, learner=args.learner,
                               learner_options=learner_options)
    except ValueError as e:
        raise UsageError(str(e).replace("mission time_limit_s", "--time-limit").replace("mission seed", "--seed")) from None
    if args.live is not None:  # the live view's poses at the control rate
        config = dataclasses.replace(config, progress_every_s=config.control_dt_s)
    return config


def _shared_beliefs(args: argparse.Namespace) -> Any:
    """The ``--beliefs`` file as loaded (a :class:`~vegplan.beliefstore.SharedBeliefFile`: saved
    back with a lock and a merge, should another mission save it meanwhile), or None without it."""
    if args.beliefs is None:
        return None
    from ..beliefstore import SharedBeliefFile

    return SharedBeliefFile.open(args.beliefs)


def _frame(args: argparse.Namespace, scenario: Any) -> Any:
    """The scenario's ``[frame]`` when an output needs it (None otherwise, or without one)."""
    if args.geojson is None and not args.record and args.live is None:
        return None
    from ..bridges.geojson import scenario_frame

    frame = scenario_frame(scenario if Path(args.scenario).is_file() else args.scenario)
    if args.geojson is not None and frame is None:
        raise UsageError(f"--geojson {args.geojson}: scenario {scenario.name} has no [frame], so there is no "
                         "longitude/latitude to write (add a [frame] to the scenario)")
    return frame


def cmd_run(args: argparse.Namespace) -> int:
    """Run the mission, streaming its events through the live view and the recorder."""
    from ..mission import Ended, iter_mission
    from .._io import inputs_read
    from ..scenario import load_scenario

    _check_live(args)
    if args.no_plot and args.plot is not None:
        raise UsageError(f"--plot {args.plot} and --no-plot together: give one")
    plot = None if args.no_plot else check_png(args.plot if args.plot is not None else DEFAULT_PLOT)
    _run_outputs(args, plot)
    options = _options(args)
    with inputs_read() as inputs:  # every file the run reads: no output may name one
        scenario = load_scenario(args.scenario)
        frame = _frame(args, scenario)
        _run_outputs(args, plot, inputs)  # before the belief file is read: it may be the scenario's GeoJSON
        # the file a first mission will write: start from the priors while there is none
        shared = _shared_beliefs(args)
    _run_outputs(args, plot, inputs)  # and no other output over the belief file just read
    beliefs = shared.loaded if shared is not None else None
    config = _config(args, scenario, beliefs, options)
    ended: list[Ended] = []

    def tap(evs: Any) -> Iterator[Any]:  # keeps the Ended event, should an output downstream fail at the end
        for ev in evs:
            check_interrupted()
            if isinstance(ev, Ended):
                ended.append(ev)
            yield ev

    events: Any = tap(iter_mission(config))
    live = None
    if args.live is not None:
        from ..bridges.live import LiveView, route_foxglove_logging

        route_foxglove_logging(quiet=args.quiet)  # -q silences foxglove-sdk; a flood is rate-limited
        start_beliefs = scenario.prior_beliefs().merged(beliefs) if beliefs is not None else scenario.prior_beliefs()
        live = LiveView(args.live, args.live_host or "127.0.0.1", scenario=scenario, frame=frame, beliefs=start_beliefs,
                        pace=args.live_pace)
        events = live.publish(events)
    if args.record is not None:
        from ..bridges.record import record_mission

        events = record_mission(events, args.record, frame=frame)  # a bad path fails here, before the robot moves
    args.shared_beliefs = shared  # what _write_outputs saves the learnt beliefs through
    try:
        return _drive(args, scenario, config, events, ended, plot, frame, live)
    finally:
        if live is not None:
            live.close()


def _drive(args: argparse.Namespace, scenario: Any, config: Any, events: Any, ended: list[Any], plot: Path | None,
           frame: Any, live: Any) -> int:
    """Drive the mission through its events (progress lines on stderr), then finish it."""
    from ..bridges.record import RecordError
    from ..mission import Progress

    quiet = args.quiet or args.json
    if not quiet:
        _progress(f"vegplan run: {scenario.name} with {args.planner} on {args.sim} ({_how_learns(args)}), "
                  f"seed {args.seed}")
    if live is not None and not quiet:
        _progress(f"vegplan run: live view on {live.url} (Foxglove: Open connection, Foxglove WebSocket)")
    report = None
    final = None
    failures: Failures = []
    last_said = -1
    try:
        for ev in events:
            if not quiet:
                _show(ev, scenario, last_said)
            if isinstance(ev, Progress):
                last_said = int(ev.t_s + 1e-6) // 5
    except RecordError as e:  # the mission ran to its end; only its recording is lost
        if not ended:
            raise
        failures.append(("--record", e))
    if ended:
        report, final = ended[-1].report, ended[-1].costmap
    # the report, the beliefs and the other outputs first: a Ctrl-C in the hold loses none of them
    code = _finish_run(args, scenario, config, report, final, failures, plot, frame)
    if live is not None and args.live_hold:
        if not quiet:
            _progress(f"vegplan run: serving the live view {args.live_hold:g} s more (Ctrl-C stops)")
        live.hold(args.live_hold)
    return code


def _show(ev: Any, scenario: Any, last_said: int) -> None:
    """Print a progress line for ``ev`` (stderr): one branch per event type."""
    from ..mission import Bounded, Measured, Planned, Progress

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


def _saves_beliefs(args: argparse.Namespace, config: Any) -> bool:
    return bool(args.beliefs) and config.baseline == "learning"


def _write_outputs(args: argparse.Namespace, scenario: Any, config: Any, report: Any, final: Any,
                   plot: Path | None, frame: Any) -> Failures:
    """Write the outputs left once the mission ended: the beliefs, the picture, the GeoJSON."""
    failures: Failures = []

    def write(what: str, how: Any) -> None:
        failed = write_output(what, how)
        if failed is not None:
            failures.append((what, failed))

    if _saves_beliefs(args, config):
        shared = args.shared_beliefs
        write("--beliefs", lambda: shared.save(report.beliefs, start=scenario.prior_beliefs()))
    if plot is not None and final is not None:
        from ..plot.mission import plot_mission

        title = (f"{scenario.name}: {args.planner} on {args.sim}, {_how_learns(args)}, seed {args.seed}: "
                 f"{report.end.value} after {report.time_driven_s:.1f} s, {report.distance_m:.1f} m, "
                 f"{len(report.measurements)} measurements, {report.replans} replans")
        field = final.field
        write("--plot", lambda: plot_mission(plot, scenario, field, report, title=title))
    if args.geojson is not None and frame is not None:
        from ..bridges.geojson import write_mission_geojson

        costs = [final.obstacle_cost(j) for j in range(len(scenario.obstacles))] if final is not None else None
        write("--geojson", lambda: write_mission_geojson(args.geojson, report, scenario, frame, costs))
    return failures


def _report_text(args: argparse.Namespace, scenario: Any, report: Any) -> str:
    """The mission's report as ``vegplan run`` prints it (without the output files)."""
    d = report.to_dict()
    med = d["planning"]["replan_median_s"]
    n_obs = len({m["obstacle"] for m in report.measurements})
    refined_note = (f" of {n_obs} obstacles (later ones refine a measurement)"
                    if n_obs != len(report.measurements) else "")
    replans = (f" (median {med * 1e3:.1f} ms, max {d['planning']['replan_max_s'] * 1e3:.1f} ms)"
               if med is not None else "")
    lines = [f"scenario      {scenario.name}", f"planner       {args.planner} on {args.sim} ({_how_learns(args)})",
             f"end           {report.end.value} ({'goal reached' if report.reached else 'goal not reached'})",
             f"time driven   {report.time_driven_s:.1f} s", f"distance      {report.distance_m:.1f} m",
             f"measurements  {len(report.measurements)}{refined_note}", f"replans       {report.replans}{replans}",
             f"wall time     {report.wall_s:.1f} s"]
    if report.map_offset is not None:
        dx, dy = scenario.map_offset
        lines.append(f"map shifted   ({report.map_offset[0]:.2f}, {report.map_offset[1]:.2f}) m estimated, map moved back"
                     f"  (scenario's [map] offset ({dx:.2f}, {dy:.2f}) m)")
    if _learns_the_site(report):
        lines += map_learnt_lines(report.map_learnt)
    for name, b in report.beliefs.items():
        if name in scenario.types:
            lines.append(f"belief        {name:8s} N({b.mean:.1f}, {b.std:.1f})  true {report.true_costs[name]:.1f}"
                         f"  ({b.observations} observation{'' if b.observations == 1 else 's'})")
    return "\n".join(lines)


def _learns_the_site(report: Any) -> bool:
    """Whether the mission's learner learns where the map is wrong (its ``resistance``
    attribute): a baseline or the paper learner only carries a belief file's cells."""
    if not report.learner or report.baseline != "learning":
        return False
    from ..learners import learns_resistance

    return learns_resistance(report.learner)


def _written_text(args: argparse.Namespace, config: Any, plot: Path | None, failed: set[str]) -> list[str]:
    """A line per output file written."""
    written = [("picture", "--plot", plot if plot is not None else None),
               ("beliefs", "--beliefs", args.beliefs if _saves_beliefs(args, config) else None),
               ("recording", "--record", args.record or None), ("geojson", "--geojson", args.geojson)]
    return [f"{label:14s}{path}" for label, flag, path in written if path is not None and flag not in failed]


def _finish_run(args: argparse.Namespace, scenario: Any, config: Any, report: Any, final: Any,
                failures: Failures, plot: Path | None, frame: Any) -> int:
    """Write the outputs left (beliefs, picture, GeoJSON), print the report, give the exit code."""
    if report is None:
        raise RuntimeError("the mission ended without an Ended event")
    failures = failures + _write_outputs(args, scenario, config, report, final, plot, frame)
    if args.json:
        print_json(report.to_dict())
    else:
        print(_report_text(args, scenario, report))
        for line in _written_text(args, config, plot, {what for what, _ in failures}):
            print(line)
    sys.stdout.flush()
    return report_outputs(failures, EXIT_OK if report.reached else EXIT_NO_PATH)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``run`` to the ``vegplan`` subparsers."""
    from ..mission.baselines import BASELINES
    from ..learners.base import DEFAULT_LEARNER
    from ..scenario import DEFAULT_SCENARIO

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
    rn.add_argument("--plot", metavar="FILE.png", default=None,
                    help=f"picture of the mission (default {DEFAULT_PLOT})")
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
    rn.add_argument("--live-host", default=None, metavar="ADDRESS",
                    help="address the live view binds (default 127.0.0.1: this machine only)")
    rn.add_argument("--live-pace", type=seconds_arg, default=None, metavar="X",
                    help="hold the mission to X simulated seconds per second (1: real time) so it can be watched")
    rn.add_argument("--live-hold", type=hold_arg, default=None, metavar="S",
                    help="keep serving the live view S seconds after the mission ends")
    rn.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    return rn
