"""``vegplan generate``: seeded random vegetation fields written as scenario TOML files that
``vegplan run``, ``vegplan plan`` and ``vegplan bench`` read (same seed, same field); with
``--site S``, one site's fields for a campaign (``vegplan bench --mode campaign``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .common import EXIT_OK, positive_arg

__all__ = ["add_parser", "cmd_generate", "MAX_GENERATE_COUNT"]

MAX_GENERATE_COUNT = 100_000
"""Most scenarios one ``vegplan generate`` writes."""


def _check_output_path(path: Path, what: str, *, folder: bool) -> None:
    """:func:`vegplan._io.check_output_path`, refusing with a :class:`~vegplan.bench.BenchError`."""
    from .._io import check_output_path
    from ..bench.request import BenchError

    check_output_path(path, what, folder=folder, error=BenchError)


def _size(s: str) -> tuple[float, float]:
    w, sep, h = s.lower().partition("x")
    try:
        size = (float(w), float(h)) if sep else (float(w), float(w))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like WIDTHxHEIGHT in metres (40x30), got {s!r}") from None
    return size


def _mix(s: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in s.split(","):
        k, sep, v = item.partition("=")
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"mix must look like grass=0.6,bush=0.3,tree=0.1, got {s!r}") from None
        if not sep:
            raise argparse.ArgumentTypeError(f"mix must look like grass=0.6,bush=0.3,tree=0.1, got {s!r}")
    return out


def _map_errors(s: str) -> Any:
    from ..generate import parse_map_errors

    try:
        return parse_map_errors(s)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _targets(args: argparse.Namespace, out: Path, single: bool) -> list[tuple[int, Path]]:
    """``(seed, file)`` of each scenario to write."""
    from ..bench.request import BenchError

    if single:
        if not out.parent.is_dir():
            raise BenchError(f"{out}: folder {out.parent} does not exist")
        _check_output_path(out, "OUT", folder=False)
        targets = [(args.seed, out)]
    else:
        if out.suffix == ".toml":
            raise BenchError(f"{out}: with --count {args.count} give a folder, not a .toml file")
        _check_output_path(out, "OUT", folder=True)
        targets = [(args.seed + i, out / f"{args.name or 'random'}-{args.seed + i}.toml") for i in range(args.count)]
    site = args.site
    if site is not None:  # one site's fields: mission k has seed site * 1000 + k, the site's priors
        if not 0 <= site < 2**53:
            raise BenchError(f"--site must be an integer in [0, 2**53), got {site}")
        targets = [(site * 1000 + k, out if single else out / f"site-{site}-{k}.toml")
                   for k in range(1, args.count + 1)]
    return targets


def _name(args: argparse.Namespace, seed: int, single: bool) -> str | None:
    """The scenario's name: ``--name`` (with the seed, for many), a site's field's, or the default."""
    name = (args.name if single else f"{args.name}-{seed}") if args.name else None
    if args.site is not None and not args.name:
        name = f"site-{args.site}-{seed - args.site * 1000}"
    return name


def cmd_generate(args: argparse.Namespace) -> int:
    """Write ``--count`` random scenarios (seeds ``seed`` on) as TOML."""
    from ..bench.request import BenchError
    from ..generate import generate_scenario, write_scenario

    out = Path(args.out)
    if not 1 <= args.count <= MAX_GENERATE_COUNT:
        raise BenchError(f"--count must be in [1, {MAX_GENERATE_COUNT:,}], got {args.count}")
    if not 0 <= args.seed or args.seed + args.count > 2**63:
        raise BenchError(f"--seed must be an integer in [0, 2**63 - count), got {args.seed}")
    single = args.count == 1 and out.suffix == ".toml"
    _check_output_path(args.out, "OUT", folder=not single)  # the name given: "" is no file (Path("") is ".")
    made = single
    for seed, path in _targets(args, out, single):
        try:
            s = generate_scenario(seed, size_m=args.size, density=args.density, mix=args.mix, priors=args.priors,
                                  belts=args.belts, resolution=args.resolution, patch_radius_m=args.patch_radius,
                                  name=_name(args, seed, single), prior_seed=args.site, map_errors=args.map_errors)
        except ValueError as e:  # every argument is checked before anything is drawn, or a file written
            raise BenchError(str(e)) from None
        if not made:  # the folder, once the first scenario is there to go in it
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise BenchError(f"{out}: cannot create the folder ({e.strerror or e})") from None
            made = True
        try:
            write_scenario(path, s)
        except ValueError as e:
            raise BenchError(f"{path}: {e}") from None
        print(f"{path}: {s.description}")
    return EXIT_OK


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``generate`` to the ``vegplan`` subparsers."""
    from ..generate import PRIORS

    g: argparse.ArgumentParser = sub.add_parser("generate", help="write seeded random vegetation scenarios (TOML)",
                              description="Write random vegetation fields as scenario TOML files that `vegplan run`, "
                                          "`vegplan plan` and `vegplan bench` read; same seed, same field.")
    g.add_argument("out", help="the .toml file to write, or a folder with --count N")
    g.add_argument("--seed", type=int, default=0, help="seed (default 0); with --count N, seeds seed..seed+N-1")
    g.add_argument("--count", type=int, default=1, help="how many scenarios (default 1)")
    g.add_argument("--site", type=int, default=None, metavar="S",
                   help="write the --count fields of site S for a campaign (`vegplan bench --mode campaign`): same "
                        "types, true costs and priors, new layouts, named site-S-1, site-S-2, ... (--seed is unused)")
    g.add_argument("--size", type=_size, default=(40.0, 30.0), metavar="WxH", help="field size in m (default 40x30)")
    g.add_argument("--density", type=float, default=4.0, help="obstacles per 100 m^2 (default 4; field has ~9)")
    g.add_argument("--mix", type=_mix, default=None, metavar="TYPE=W,...",
                   help="relative frequency of grass, bush, tree, rock (default grass=0.55,bush=0.3,tree=0.1,rock=0.05)")
    g.add_argument("--priors", choices=PRIORS, default="right",
                   help="the priors: right (near the truth, default), swapped (grass and bush), pessimistic "
                        "(vegetation near-lethal), optimistic (vegetation free), random")
    g.add_argument("--belts", type=int, default=0, help="obstacles in K bands across the way (default 0: anywhere)")
    g.add_argument("--resolution", type=positive_arg(float, "--resolution"), default=0.2, help="cell size in m (0.2)")
    g.add_argument("--patch-radius", type=positive_arg(float, "--patch-radius"), default=2.0,
                   help="mean radius of grass and bush patches in m (default 2)")
    g.add_argument("--map-errors", type=_map_errors, default=None, metavar="KIND=V,...",
                   help="make the robot's map wrong, the world as drawn: mislabel=F (a fraction of the grass and "
                        "bush patches mapped as another type), unmapped=F (a fraction left out of the map), "
                        "offset=M (the map shifted by M metres); e.g. mislabel=0.2,unmapped=0.1,offset=1.0")
    g.add_argument("--name", help="scenario name (default random-<seed>)")
    g.set_defaults(func=cmd_generate)
    return g


