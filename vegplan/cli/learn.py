"""The ``vegplan learn`` command: learn the vegetation costs from a robot's own bags.

``vegplan learn BAG [BAG ...] --scenario SCENARIO [--beliefs FILE] [--learner NAME] [--json]
[--plot FILE.png]`` reads the bags (rosbag2 folders in sqlite3 or mcap storage, ``.mcap`` files,
ROS 1 ``.bag`` files), feeds their odometry and commands to the mission's learning core with the
learner ``NAME`` (default the default learner), as one campaign in time order
(:func:`vegplan.bridges.bag.learn_from_bags`), and prints a per-type table: the measurements, the
belief before and after, and the time in each type. ``--beliefs FILE`` starts from that belief
file when it exists and writes the learnt beliefs back atomically (as ``vegplan run --beliefs``);
``--json`` prints the same as one JSON object with ``beliefs`` keyed by type (``mean``, ``std``,
``n``); ``--plot`` draws the driven path over the map coloured by the measured slowdown, with each
measurement and a belief panel per type.

Exit status 0 (also when the path never touched the map's obstacles: then no file is written
unless resistance cells were learnt, slowdowns where the map shows no vegetation), 2 for a user error (a missing or unreadable bag, no usable topic: one line naming
the file, listing the topics the bag has), 4 when the result was printed but an output file was
not written.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from .common import (
    ExitCode,
    check_png,
    checked_learner_options,
    common_options,
    learner_arguments,
    map_learnt_lines,
    positive_arg,
    print_json,
    read_scenario_and_beliefs,
    report_outputs,
    seed_arg,
    write_output,
)

__all__ = ["add_parser", "cmd_learn"]

log = logging.getLogger(__name__)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``learn`` to an ``argparse`` subparsers object."""
    from ..bridges.bag import DEFAULT_CMD_TOPIC, DEFAULT_FIX_TOPIC, DEFAULT_ODOM_TOPIC, DEFAULT_TF_TOPIC, POSE_SOURCES

    lp: argparse.ArgumentParser = sub.add_parser(
        "learn", help="learn vegetation costs from a robot's bags (rosbag2, mcap, ROS 1)",
        description="Learn the vegetation costs of a scenario from recorded drives (/cmd_vel and /odom), with "
                    "the mission's meter and learner.")
    lp.add_argument("bags", nargs="+", metavar="BAG",
                    help="a rosbag2 folder (sqlite3 or mcap), an .mcap file or a ROS 1 .bag file")
    lp.add_argument("--scenario", required=True, help="the map driven on: a built-in scenario name or a .toml file")
    lp.add_argument("--beliefs", metavar="FILE",
                    help="belief database (JSON) to start from if it exists; the learnt beliefs are written back")
    learner_arguments(lp)
    lp.add_argument("--seed", type=seed_arg, default=0, help="seed of the learner's draws (default 0, as a mission)")
    lp.add_argument("--cmd-topic", default=DEFAULT_CMD_TOPIC,
                    help=f"velocity commands, geometry_msgs/Twist or TwistStamped (default {DEFAULT_CMD_TOPIC})")
    lp.add_argument("--odom-topic", default=DEFAULT_ODOM_TOPIC,
                    help=f"odometry, nav_msgs/Odometry (default {DEFAULT_ODOM_TOPIC})")
    lp.add_argument("--tf-topic", default=DEFAULT_TF_TOPIC, help=f"transforms (default {DEFAULT_TF_TOPIC})")
    lp.add_argument("--fix-topic", default=DEFAULT_FIX_TOPIC,
                    help=f"sensor_msgs/NavSatFix, for --pose fix (default {DEFAULT_FIX_TOPIC})")
    lp.add_argument("--map-frame", default="map", help="the scenario's frame on /tf (default map)")
    lp.add_argument("--pose", choices=POSE_SOURCES, default="auto",
                    help="where the pose comes from: tf (map -> odom composed with the odometry), odom (the "
                         "odometry frame as the map frame), fix (NavSatFix with the scenario's [frame]); auto "
                         "(default): tf where the bag has map -> odom, else odom")
    lp.add_argument("--cmd-timeout", type=positive_arg(float, "--cmd-timeout"), default=0.5, metavar="S",
                    help="a command older than S seconds counts as zero (default 0.5)")
    lp.add_argument("--gap", type=positive_arg(float, "--gap"), default=0.5, metavar="S",
                    help="odometry silent for more than S seconds is a gap (default 0.5)")
    lp.add_argument("--json", action="store_true", help="print the result as one JSON object")
    lp.add_argument("--plot", metavar="FILE.png", help="draw the driven path, the measurements and the beliefs")
    common_options(lp, top=False)
    lp.set_defaults(func=cmd_learn)
    return lp


