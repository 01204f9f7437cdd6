"""The ``vegplan export`` command: a scenario's costmap as a Nav2 ``map_server`` map.

``vegplan export SCENARIO --format nav2 -o DIR [--learner NAME] [--beliefs FILE] [--seed N] [--mean]
[--name NAME] [--lethal-above C] [--no-inflate] [--nav2-params BASE]`` writes ``DIR/NAME.pgm``, ``DIR/NAME.yaml`` and
``DIR/nav2_params.yaml`` (see :mod:`vegplan.bridges.nav2`): cells of cost ``C`` (default 250)
or more are exported lethal; ``--no-inflate`` exports the obstacles as drawn (a costmap with
``footprint_radius`` 0) for use under Nav2's own inflation layer, which the parameter file then
configures; by default the obstacles are grown by the scenario's ``footprint_radius``, as vegplan
plans on them, and the parameter file has no inflation layer.

The costmap exported is the one a mission plans its first path on
(:func:`vegplan.bridges.nav2.export_costs`): the planned costs of ``--learner NAME`` (default the
default learner, ``explore``) started from the scenario's priors, or those of ``--beliefs FILE``
(learned by ``vegplan run --beliefs FILE``; types it lacks take the priors), with ``--seed N``;
every solid obstacle, and every type the learner believes solid, lethal. ``--learner paper`` gives
the seed paper's draws, as before (each obstacle's cost drawn from its type's belief with the seed,
as ``vegplan plan`` draws), and ``--mean`` (which implies ``--learner paper``) every obstacle at
its type's belief mean. ``--nav2-params BASE`` writes ``nav2_params.yaml`` as the parameter file
BASE with vegplan's parameters merged in (vegplan's keys win), instead of the overlay alone. A
scenario's static map, when it has one, lies under the obstacles.

Exit status 0, or 2 on a user error (one line on stderr). :func:`add_parser` adds the subcommand
to vegplan's parser; :func:`main` runs it alone.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any, Sequence

from ..errors import VegplanError
from .common import seed_arg

__all__ = ["add_parser", "add_parsers", "cmd_export", "main"]

log = logging.getLogger(__name__)

FORMATS = ("nav2",)


def _lethal_arg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a cost in (0, 254], got {text!r}") from None
    if not 0.0 < v <= 254.0:
        raise argparse.ArgumentTypeError(f"must be a cost in (0, 254], got {text!r}")
    return v


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``export`` to an ``argparse`` subparsers object (``parser.add_subparsers()``)."""
    from ..bridges.nav2 import DEFAULT_LETHAL_ABOVE

    ex: argparse.ArgumentParser = sub.add_parser("export", help="write a scenario's costmap for other tools (a Nav2 map)",
                               description="Write a scenario's costmap as a Nav2 map_server map (PGM + YAML).")
    ex.add_argument("scenario", help="a built-in scenario name or a scenario .toml file")
    ex.add_argument("--format", choices=FORMATS, default="nav2", help="output format (default nav2)")
    ex.add_argument("-o", "--output", metavar="DIR", required=True,
                    help="output folder (created if missing); writes NAME.pgm, NAME.yaml and nav2_params.yaml")
    ex.add_argument("--name", default="map", help="file stem of the map (default map)")
    ex.add_argument("--beliefs", metavar="FILE",
                    help="a belief database (JSON) to draw the costs from instead of the priors")
    ex.add_argument("--seed", type=seed_arg, default=0,
                    help="seed of the cost draws (an integer in [0, 2**63), default 0, as vegplan plan)")
    ex.add_argument("--mean", action="store_true",
                    help="every obstacle at its type's belief mean (no draw; the paper learner's, implies --learner paper)")
    ex.add_argument("--learner", metavar="NAME", default=None,
                    help="the learner whose planned costs are exported (default the default learner, explore; "
                         "'paper' for the seed paper's draws)")
    ex.add_argument("--nav2-params", metavar="BASE", default=None,
                    help="a Nav2 parameter file (e.g. nav2_bringup's params/nav2_params.yaml) to merge vegplan's "
                         "parameters into; the result is written as nav2_params.yaml")
    ex.add_argument("--lethal-above", type=_lethal_arg, default=DEFAULT_LETHAL_ABOVE, metavar="C",
                    help=f"cells of cost C or more (costmap units, in (0, 254]) are exported lethal, occupancy 100 "
                         f"(default {DEFAULT_LETHAL_ABOVE:g})")
    ex.add_argument("--no-inflate", action="store_true",
                    help="export the obstacles as drawn, not grown by the footprint radius (for Nav2's own "
                         "inflation layer)")
    ex.set_defaults(func=cmd_export)
    return ex


def add_parsers(subparsers: Any) -> None:
    """Add ``export`` to an ``argparse`` subparsers object (the old name of :func:`add_parser`)."""
    add_parser(subparsers)


