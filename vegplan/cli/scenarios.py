"""``vegplan scenarios``: the built-in scenarios, one line each (or a JSON list)."""

from __future__ import annotations

import argparse
from typing import Any

from .common import EXIT_OK, add_command, print_json

__all__ = ["add_parser", "cmd_scenarios"]


def cmd_scenarios(args: argparse.Namespace) -> int:
    """List the built-in scenarios: size, obstacles, description (``--json``: types, start, goal too)."""
    from ..scenario import builtin_scenarios, load_scenario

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


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``scenarios`` to the ``vegplan`` subparsers."""
    ss = add_command(sub, "scenarios", cmd_scenarios, "list the built-in scenarios")
    ss.add_argument("--json", action="store_true", help="print a JSON list")
    return ss
