"""The ``vegplan ros2`` command: a live ROS 2 node that learns as the robot drives and feeds Nav2.

``vegplan ros2 SCENARIO [--beliefs FILE] [--learner NAME] [--domain-id N] [--discovery
localhost|subnet] [--twist-stamped] [-r FROM:=TO ...] [--params-file FILE] [--json]`` joins the
ROS 2 graph as a DDS participant (:mod:`vegplan.bridges.ros2`, no rclpy), subscribes ``/cmd_vel``,
``/odom``, ``/tf`` and ``/tf_static``, and publishes ``/vegplan/costmap`` (and its
``_updates``), ``/vegplan/beliefs`` and ``/vegplan/measurements``. It prints the Nav2 static
layer's parameters and writes them to ``--params-file`` (default ``vegplan_nav2_params.yaml``).
``--beliefs FILE`` starts from that file when it exists and writes the beliefs back, atomically,
after every measurement, as a shared belief file (:class:`vegplan.beliefstore.SharedBeliefFile`:
locked, this node's evidence added to the file as it is then, so that robots and missions that
save it meanwhile keep theirs). No output may name an input of the run (``vegplan._io.check_outputs``).

SIGINT (Ctrl-C) or SIGTERM stops it, from the moment the command starts: what had arrived is
learnt, the beliefs are written, what was learnt is printed (further signals are then ignored) (``--json``: one JSON object; the start-up lines then go to stderr), and it
exits 0. Exit 2 for a user error (one line), 4 when the beliefs could not be written at the end.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
from typing import Any

from .common import (
    ExitCode,
    UsageError,
    checked_learner_options,
    common_options,
    learner_arguments,
    positive_arg,
    read_scenario_and_beliefs,
    report_outputs,
    seed_arg,
    write_output,
)

__all__ = ["add_parser", "cmd_ros2"]

log = logging.getLogger(__name__)

DEFAULT_PARAMS_FILE = "vegplan_nav2_params.yaml"


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = -1.0
    if not 0.0 < v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a fraction in (0, 1], got {text!r}")
    return v


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``ros2`` to an ``argparse`` subparsers object."""
    from ..bridges.nav2 import DEFAULT_LETHAL_ABOVE
    from ..bridges.ros2 import DISCOVERY

    rp: argparse.ArgumentParser = sub.add_parser(
        "ros2", help="a live ROS 2 node: learn from /cmd_vel and /odom, publish the costmap for Nav2",
        description="Join the ROS 2 graph (DDS, no rclpy), learn the vegetation costs from /cmd_vel and /odom as "
                    "the robot drives, and publish the learnt costmap for Nav2's static layer. Stop with Ctrl-C or "
                    "SIGTERM.")
    rp.add_argument("scenario", help="the map driven on: a built-in scenario name or a .toml file (frame map)")
    rp.add_argument("--beliefs", metavar="FILE",
                    help="belief database (JSON) to start from if it exists; written back after every measurement")
    learner_arguments(rp)
    rp.add_argument("--seed", type=seed_arg, default=0, help="seed of the learner's draws (default 0, as vegplan learn)")
    rp.add_argument("--domain-id", type=int, default=None, metavar="N",
                    help="the DDS domain (default ROS_DOMAIN_ID, else 0)")
    rp.add_argument("--discovery", choices=DISCOVERY, default="localhost",
                    help="localhost (default: loopback only, no multicast) or subnet (the robot's network: your "
                         "CYCLONEDDS_URI, else Cyclone DDS's defaults)")
    rp.add_argument("--twist-stamped", action="store_true",
                    help="/cmd_vel is geometry_msgs/TwistStamped (times from the header stamps); default "
                         "geometry_msgs/Twist (times as received)")
    rp.add_argument("--best-effort", action="store_true",
                    help="subscribe best-effort (matches a best-effort publisher of /odom or /cmd_vel)")
    rp.add_argument("-r", "--remap", action="append", default=[], metavar="FROM:=TO",
                    help="rename a topic of the node, e.g. -r /cmd_vel:=/robot/cmd_vel (repeatable)")
    rp.add_argument("--map-frame", default="map", help="the scenario's frame on /tf and the costmap's (default map)")
    rp.add_argument("--cmd-timeout", type=positive_arg(float, "--cmd-timeout"), default=0.5, metavar="S",
                    help="a command older than S seconds counts as zero (default 0.5)")
    rp.add_argument("--gap", type=positive_arg(float, "--gap"), default=0.5, metavar="S",
                    help="odometry silent for more than S seconds is a gap (default 0.5)")
    rp.add_argument("--lethal-above", type=float, default=DEFAULT_LETHAL_ABOVE, metavar="C",
                    help=f"cells of cost C or more are occupancy 100 (default {DEFAULT_LETHAL_ABOVE:g}, as vegplan export)")
    rp.add_argument("--no-inflate", action="store_true",
                    help="the obstacles as drawn, not grown by the footprint radius (for Nav2's inflation layer)")
    rp.add_argument("--full-above", type=_fraction, default=0.5, metavar="F",
                    help="a repaint covering more than this fraction of the grid is sent whole (default 0.5)")
    rp.add_argument("--refresh", type=positive_arg(float, "--refresh"), default=2.0, metavar="S",
                    help="a grid made stale by updates is sent whole after S seconds without a change, for "
                         "subscribers that join late (default 2)")
    rp.add_argument("--params-file", metavar="FILE", default=DEFAULT_PARAMS_FILE,
                    help=f"where to write the Nav2 parameters (default {DEFAULT_PARAMS_FILE})")
    rp.add_argument("--json", action="store_true", help="print what was learnt as one JSON object at the end")
    common_options(rp, top=False)
    rp.set_defaults(func=cmd_ros2)
    return rp


