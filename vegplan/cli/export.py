"""The ``vegplan export`` command: a scenario's costmap as a Nav2 ``map_server`` map.

``vegplan export SCENARIO --format nav2 -o DIR [--beliefs FILE] [--seed N] [--mean] [--name NAME]
[--lethal-above C] [--no-inflate]`` writes ``DIR/NAME.pgm``, ``DIR/NAME.yaml`` and
``DIR/nav2_params.yaml`` (see :mod:`vegplan.bridges.nav2`): cells of cost ``C`` (default 250)
or more are exported lethal; ``--no-inflate`` exports the obstacles as drawn (a costmap with
``footprint_radius`` 0) for use under Nav2's own inflation layer, which the parameter file then
configures; by default the obstacles are grown by the scenario's ``footprint_radius``, as vegplan
plans on them, and the parameter file has no inflation layer.

The costmap exported is the one ``vegplan plan SCENARIO --seed N [--beliefs FILE]`` plans on
and a mission starts from: each obstacle's cost drawn from its type's belief with the seed
(numpy ``default_rng(N)``, as ``vegplan plan`` draws), the beliefs being the scenario's priors,
or those of ``--beliefs FILE`` (learned by ``vegplan run --beliefs FILE``; types it lacks take
the priors). With ``--mean`` every obstacle takes its type's belief mean instead (the expected
costmap, no draw). A scenario's static map, when it has one, lies under the obstacles.

Exit status 0, or 2 on a user error (one line on stderr). :func:`add_parser` adds the subcommand
to vegplan's parser; :func:`main` runs it alone.
"""

from __future__ import annotations

import argparse
import dataclasses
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
    ex.add_argument("--mean", action="store_true", help="every obstacle at its type's belief mean (no draw)")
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
    from ..beliefs import BeliefDB, InstanceCosts
    from ..costmap import costmap_for
    from ..scenario import load_scenario
    import numpy as np

    from .._io import check_output_path
    from ..bridges import BridgeError
    from ..bridges.nav2 import write_nav2_map

    out = Path(args.output)
    check_output_path(out, "-o", folder=True, error=BridgeError)  # before the scenario is loaded and drawn
    name = str(args.name)
    if not name or "/" in name or name.startswith("."):
        raise BridgeError(f"--name {name!r}: must be a plain file stem such as 'map'")
    scenario = load_scenario(args.scenario)
    beliefs = scenario.prior_beliefs()
    if args.beliefs:
        beliefs = beliefs.merged(BeliefDB.load(args.beliefs))
    types = scenario.obstacle_types()
    if args.mean:
        costs = np.array([min(max(beliefs[t].mean, 0.0), 254.0) for t in types], dtype=float)
    else:
        costs = InstanceCosts.draw(beliefs, types, np.random.default_rng(args.seed)).costs
    grown_by = 0.0 if args.no_inflate else float(scenario.footprint_radius)
    raster = dataclasses.replace(scenario, footprint_radius=0.0) if args.no_inflate else scenario
    cm = costmap_for(raster, costs)
    if not out.exists():
        try:
            out.mkdir(parents=True)
        except OSError as e:
            raise BridgeError(f"-o {args.output}: cannot create the folder ({e.strerror or e})") from None
    files = write_nav2_map(cm.field, out, name, lethal_above=args.lethal_above, grown_by_m=grown_by,
                           robot_radius_m=float(scenario.footprint_radius))
    sys.stdout.write(f"map      {files.yaml}\nimage    {files.image}\nparams   {files.params}\n"
                     f"size     {cm.field.shape[1]} x {cm.field.shape[0]} cells at {cm.field.resolution} m\n"
                     f"costs    {'belief means' if args.mean else f'drawn with seed {args.seed}'} from "
                     f"{args.beliefs or 'the priors'}\n"
                     f"lethal   cost >= {args.lethal_above:g}; obstacles "
                     f"{'as drawn (for Nav2 inflation)' if args.no_inflate else f'grown by {grown_by:g} m'}\n")
    return 0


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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