def cmd_export(args: argparse.Namespace) -> int:
    """Run ``vegplan export`` for parsed arguments; returns the exit status."""
    from ..beliefs import BeliefDB
    from ..scenario import load_scenario

    from .._io import check_output_path, check_outputs, inputs_read
    from ..bridges import BridgeError
    from ..bridges.nav2 import check_map_name, export_costmap, load_nav2_params, map_outputs, write_nav2_map

    check_output_path(args.output, "-o", folder=True, error=BridgeError)  # before the scenario is loaded and drawn
    out = Path(args.output)
    name = str(args.name)
    check_map_name(name, what="--name")
    outputs = map_outputs(out, name)
    check_outputs(outputs, error=BridgeError)  # one file each (hard and symbolic links, case), regular or new
    with inputs_read() as inputs:  # the parameter file, the belief file, the scenario and its files
        base = load_nav2_params(args.nav2_params) if args.nav2_params else None
        scenario = load_scenario(args.scenario)
        beliefs = BeliefDB.load(args.beliefs) if args.beliefs else None
    check_outputs(outputs, inputs=inputs, error=BridgeError)  # none over an input, before anything is drawn
    cm = export_costmap(scenario, learner=args.learner, beliefs=beliefs, seed=args.seed, mean=args.mean,
                        inflate=not args.no_inflate)
    grown_by = 0.0 if args.no_inflate else float(scenario.footprint_radius)
    if not out.exists():
        try:
            out.mkdir(parents=True)
        except OSError as e:
            raise BridgeError(f"-o {args.output}: cannot create the folder ({e.strerror or e})") from None
    files = write_nav2_map(cm.field, out, name, lethal_above=args.lethal_above, grown_by_m=grown_by,
                           robot_radius_m=float(scenario.footprint_radius), base_params=base)
    sys.stdout.write(f"map      {files.yaml}\nimage    {files.image}\nparams   {files.params}\n"
                     f"size     {cm.field.shape[1]} x {cm.field.shape[0]} cells at {cm.field.resolution} m\n"
                     f"costs    {_costs_line(args)} from {args.beliefs or 'the priors'}\n"
                     + _cells_line(scenario, beliefs, args)
                     + f"lethal   cost >= {args.lethal_above:g}; obstacles "
                     f"{'as drawn (for Nav2 inflation)' if args.no_inflate else f'grown by {grown_by:g} m'}\n"
                     + _dropped_line(base, args))
    return 0


def _dropped_line(base: Any, args: argparse.Namespace) -> str:
    """The line naming the base file's global costmap layers the parameters drop (empty: none)."""
    from ..bridges.nav2 import dropped_global_layers

    dropped = dropped_global_layers(base, not args.no_inflate)
    if not dropped:
        return ""
    if args.no_inflate:
        kept, where = "[static_layer, inflation_layer]", "between them"
    else:
        kept, where = "[static_layer] (the map is grown already: an inflation layer would grow it again)", \
            "after static_layer"
    return (f"dropped  {args.nav2_params}'s global costmap layers {', '.join(dropped)}: the global costmap is {kept}; "
            f"add a sensor layer such as obstacle_layer back {where} for global plans that see what the sensors see\n")


def _cells_line(scenario: Any, beliefs: Any, args: argparse.Namespace) -> str:
    """The line on the learnt resistance cells painted in (empty without any)."""
    from ..bridges.nav2 import export_learner, learnt_cells
    from ..mission.events import map_learnt

    if learnt_cells(scenario.map_view(), beliefs, export_learner(args.learner, args.mean)) is None:
        return ""
    m = map_learnt(beliefs)  # the same cells: those that cost, and the lethal ones among them
    n, lethal = m["resistance_cells"], m["held_cells"]
    return (f"learnt   {n} resistance cells painted in" + (f", {lethal} lethal" if lethal else "")
            + " (slowdowns where the map shows no vegetation)\n")


def _costs_line(args: argparse.Namespace) -> str:
    from ..bridges.nav2 import PAPER_LEARNER, export_learner

    if args.mean:
        return "belief means (paper learner)"
    name = export_learner(args.learner)
    if name == PAPER_LEARNER:
        return f"paper learner, drawn with seed {args.seed}"
    return f"planned by learner {name} (seed {args.seed}), solids lethal"


def main(argv: Sequence[str] | None = None) -> int:
    """``vegplan``'s parser with only the ``export`` command (its own errors: one line, exit 2)."""
    parser = argparse.ArgumentParser(prog="vegplan")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except VegplanError as e:
        sys.stderr.write(f"vegplan: error: {e}\n")
        return 2
    except OSError as e:
        sys.stderr.write(f"vegplan: error: {e.filename or ''}: {e.strerror or e}\n")
        return 2
