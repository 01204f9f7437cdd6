"""``vegplan plugins``: the installed planner, simulator and learner plugins, and those skipped."""

from __future__ import annotations

import argparse
from typing import Any

from .common import EXIT_OK, add_command, one_line, print_json

__all__ = ["add_parser", "cmd_plugins"]


def cmd_plugins(args: argparse.Namespace) -> int:
    """List the plugins (``--json``: one JSON list, the problems with ``kind`` skipped or conflict)."""
    from ..registry import get_registry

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
        if args.options:
            _print_table(e)
    for pr in problems:
        if pr["kind"] == "skipped":
            print(f"skipped   {pr['plugin']} from {pr['distribution']}: {one_line(pr['reason'])}")
        else:
            print(f"conflict  {pr['name']}: {one_line(pr['reason'])}")
    return EXIT_OK


def _print_table(entry: dict[str, Any]) -> None:
    """A plugin's option table, a line per option: name, type, default, what it takes, its doc."""
    table = entry.get("option_table")
    if table is None:
        print("          (declares no option table: its factory's signature is all there is)")
        return
    if not table:
        print("          (takes no options)")
    for o in table:
        default = "-" if o["default"] is None else o["default"]
        print(f"          {o['name']:22s} {o['type']:6s} default {default!s:10s} {o['accepts']}: {one_line(o['doc'])}")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``plugins`` to the ``vegplan`` subparsers."""
    sp = add_command(sub, "plugins", cmd_plugins, "list installed planner, simulator and learner plugins (and skipped ones)")
    sp.add_argument("--json", action="store_true", help="print a JSON list (with each plugin's option table)")
    sp.add_argument("--options", action="store_true",
                    help="show each plugin's options: type, default, range and what each does")
    return sp
