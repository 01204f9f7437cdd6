"""Build real (unpacked) distributions in a temporary folder, for entry-point discovery tests."""

from __future__ import annotations

import importlib
import sys
import textwrap
from pathlib import Path

REFERENCE = Path(__file__).with_name("reference_dijkstra.py")


def make_dist(folder: Path, dist: str, module: str, source: str, entry_name: str | None = None) -> None:
    """Write ``module.py`` and a ``<dist>-0.1.dist-info`` whose ``vegplan`` entry point names it."""
    (folder / f"{module}.py").write_text(source)
    info = folder / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[vegplan]\n{entry_name or module} = {module}\n")


def dijkstra_plugin_source(planner_name: str = "refdijkstra") -> str:
    """A plugin module: the reference Dijkstra plus a hook registering it."""
    return REFERENCE.read_text() + textwrap.dedent(f"""

        from vegplan import PlannerSpec, hookimpl


        @hookimpl
        def vegplan_planners():
            return [PlannerSpec(name={planner_name!r}, factory=__name__ + ":ReferenceDijkstra",
                                summary="plain reference Dijkstra (tests)", capabilities=("grid", "optimal"))]
        """)


def activate(monkeypatch, folder: Path) -> None:
    monkeypatch.syspath_prepend(str(folder))
    importlib.invalidate_caches()
    for name in list(sys.modules):
        if name.startswith("vp_test_"):
            del sys.modules[name]