def _remaps(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        a, sep, b = item.partition(":=")
        if not sep or not a or not b:
            raise UsageError(f"-r {item!r}: a remapping looks like FROM:=TO, e.g. /cmd_vel:=/robot/cmd_vel")
        out[a] = b
    return out


def _fmt(b: Any) -> str:
    return "-" if b is None else f"N({b['mean']:.1f}, {b['std']:.1f})"


def _text(s: dict[str, Any], note: str) -> str:
    lines = [f"learnt        scenario {s['scenario']}, learner {s['learner']}: {s['samples']} samples, "
             f"{s['measurements']} measurement(s); pose from {s['pose'] or '-'}, {s['stamps']} times",
             f"{'type':10s} {'measured':>8s}  {'before':>16s}  {'after':>16s}  {'time in type':>12s}"]
    for t, b in s["beliefs"].items():
        after = {"mean": b["mean"], "std": b["std"]} if "mean" in b else None
        lines.append(f"{t:10s} {b['n']:8d}  {_fmt(b['before']):>16s}  {_fmt(after):>16s}  {b['time_in_type_s']:10.1f} s")
    heard = ", ".join(f"{n} {k}" for k, n in s["received"].items()) or "nothing"
    lines.append(f"heard         {heard}")
    if s["bad"]:
        lines.append("skipped       " + ", ".join(f"{n} x {k}" for k, n in s["bad"].items()))
    lines.append(f"published     {s['costmaps']} costmap(s), {s['costmap_updates']} update(s)")
    lines.append(f"beliefs       {note}")
    return "\n".join(lines)


class _Stop:
    """SIGINT and SIGTERM set :attr:`asked` (the node stops at its next wake-up). Placed before
    the slow start-up; a third one while the node starts or runs raises ``KeyboardInterrupt``
    (the user insists). Once :attr:`finishing` (the final save and the summary), they are only
    counted: what was learnt is written and printed whole, without a traceback."""

    def __init__(self) -> None:
        self.asked = 0
        self.finishing = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "_Stop":
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.asked += 1
        if self.asked > 2 and not self.finishing:
            raise KeyboardInterrupt

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


class _BeliefSaver:
    """Saves the node's beliefs into the shared ``--beliefs`` file
    (:class:`~vegplan.beliefstore.SharedBeliefFile`: a lock, and this node's evidence added to
    the file as it is now), each save adding what was learnt since the one before."""

    def __init__(self, shared: Any, start: Any) -> None:
        self._shared, self._start = shared, start

    def __call__(self, beliefs: Any) -> None:
        from ..beliefstore import SharedBeliefFile

        self._shared.save(beliefs, start=self._start)
        # the next save's base is what this one added, not the merged file: another robot's
        # evidence in it is not this node's, and must not be taken away again
        self._shared = SharedBeliefFile(self._shared.path, beliefs.within_file_limits().to_json(), None)


def cmd_ros2(args: argparse.Namespace) -> int:
    """Run the node until SIGINT or SIGTERM; print what it learnt."""
    with _Stop() as stop:  # before the slow start-up: a Ctrl-C there stops the node as it comes up
        return _run(args, stop)


def _run(args: argparse.Namespace, stop: _Stop) -> int:
    from .._io import atomic_write
    from ..bridges.ros2 import Ros2Node, TopicLearner, Topics, domain_id, nav2_params_text

    if not 0.0 < args.lethal_above <= 254.0:
        raise UsageError(f"--lethal-above {args.lethal_above:g}: must be a cost in (0, 254]")
    learner_options = checked_learner_options(args)
    topics = Topics().remapped(_remaps(args.remap))
    domain = domain_id(args.domain_id, os.environ)
    outputs = {flag: path for flag, path in (("--beliefs", args.beliefs), ("--params-file", args.params_file))
               if path is not None}
    scenario, shared = read_scenario_and_beliefs(args.scenario, args.beliefs, outputs)
    node = Ros2Node(topics, domain=domain, discovery=args.discovery, best_effort=args.best_effort,
                    stamped=args.twist_stamped)
    # the priors: the base of the types the file lacked, should another robot add them meanwhile
    save = _BeliefSaver(shared, scenario.prior_beliefs()) if shared is not None else None
    learner = TopicLearner(scenario, node.publish, save=save, beliefs=shared.loaded if shared is not None else None,
                           learner=args.learner, learner_options=learner_options, seed=args.seed,
                           stamped=args.twist_stamped, map_frame=args.map_frame, cmd_timeout_s=args.cmd_timeout,
                           gap_s=args.gap, lethal_above=args.lethal_above, inflate=not args.no_inflate,
                           full_above=args.full_above, refresh_s=args.refresh)
    field = learner.costmap.field
    params = nav2_params_text(topics.costmap, field.resolution, learner.grown_by_m,
                              float(learner.scenario.footprint_radius))
    failures: list[tuple[str, BaseException]] = []
    e = write_output("--params-file", lambda: atomic_write(args.params_file, lambda fh: fh.write(params.encode())))
    if e is not None:
        failures.append(("--params-file", e))
    out = sys.stderr if args.json else sys.stdout
    node.open()
    try:
        learner.start()
        out.write(_banner(args, topics, domain, node, field) + "\n# " + f"written to {args.params_file}\n"
                  + params + "listening     (Ctrl-C or SIGTERM to stop)\n")
        out.flush()
        node.spin(learner, lambda: stop.asked > 0)
        stop.finishing = True
        learner.finish()
    finally:
        stop.finishing = True  # from here on a signal is counted, never raised
        node.close()
    written = None
    if save is not None and learner.learnt:
        e = write_output("--beliefs", lambda: save(learner.beliefs))
        if e is not None:
            failures.append(("--beliefs", e))
        else:
            written = args.beliefs
    summary = learner.summary()
    if args.json:
        sys.stdout.write(json.dumps({**summary, "beliefs_file": written}, indent=2) + "\n")
    else:
        note = (f"written to {written}" if written else
                "unchanged, no file written" if args.beliefs is not None else "not saved (no --beliefs)")
        sys.stdout.write(_text(summary, note) + "\n")
    sys.stdout.flush()
    return report_outputs(failures, ExitCode.OK)


def _banner(args: argparse.Namespace, topics: Any, domain: int, node: Any, field: Any) -> str:
    from ..bridges.ros2 import LOCALHOST_CONFIG

    n = topics.names()
    where = ("localhost (the loopback interface, unicast, no multicast"
             + (", over your CYCLONEDDS_URI" if os.environ.get("CYCLONEDDS_URI") else "") + ")"
             if args.discovery == "localhost" else
             "subnet (" + ("your CYCLONEDDS_URI" if os.environ.get("CYCLONEDDS_URI") else "Cyclone DDS's defaults") + ")")
    cmd = "geometry_msgs/msg/TwistStamped" if args.twist_stamped else "geometry_msgs/msg/Twist"
    ros_side = ([f"ros side      give the ROS 2 nodes the same discovery (required on Humble, where ROS_LOCALHOST_ONLY "
                 f"keeps multicast): RMW_IMPLEMENTATION=rmw_cyclonedds_cpp CYCLONEDDS_URI='{LOCALHOST_CONFIG}'"]
                if args.discovery == "localhost" else [])
    return "\n".join([
        f"vegplan ros2  scenario {args.scenario}, learner {args.learner}; DDS domain {domain}, discovery {where}",
        f"subscribes    {n['cmd_vel']} ({cmd}), {n['odom']} (nav_msgs/msg/Odometry), {n['tf']}, {n['tf_static']}",
        f"publishes     {n['costmap']} (nav_msgs/msg/OccupancyGrid, {field.shape[1]} x {field.shape[0]} at "
        f"{field.resolution:g} m, frame {args.map_frame}), {n['costmap_updates']} (map_msgs/msg/OccupancyGridUpdate), "
        f"{n['beliefs']}, {n['measurements']} (std_msgs/msg/String, JSON)",
        *ros_side,
        "nav2          the static layer's parameters:"])