def _fmt(b: Any) -> str:
    return "-" if b is None else f"N({b.mean:.1f}, {b.std:.1f})"


def _table(r: Any) -> list[str]:
    lines = [f"{'type':10s} {'measured':>8s}  {'before':>16s}  {'after':>16s}  {'time in type':>12s}"]
    for t in r.types():
        b, a = r.beliefs_before.get(t), r.beliefs.get(t)
        lines.append(f"{t:10s} {r.measurements_of(t):8d}  {_fmt(b):>16s}  {_fmt(a):>16s}  "
                     f"{r.time_in_type_s.get(t, 0.0):10.1f} s")
    return lines


def _text(r: Any, beliefs_note: str) -> str:
    lines = [f"learn         scenario {r.scenario.name}, learner {r.learner}, {len(r.bags)} bag(s)"]
    for b in r.bags:
        pose = {"tf": "/tf (map -> odom composed with the odometry)", "odom": "the odometry (odom as the map frame)",
                "fix": "/fix with the scenario's [frame]"}[b.pose_source]
        lines.append(f"bag           {b.path}: {b.duration_s:.1f} s, {len(b)} samples, {b.gaps} gap(s); pose from "
                     f"{pose}; {'header stamps' if b.stamps == 'header' else 'receive times'}")
    if not r.touched:
        lines.append("touched       the path never touched the map's obstacles"
                     + ("" if r.learnt else ": nothing learnt"))
    lines += map_learnt_lines(r.map_learnt)
    lines += _table(r)
    lines.append(f"beliefs       {beliefs_note}")
    return "\n".join(lines)


def cmd_learn(args: argparse.Namespace) -> int:
    """Learn from the bags, write the beliefs and the picture, print the table."""
    from ..bridges.bag import learn_from_bags

    plot = check_png(args.plot)
    learner_options = checked_learner_options(args)
    outputs = {flag: path for flag, path in (("--beliefs", args.beliefs), ("--plot", args.plot)) if path is not None}
    scenario, shared = read_scenario_and_beliefs(args.scenario, args.beliefs, outputs,
                                                 inputs=[("bag", b) for b in args.bags])
    start = shared.loaded if shared is not None else None
    r = learn_from_bags(args.bags, scenario, beliefs=start, learner=args.learner,
                        learner_options=learner_options, seed=args.seed,
                        cmd_topic=args.cmd_topic, odom_topic=args.odom_topic, tf_topic=args.tf_topic,
                        fix_topic=args.fix_topic, map_frame=args.map_frame, pose=args.pose,
                        cmd_timeout_s=args.cmd_timeout, gap_s=args.gap)
    failures: list[tuple[str, BaseException]] = []
    written = None
    if shared is not None and r.learnt:
        e = write_output("--beliefs", lambda: shared.save(r.beliefs, start=r.beliefs_before))
        if e is not None:
            failures.append(("--beliefs", e))
        else:
            written = args.beliefs
    if plot is not None:
        from ..plot.learn import plot_learning

        e = write_output("--plot", lambda: plot_learning(plot, r))
        if e is not None:
            failures.append(("--plot", e))
    if args.json:
        out = r.to_dict()
        out["beliefs_file"] = written
        print_json(out)
    else:
        note = (f"written to {written}" if written else
                "unchanged, no file written" if args.beliefs is not None else "not saved (no --beliefs)")
        sys.stdout.write(_text(r, note) + "\n")
    return report_outputs(failures, ExitCode.OK)
